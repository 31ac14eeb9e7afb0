"""Hybrid physics: pymunk only where contact is possible.

:class:`HybridPhysics` is :class:`navbench.world.physics.BatchPhysics` with one
change. A robot that cannot reach a solid within the control step (its free
flag: no solid within the free reach, twice the top speed times the step plus
5 mm beyond the body, when the step begins) does not step its pymunk Space: it
advances by the kinematic backend's free-motion model
(:func:`navbench.world.kinematic.free_drive`), vectorised over every such robot
of the batch. A robot within reach steps its own Space exactly as
``BatchPhysics`` does, contacts and all.

State is handed over at each switch: a robot leaving its Space takes the
body's velocity and yaw rate into :attr:`HybridPhysics.velocity`; a robot
entering it has its pose, velocity and yaw rate written into the body first.
The drive joints' accumulated impulses (Chipmunk's warm start) cannot be set
through Chipmunk's API and are left as the Space last had them; a robot that
enters its Space runs the full solver count (it is near a solid), which
settles them (tests: over 60 s of abrupt commands the free motion agrees with
pymunk within 1e-9 m, and in cluttered rooms the trajectories stay within the
drift of the solver).

The switch rule reads the robot's own state only, so a world moves the same
alone and in any batch (tested bit for bit). A lone robot glides on Python
numbers by the same float operations (twin-tested).
"""

from __future__ import annotations

import numpy as np
from pymunk._chipmunk import lib

from navbench.world.epuck import BODY_MASS, MAX_WHEEL_SPEED, wheel_to_body
from navbench.world.kinematic import INERTIA, MAX_DRIVE_FORCE, MAX_DRIVE_TORQUE, free_drive, free_drive_one
from navbench.world.physics import BatchPhysics


class HybridPhysics(BatchPhysics):
    """B worlds: free robots glide by the kinematic model, the others step pymunk.

    Same interface as :class:`BatchPhysics` (``poses`` (B, 3), ``contact`` (B,), ``step``);
    ``velocity`` (B, 3) m/s, m/s, rad/s holds the state of robots outside their Space.
    """

    def __init__(self, worlds, dt, substeps):
        super().__init__(worlds, dt, substeps)
        self.velocity = np.zeros((len(self.spaces), 3))
        self.in_space = np.ones(len(self.spaces), dtype=bool)  # the Space's body holds the robot's state
        self._anchor_rows = np.array(self._anchors, dtype=float).reshape(-1, 3)  # _anchors as an array
        self._max_dv = MAX_DRIVE_FORCE * self.dt_sub / BODY_MASS
        self._max_dw = MAX_DRIVE_TORQUE * self.dt_sub / INERTIA

    def replace(self, indices, worlds):
        """:meth:`BatchPhysics.replace`: fresh robots, at rest in their Spaces, in worlds ``indices``."""
        super().replace(indices, worlds)
        for b in (int(i) for i in indices):
            self.velocity[b], self.in_space[b], self._anchor_rows[b] = 0.0, True, self._anchors[b]

    def step(self, wheels, active=None):
        """Step the worlds with ``active`` True (default all); returns clamped wheels (B, 2)."""
        if len(self.spaces) == 1:
            return super().step(wheels, active)  # the lone path: _step_one, through _advance below
        wheels = np.minimum(np.maximum(np.asarray(wheels, dtype=float), -MAX_WHEEL_SPEED), MAX_WHEEL_SPEED)
        idx = self._every if active is None else np.flatnonzero(active)
        if len(idx) == 0:
            return wheels
        rows = self._rows(idx)
        v, w = wheel_to_body(wheels[rows, 0], wheels[rows, 1])
        vx, vy, yaw_rate = self._control_velocities(v, w, self.poses[rows, 2])
        free = self._free[idx]  # a copy: gliding renews the flags
        if free.all():  # the common case: no subsets to gather
            self._glide(idx, np.stack([vx, vy, yaw_rate], axis=1))
            return wheels
        if np.count_nonzero(free):
            self._glide(idx[free], np.stack([vx[free], vy[free], yaw_rate[free]], axis=1))
        rigid = ~free
        self._step_spaces(idx[rigid], vx[rigid], vy[rigid], yaw_rate[rigid])
        return wheels

    def _rows(self, idx):
        """Robots ``idx`` (sorted, unique) as an index for their rows: every robot's as a slice (views
        instead of gathered copies, the same values)."""
        return slice(None) if len(idx) == len(self.spaces) else idx

    def _step_spaces(self, idx, vx, vy, w):
        """Robots ``idx`` (K,) near a solid step their Spaces towards the control velocities (K,)."""
        rows = idx.tolist()
        self._enter_spaces(rows)
        poses, free, near = BatchPhysics._advance(self, rows, vx.tolist(), vy.tolist(), w.tolist())
        self.poses[idx] = np.array(poses).reshape(-1, 3)
        self._free[idx], self.contact[idx] = free, False
        self._anchor_rows[idx] = [self._anchors[b] for b in rows]
        for b in idx[np.array(near, dtype=bool)].tolist():
            self.contact[b] = self.spaces[b].in_contact()

    def _glide(self, idx, target):
        """Free robots ``idx`` (K,) glide one control step towards ``target`` (K, 3) m/s, m/s, rad/s."""
        rows = self._rows(idx)
        for b in idx[self.in_space[rows]].tolist():
            self._leave_space(b)
        pose, vel = free_drive(self.poses[rows], self.velocity[rows], target, self.substeps, self.dt_sub,
                               self._max_dv, self._max_dw)  # (free_drive does not write its inputs)
        self.poses[rows], self.velocity[rows], self.contact[rows] = pose, vel, False
        anchor = self._anchor_rows[rows]
        room = anchor[:, 2] - np.hypot(pose[:, 0] - anchor[:, 0], pose[:, 1] - anchor[:, 1])
        for j in np.flatnonzero(room < self._free_reach).tolist():  # clearance used up: ask Chipmunk
            self._free[idx[j]] = self._query(int(idx[j]), *pose[j, :2].tolist())

    def _advance(self, idx, vx, vy, w):
        """The lone path (:meth:`BatchPhysics._step_one`): :meth:`_glide` on Python numbers (the same
        float operations) if the robot is free, else its Space."""
        (b,) = idx
        if not self._free[b]:
            self._enter_spaces(idx)
            out = super()._advance(idx, vx, vy, w)
            self._anchor_rows[b] = self._anchors[b]
            return out
        if self.in_space[b]:
            self._leave_space(b)
        (x, y, a), vel = free_drive_one(tuple(self.poses[b].tolist()), tuple(self.velocity[b].tolist()),
                                        (vx[0], vy[0], w[0]), self.substeps, self.dt_sub, self._max_dv,
                                        self._max_dw)
        self.velocity[b] = vel
        ax, ay, room = self._anchor_rows[b].tolist()
        free = True
        if room - float(np.hypot(x - ax, y - ay)) < self._free_reach:  # NumPy's hypot, as _glide
            free = self._query(b, x, y)
        return [x, y, a], [free], [False]

    def _query(self, b, x, y):
        """Robot ``b``'s free flag from a nearest-solid query at (x, y); renews its anchor. A robot
        that was free cannot have come within the contact margin of a solid in one step."""
        free, _, anchor = self._surroundings(b, x, y)
        self._anchors[b] = anchor
        self._anchor_rows[b] = anchor
        return free

    def _enter_spaces(self, idx):
        """Hand the robots of ``idx`` (list) that glided last back to their Spaces: pose and velocities."""
        for b in idx:
            if self.in_space[b]:
                continue
            _, robot, _ = self._c[b]
            x, y, a = self.poses[b].tolist()
            vx, vy, w = self.velocity[b].tolist()
            lib.cpBodySetPosition(robot, (x, y))
            lib.cpBodySetAngle(robot, a)
            lib.cpBodySetVelocity(robot, (vx, vy))
            lib.cpBodySetAngularVelocity(robot, w)
            self.in_space[b] = True

    def _leave_space(self, b):
        """Take robot ``b``'s velocities out of its Space (its pose is in :attr:`poses` already)."""
        _, robot, _ = self._c[b]
        v = lib.cpBodyGetVelocity(robot)
        self.velocity[b] = v.x, v.y, lib.cpBodyGetAngularVelocity(robot)
        self.in_space[b] = False
