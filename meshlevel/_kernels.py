"""The compiled kernels, loaded in one place.

load(name) -> module or None
    name : the dotted name of one of :data:`EXTENSIONS`, e.g.
    ``"meshlevel.implicit._stencil"``.
    Returns the extension module, or None when it is not available; every
    module with a compiled path then runs its numpy/scipy fallback, which
    computes the same numbers (the ``needs_kernels`` tests compare them).
status() -> dict
    Each extension's name and whether it loads (for reports and the tests).

Two environment variables, read at every call:

``MESHLEVEL_NO_KERNELS=1``
    ``load`` returns None for every extension, built or not: the numpy
    fallbacks run in the same checkout (``make test`` runs the exact-answer
    tests a second time this way).  It wins over the next one.
``MESHLEVEL_REQUIRE_KERNELS=1``
    An extension that fails to import raises :class:`ImportError` (naming
    it and the reason) instead of falling back: a build without a compiler
    cannot pass for a complete one.  ``make test`` and ``.ci/run`` set it,
    and ``setup.py`` then makes every extension mandatory.

The switches are read when the importing module is imported (module-level
``load`` calls), so they must be set before ``import meshlevel``.

The kernels' OpenMP threads wait passively (``OMP_WAIT_POLICY=PASSIVE`` is
set, unless the environment already says otherwise, before the first
extension loads the OpenMP runtime): a thread that has finished its rows
sleeps at the end of the loop instead of spinning. On cores shared with other
processes a spinning waiter takes the time slice the last working thread
needs, and a kernel called once per series term pays that at every call.

See also: setup.py (the extensions and their compiler flags), tests/conftest.py
(the ``needs_kernels`` marker).
"""

from __future__ import annotations

import importlib
import os
from types import ModuleType

__all__ = ["EXTENSIONS", "load", "status", "kernels_disabled", "kernels_required"]

#: Every compiled extension of the package (setup.py builds exactly these).
EXTENSIONS = (
    "meshlevel._gradient",
    "meshlevel._graph",
    "meshlevel.convert._folds",
    "meshlevel.convert._marching",
    "meshlevel.convert._pointtri",
    "meshlevel.implicit._stencil",
)


def kernels_disabled() -> bool:
    """Whether ``MESHLEVEL_NO_KERNELS=1`` is set (every :func:`load` returns None)."""
    return os.environ.get("MESHLEVEL_NO_KERNELS", "") == "1"


def kernels_required() -> bool:
    """Whether ``MESHLEVEL_REQUIRE_KERNELS=1`` is set (a missing extension raises)."""
    return os.environ.get("MESHLEVEL_REQUIRE_KERNELS", "") == "1"


def load(name: str) -> ModuleType | None:
    """The compiled extension ``name``, or None when it is unavailable or disabled.

    Parameters
    ----------
    name : str
        One of :data:`EXTENSIONS`.

    Returns
    -------
    module or None
        None when ``MESHLEVEL_NO_KERNELS=1``, or when the import fails and
        ``MESHLEVEL_REQUIRE_KERNELS`` is not set.

    Raises
    ------
    ValueError
        ``name`` is not one of :data:`EXTENSIONS` (a typo would otherwise
        silently select the fallback).
    ImportError
        The import failed and ``MESHLEVEL_REQUIRE_KERNELS=1``.

    Examples
    --------
    >>> from meshlevel._kernels import load
    >>> stencil = load("meshlevel.implicit._stencil")
    >>> stencil is None or hasattr(stencil, "laplacian7")
    True
    """
    if name not in EXTENSIONS:
        raise ValueError(f"{name!r} is not a compiled extension of meshlevel ({', '.join(EXTENSIONS)})")
    if kernels_disabled():
        return None
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # read once, when the OpenMP runtime loads
    try:
        return importlib.import_module(name)
    except ImportError as err:
        if kernels_required():
            raise ImportError(
                f"the compiled kernel {name} does not import ({err}) and MESHLEVEL_REQUIRE_KERNELS=1: "
                "rebuild with a C compiler and OpenMP (pip install -e .)"
            ) from err
        return None


def status() -> dict[str, bool]:
    """``{name: loads}`` for every extension of :data:`EXTENSIONS`, under the current switches."""
    return {name: load(name) is not None for name in EXTENSIONS}
