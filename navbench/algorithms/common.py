"""Small helpers shared by controllers (pure functions over batched arrays)."""

from __future__ import annotations

import numpy as np

from navbench.world.raycast import wrap_angle

#: IR indices (Webots ps0..ps7): front-right, right-45, right, rear-right, rear-left, left, left-45, front-left
PS_FRONT = (0, 7)
PS_FRONT_WIDE = (0, 1, 6, 7)
PS_LEFT = (5, 6)
PS_RIGHT = (1, 2)


def both(speed_left, speed_right, n):
    """Wheel speeds (B, 2) from scalars or (B,) arrays."""
    out = np.empty((n, 2))
    out[:, 0] = speed_left
    out[:, 1] = speed_right
    return out


def spin(direction, speed):
    """Wheel speeds (B, 2) spinning in place: direction +1 counter-clockwise (left), -1 clockwise."""
    d = np.asarray(direction, dtype=float)
    return both(-d * speed, d * speed, len(d))


def rotate_towards(heading, target, speed, gain=4.0):
    """Wheel speeds (B, 2) turning in place towards ``target`` (rad), proportional then saturated."""
    err = wrap_angle(np.asarray(target) - np.asarray(heading))
    w = np.minimum(np.maximum(gain * err, -1.0), 1.0) * speed
    return both(-w, w, len(w)), np.abs(err)


def hold_heading(heading, target, speed, gain=3.0):
    """Wheel speeds (B, 2) driving at ``speed`` while steering proportionally onto ``target`` (rad)."""
    err = wrap_angle(np.asarray(target) - np.asarray(heading))
    c = np.minimum(np.maximum(gain * err, -0.5), 0.5) * speed
    return both(speed - c, speed + c, len(c))


def first_of(conditions, choices, default):
    """``np.select`` by nested ``np.where``: the same values, fewer passes for a few conditions."""
    out = default
    for condition, choice in zip(reversed(conditions), reversed(choices)):
        out = np.where(condition, choice, out)
    return out
