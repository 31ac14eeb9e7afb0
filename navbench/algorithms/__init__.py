"""Navigation controllers: one module per family, and a registry by name.

Algorithms see only observations and return wheel speeds; they import
nothing from metrics, the episode loop or sweeps.
"""

from navbench.algorithms.base import Controller, Params, ParamError, param
from navbench.algorithms.registry import UnknownAlgorithm, available, get, register

__all__ = ["Controller", "ParamError", "Params", "UnknownAlgorithm", "available", "get", "param", "register"]
