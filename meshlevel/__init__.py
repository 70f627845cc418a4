"""meshlevel: PDE regularization of data on triangle meshes and level sets.

Imported lazily: ``import meshlevel`` loads nothing else until a name is
used, so that ``meshlevel --help`` and short runs import only what they use.

Names: smooth_data (meshlevel.api: arrays in, array out), smooth_cifti and
CiftiSmoothing (meshlevel.cifti_smooth: a dense CIFTI-2 file's structures), Surface,
LevelSet, TimeSpec, GridSpec, and the errors MeshlevelError, UsageError,
DataError, EnvironmentalError, ParameterError.
"""

from .version import __version__

__all__ = [
    "DataError",
    "EnvironmentalError",
    "GridSpec",
    "LevelSet",
    "MeshlevelError",
    "ParameterError",
    "Surface",
    "TimeSpec",
    "UsageError",
    "__version__",
    "smooth_data",
    "smooth_cifti",
    "CiftiSmoothing",
]


def __getattr__(name: str):
    if name in ("DataError", "EnvironmentalError", "MeshlevelError", "ParameterError", "UsageError"):
        from . import errors

        return getattr(errors, name)
    if name == "smooth_data":
        from .api import smooth_data

        return smooth_data
    if name in ("smooth_cifti", "CiftiSmoothing"):
        from . import cifti_smooth

        return getattr(cifti_smooth, name)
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
