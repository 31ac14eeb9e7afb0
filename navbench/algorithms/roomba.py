"""``roomba``: the multi-mode coverage behaviour iRobot published (Jones & Mass, US 6,809,490).

The patent covers a room with no map by switching between a few behaviours: spot coverage (an
outward spiral), obstacle (wall) following for a while after a bump, and random bounce (straight
runs, a turn by a random angle at each bump), switched on timers and bump counts, with escape
behaviours on top. Here, on the e-puck's IR ring (a "bump" is the front IR above
``front_threshold``) and its odometry heading (never ``obs["pose"]``: tested)::

    start in SPOT
    SPOT:    spiral outwards (radius grows one body width per turn)
             bump                      -> FOLLOW
             radius > spot_radius      -> BOUNCE
    BOUNCE:  straight ahead
             bump: bumps += 1
                   bumps >= follow_after_bumps -> FOLLOW, bumps = 0
                   else                       -> TURN by a random angle away from the bump side
             open_time s without a bump -> SPOT (spot coverage where the floor is open)
    TURN:    spin in place to the drawn heading (odometry), on while the front is still blocked
             -> BOUNCE
             escape_after s turning without a clear front (wedged in a gap: every heading shows an
             obstacle to the 45-degree sensors) -> BOUNCE once straight ahead (ps0, ps7) is clear
             (a bounce bump is then straight ahead blocked, the diagonals being blocked already)
    FOLLOW:  follow the boundary on the right (``wall_follow``'s IR rule, as the Roomba's side brush)
             for a random time in [follow_min_s, follow_max_s] -> TURN away from it (random angle)

Deviations and choices, each with its reason:

* The patent gives the behaviours and the switching rules, not e-puck-scale values: every number
  here (spiral size, follow times, bump count, turn range) is ours, chosen on generator world seeds
  below 1,000 (5 m rooms at clutter 0.1) and listed in :class:`RoombaParams`.
* The bounce turn is uniform in [``turn_min``, ``turn_max``] = [0.5, 2.6] rad away from the bump
  side (the patent: a turn by a random angle; the range is ours). Turns near pi send the robot back
  along the track it just drove, over covered floor; the old [1, pi] covered 0.607 of 20 tuning
  rooms in an hour (median) against 0.633 with [0.5, 2.6] (docs/algorithms.md has the figures).
* A bump is the front IR (ps0, ps1, ps6, ps7 above the threshold, as the study's vacuums), not a
  bumper switch: the e-puck has none, and a contact would push the body.
* Obstacle following ends on a timer rather than a distance: a follower pinned in a corner keeps
  its timer running (the timer and the random turn are what free it here).
* Of the patent's escape behaviours, one: a turn that finds no clear front within ``escape_after``
  ends as soon as straight ahead is clear. Without it the robot, once in a gap about 10 cm wide
  (the generator's ``min_gap``), spins there for the rest of the run (measured on tuning rooms:
  coverage frozen from minute 13 in one of 12 rooms; tested in a 10 cm corridor).
* Random draws come from the run's ``roomba`` noise stream (one block per step for the batch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navbench.algorithms.base import ParamError, no_failure, param
from navbench.algorithms.common import both, first_of, rotate_towards
from navbench.algorithms.registry import register
from navbench.algorithms.vacuum import VacuumParams, _Vacuum, follow_boundary
from navbench.world.epuck import AXLE_LENGTH, BODY_RADIUS, MAX_WHEEL_SPEED, WHEEL_RADIUS
from navbench.world.raycast import wrap_angle

SPOT, BOUNCE, TURN, FOLLOW = 0, 1, 2, 3


@dataclass(frozen=True)
class RoombaParams(VacuumParams):
    spot_radius: float = param(0.3, "m", "ours", "spot coverage ends when the spiral's radius reaches this",
                               low=0.0, high=10.0, low_open=True)
    pitch: float = param(2 * BODY_RADIUS, "m", "ours", "growth of the spot spiral's radius per turn: the body width",
                         low=0.01, high=10.0)
    open_time: float = param(30.0, "s", "ours", "bounce runs this long without a bump start a spot spiral",
                             low=0.0, high=3600.0, low_open=True)
    follow_after_bumps: int = param(6, "-", "ours", "bounce bumps before the next one starts obstacle following",
                                    low=1, high=1000)
    follow_min_s: float = param(3.0, "s", "ours", "shortest obstacle-following episode", low=0.0, high=3600.0)
    follow_max_s: float = param(15.0, "s", "ours", "longest obstacle-following episode", low=0.0, high=3600.0,
                                low_open=True)
    follow_speed: float = param(5.0, "rad/s", "ours", "wheel speed while following an obstacle", low=0.0,
                                high=MAX_WHEEL_SPEED, low_open=True)
    turn_min: float = param(0.5, "rad", "ours", "smallest random bounce turn, away from the bump side",
                            low=0.0, high=np.pi)
    turn_max: float = param(2.6, "rad", "ours", "largest random bounce turn (short of pi: a half turn drives back "
                            "along the track just driven)", low=0.0, high=np.pi, low_open=True)
    heading_tolerance: float = param(0.05, "rad", "ours", "a bounce turn ends within this of its drawn heading",
                                     low=0.0, high=np.pi, low_open=True)
    escape_after: float = param(5.0, "s", "ours", "a turn this long (the front never clear: wedged in a gap) ends "
                                "as soon as straight ahead (ps0, ps7) is clear", low=0.0, high=3600.0, low_open=True)

    def validate(self, where="params"):
        super().validate(where)
        if self.follow_min_s > self.follow_max_s:
            raise ParamError(f"{where}.follow_min_s: must be <= follow_max_s ({self.follow_max_s:g} s), "
                             f"got {self.follow_min_s!r}")
        if self.turn_min > self.turn_max:
            raise ParamError(f"{where}.turn_min: must be <= turn_max ({self.turn_max:g} rad), got {self.turn_min!r}")


@register
class Roomba(_Vacuum):
    name = "roomba"
    description = "iRobot's multi-mode coverage (US 6,809,490): spot spiral, obstacle following, random bounce"
    Params = RoombaParams

    def reset(self, obs, rng):
        super().reset(obs, rng)
        n = len(obs["pose"])
        self.state = np.full(n, SPOT)
        self.travelled = np.zeros(n)  # m along the current spot spiral
        self.clock = np.zeros(n)  # s in the current state (bounce: since the last bump)
        self.follow_for = np.zeros(n)  # s the current obstacle following lasts
        self.bumps = np.zeros(n, dtype=np.int64)
        self.target = obs["odometry"][:, 2].copy()

    def act(self, obs):
        p = self.params
        odo, ir, dt = obs["odometry"], obs["ir"], obs["dt"]
        n = len(odo)
        blocked, new = self.encounter(obs)
        u = self.rng.uniform("roomba", obs["step"], 2)  # (B, 2): turn size, follow time
        st = self.state
        self.clock += dt
        radius = np.sqrt(p.pitch**2 + p.pitch * self.travelled / np.pi)  # Archimedean spiral
        # Which behaviour's condition fires (the previous state's exits):
        spot_bump = (st == SPOT) & blocked
        spot_done = (st == SPOT) & ~blocked & (radius > p.spot_radius)
        ahead_clear = np.maximum(ir[:, 0], ir[:, 7]) <= p.front_threshold
        bounce_bump = (st == BOUNCE) & (new | ~ahead_clear)  # ps0/ps7: after an escape the front is still blocked
        self.bumps += bounce_bump
        to_follow = spot_bump | (bounce_bump & (self.bumps >= p.follow_after_bumps))
        to_turn = (bounce_bump & ~to_follow) | ((st == FOLLOW) & (self.clock >= self.follow_for))
        to_spot = (st == BOUNCE) & ~blocked & (self.clock >= p.open_time)
        turned = (st == TURN) & ((~blocked & (np.abs(wrap_angle(self.target - odo[:, 2])) < p.heading_tolerance))
                                 | (ahead_clear & (self.clock >= p.escape_after)))
        # Turn away from the side the obstacle is on (in FOLLOW it is on the right: turn left).
        right_side = np.maximum(ir[:, 0], ir[:, 1]) >= np.maximum(ir[:, 6], ir[:, 7])
        away = np.where((st == FOLLOW) | right_side, 1.0, -1.0)
        angle = p.turn_min + u[:, 0] * (p.turn_max - p.turn_min)
        self.target = np.where(to_turn, odo[:, 2] + away * angle, self.target)
        self.bumps = np.where(to_follow, 0, self.bumps)
        self.follow_for = np.where(to_follow, p.follow_min_s + u[:, 1] * (p.follow_max_s - p.follow_min_s),
                                   self.follow_for)
        self.travelled = np.where(to_spot, 0.0, self.travelled)
        st = first_of([to_follow, to_turn, to_spot, spot_done | turned], [FOLLOW, TURN, SPOT, BOUNCE], st)
        self.clock = np.where(st != self.state, 0.0, self.clock)
        self.state = st
        # A blocked front at the end of a turn keeps turning the same way.
        self.target = np.where((st == TURN) & blocked & (np.abs(wrap_angle(self.target - odo[:, 2])) < 0.3),
                               self.target + np.sign(wrap_angle(self.target - odo[:, 2]) + 1e-9) * 0.3, self.target)
        spiralling = st == SPOT
        self.travelled = np.where(spiralling, self.travelled + p.speed * WHEEL_RADIUS * dt, self.travelled)
        wheels = both(p.speed, p.speed, n)  # bounce: straight ahead
        if spiralling.any():
            sin_angle = AXLE_LENGTH / (radius + AXLE_LENGTH / 2)  # the turn that gives that radius (see spiral)
            wheels = np.where(spiralling[:, None], both(p.speed * (1.0 - sin_angle), p.speed, n), wheels)
        if (st == TURN).any():
            turning, _ = rotate_towards(odo[:, 2], self.target, p.speed)  # spins as fast as random's
            wheels = np.where((st == TURN)[:, None], turning, wheels)
        if (st == FOLLOW).any():
            wheels = np.where((st == FOLLOW)[:, None], follow_boundary(ir, np.ones(n), p.follow_speed), wheels)
        return wheels, no_failure(obs)

