"""A controller with a bug, to show a failing run is recorded and the sweep goes on."""

from navbench.algorithms import Controller


class Broken(Controller):
    name = "broken"
    description = "raises on its first step"
    task = "none"

    def act(self, obs):
        raise RuntimeError("controller bug")
