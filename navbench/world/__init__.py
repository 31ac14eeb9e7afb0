"""The simulation core: geometry, generation, physics and sensors.

Knows nothing of algorithms, metrics or sweeps.
"""

from navbench.world.geometry import FloorLine, World, WorldError, arena_walls, thin_wall
from navbench.world.generate import random_world

__all__ = ["FloorLine", "World", "WorldError", "arena_walls", "random_world", "thin_wall"]
