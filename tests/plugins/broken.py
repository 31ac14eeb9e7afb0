"""A controller with a bug, to show a failing run is recorded and the sweep goes on."""

from navbench.algorithms import Controller


class Broken(Controller):
    name = "broken"
    description = "raises on its first step"
    task = "none"

    def act(self, obs):
        raise RuntimeError("controller bug")


class NanWheels(Controller):
    name = "nan_wheels"
    description = "commands NaN wheel speeds after a second, as a diverging controller would"
    task = "none"

    def act(self, obs):
        import numpy as np

        n = len(obs["pose"])
        speed = np.nan if obs["step"] > 30 else 1.0
        return np.full((n, 2), speed), np.zeros(n, dtype=bool)
