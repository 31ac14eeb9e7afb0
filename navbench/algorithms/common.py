"""Small helpers shared by controllers (pure functions over batched arrays)."""

from __future__ import annotations

import numpy as np

from navbench.world.raycast import wrap_angle

#: IR indices (Webots ps0..ps7): front-right, right-45, right, rear-right, rear-left, left, left-45, front-left
PS_FRONT = (0, 7)
PS_FRONT_WIDE = (0, 1, 6, 7)
PS_LEFT = (5, 6)
PS_RIGHT = (1, 2)


def spin(direction, speed):
    """Wheel speeds (B, 2) spinning in place: direction +1 counter-clockwise (left), -1 clockwise."""
    d = np.asarray(direction, dtype=float)
    return np.stack([-d * speed, d * speed], axis=-1)


def rotate_towards(heading, target, speed, gain=4.0):
    """Wheel speeds (B, 2) turning in place towards ``target`` (rad), proportional then saturated."""
    err = wrap_angle(np.asarray(target) - np.asarray(heading))
    w = np.clip(gain * err, -1.0, 1.0) * speed
    return np.stack([-w, w], axis=-1), np.abs(err)


def both(speed_left, speed_right, n):
    """Wheel speeds (B, 2) from scalars or (B,) arrays."""
    return np.stack([np.broadcast_to(speed_left, n), np.broadcast_to(speed_right, n)], axis=-1).astype(float)


def hold_heading(heading, target, speed, gain=3.0):
    """Wheel speeds (B, 2) driving at ``speed`` while steering proportionally onto ``target`` (rad)."""
    err = wrap_angle(np.asarray(target) - np.asarray(heading))
    c = np.clip(gain * err, -0.5, 0.5) * speed
    return np.stack([speed - c, speed + c], axis=-1)
