"""Compiled kernels. Everything else is in pyproject.toml.

The extensions are optional: without a C compiler (or OpenMP) the install
still succeeds and meshlevel falls back to its numpy/scipy paths, which
compute the same numbers more slowly (tests/test_kernels.py compares them).
"""
from setuptools import Extension, setup

FLAGS = dict(extra_compile_args=["-O3", "-fopenmp"], extra_link_args=["-fopenmp"], optional=True)

setup(
    ext_modules=[
        Extension("meshlevel.implicit._stencil", ["meshlevel/implicit/_stencil.c"], **FLAGS),
        # no fused multiply-adds: the kernel repeats numpy's arithmetic bit for bit
        Extension("meshlevel.convert._pointtri", ["meshlevel/convert/_pointtri.c"],
                  **{**FLAGS, "extra_compile_args": FLAGS["extra_compile_args"] + ["-ffp-contract=off"]}),
    ]
)
