"""A pure-NumPy kinematic backend for very large batches of independent worlds.

:class:`KinematicPhysics` has the interface of
:class:`navbench.world.physics.BatchPhysics` (``poses``, ``contact``,
``step``) and steps every world with a handful of vectorised NumPy calls
instead of one pymunk Space per world, so from about a thousand worlds up it
is the faster engine (``navbench bench`` measures it).

What it models, per sub-step of ``dt / substeps`` (as pymunk does):

* the drive: the body velocity moves towards the control velocity (the chord
  of the commanded arc, :func:`chord_velocities`) by at most the drive's
  traction limit, ``MAX_DRIVE_FORCE * dt_sub / BODY_MASS`` (a vector clamp) and
  ``MAX_DRIVE_TORQUE * dt_sub / inertia`` for the yaw rate, exactly what the
  force-limited pivot and gear joints give a free body; the pose advances
  first, with the velocity of the previous sub-step (Chipmunk's order);
* contacts: after every group of sub-steps in which the body moves at most
  half its radius (so it cannot pass through a wall, however thin), the disc
  is projected out of the static segments and circles it overlaps, deepest
  first, and loses its velocity into them (frictionless, inelastic). A robot
  whose projection does not settle within :data:`MAX_PUSHES` goes back to
  where the move started, so the disc never overlaps a solid.

It agrees with pymunk on contact-free trajectories (to rounding, tests prove
it); in contact it slides without the solver's slop and springiness, and a
robot pushed by several walls at once may stop slightly earlier.
The broad phase is :class:`navbench.world.raycast.Grid`; a robot is checked
only once it has moved farther than its clearance at its last check.
"""

from __future__ import annotations

import math

import numpy as np

from navbench.world import raycast
from navbench.world.epuck import BODY_MASS, BODY_RADIUS, MAX_WHEEL_SPEED, WHEEL_RADIUS, wheel_to_body

MAX_DRIVE_FORCE = 1.0  #: N, traction limit of the drive (0.6 g on 0.16 kg); pymunk's pivot joint too
MAX_DRIVE_TORQUE = 0.05  #: N m, limit of the yaw drive; pymunk's gear joint too
INERTIA = 0.5 * BODY_MASS * BODY_RADIUS**2  #: kg m^2, a uniform disc (pymunk.moment_for_circle)
SUBSTEP = 0.004  #: s, the longest sub-step (8 per 32 ms control step, as the pymunk backend)
MAX_PUSHES = 8  #: projections per move before a robot that still overlaps is sent back
SKIN = 1e-9  #: m, a projected disc ends this far outside the solid (so rounding cannot leave it inside)
CONTACT_SKIN = 2e-4  #: m, a solid this close counts as a contact (pymunk's collision slop)


def default_substeps(dt):
    """Sub-steps of one ``dt`` s control step, none longer than :data:`SUBSTEP` (8 at 32 ms)."""
    return max(1, math.ceil(dt / SUBSTEP - 1e-9))


def chord_velocities(v, w, angle, dt):
    """Velocity (vx, vy) m/s along the chord of each arc of forward speed ``v`` (K,) m/s and
    yaw rate ``w`` (K,) rad/s over ``dt`` s from heading ``angle`` (K,) rad: a body moving
    at it for ``dt`` ends where exact differential-drive kinematics put it."""
    half_turn = 0.5 * w * dt
    with np.errstate(invalid="ignore", divide="ignore"):
        chord = v * np.where(half_turn != 0.0, np.sin(half_turn) / half_turn, 1.0)
    mid = angle + half_turn
    return chord * np.cos(mid), chord * np.sin(mid)


def free_drive(pose, vel, target, n, dt_sub, max_dv, max_dw):
    """``n`` contact-free sub-steps of ``dt_sub`` s: poses (K, 3) m, m, rad with velocities (K, 3)
    m/s, m/s, rad/s driven towards ``target`` (K, 3) by at most ``max_dv`` m/s (a vector clamp)
    and ``max_dw`` rad/s per sub-step, as pymunk's force-limited joints drive a free body.
    Returns the new (pose, vel).

    Once a sub-step clamps no robot, every velocity is within rounding of its target, so no later
    sub-step can clamp one: the clamps are then skipped (the same values). The poses advance by one
    sequential sum (``np.add.accumulate``) of each sub-step's move, in Chipmunk's order (the pose
    moves with the velocity of the last solve, then the solver runs): the bits of one addition per
    sub-step (twin-tested)."""
    moves = np.empty((n + 1,) + np.shape(pose))  # the pose, then each sub-step's velocity
    moves[0] = pose
    max_dv2 = max_dv * max_dv
    clamping = True
    for i in range(n):
        moves[i + 1] = vel
        dv = target - vel
        if clamping:
            norm2 = dv[:, 0] * dv[:, 0] + dv[:, 1] * dv[:, 1]
            over = norm2 > max_dv2
            turn = dv[:, 2]
            steep = np.count_nonzero((turn > max_dw) | (turn < -max_dw))
            if np.count_nonzero(over):
                dv[over, :2] *= (max_dv / np.sqrt(norm2[over]))[:, None]
            elif not steep:
                clamping = False
            if steep:
                np.minimum(np.maximum(turn, -max_dw, out=turn), max_dw, out=turn)
        vel = vel + dv
    np.multiply(moves[1:], dt_sub, out=moves[1:])
    return np.add.accumulate(moves, axis=0)[-1], vel


def free_drive_one(pose, vel, target, n, dt_sub, max_dv, max_dw):
    """:func:`free_drive` of one robot on Python numbers: 3-tuples in and out, the same float
    operations in the same order (so the same bits)."""
    x, y, a = pose
    vx, vy, w = vel
    tx, ty, tw = target
    max_dv2 = max_dv * max_dv
    for _ in range(n):
        dvx, dvy, dw = tx - vx, ty - vy, tw - w
        norm2 = dvx * dvx + dvy * dvy
        if norm2 > max_dv2:
            scale = max_dv / math.sqrt(norm2)
            dvx, dvy = dvx * scale, dvy * scale
        dw = min(max(dw, -max_dw), max_dw)
        x, y, a = x + vx * dt_sub, y + vy * dt_sub, a + w * dt_sub
        vx, vy, w = vx + dvx, vy + dvy, w + dw
    return (x, y, a), (vx, vy, w)


class KinematicPhysics:
    """B worlds with one e-puck disc each, pure NumPy (see the module docstring).

    ``step(wheels (B, 2) rad/s, active (B,) bool)`` clamps wheel speeds to
    +/-6.28 rad/s and returns them; ``poses`` (B, 3) m, m, rad; ``velocity``
    (B, 3) m/s, m/s, rad/s; ``contact`` (B,) bool.
    """

    def __init__(self, worlds, dt, substeps=None, geometry=None):
        self.geometry = geometry if geometry is not None else raycast.BatchGeometry.from_arrays(
            [(w.segments, w.circles) for w in worlds])
        self.dt = float(dt)
        self.substeps = int(substeps) if substeps is not None else default_substeps(self.dt)
        self.dt_sub = self.dt / self.substeps
        top_speed = WHEEL_RADIUS * MAX_WHEEL_SPEED  # m/s, no drive makes the body faster
        if top_speed * self.dt_sub > 0.5 * BODY_RADIUS:  # a move longer than that could pass a thin wall
            raise ValueError(f"kinematic sub-steps must be at most {0.5 * BODY_RADIUS / top_speed:.3f} s, "
                             f"got {self.dt_sub:g} s ({self.substeps} per {self.dt:g} s step)")
        for b, w in enumerate(worlds):
            if w.inside_solid(np.array([w.start[:2]]))[0]:  # boundaries are what is tested: start outside
                raise ValueError(f"world {b} ({w.name}): the robot starts inside a solid")
        self.group = max(1, int(0.5 * BODY_RADIUS / (top_speed * self.dt_sub)))  # sub-steps per contact check
        self.max_dv = MAX_DRIVE_FORCE * self.dt_sub / BODY_MASS
        self.max_dw = MAX_DRIVE_TORQUE * self.dt_sub / INERTIA
        self.poses = np.array([w.start for w in worlds], dtype=float).reshape(-1, 3)
        self.velocity = np.zeros((len(self.poses), 3))
        self.contact = np.zeros(len(self.poses), dtype=bool)
        self.clearance = np.full(len(self.poses), -np.inf)  # m the body may move before it must be checked
        # the disc overlaps no solid; a start that does is pushed out as far as it goes (and never sent back)
        self.clear = np.zeros(len(self.poses), dtype=bool)
        self._resolve(np.arange(len(self.poses)), self.poses[:, :2].copy())
        self.contact[:] = False  # as the pymunk backend: no contact before the first step

    def replace(self, indices, worlds, geometry):
        """Put ``worlds`` in place of worlds ``indices`` (robots at their starts, at rest, as in a new
        :class:`KinematicPhysics`); ``geometry``: the :class:`raycast.BatchGeometry` of the new batch."""
        fresh = KinematicPhysics(worlds, self.dt, self.substeps)
        idx = np.asarray(indices, dtype=np.int64)
        self.geometry = geometry
        for name in ("poses", "velocity", "contact", "clearance", "clear"):
            getattr(self, name)[idx] = getattr(fresh, name)

    def close(self):
        """Nothing to tear down (NumPy arrays only); the physics backends share this call."""

    def step(self, wheels, active=None):
        """Advance the worlds with ``active`` True (default all) one control step; returns clamped wheels."""
        wheels = np.minimum(np.maximum(np.asarray(wheels, dtype=float), -MAX_WHEEL_SPEED), MAX_WHEEL_SPEED)
        idx = np.arange(len(self.poses)) if active is None else np.flatnonzero(active)
        if len(idx) == 0:
            return wheels
        v, w = wheel_to_body(wheels[idx, 0], wheels[idx, 1])
        target = np.empty((len(idx), 3))
        target[:, 0], target[:, 1] = chord_velocities(v, w, self.poses[idx, 2], self.dt)
        target[:, 2] = w
        left = self.substeps
        while left > 0:
            n = min(self.group, left)
            start = self.poses[idx, :2]
            self.poses[idx], self.velocity[idx] = self._drive(self.poses[idx], self.velocity[idx], target, n)
            self._resolve(idx, start)
            left -= n
        return wheels

    def _drive(self, pose, vel, target, n):
        """``n`` contact-free sub-steps of poses (K, 3) with velocities (K, 3) towards ``target`` (K, 3)."""
        return free_drive(pose, vel, target, n, self.dt_sub, self.max_dv, self.max_dw)

    def _resolve(self, idx, start):
        """Project the discs of robots ``idx`` out of the solids they overlap; ``start`` (K, 2):
        where their move began (where a robot that cannot be pushed out goes back to, if it
        was clear there). Updates contact, clearance and clear."""
        self.clearance[idx] -= np.hypot(*(self.poses[idx, :2] - start).T)
        self.contact[idx] = False
        check = idx[self.clearance[idx] <= CONTACT_SKIN]  # the others cannot touch anything yet
        if len(check) == 0:
            return
        origin = start[np.searchsorted(idx, check)]  # (M, 2) where each checked move began
        gathered = self.poses[check, :2]  # (M, 2) where the broad phase looked
        pairs = _Pairs(self.geometry, gathered, check)
        owner, nx, ny, gap, unsided = pairs.gaps(gathered, None)
        self._note_clearance(check, owner, gap)
        pushed = np.zeros(len(check), dtype=bool)
        for _ in range(MAX_PUSHES):
            deep = gap < 0.0
            if not deep.any():
                break
            robot, nx, ny, depth = _deepest(owner[deep], nx[deep], ny[deep], gap[deep], unsided[deep],
                                            self.poses[check, :2] - origin)
            rows = check[robot]
            self.poses[rows, 0] += nx * (depth + SKIN)
            self.poses[rows, 1] += ny * (depth + SKIN)
            into = np.minimum(self.velocity[rows, 0] * nx + self.velocity[rows, 1] * ny, 0.0)
            self.velocity[rows, 0] -= into * nx
            self.velocity[rows, 1] -= into * ny
            pushed[robot] = True
            owner, nx, ny, gap, unsided = pairs.gaps(self.poses[check, :2], robot)
        # still overlapping, or pushed beyond what the broad phase saw: back to the start of the move
        # if that was clear (else the robot stays where the pushes left it, to try again next move)
        stuck = np.zeros(len(check), dtype=bool)
        stuck[owner[gap < 0.0]] = True
        shift = self.poses[check, :2] - gathered
        stuck |= np.hypot(shift[:, 0], shift[:, 1]) > raycast.GRID_REACH - BODY_RADIUS
        back = stuck & self.clear[check]
        if back.any():
            rows = check[back]
            self.poses[rows, :2] = origin[back]
            self.velocity[rows, :2] = 0.0
        self.clear[check] = ~stuck | back
        self.contact[check[pushed]] = True
        self.clearance[check[pushed]] = 0.0  # checked again after any move

    def _note_clearance(self, check, owner, gap):
        """Contacts and clearances of robots ``check`` from the gaps (P,) of their candidate pairs."""
        nearest = np.full(len(check), raycast.GRID_REACH - BODY_RADIUS)  # nothing unlisted is nearer
        np.minimum.at(nearest, owner, gap)
        self.contact[check] = nearest < CONTACT_SKIN
        self.clearance[check] = nearest


class _Pairs:
    """The candidate (robot, solid) pairs of robots at ``centres`` (K, 2) in ``worlds`` (K,),
    from the broad phase: every solid within :data:`raycast.GRID_REACH` of each centre."""

    def __init__(self, geometry, centres, worlds):
        (self.seg_owner, segs), (self.circ_owner, circs) = geometry.grid.query(centres, worlds)
        self.segments = geometry.segments[segs]
        self.circles = geometry.circles[circs]

    def gaps(self, centres, robots=None):
        """(owner (P,), nx, ny, gap, unsided) of the pairs of ``robots`` (indices into ``centres``
        (K, 2), default all): the unit normal (nx, ny) from each solid to the centre, the gap
        (m, negative when the disc overlaps the solid), and True where a centre lies exactly on
        a segment, whose normal is then its perpendicular on either side (NaN on a circle's centre)."""
        seg = None if robots is None else np.flatnonzero(np.isin(self.seg_owner, robots))
        circ = None if robots is None else np.flatnonzero(np.isin(self.circ_owner, robots))
        so = self.seg_owner if seg is None else self.seg_owner[seg]
        s = self.segments if seg is None else self.segments[seg]
        co = self.circ_owner if circ is None else self.circ_owner[circ]
        c = self.circles if circ is None else self.circles[circ]
        px, py = centres[so, 0], centres[so, 1]
        sx, sy = raycast.point_segment_offset(px, py, s[:, 0], s[:, 1], s[:, 2], s[:, 3])
        cx, cy = centres[co, 0] - c[:, 0], centres[co, 1] - c[:, 1]
        owner = np.concatenate([so, co])
        dx, dy = np.concatenate([sx, cx]), np.concatenate([sy, cy])
        dist = np.hypot(dx, dy)
        gap = dist - BODY_RADIUS - np.concatenate([np.zeros(len(so)), c[:, 2]])
        with np.errstate(invalid="ignore", divide="ignore"):
            dx, dy = dx / dist, dy / dist  # NaN where a centre lies on a solid's boundary
        unsided = np.zeros(len(owner), dtype=bool)  # a segment's perpendicular, its side still open
        on_segment = np.flatnonzero(dist[: len(so)] == 0.0)
        if len(on_segment):
            ex, ey = s[on_segment, 2] - s[on_segment, 0], s[on_segment, 3] - s[on_segment, 1]
            length = np.maximum(np.hypot(ex, ey), 1e-300)
            dx[on_segment], dy[on_segment] = -ey / length, ex / length
            unsided[on_segment] = True
        return owner, dx, dy, gap, unsided


def _deepest(owner, nx, ny, gap, unsided, motion):
    """The deepest overlap of each robot among pairs (owner, unit normal (nx, ny), gap < 0,
    unsided): (robots, nx, ny, depth > 0). An unsided normal (a centre exactly on a segment)
    takes the side the robot came from (its ``motion`` (K, 2) reversed); a centre exactly on a
    circle's centre is pushed back along the reversed motion, or along +x if it did not move."""
    order = np.lexsort((gap, owner))
    first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
    robot, nx, ny = owner[first], nx[first], ny[first]
    back = -motion[robot]
    flip = unsided[first] & (back[:, 0] * nx + back[:, 1] * ny < 0.0)
    nx[flip], ny[flip] = -nx[flip], -ny[flip]
    bad = ~np.isfinite(nx)
    if bad.any():
        length = np.hypot(back[bad, 0], back[bad, 1])
        safe = length > 0.0
        nx[bad] = np.where(safe, back[bad, 0] / np.where(safe, length, 1.0), 1.0)
        ny[bad] = np.where(safe, back[bad, 1] / np.where(safe, length, 1.0), 0.0)
    return robot, nx, ny, -gap[first]
