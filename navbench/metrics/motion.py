"""Per-step accumulators of motion: path length, contacts, goal reaching (batched)."""

from __future__ import annotations

import numpy as np


#: m, how far beyond its goal tolerance a robot must be known to be for its goal test to be skipped
#: (far more than the rounding of the distances and of the path lengths summed since the last test)
GOAL_SLACK = 1e-9
#: steps after which the goal test runs whatever the margins (bounds the rounding summed in them:
#: 4,096 steps of 1e-14 each, for worlds up to ~100 m, stay far below GOAL_SLACK)
GOAL_RETEST = 4096


class MotionMetrics:
    """Path length (m), contact onsets and contact time (s), first goal reach (s) for B robots.

    goals: (B, 2) m, NaN rows for worlds without a goal; tolerance: m. ``arrived`` (B,) bool,
    read-only: the robot is within the tolerance of its goal at the last update (as :meth:`at_goal`).

    The goal test is skipped while every robot is farther from its goal than it can have
    travelled since its last test: its distance then, less the path since, still exceeds the
    tolerance (by :data:`GOAL_SLACK`), so the test would say no; and at least every
    :data:`GOAL_RETEST` steps.
    """

    def __init__(self, poses, goals, tolerance, dt):
        n = len(poses)
        self.dt = dt
        self.goals = np.asarray(goals, dtype=float).reshape(n, 2)
        self.tolerance = tolerance
        self.path_length = np.zeros(n)
        self.contact_time = np.zeros(n)
        self.onsets = [[] for _ in range(n)]
        self.in_contact = np.zeros(n, dtype=bool)
        self.time_to_goal = np.full(n, np.nan)
        self.turning = np.zeros(n)
        self._has_goal = np.isfinite(self.goals).all(axis=1)
        self._nobody = np.zeros(n, dtype=bool)
        self._nobody.flags.writeable = False
        self._test_goal(poses, 0.0)

    def at_goal(self, poses):
        """(B,) bool: the body centre is within the tolerance of the goal."""
        return self._distance(poses) <= self.tolerance  # NaN goals compare False

    def _distance(self, poses):
        return np.hypot(poses[:, 0] - self.goals[:, 0], poses[:, 1] - self.goals[:, 1])

    def _test_goal(self, poses, t, active=None):
        """Test every robot at ``poses``: set ``arrived`` and the margins, and record time ``t`` (s)
        as the first goal reach of the ``active`` robots (None: all) that arrived."""
        d = self._distance(poses)
        self.arrived = d <= self.tolerance  # NaN goals compare False
        self._untested = 0  # steps since this test
        self._margin = np.where(self._has_goal, d - self.tolerance, np.inf)  # m to travel before arriving
        reached = self.arrived & np.isnan(self.time_to_goal)
        if active is not None:
            reached &= active
        self.time_to_goal[reached] = t

    def update(self, old, new, contact, t, active=None):
        """Account one control step ending at time ``t`` (s) for ``active`` (B,) bool robots
        (None: all of them)."""
        if len(new) == 1 and (active is None or active[0]):
            return self._update_one(old[0].tolist(), new[0].tolist(), bool(contact[0]), t)
        delta = new - old  # (B, 3)
        step = np.hypot(delta[:, 0], delta[:, 1])
        turn = np.abs(delta[:, 2])
        if active is None:
            self.path_length += step
            self.turning += turn
            touching = contact
        else:
            np.add(self.path_length, step, out=self.path_length, where=active)
            np.add(self.turning, turn, out=self.turning, where=active)
            touching = contact & active
        if np.count_nonzero(touching):  # count_nonzero: NumPy's cheapest any()
            np.add(self.contact_time, self.dt, out=self.contact_time, where=touching)
            for b in np.flatnonzero(touching & ~self.in_contact):
                self.onsets[b].append(t)
        self.in_contact = contact.copy() if active is None else np.where(active, contact, self.in_contact)
        self._margin -= step  # finished robots do not move; a NaN step makes the margin NaN: tested
        self._after_step(np.count_nonzero(self._margin > GOAL_SLACK) == len(self._margin), new, t, active)

    def _update_one(self, old, new, touching, t):
        """:meth:`update` for one robot, poses as Python numbers: the same float operations
        (the distance by NumPy's hypot, as in the batch; twin-tested)."""
        step = float(np.hypot(new[0] - old[0], new[1] - old[1]))
        self.path_length[0] += step
        self.turning[0] += abs(new[2] - old[2])
        if touching:
            self.contact_time[0] += self.dt
            if not self.in_contact[0]:
                self.onsets[0].append(t)
        self.in_contact = np.array([touching])
        self._margin[0] -= step
        self._after_step(self._margin[0] > GOAL_SLACK, np.array([new]), t)

    def _after_step(self, clear, poses, t, active=None):
        """Skip the goal test if every margin holds (``clear``; False where a margin is NaN) and the
        last test is fewer than :data:`GOAL_RETEST` steps back, else test at ``poses``."""
        self._untested += 1
        if clear and self._untested < GOAL_RETEST:
            self.arrived = self._nobody
        else:
            self._test_goal(poses, t, active)
