"""Open-loop wheel speeds, for calibration."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navbench.algorithms.base import Controller, Params, no_failure, param
from navbench.algorithms.registry import register


@dataclass(frozen=True)
class ConstantParams(Params):
    left: float = param(6.28, "rad/s", "ours", "left wheel speed")
    right: float = param(6.28, "rad/s", "ours", "right wheel speed")


@register
class Constant(Controller):
    name = "constant"
    description = "open-loop wheel speeds left, right (rad/s), for calibration"
    sensors = frozenset()
    task = "none"
    Params = ConstantParams

    def act(self, obs):
        n = len(obs["pose"])
        wheels = np.tile([self.params.left, self.params.right], (n, 1))
        return wheels, no_failure(obs)
