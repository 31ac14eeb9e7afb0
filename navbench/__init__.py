"""navbench: fast, reproducible 2D benchmarks of e-puck navigation methods."""

__version__ = "0.1.0"

from navbench.world import FloorLine, World, WorldError, random_world  # noqa: E402

__all__ = ["FloorLine", "World", "WorldError", "random_world", "__version__"]
