"""Per-step accumulators of motion: path length, contacts, goal reaching (batched)."""

from __future__ import annotations

import numpy as np


class MotionMetrics:
    """Path length (m), contact onsets and contact time (s), first goal reach (s) for B robots.

    goals: (B, 2) m, NaN rows for worlds without a goal; tolerance: m.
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
        self._waiting = np.isfinite(self.goals).all(axis=1)  # (B,) has a goal it has not reached yet
        self._check_goal(poses, 0.0)

    def at_goal(self, poses):
        """(B,) bool: the body centre is within the tolerance of the goal."""
        d = np.hypot(poses[:, 0] - self.goals[:, 0], poses[:, 1] - self.goals[:, 1])
        return d <= self.tolerance  # NaN goals compare False

    def _check_goal(self, poses, t, active=None):
        """Record time ``t`` (s) as the first goal reach of the ``active`` robots (None: all) at their goal."""
        if not self._waiting.any():  # no goals, or all of them reached already
            return
        reached = self.at_goal(poses) & self._waiting
        if active is not None:
            reached &= active
        self.time_to_goal[reached] = t
        self._waiting &= ~reached

    def update(self, old, new, contact, t, active=None):
        """Account one control step ending at time ``t`` (s) for ``active`` (B,) bool robots
        (None: all of them)."""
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
        if touching.any():
            np.add(self.contact_time, self.dt, out=self.contact_time, where=touching)
            for b in np.flatnonzero(touching & ~self.in_contact):
                self.onsets[b].append(t)
        self.in_contact = contact.copy() if active is None else np.where(active, contact, self.in_contact)
        self._check_goal(new, t, active)
