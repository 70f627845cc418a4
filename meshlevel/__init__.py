"""meshlevel: PDE regularization of data on triangle meshes and level sets.

Imported lazily: ``import meshlevel`` loads nothing else until a name is
used, so that ``meshlevel --help`` and short runs import only what they use.

Names: smooth_data (meshlevel.api: arrays in, array out), smooth_fields
(a Surface's fields, every choice of ``meshlevel smooth``), Flow, Surface,
LevelSet, TimeSpec, GridSpec, DomainSpec, and the errors MeshlevelError, UsageError,
DataError, EnvironmentalError, ParameterError.
"""

from .version import __version__

__all__ = [
    "DataError",
    "DomainSpec",
    "EnvironmentalError",
    "Flow",
    "GridSpec",
    "LevelSet",
    "MeshlevelError",
    "ParameterError",
    "Surface",
    "TimeSpec",
    "UsageError",
    "__version__",
    "smooth_data",
    "smooth_fields",
]


def __getattr__(name: str):
    if name in ("DataError", "EnvironmentalError", "MeshlevelError", "ParameterError", "UsageError"):
        from . import errors

        return getattr(errors, name)
    if name in ("smooth_data", "smooth_fields"):
        from . import api

        return getattr(api, name)
    if name == "Flow":
        from .flows import Flow

        return Flow
    if name == "DomainSpec":
        from .domain import DomainSpec

        return DomainSpec
    if name in ("TimeSpec", "GridSpec"):
        from . import options

        return getattr(options, name)
    if name == "Surface":
        from .geometry.surface import Surface

        return Surface
    if name == "LevelSet":
        from .geometry.levelset import LevelSet

        return LevelSet
    raise AttributeError(f"module 'meshlevel' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public names (loaded on first use by __getattr__), so that dir() and a REPL complete them."""
    return sorted(set(globals()) | set(__all__))
