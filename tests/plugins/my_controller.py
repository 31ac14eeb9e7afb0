"""A user's controller living outside navbench, imported as tests.plugins.my_controller:Spinner."""

from dataclasses import dataclass

import numpy as np

from navbench.algorithms import Controller, Params, param


@dataclass(frozen=True)
class SpinnerParams(Params):
    speed: float = param(2.0, "rad/s", "ours", "spin speed")


class Spinner(Controller):
    name = "spinner"
    description = "spins in place"
    task = "none"
    Params = SpinnerParams

    def act(self, obs):
        n = len(obs["pose"])
        return np.tile([-self.params.speed, self.params.speed], (n, 1)), np.zeros(n, dtype=bool)


class OneCommand(Controller):
    """Returns one (2,) command for the whole batch (a shape that broadcasts to its rows)."""

    name = "one_command"
    description = "drives every robot with the same two wheel speeds, given once"
    task = "none"
    Params = SpinnerParams

    def act(self, obs):
        return np.array([self.params.speed, self.params.speed]), np.zeros(len(obs["pose"]), dtype=bool)
