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
        self._any_goal = bool(np.isfinite(self.goals).all(axis=1).any())  # else no goal check is needed
        self._check_goal(poses, 0.0, np.ones(n, dtype=bool))

    def at_goal(self, poses):
        """(B,) bool: the body centre is within the tolerance of the goal."""
        d = np.hypot(poses[:, 0] - self.goals[:, 0], poses[:, 1] - self.goals[:, 1])
        return d <= self.tolerance  # NaN goals compare False

    def _check_goal(self, poses, t, active):
        if not self._any_goal:
            return
        reached = active & self.at_goal(poses) & np.isnan(self.time_to_goal)
        self.time_to_goal[reached] = t

    def update(self, old, new, contact, t, active):
        """Account one control step ending at time ``t`` (s) for ``active`` robots."""
        delta = new - old  # (B, 3)
        step = np.hypot(delta[:, 0], delta[:, 1])
        np.add(self.path_length, step, out=self.path_length, where=active)
        np.add(self.turning, np.abs(delta[:, 2]), out=self.turning, where=active)
        touching = contact & active
        if touching.any():
            np.add(self.contact_time, self.dt, out=self.contact_time, where=touching)
            for b in np.flatnonzero(touching & ~self.in_contact):
                self.onsets[b].append(t)
        self.in_contact = np.where(active, contact, self.in_contact)
        self._check_goal(new, t, active)
