"""Vacuum coverage: the study's random, zigzag, spiral and snake, plus spiral_rect and snake_lanes.

``random``, ``zigzag``, ``spiral`` and ``snake`` follow the study's code
(section 4.4), with ``read_front_obstacle()`` = any of ps0, ps1, ps6, ps7 above
``front_threshold`` and SPEED / TURN_SPEED as parameters. Deviations, each the
least that makes the code work in a closed loop at 32 ms:

* ``random``: the study draws the turn direction anew on every step while the
  obstacle is in front, so the robot dithers in place; the direction is drawn
  once per encounter (latched until the front clears).
* ``zigzag``: the study flips ``zigzag_dir`` on every step while blocked, so
  the arc direction after an encounter is a coin toss of the encounter's length;
  it flips once per encounter.
* ``snake``: the study toggles its turn direction on every step while blocked,
  so it wobbles in place; the toggle happens once per encounter.
* ``spiral``: the study grows ``spiral_angle`` by 0.01 per step, so
  ``sin(spiral_angle)`` oscillates, the curvature cycles every 20 s and the
  robot circles near its start for ever (measured: 2 % of the empty room in
  30 min). The wheel law ``left = SPEED (1 - sin(spiral_angle)), right = SPEED``
  is kept, with ``sin(spiral_angle)`` set from the distance driven so that the
  radius grows like an Archimedean spiral of pitch ``pitch`` (one body width):
  a radius R needs ``sin(spiral_angle) = L / (R + L / 2)`` (L the axle).
* ``zigzag``'s arcs use ``arc_ratio`` (default 0.99) for the study's 0.8: at
  the e-puck's 52 mm axle, 0.8 circles with a 0.23 m radius and never meets a
  wall in an open room (measured: 0.4 % of the empty room in 30 min), where the
  study describes "straight lines at a slight angle".

``spiral_rect`` and ``snake_lanes`` follow the study's text and steer on the
odometry pose (encoders) and the IR, as a real e-puck would (never ``obs["pose"]``:
tested); ``docs/algorithms.md`` has the measurements:

* ``spiral_rect``: straight legs and 90-degree left turns in one spiral frame
  (origin and first heading on odometry): each leg runs along the edge reached
  by the last leg of the direction on its right and ends one ``lane_width``
  beyond the last leg of its own direction, so the legs grow by ``lane_width``
  every two turns and a leg that ended early does not shift the rest. A leg cut
  short by an obstacle goes round it (IR boundary following, boundary on the
  right, the covered side) back onto the leg's line past it and continues (ours:
  the study's spiral turned early and retraced the same strip in clutter). Where
  legs of the same direction met a boundary before (the wall; or one followed
  for 20 lane widths, or ``max_detour`` away from the line, without getting back
  to it, or after going round for as long as 40 lane widths take), the leg
  ends early as in the study. Ours, as spiral-coverage robots do: a spiral is
  spent when a loop (four legs) grows its rectangle by less than ``min_gain`` of
  the area the loop swept (its odometer path x ``lane_width``), or less than
  ``min_gain_walls`` if it went round nothing (the first loop, which gains 2/3,
  is exempt): its rim is boxed in by walls and obstacles or it mostly goes round
  them, and going on would retrace. It is left by a straight run of ``leave_distance`` in a random
  direction, turning a random angle (90-270 degrees) away at obstacles, and a
  new spiral starts where the run ends. It keeps no map: the spiral's frame,
  four edges and four boundaries, and an odometer.
* ``snake_lanes``: boustrophedon; lanes one ``lane_width`` (the body width)
  apart. Ours, so that one sweep covers the whole room: it first drives to a
  wall, squares up to it (ps0 = ps7) and runs the first lane along it; each lane
  end shifts one lane width by following the boundary, away from the first wall.
  A lane that ends more than two lane widths short of the furthest lane end seen
  in its direction met an obstacle, not the wall: it goes round it (boundary
  following) back onto the lane's line and continues the lane. When a shift no
  longer gains ground (the far wall), a new sweep starts at right angles from
  that corner. No map, no planned return (``boustrophedon_online`` does that).
  A lane blocked within one lane width of its start ends at the wall (a shift),
  as going round the boundary it just left would follow it straight back.
  The lane-end test reads ps0/ps7 only: the 45-degree sensors see the wall the
  lane runs along. Ours, a bump on odometry (no bumper on an e-puck): wheels
  driving forward for ``stall_time`` while the odometry moves less than a fifth
  of what they ask is an obstacle the IR misses (a thin plate's end head-on
  between ps0 and ps7): it ends a lane (or the seek) like a seen one, and the
  robot backs off and turns away from the boundary side (``escape_time``),
  during a boundary follow too. A follow that gives up (20 lane widths without
  getting back to the lane's line) starts the next lane where the robot is, but
  never behind the lane after the current one: the sweep never goes back.
  Ours, against a restart loop: the robot remembers where its last
  ``remembered_sweeps`` sweeps started (odometry, a few numbers, no map). A sweep
  never starts within ``revisit_radius`` of one of them (it would repeat that
  sweep): where a sweep ends, or the robot squares up to a wall, that near one,
  the spot is left on spiral_rect's leave run (``leave_distance`` straight, a
  random 90-270 degree turn at obstacles), heading away from the nearest
  remembered origin (within ``leave_spread``, at random; turned onto the
  nearest heading 45-135 degrees away from the boundary, or 90-270 from a wall
  ahead, where it is not one): the old sweep went from there, so the ground
  across is likelier new (in a corridor, further down it). Then the robot drives on to the next boundary and
  starts a sweep there as at the start (square up, first lane along it); after
  ``max_leaves`` runs in a row it starts there anyway (a room that small is
  swept again rather than left for ever). Without it the corner where a sweep ended
  decided the next sweep, deterministically, and a corner became an attractor:
  in a corner pocket sweeps of one or two lanes restarted in the same corner,
  and beside an interior wall sweeps alternated between the two ends of one
  strip (furnished tuning room 308: 23 sweeps in 30 min, flat at 0.16 for 14
  min). The run is random: a deterministic leave (following the boundary) took
  room 308 from the strip to the same spot twice, and back. Uniformly random
  headings (the first version) sent the robot in the maps corridor back over
  the swept part (15 min: 44 % against 83 % without the rule).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navbench.algorithms.base import Controller, Params, no_failure, param
from navbench.algorithms.common import PS_FRONT_WIDE, both, first_of, hold_heading, rotate_towards, spin
from navbench.algorithms.registry import register
from navbench.world.epuck import AXLE_LENGTH, BODY_RADIUS, WHEEL_RADIUS
from navbench.world.raycast import wrap_angle


@dataclass(frozen=True)
class VacuumParams(Params):
    speed: float = param(5.0, "rad/s", "ours", "SPEED: wheel speed while driving (the study names no value)",
                         low=0.0, low_open=True)
    turn_speed: float = param(3.0, "rad/s", "ours", "TURN_SPEED: wheel speed while turning in place",
                              low=0.0, low_open=True)
    front_threshold: float = param(150.0, "raw", "ours", "read_front_obstacle: ps0/ps1/ps6/ps7 above this (~4.5 cm)",
                                   low=0.0, high=4095.0)


def front_obstacle(obs, threshold):
    """(B,) bool: the study's read_front_obstacle() on the four front IR sensors."""
    ir = obs["ir"]
    a, b, c, d = PS_FRONT_WIDE  # max is exact in any order
    return np.maximum(np.maximum(ir[:, a], ir[:, b]), np.maximum(ir[:, c], ir[:, d])) > threshold


class _Vacuum(Controller):
    sensors = frozenset({"ir"})
    task = "coverage"
    Params = VacuumParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        self.was_blocked = np.zeros(len(obs["pose"]), dtype=bool)

    def encounter(self, obs):
        """(blocked (B,), new encounter (B,)): the front is blocked, and was not a step ago."""
        blocked = front_obstacle(obs, self.params.front_threshold)
        new = blocked & ~self.was_blocked
        self.was_blocked = blocked
        return blocked, new


@dataclass(frozen=True)
class RandomParams(VacuumParams):
    turn_probability: float = param(0.05, "-", "study", "chance per step of a random turn step in the open",
                                    low=0.0, high=1.0)


@register
class RandomVacuum(_Vacuum):
    name = "random"
    description = "the study's random vacuum: straight ahead, random spins at obstacles and now and then"
    Params = RandomParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        self.turn = np.ones(len(obs["pose"]))

    def act(self, obs):
        p = self.params
        n = len(obs["pose"])
        blocked, new = self.encounter(obs)
        u = self.rng.uniform("random_vacuum", obs["step"], 3)  # (B, 3): encounter side, chance, side
        self.turn = np.where(new, np.where(u[:, 0] < 0.5, -1.0, 1.0), self.turn)
        wander = ~blocked & (u[:, 1] < p.turn_probability)
        wander_turn = np.where(u[:, 2] < 0.5, -1.0, 1.0)
        wheels = first_of(
            [blocked[:, None], wander[:, None]],
            [spin(-self.turn, p.speed), spin(-wander_turn, p.speed)],  # study: (SPEED*turn, -SPEED*turn)
            default=both(p.speed, p.speed, n),
        )
        return wheels, no_failure(obs)


@dataclass(frozen=True)
class ZigzagParams(VacuumParams):
    arc_ratio: float = param(0.99, "-", "ours", "inner / outer wheel speed on the arcs (the study's 0.8 circles "
                             "in place at the e-puck's scale)", low=0.0, high=1.0)


@register
class ZigzagVacuum(_Vacuum):
    name = "zigzag"
    description = "the study's zigzag vacuum: gentle arcs, sharp turn and arc flip at obstacles"
    Params = ZigzagParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        self.direction = np.ones(len(obs["pose"]))

    def act(self, obs):
        p = self.params
        n = len(obs["pose"])
        blocked, new = self.encounter(obs)
        self.direction = np.where(new, -self.direction, self.direction)
        right_arc = both(p.speed, p.arc_ratio * p.speed, n)
        left_arc = both(p.arc_ratio * p.speed, p.speed, n)
        wheels = first_of(
            [blocked[:, None], (self.direction == 1)[:, None]],
            [both(p.turn_speed, -p.turn_speed, n), right_arc],
            default=left_arc,
        )
        return wheels, no_failure(obs)


@dataclass(frozen=True)
class SpiralParams(VacuumParams):
    pitch: float = param(2 * BODY_RADIUS, "m", "ours", "growth of the spiral's radius per turn: the body width",
                         low=0.01, high=10.0)


@register
class SpiralVacuum(_Vacuum):
    name = "spiral"
    description = "the study's spiral vacuum: left wheel SPEED (1 - sin(spiral_angle)), spin left at obstacles"
    Params = SpiralParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        self.travelled = np.zeros(len(obs["pose"]))

    def act(self, obs):
        p = self.params
        n = len(obs["pose"])
        blocked, _ = self.encounter(obs)
        v = p.speed * WHEEL_RADIUS
        self.travelled = np.where(blocked, self.travelled, self.travelled + v * obs["dt"])
        radius = np.sqrt(p.pitch**2 + p.pitch * self.travelled / np.pi)  # Archimedean spiral
        sin_angle = AXLE_LENGTH / (radius + AXLE_LENGTH / 2)  # the turn that gives that radius
        spiralling = both(p.speed * (1.0 - sin_angle), p.speed, n)
        wheels = np.where(blocked[:, None], both(-p.speed, p.speed, n), spiralling)
        return wheels, no_failure(obs)


@register
class SnakeVacuum(_Vacuum):
    name = "snake"
    description = "the study's snake vacuum: straight runs, spin alternately right and left at obstacles"

    def reset(self, obs, rng):
        super().reset(obs, rng)
        self.toggle = np.zeros(len(obs["pose"]), dtype=bool)

    def act(self, obs):
        p = self.params
        n = len(obs["pose"])
        blocked, new = self.encounter(obs)
        self.toggle = np.where(new, ~self.toggle, self.toggle)
        wheels = first_of(
            [blocked[:, None] & self.toggle[:, None], blocked[:, None]],
            [both(p.speed, -p.speed, n), both(-p.speed, p.speed, n)],
            default=both(p.speed, p.speed, n),
        )
        return wheels, no_failure(obs)


@dataclass(frozen=True)
class LaneParams(VacuumParams):
    lane_width: float = param(2 * BODY_RADIUS, "m", "study", "lane spacing / leg growth: the body width",
                              low=0.01, high=10.0)
    heading_tolerance: float = param(0.02, "rad", "ours", "a turn ends within this of its target heading",
                                     low=0.0, high=np.pi, low_open=True)


DRIVE, TURN = 0, 1


ROUND = 2  # spiral_rect's third state: going round an obstacle on the leg


@dataclass(frozen=True)
class SpiralRectParams(LaneParams):
    max_detour: float = param(10 * 2 * BODY_RADIUS, "m", "ours", "going round an obstacle gives up (it is a "
                              "boundary: the leg ends) beyond this far from the leg's line", low=0.0, high=10.0,
                              low_open=True)
    min_gain: float = param(0.75, "-", "ours", "a spiral is spent when a loop (four legs) that went round an "
                            "obstacle grows its rectangle by less than this fraction of the area the loop swept (path "
                            "x lane_width); it is then left for a new one", low=0.0, high=1.0)
    min_gain_walls: float = param(0.2, "-", "ours", "min_gain of a loop that went round nothing (bounded by walls "
                                  "only; 1/4 when three sides are bounded)", low=0.0, high=1.0)
    leave_distance: float = param(20 * 2 * BODY_RADIUS, "m", "ours", "a spent spiral is left by a straight run "
                                  "of this length (random turns at obstacles); a new spiral starts where it ends",
                                  low=0.0, high=100.0, low_open=True)


@register
class SpiralRect(_Vacuum):
    name = "spiral_rect"
    description = "rectangular spiral on odometry: straight legs, 90-degree turns, legs grow every two turns"
    Params = SpiralRectParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        n = len(obs["pose"])
        odo = obs["odometry"]
        self.state = np.full(n, DRIVE)
        self.origin = np.zeros((n, 2))  # of the spiral's frame (odometry, m)
        self.h0 = np.zeros(n)  # the first leg's heading (rad); leg direction k runs along h0 + k pi/2
        self.turns = np.zeros(n, dtype=np.int64)
        self.edge = np.zeros((n, 4))  # per direction k: where the spiral's last leg of k ended (m along k)
        self.wall_at = np.full((n, 4), np.nan)  # per direction k: furthest boundary a leg could not pass (m)
        self.loop_start = np.zeros((n, 2))  # the spiral's rectangle (m2) and the odometer (m) when its loop began
        self.odometer = np.zeros(n)  # m driven
        self.went_round = np.zeros(n, dtype=bool)  # the current loop went round an obstacle (and back)
        self.leaving = np.zeros(n, dtype=bool)  # on the run from a spent spiral to a new one
        self.run = np.zeros(n)  # m driven since the run began
        self.heading = odo[:, 2].copy()  # the current leg's or run's heading (rad)
        self._restart(np.ones(n, dtype=bool), odo)
        self.hit = np.zeros(n)  # m along the leg where it met the obstacle being gone round
        self.followed = np.zeros(n)  # m driven round it
        self.round_time = np.zeros(n)  # s spent going round it
        self.last = odo[:, :2].copy()

    def _restart(self, where, odo):
        """A new spiral from the odometry pose ``odo`` (B, 3), first leg straight ahead, for ``where`` (B,)."""
        self.origin = np.where(where[:, None], odo[:, :2], self.origin)
        self.h0 = np.where(where, odo[:, 2], self.h0)
        self.turns = np.where(where, 0, self.turns)
        self.edge = np.where(where[:, None], 0.0, self.edge)
        self.wall_at = np.where(where[:, None], np.nan, self.wall_at)
        self.loop_start = np.where(where[:, None], np.column_stack([np.zeros(len(where)), self.odometer]),
                                   self.loop_start)
        self.went_round = np.where(where, False, self.went_round)
        self.leaving = np.where(where, False, self.leaving)
        self.heading = np.where(where, odo[:, 2], self.heading)

    def _coordinates(self, odo):
        """(B, 4) m: the odometry position along each leg direction k (h0 + k pi/2) from the origin."""
        rel = odo[:, :2] - self.origin
        c, s = np.cos(self.h0), np.sin(self.h0)
        east, north = rel[:, 0] * c + rel[:, 1] * s, -rel[:, 0] * s + rel[:, 1] * c
        return np.column_stack([east, north, -east, -north])

    def _line_offset(self, odo):
        """(along (B,), outside (B,)) m: position along the leg, and right of its line (the edge of the
        last leg of the direction on its right)."""
        rows, k = np.arange(len(odo)), self.turns % 4
        coords = self._coordinates(odo)
        return coords[rows, k], coords[rows, (k - 1) % 4] - self.edge[rows, (k - 1) % 4]

    def act(self, obs):
        p = self.params
        odo, ir = obs["odometry"], obs["ir"]
        n = len(odo)
        rows, k = np.arange(n), self.turns % 4
        blocked = np.maximum(ir[:, 0], ir[:, 7]) > p.front_threshold
        moved = np.hypot(*(odo[:, :2] - self.last).T)
        self.followed += moved
        self.run += moved
        self.odometer += moved
        self.last = odo[:, :2].copy()
        along, outside = self._line_offset(odo)
        spiral, driving = ~self.leaving, self.state == DRIVE
        # A leg cut short where legs of this direction met a boundary before (a wall): it ends, as in the
        # study; anywhere else an obstacle: go round it (boundary on the right) and continue the leg.
        wall = self.wall_at[rows, k]
        hit = spiral & driving & blocked
        at_wall = hit & (along >= wall - 2 * p.lane_width)  # NaN: False
        round_ = hit & ~at_wall
        self.hit = np.where(round_, along, self.hit)
        self.followed = np.where(round_, 0.0, self.followed)
        self.round_time = np.where(round_, 0.0, self.round_time + obs["dt"])
        going_round = self.state == ROUND
        back = going_round & (np.abs(outside) < 0.5 * p.lane_width) & (along > self.hit + p.lane_width)
        given_up = (self.followed > 20 * p.lane_width) | (np.abs(outside) > p.max_detour) | (
            self.round_time * p.speed * WHEEL_RADIUS > 40 * p.lane_width)  # wriggling in a corner: as long as 40
        stuck = going_round & ~back & given_up
        self.wall_at[rows, k] = np.where(stuck | at_wall, np.fmax(wall, along), wall)
        state = np.where(round_, ROUND, self.state)
        state = np.where(back, TURN, state)  # back onto the leg's heading, then on along it
        self.went_round |= back
        end_leg = (spiral & driving & ((along >= self.edge[rows, k] + p.lane_width) | at_wall)) | stuck
        self.edge[rows, k] = np.where(end_leg, along, self.edge[rows, k])
        self.turns += end_leg
        # Spent: a loop that grew the spiral's rectangle by less than min_gain of the area it swept (its
        # rim bounded by walls and obstacles, or mostly going round them): going on would retrace.
        loop_done = end_leg & (self.turns % 4 == 0)
        loop_end = loop_done & (self.turns > 4)  # a perfect first loop gains 2/3 only
        rectangle = (self.edge[:, 0] + self.edge[:, 2]) * (self.edge[:, 1] + self.edge[:, 3])
        swept = (self.odometer - self.loop_start[:, 1]) * p.lane_width
        least = np.where(self.went_round, p.min_gain, p.min_gain_walls)
        spent = loop_end & (rectangle - self.loop_start[:, 0] < least * swept)
        self.loop_start = np.where(loop_done[:, None], np.column_stack([rectangle, self.odometer]), self.loop_start)
        self.went_round &= ~loop_done
        self.heading = np.where(spiral, self.h0 + (self.turns % 4) * (np.pi / 2), self.heading)
        state = np.where(end_leg, TURN, state)
        # A spent spiral is left on a straight run in a random direction, turning a random angle away at
        # obstacles; where the run ends a new spiral starts.
        bounce = self.leaving & driving & blocked
        arrived = self.leaving & driving & ~blocked & (self.run >= p.leave_distance)
        if np.any(spent | bounce):
            u = self.rng.uniform("spiral_rect_leave", obs["step"], 1)[:, 0]
            self.heading = np.where(spent, odo[:, 2] + 2 * np.pi * u, self.heading)
            self.heading = np.where(bounce, odo[:, 2] + np.pi * (0.5 + u), self.heading)
        self.leaving |= spent
        self.run = np.where(spent, 0.0, self.run)
        state = np.where(bounce, TURN, state)
        self._restart(arrived, odo)
        turning, error = rotate_towards(odo[:, 2], self.heading, p.turn_speed)
        state = np.where((state == TURN) & (error < p.heading_tolerance), DRIVE, state)
        self.state = state
        if np.any(end_leg | arrived):  # a new leg's line, or a spiral that started on this step
            _, outside = self._line_offset(odo)
        steer = np.where(self.leaving, 0.0, np.clip(4.0 * outside, -0.5, 0.5))  # keep to the leg's line
        wheels = first_of(
            [(state == TURN)[:, None], (state == ROUND)[:, None]],
            [turning, follow_boundary(ir, np.ones(n), p.speed)],
            default=hold_heading(odo[:, 2], self.heading + steer, p.speed),
        )
        return wheels, no_failure(obs)


SEEK, ALIGN, PIVOT, LANE, SHIFT, AROUND, LEAVE = 0, 1, 2, 3, 4, 5, 6
LEAVE_TURNED = 0.3  # rad: a leave run turns in place until within this of its heading, then drives, steering


@dataclass(frozen=True)
class SnakeLanesParams(LaneParams):
    stall_time: float = param(1.0, "s", "ours", "driving forward this long without the odometry moving is a "
                              "bump: the front counts as blocked and the robot backs off and turns away",
                              low=0.0, high=60.0, low_open=True)
    escape_time: float = param(0.6, "s", "ours", "a bump's escape: reverse for half of it, then turn away from "
                               "the boundary side", low=0.0, high=10.0, low_open=True)
    remembered_sweeps: int = param(8, "-", "ours", "the origins of this many recent sweeps are remembered (a "
                                   "ring of numbers, no map)", low=1, high=1000)
    revisit_radius: float = param(4 * 2 * BODY_RADIUS, "m", "ours", "a sweep starting this near a remembered "
                                  "sweep origin (where one ends, or where the robot squares up to a wall) would "
                                  "repeat that sweep: the spot is left first", low=0.0,
                                  high=100.0)
    max_leaves: int = param(2, "-", "ours", "leave runs in a row at most: then a sweep starts where the robot "
                            "squared up, near a remembered origin or not (a room that small is swept again)",
                            low=1, high=1000)
    leave_distance: float = param(20 * 2 * BODY_RADIUS, "m", "ours", "a revisited spot is left by a straight "
                                  "run of this length, random turns at obstacles (spiral_rect's leave run), "
                                  "then straight on to the next boundary", low=0.0, high=100.0, low_open=True)
    leave_spread: float = param(np.pi / 2, "rad", "ours", "a leave run heads away from the remembered sweep origin "
                                "nearest the robot, within +-half this at random (then turned onto the nearest "
                                "heading away from the boundary, if need be)", low=0.0, high=2 * np.pi)


def follow_boundary(ir, side, speed, front_threshold=120.0, side_threshold=100.0, arc_ratio=0.25):
    """Wheel speeds (B, 2) of the IR boundary-following rule (``wall_follow``'s, per robot):
    ``side`` (B,) +1 keeps the boundary on the right, -1 on the left."""
    n = len(ir)
    right = side > 0
    side_reading = np.where(right, np.maximum(ir[:, 1], ir[:, 2]), np.maximum(ir[:, 5], ir[:, 6]))
    diagonal = np.where(right, ir[:, 1], ir[:, 6])
    front = np.maximum(np.maximum(ir[:, 0], ir[:, 7]), diagonal) > front_threshold
    seen = side_reading > side_threshold
    away = spin(side, speed)  # right-hand boundary: turn left in place
    towards = np.where(right[:, None], both(speed, arc_ratio * speed, n), both(arc_ratio * speed, speed, n))
    return first_of([front[:, None], ~seen[:, None]], [away, towards], default=both(speed, speed, n))


def on_arc(angle, low, high):
    """(B,) rad: ``angle`` (B,) where it lies on the arc from ``low`` counter-clockwise to ``high`` (rad, low <=
    high < low + 2 pi), else the arc's nearer end (angles returned in [low, high])."""
    past_low = np.mod(angle - low, 2 * np.pi)
    width = high - low
    beyond = past_low - width  # how far past high; 2 pi - past_low: how far short of low
    return low + np.where(past_low <= width, past_low, np.where(beyond < 2 * np.pi - past_low, width, 0.0))


@register
class SnakeLanes(_Vacuum):
    name = "snake_lanes"
    description = "boustrophedon on odometry from a wall: lanes one body width apart, obstacles gone round"
    Params = SnakeLanesParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        n = len(obs["pose"])
        odo = obs["odometry"]
        self.state = np.full(n, SEEK)
        self.after_turn = np.full(n, LANE)  # the state a PIVOT leads to
        self.h0 = odo[:, 2].copy()  # lane axis heading (rad); lanes run along +-h0
        self.s = np.ones(n)  # the shift direction: h0 + s pi/2
        self.d = np.ones(n)  # the current lane runs along d h0
        self.origin = odo[:, :2].copy()  # of the lane frame
        self.lane_v = np.zeros(n)  # the current lane's offset along the shift direction, m
        self.extent = np.full((n, 2), np.nan)  # furthest lane ends seen along -h0 and +h0 (u, m)
        self.hit = np.zeros((n, 2))  # (u, v) where the current boundary following began
        self.lane_u0 = np.zeros(n)  # u where the current lane (or its continuation) began, m
        self.followed = np.zeros(n)  # m driven along the current boundary
        self.target = odo[:, 2].copy()
        self.align_steps = np.zeros(n, dtype=np.int64)
        self.last = odo[:, :2].copy()
        self.forward = np.zeros(n)  # m/s: the forward speed the last wheel command asked for
        self.stalled = np.zeros(n)  # s spent driving forward without the odometry moving
        self.escape = np.zeros(n)  # s left of a bump's escape (reverse, then turn away)
        self.origins = np.full((n, self.params.remembered_sweeps, 2), np.nan)  # recent sweep origins (odometry, m)
        self.sweeps = np.zeros(n, dtype=np.int64)  # sweeps started; origins[:, sweeps % remembered] is next
        self.leaves = np.zeros(n, dtype=np.int64)  # leave runs since the last sweep started

    def _bump(self, moved, dt):
        """(B,) bool: a bump, the last ``stall_time`` s of forward wheel commands moved the odometry less
        than a fifth of what they asked (``moved`` (B,) m this step): an obstacle the IR misses, e.g. a
        thin plate's end between ps0 and ps7, which the robot is pushing against."""
        p = self.params
        pushing = self.forward > 0.2 * p.speed * WHEEL_RADIUS
        stuck = pushing & (moved < 0.2 * self.forward * dt)
        self.stalled = np.where(stuck, self.stalled + dt, np.where(pushing, 0.0, self.stalled))
        bump = self.stalled > p.stall_time
        self.stalled = np.where(bump, 0.0, self.stalled)
        self.escape = np.where(bump, p.escape_time, np.maximum(self.escape - dt, 0.0))
        return bump

    def _frame(self, odo):
        """(u, v) (B,) m: odometry position along h0 and along the shift direction."""
        rel = odo[:, :2] - self.origin
        c, s = np.cos(self.h0), np.sin(self.h0)
        return rel[:, 0] * c + rel[:, 1] * s, self.s * (-rel[:, 0] * s + rel[:, 1] * c)

    def act(self, obs):
        p = self.params
        odo, ir = obs["odometry"], obs["ir"]
        blocked = np.maximum(ir[:, 0], ir[:, 7]) > p.front_threshold  # ps0/ps7: the 45-degree ones see the lane's wall
        st = self.state
        moved = np.hypot(*(odo[:, :2] - self.last).T)
        self.followed += moved
        self.last = odo[:, :2].copy()
        blocked |= self._bump(moved, obs["dt"])  # a bump ends a lane (or the seek) like an IR-seen boundary
        # SEEK: straight on to the first wall; then square up to it and turn to run along it.
        found = (st == SEEK) & blocked
        st = np.where(found, ALIGN, st)
        self.align_steps = np.where(found, 0, self.align_steps + 1)
        balance = ir[:, 7] - ir[:, 0]  # > 0: the wall is nearer on the left
        squared = (st == ALIGN) & ((np.abs(balance) < 0.1 * np.maximum(ir[:, 0], ir[:, 7])) | (self.align_steps > 60))
        # A sweep starting here would repeat a recent one; but after max_leaves runs in a row (a small room,
        # near remembered origins everywhere) it starts anyway, rather than leave for ever.
        revisit = self._near_origin(odo) & (self.leaves < self.params.max_leaves)
        aligned = squared & ~revisit
        self.h0 = np.where(aligned, odo[:, 2] + np.pi / 2, self.h0)  # the wall on the right
        self.origin = np.where(aligned[:, None], odo[:, :2], self.origin)
        self.s = np.where(aligned, 1.0, self.s)
        self.d = np.where(aligned, 1.0, self.d)
        self.lane_v = np.where(aligned, 0.0, self.lane_v)
        self.extent = np.where(aligned[:, None], np.nan, self.extent)
        self.target = np.where(aligned, self.h0, self.target)
        self.after_turn = np.where(aligned, LANE, self.after_turn)
        st = np.where(aligned, PIVOT, st)
        u, v = self._frame(odo)
        # LANE ends at a boundary: near the furthest lane end seen on this side, it is the wall (shift to
        # the next lane along it); well short of it, an obstacle on the lane (go round it, back to the lane).
        side = (self.d > 0).astype(int)
        known = self.extent[np.arange(len(st)), side]
        short = self.d * (known - u) > 2 * p.lane_width  # NaN (no lane end seen yet): False
        end = (st == LANE) & blocked
        # Blocked within a lane width of the lane's start: the boundary it just left (going round would
        # follow it straight back: a strip retraced for the rest of the run), so shift instead.
        wall_end = end & (~short | (self.d * (u - self.lane_u0) < p.lane_width))
        self.extent[np.arange(len(st)), side] = np.where(
            wall_end, np.where(np.isnan(known), u, np.where(self.d > 0, np.fmax(known, u), np.fmin(known, u))), known)
        st = np.where(wall_end, SHIFT, np.where(end, AROUND, st))
        self.hit = np.where(end[:, None], np.column_stack([u, v]), self.hit)
        self.followed = np.where(end, 0.0, self.followed)
        # SHIFT: follow the boundary until one lane width further; the next lane runs back.
        shifted = (st == SHIFT) & (v >= self.lane_v + p.lane_width)
        far_side = (st == SHIFT) & ~shifted & (self.followed > 4 * p.lane_width)
        self.lane_v = np.where(shifted, self.lane_v + p.lane_width, self.lane_v)
        # AROUND: back on the lane line past the obstacle: on along the lane; gone round too far: a new lane here
        back = (st == AROUND) & (np.abs(v - self.lane_v) < 0.3 * p.lane_width) & (self.d * (u - self.hit[:, 0]) > p.lane_width)
        lost = (st == AROUND) & ~back & (self.followed > 20 * p.lane_width)
        # The new lane is where the robot is, but never behind the next lane: a follow that came back round
        # the obstacle to the covered side set the sweep back, and it went round the same obstacle again.
        self.lane_v = np.where(lost, np.fmax(v, self.lane_v + p.lane_width), self.lane_v)
        turn_back = shifted | lost
        self.d = np.where(turn_back, -self.d, self.d)
        # The far side reached: sweep again across the lanes, from this corner, away from the far wall; but
        # where an earlier sweep started (a corner pocket, the ends of a strip beside a wall) leave the spot first.
        leave, new_sweep, run_done = self._sweep_end(obs, st, far_side, squared, revisit, blocked)
        st = np.where(leave, LEAVE, np.where(run_done, SEEK, st))
        self._remember(new_sweep | aligned, odo)
        self.h0 = np.where(new_sweep, odo[:, 2], self.h0)
        self.s = np.where(new_sweep, np.where(self._follow_side() > 0, 1.0, -1.0), self.s)
        self.origin = np.where(new_sweep[:, None], odo[:, :2], self.origin)
        self.d = np.where(new_sweep, 1.0, self.d)
        self.lane_v = np.where(new_sweep, 0.0, self.lane_v)
        self.extent = np.where(new_sweep[:, None], np.nan, self.extent)
        relane = turn_back | back | new_sweep
        self.target = np.where(relane, self.h0 + np.where(self.d > 0, 0.0, np.pi), self.target)
        st = np.where(relane, PIVOT, st)
        turning, error = rotate_towards(odo[:, 2], self.target, p.turn_speed)
        st = np.where((st == PIVOT) & (error < p.heading_tolerance), self.after_turn, st)
        self.state = st
        u, v = self._frame(odo)
        self.lane_u0 = np.where(relane | aligned, u, self.lane_u0)
        lane_heading = self.h0 + np.where(self.d > 0, 0.0, np.pi)
        steer = np.clip(-self.d * self.s * 4.0 * (v - self.lane_v), -0.5, 0.5)  # back onto the lane line
        n, side = len(st), self._follow_side()
        reverse, turn_away = self.escape > 0.5 * p.escape_time, self.escape > 0.0
        wheels = first_of(
            [reverse[:, None], turn_away[:, None], (st == SEEK)[:, None], (st == ALIGN)[:, None],
             ((st == PIVOT) | ((st == LEAVE) & (error >= LEAVE_TURNED)))[:, None], (st == LANE)[:, None],
             (st == LEAVE)[:, None]],
            [both(-p.speed, -p.speed, n), spin(side, p.turn_speed), both(p.speed, p.speed, n),
             spin(np.sign(balance), 0.5 * p.turn_speed), turning, hold_heading(odo[:, 2], lane_heading + steer, p.speed),
             hold_heading(odo[:, 2], self.target, p.speed)],
            default=follow_boundary(ir, side, 0.6 * p.speed),
        )
        self.forward = 0.5 * WHEEL_RADIUS * (wheels[:, 0] + wheels[:, 1])
        return wheels, no_failure(obs)

    def _from_origins(self, odo):
        """(gap (B, remembered, 2) m from each remembered sweep origin to the odometry position of ``odo``
        (B, 3), NaN where none is remembered yet; its length (B, remembered) m, inf there)."""
        gap = odo[:, None, :2] - self.origins
        dist = np.hypot(gap[..., 0], gap[..., 1])
        return gap, np.where(np.isnan(dist), np.inf, dist)

    def _near_origin(self, odo):
        """(B,) bool: the odometry position of ``odo`` (B, 3) is within revisit_radius of a remembered sweep
        origin."""
        return (self._from_origins(odo)[1] < self.params.revisit_radius).any(axis=1)

    def _away_heading(self, odo):
        """(B,) rad: the heading from the remembered sweep origin nearest the odometry position of ``odo``
        (B, 3) to it (the run leaves that origin behind); 0 where none is remembered."""
        gap, dist = self._from_origins(odo)
        nearest = gap[np.arange(len(gap)), np.argmin(dist, axis=1)]
        return np.arctan2(np.nan_to_num(nearest[:, 1]), np.nan_to_num(nearest[:, 0]))

    def _sweep_end(self, obs, st, far_side, squared, revisit, blocked):
        """(leave (B,), new sweep (B,), run done (B,)) bool: where the spot is left on a straight run (a sweep
        would start ``revisit`` (B,) near a remembered origin: where the sweep ``far_side`` (B,) ends, or where
        the robot ``squared`` (B,) up to a wall), where a new sweep starts here (the other ends), and where a
        run has gone leave_distance (on to the next boundary: SEEK). The run heads away from the nearest
        remembered origin, +-leave_spread / 2 at random, turned onto the nearest heading 45-135 degrees away
        from the boundary (90-270 from a wall ahead) where it is not one, and turns a random 90-270 degrees at
        obstacles (spiral_rect's leave run); ``blocked`` (B,): the front."""
        p = self.params
        leave_side, leave_ahead = far_side & revisit, squared & revisit
        heading = obs["odometry"][:, 2]
        bounce = (st == LEAVE) & blocked & (np.abs(wrap_angle(self.target - heading)) < LEAVE_TURNED)  # driving
        if np.any(leave_side | leave_ahead | bounce):
            u = self.rng.uniform("snake_lanes_leave", obs["step"], 1)[:, 0]
            away = wrap_angle(self._away_heading(obs["odometry"]) + p.leave_spread * (u - 0.5) - heading)
            side = self._follow_side()
            off_side = side * on_arc(side * away, 0.25 * np.pi, 0.75 * np.pi)  # 45-135 degrees to the follow side
            off_wall = on_arc(away, 0.5 * np.pi, 1.5 * np.pi)  # 90-270 degrees: away from a wall ahead
            self.target = np.where(leave_side, heading + off_side, self.target)
            self.target = np.where(leave_ahead, heading + off_wall, self.target)
            self.target = np.where(bounce, heading + np.pi * (0.5 + u), self.target)
        leave = leave_side | leave_ahead
        self.followed = np.where(leave, 0.0, self.followed)
        self.leaves += leave
        done = (st == LEAVE) & ~blocked & (self.followed >= p.leave_distance)
        return leave, far_side & ~revisit, done

    def _remember(self, where, odo):
        """Store the odometry position of ``odo`` (B, 3) as a new sweep's origin, for ``where`` (B,)."""
        rows = np.flatnonzero(where)
        self.origins[rows, self.sweeps[rows] % self.params.remembered_sweeps] = odo[rows, :2]
        self.sweeps[rows] += 1
        self.leaves[rows] = 0

    def _follow_side(self):
        """(B,) +1: a boundary is followed on the right (turning towards the shift side from a lane
        along +h0 with the shift to its left), -1 on the left."""
        return self.d * self.s
