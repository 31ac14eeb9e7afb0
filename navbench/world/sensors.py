"""e-puck sensor models as pure functions over batched arrays (leading axis B).

IR and ground values are what the Webots devices return (raw units); lidar
ranges are metres; poses are (x, y, theta) in m, m, rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from navbench.world import epuck, raycast
from navbench.world.raycast import TWO_PI


@dataclass(frozen=True)
class SensorConfig:
    """Which sensors to compute, and their noise (defaults: the Webots levels).

    ir, ground, lidar : compute that sensor (a vacuum run pays for no lidar)
    noise : master switch for all sensor and odometry noise
    ir_noise, ground_noise : scale of the Webots lookup-table noise (1 = Webots)
    lidar_beams, lidar_fov (rad), lidar_range (m) : the fan, Webots beam order
    lidar_noise : std-dev as a fraction of ``lidar_range`` (Webots semantics;
        0.0043 is the Robotis LDS-01's value)
    encoder_resolution : rad, quantisation of the wheel encoders (Webots e-puck:
        2 pi / 1000); 0 for continuous encoders
    odometry_noise : relative std-dev of each wheel increment (slip), 0 in Webots
    ground_spot : m, half-width of the ground sensor's footprint: readings blend
        linearly across a line edge over +/- this distance (anti-aliased edges)
    """

    ir: bool = True
    ground: bool = True
    lidar: bool = False
    noise: bool = True
    ir_noise: float = 1.0
    ground_noise: float = 1.0
    lidar_beams: int = 180
    lidar_fov: float = 2 * np.pi
    lidar_range: float = 1.5
    lidar_noise: float = 0.0043
    encoder_resolution: float = epuck.ENCODER_RESOLUTION
    odometry_noise: float = 0.0
    ground_spot: float = 0.002

    def __post_init__(self):
        for name in ("ir_noise", "ground_noise", "lidar_noise", "encoder_resolution",
                     "odometry_noise", "ground_spot"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"sensor setting {name} must be a finite number >= 0, got {value!r}")
        if not (isinstance(self.lidar_beams, (int, np.integer)) and 1 <= self.lidar_beams <= 100_000):
            raise ValueError(f"lidar_beams must be an integer in [1, 100000], got {self.lidar_beams!r}")
        if not (0 < self.lidar_fov <= 2 * np.pi):
            raise ValueError(f"lidar_fov must be in (0, 2 pi] rad, got {self.lidar_fov!r}")
        if not (np.isfinite(self.lidar_range) and self.lidar_range > 0):
            raise ValueError(f"lidar_range must be a positive number of metres, got {self.lidar_range!r}")


def body_to_world(poses, points):
    """Body-frame points (K, 2) at poses (B, 3) -> world points (B, K, 2), m."""
    c = np.cos(poses[:, 2])[:, None]
    s = np.sin(poses[:, 2])[:, None]
    out = np.empty((len(poses), len(points), 2))
    out[..., 0] = poses[:, 0:1] + c * points[:, 0] - s * points[:, 1]
    out[..., 1] = poses[:, 1:2] + s * points[:, 0] + c * points[:, 1]
    return out


#: m, how far from the robot's centre an IR ray can reach (range plus the sensors' offset, rounded up)
IR_REACH = epuck.IR_MAX_RANGE + float(np.max(np.hypot(epuck.IR_POSES[:, 0], epuck.IR_POSES[:, 1]))) + 1e-9


def ir_rays(poses):
    """Origins (B, 8, 2) m and world angles (B, 8) rad of the IR rays ps0..ps7."""
    origins = body_to_world(poses, epuck.IR_POSES[:, :2])
    return origins, poses[:, 2:3] + epuck.IR_POSES[:, 2]


_IR_POSES = epuck.IR_POSES.tolist()


def ir_rays_one(poses):
    """:func:`ir_rays` of one robot (``poses`` (1, 3)) as Python numbers: 8 origins (x, y) m and 8 angles
    rad, by the float operations of :func:`body_to_world` (its cosine and sine from NumPy)."""
    (x, y, theta), = poses.tolist()
    c, s = np.cos(poses[:, 2]).item(), np.sin(poses[:, 2]).item()
    origins = [(x + c * px - s * py, y + s * px + c * py) for px, py, _ in _IR_POSES]
    return origins, [theta + a for _, _, a in _IR_POSES]


def ir_values(distances, noise=None):
    """Raw IR values (B, 8) from distances (m) with the Webots table.

    ``noise``: standard normals of the same shape, scaled by the table's relative
    std-dev, or None for noiseless values. Values are clipped to [0, 4095].
    """
    return ir_noisy(*ir_levels(distances, noise is not None), noise)


def ir_levels(distances, noisy=True):
    """(noise-free raw IR values, their relative noise std-devs or None) at distances (m): the
    parts of :func:`ir_values` that do not depend on the noise."""
    value = np.interp(distances, epuck.IR_TABLE_DISTANCE, epuck.IR_TABLE_VALUE)
    return value, (np.interp(distances, epuck.IR_TABLE_DISTANCE, epuck.IR_TABLE_NOISE) if noisy else None)


def ir_noisy(value, sigma, noise):
    """IR values from their :func:`ir_levels` and standard normals ``noise`` (None: ``value``)."""
    if noise is None:
        return value
    return np.minimum(np.maximum(value * (1.0 + sigma * noise), 0.0), epuck.IR_TABLE_VALUE[0])


def floor_reflectance(lines, line_world, floor, points, spot):
    """Red level of the floor under points (B, K, 2): (B, K) in [0, 1].

    lines: (L, 6) rows (ax, ay, bx, by, half_width, reflectance) of all worlds;
    line_world: (L,) world index; floor: (B,) reflectance of the bare floor.
    Overlapping marks: the darkest wins.
    """
    n_worlds, n_points = points.shape[:2]
    out = np.repeat(np.asarray(floor, dtype=float)[:, None], n_points, axis=1)
    if len(lines) == 0:
        return out
    p = points[line_world]  # (L, K, 2)
    d = raycast.point_segment_distance(p[..., 0], p[..., 1], *(lines[:, i, None] for i in range(4)))
    cover = np.minimum(np.maximum((lines[:, 4, None] + spot - d) / (2.0 * spot), 0.0), 1.0) if spot > 0 else (
        d <= lines[:, 4, None]).astype(float)
    base = out[line_world]
    refl = base - cover * (base - lines[:, 5, None])
    flat = out.reshape(-1)
    idx = (line_world[:, None] * n_points + np.arange(n_points)).ravel()
    np.minimum.at(flat, idx, refl.ravel())
    return flat.reshape(n_worlds, n_points)


def ground_values(reflectance, noise=None):
    """Raw ground-sensor values from floor red levels, with the Webots infra-red model.

    The sensor's 3.3 mm height is divided by the reflection factor f, then
    looked up in the table (0 m -> 1000, 0.016 m -> 300): white ~843, black 300.
    """
    return ground_noisy(*ground_levels(reflectance, noise is not None), noise)


def ground_levels(reflectance, noisy=True):
    """(noise-free raw ground values, their relative noise std-devs or None) over floor red levels:
    the parts of :func:`ground_values` that do not depend on the noise."""
    distance = epuck.GROUND_HEIGHT / epuck.infrared_factor(reflectance)
    value = np.interp(distance, epuck.GROUND_TABLE_DISTANCE, epuck.GROUND_TABLE_VALUE)
    return value, (np.interp(distance, epuck.GROUND_TABLE_DISTANCE, epuck.GROUND_TABLE_NOISE) if noisy else None)


def ground_noisy(value, sigma, noise):
    """Ground values from their :func:`ground_levels` and standard normals ``noise`` (None: ``value``)."""
    if noise is None:
        return value
    return np.maximum(value * (1.0 + sigma * noise), 0.0)


def lidar_ranges(ranges, max_range, noise=None, sigma=0.0):
    """Noisy lidar ranges (B, n): in-range beams get N(0, sigma * max_range), clipped to [0, max_range].

    Beams that hit nothing return exactly ``max_range`` (Webots returns inf).
    ``noise``: standard normals (B, n), or a callable that takes the flat
    indices (H,) of the beams that hit and returns their normals (H,).
    """
    if noise is None or sigma == 0.0:
        return ranges
    if not callable(noise):  # every beam's normals: noise on all, then the beams that missed reset
        return np.where(ranges < max_range, _noisy_ranges(ranges, noise, sigma, max_range), float(max_range))
    flat = (ranges < max_range).ravel().nonzero()[0]
    noisy = _noisy_ranges(ranges.ravel()[flat], noise(flat), sigma, max_range)
    out = np.full(ranges.size, float(max_range))
    out[flat] = noisy
    return out.reshape(ranges.shape)


def _noisy_ranges(ranges, z, sigma, max_range):
    """``ranges`` plus ``z * sigma * max_range``, clipped to [0, max_range] (a new array)."""
    noisy = np.multiply(z, sigma * max_range)
    np.add(ranges, noisy, out=noisy)
    np.maximum(noisy, 0.0, out=noisy)
    return np.minimum(noisy, max_range, out=noisy)


def _rint(q):
    """``np.rint`` of a Python float: half to even, the sign kept (-0.3 -> -0.0), inf and NaN unchanged."""
    return math.copysign(round(q), q) if math.isfinite(q) else q


class Odometry:
    """Wheel encoders and dead-reckoned pose for B robots.

    Encoder angles (B, 2) rad accumulate the wheel rotation implied by each
    step's true body motion (no-slip wheels), plus optional relative slip
    noise, and are read quantised to ``resolution``. The odometry pose (B, 3)
    integrates the quantised increments (midpoint rule) from the start pose.
    """

    def __init__(self, start_poses, resolution):
        self.resolution = resolution
        self.angles = np.zeros((len(start_poses), 2))
        self.readings = np.zeros((len(start_poses), 2))
        self.pose = np.array(start_poses, dtype=float)

    def update(self, old_poses, new_poses, slip=None):
        """Advance with the true poses before and after a step; ``slip``: (B, 2) relative noise."""
        if len(old_poses) == 1 and slip is None:
            old, new = old_poses[0].tolist(), new_poses[0].tolist()
            if all(map(math.isfinite, old + new)):
                return self._update_one(old, new)
        delta = new_poses - old_poses  # (B, 3)
        dtheta = raycast.wrap_angle(delta[:, 2])
        mid = old_poses[:, 2] + 0.5 * dtheta
        ds = delta[:, 0] * np.cos(mid) + delta[:, 1] * np.sin(mid)
        half = 0.5 * epuck.AXLE_LENGTH * dtheta
        wheel = np.empty((len(ds), 2))
        wheel[:, 0], wheel[:, 1] = ds - half, ds + half
        wheel /= epuck.WHEEL_RADIUS
        if slip is not None:
            wheel = wheel * (1.0 + slip)
        self.angles += wheel
        if self.resolution > 0:
            readings = np.rint(self.angles / self.resolution)  # np.round's own kernel, without its wrapper
            readings *= self.resolution
        else:
            readings = self.angles.copy()
        inc = readings - self.readings
        self.readings = readings
        ds_o = 0.5 * epuck.WHEEL_RADIUS * (inc[:, 0] + inc[:, 1])
        dth_o = epuck.WHEEL_RADIUS * (inc[:, 1] - inc[:, 0]) / epuck.AXLE_LENGTH
        heading = self.pose[:, 2] + 0.5 * dth_o
        self.pose[:, 0] += ds_o * np.cos(heading)
        self.pose[:, 1] += ds_o * np.sin(heading)
        self.pose[:, 2] += dth_o

    def _update_one(self, old, new):
        """:meth:`update` for one robot without slip, on Python numbers: the same float operations
        in the same order (sines and cosines from NumPy, as in the batch; twin-tested)."""
        dx, dy, turn = new[0] - old[0], new[1] - old[1], new[2] - old[2]
        dtheta = turn - TWO_PI * math.floor((turn + math.pi) / TWO_PI)  # raycast.wrap_angle
        mid = old[2] + 0.5 * dtheta
        ds = dx * float(np.cos(mid)) + dy * float(np.sin(mid))
        half = 0.5 * epuck.AXLE_LENGTH * dtheta
        a0, a1 = self.angles[0].tolist()
        a0, a1 = a0 + (ds - half) / epuck.WHEEL_RADIUS, a1 + (ds + half) / epuck.WHEEL_RADIUS
        self.angles[0] = a0, a1
        res = self.resolution
        r0, r1 = (_rint(a0 / res) * res, _rint(a1 / res) * res) if res > 0 else (a0, a1)
        old_r0, old_r1 = self.readings[0].tolist()
        self.readings = np.array([[r0, r1]])
        inc0, inc1 = r0 - old_r0, r1 - old_r1
        ds_o = 0.5 * epuck.WHEEL_RADIUS * (inc0 + inc1)
        dth_o = epuck.WHEEL_RADIUS * (inc1 - inc0) / epuck.AXLE_LENGTH
        x, y, theta = self.pose[0].tolist()
        heading = theta + 0.5 * dth_o
        self.pose[0] = x + ds_o * float(np.cos(heading)), y + ds_o * float(np.sin(heading)), theta + dth_o
