"""meshlevel: PDE regularization of data on triangle meshes and level sets.

Imported lazily: ``import meshlevel`` loads nothing else until a name is
used, so that ``meshlevel --help`` and short runs start fast.
"""

__version__ = "0.1.0"

__all__ = ["DataError", "LevelSet", "MeshlevelError", "Surface", "UsageError", "__version__"]


def __getattr__(name: str):
    if name in ("DataError", "MeshlevelError", "UsageError"):
        from . import errors

        return getattr(errors, name)
    if name == "Surface":
        from .surface import Surface

        return Surface
    if name == "LevelSet":
        from .levelset import LevelSet

        return LevelSet
    raise AttributeError(f"module 'meshlevel' has no attribute {name!r}")
