"""Compiled kernels. Everything else is in pyproject.toml.

Extensions are optional by default: without a C compiler (or OpenMP) the
install still succeeds and meshlevel runs its numpy/scipy fallbacks, which
compute the same numbers (meshlevel/_kernels.py loads the kernels; the
``needs_kernels`` tests compare both paths).

Environment switches, read at build time:

``MESHLEVEL_REQUIRE_KERNELS=1``
    Every extension is mandatory (``optional=False``): a kernel that does not
    compile fails the install.  ``make test`` and ``.ci/run`` set it.
``MESHLEVEL_NATIVE=1``
    Adds ``-march=native`` to the kernels that profit from wide vector units
    (the stencil, gradient and marching-cubes kernels).  Off by default, so
    that a built wheel runs on any x86-64 machine.

The point-triangle kernel is always compiled with ``-ffp-contract=off``: it
repeats numpy's arithmetic operation for operation, so both paths of
convert.distance agree bit for bit; fused multiply-adds would round differently.
"""

import os

from setuptools import Extension, setup

REQUIRED = os.environ.get("MESHLEVEL_REQUIRE_KERNELS", "") == "1"
NATIVE_FLAGS = ["-march=native"] if os.environ.get("MESHLEVEL_NATIVE", "") == "1" else []

FLAGS = dict(extra_compile_args=["-O3", "-fopenmp"], extra_link_args=["-fopenmp"], optional=not REQUIRED)
VECTOR = {**FLAGS, "extra_compile_args": FLAGS["extra_compile_args"] + NATIVE_FLAGS}
NO_FMA = {**FLAGS, "extra_compile_args": FLAGS["extra_compile_args"] + ["-ffp-contract=off"]}

setup(
    ext_modules=[
        Extension("meshlevel.implicit._stencil", ["meshlevel/implicit/_stencil.c"],
                  depends=["meshlevel/_conductance.h", "meshlevel/_buffers.h"], **VECTOR),
        Extension("meshlevel._gradient", ["meshlevel/_gradient.c"],
                  depends=["meshlevel/_conductance.h", "meshlevel/_buffers.h"], **VECTOR),
        Extension("meshlevel.convert._marching", ["meshlevel/convert/_marching.c"], **VECTOR),
        Extension("meshlevel.convert._folds", ["meshlevel/convert/_folds.c"], depends=["meshlevel/_buffers.h"],
                  **FLAGS),
        Extension("meshlevel._graph", ["meshlevel/_graph.c"], depends=["meshlevel/_buffers.h"], **FLAGS),
        Extension("meshlevel.convert._pointtri", ["meshlevel/convert/_pointtri.c"],
                  depends=["meshlevel/_buffers.h", "meshlevel/convert/_intersect.h"], **NO_FMA),
    ]
)
