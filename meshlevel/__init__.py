"""meshlevel: PDE regularization of data on triangle meshes and level sets.

Imported lazily: ``import meshlevel`` loads nothing else until a name is
used, so that ``meshlevel --help`` and short runs import only what they use.

Names: smooth_data (meshlevel.api: arrays in, array out), smooth_fields
(a Surface's fields, every choice of ``meshlevel smooth``), smooth_cifti and
CiftiSmoothing (meshlevel.cifti_smooth: a dense CIFTI-2 file's structures), Flow,
Surface, LevelSet, TimeSpec, GridSpec, DomainSpec, and the errors MeshlevelError, UsageError,
DataError, EnvironmentalError, ParameterError.
"""

import importlib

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
    "smooth_cifti",
    "CiftiSmoothing",
]


#: Where each public name is defined: loaded on first use (PEP 562), so that ``import meshlevel.errors``
#: (the command line's first import) and ``meshlevel --help`` do not import the whole library.
WHERE = {
    "DataError": "meshlevel.errors", "EnvironmentalError": "meshlevel.errors", "MeshlevelError": "meshlevel.errors",
    "ParameterError": "meshlevel.errors", "UsageError": "meshlevel.errors",
    "smooth_data": "meshlevel.api", "smooth_fields": "meshlevel.api", "Flow": "meshlevel.flows",
    "DomainSpec": "meshlevel.domain", "TimeSpec": "meshlevel.options", "GridSpec": "meshlevel.options",
    "Surface": "meshlevel.geometry.surface", "LevelSet": "meshlevel.geometry.levelset",
    "smooth_cifti": "meshlevel.cifti_smooth", "CiftiSmoothing": "meshlevel.cifti_smooth",
}


def __getattr__(name: str):
    if name in WHERE:
        return getattr(importlib.import_module(WHERE[name]), name)
    raise AttributeError(f"module 'meshlevel' has no attribute {name!r}")


def __dir__() -> list[str]:
    """The public names (loaded on first use by __getattr__), so that dir() and a REPL complete them."""
    return sorted(set(globals()) | set(__all__))
