"""Compiled kernels. Everything else is in pyproject.toml.

The extensions are optional: without a C compiler (or OpenMP) the install
still succeeds and meshlevel falls back to its numpy/scipy paths, which
compute the same numbers more slowly (tests/test_kernels.py,
tests/test_stencil.py and tests/test_distance.py compare them).

-march=native: the kernels are built on the machine that runs them (pip
install from source); AVX2 FMAs took the tricubic extension from 39 to 31 ms
per product on 2.33 M rows. The distance kernel keeps numpy's rounding
instead (no contraction), so both of its paths agree bit for bit.
"""
from setuptools import Extension, setup

FLAGS = dict(extra_compile_args=["-O3", "-fopenmp"], extra_link_args=["-fopenmp"], optional=True)
NATIVE = {**FLAGS, "extra_compile_args": FLAGS["extra_compile_args"] + ["-march=native"]}

setup(
    ext_modules=[
        Extension("meshlevel.implicit._stencil", ["meshlevel/implicit/_stencil.c"],
                  depends=["meshlevel/_conductance.h", "meshlevel/_buffers.h"], **NATIVE),
        Extension("meshlevel._gradient", ["meshlevel/_gradient.c"],
                  depends=["meshlevel/_conductance.h", "meshlevel/_buffers.h"], **NATIVE),
        Extension("meshlevel.convert._marching", ["meshlevel/convert/_marching.c"], **NATIVE),
        Extension("meshlevel.convert._folds", ["meshlevel/convert/_folds.c"], depends=["meshlevel/_buffers.h"],
                  **FLAGS),
        Extension("meshlevel._graph", ["meshlevel/_graph.c"], depends=["meshlevel/_buffers.h"], **FLAGS),
        # no fused multiply-adds: the kernel repeats numpy's arithmetic bit for bit
        Extension("meshlevel.convert._pointtri", ["meshlevel/convert/_pointtri.c"], depends=["meshlevel/_buffers.h"],
                  **{**FLAGS, "extra_compile_args": FLAGS["extra_compile_args"] + ["-ffp-contract=off"]}),
    ]
)
