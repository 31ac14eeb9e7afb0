"""navbench: fast, reproducible 2D benchmarks of e-puck navigation methods."""

__version__ = "0.1.0"

__all__ = ["FloorLine", "World", "WorldError", "random_world", "__version__"]


def __getattr__(name):
    # Imported on first use, so `navbench --help` does not pay for shapely and scipy.
    if name in ("FloorLine", "World", "WorldError", "random_world"):
        from navbench import world

        return getattr(world, name)
    raise AttributeError(f"module 'navbench' has no attribute {name!r}")
