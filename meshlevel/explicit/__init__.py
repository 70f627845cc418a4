"""Operators of the mesh (explicit) backend: data per vertex of a triangle mesh.

``grad`` (face gradient D), ``massmatrix`` (lumped M), ``cotmatrix`` (the
closed cotangent formula, kept as the reference Dᵀ diag(A) D must equal),
``parametric`` (the thesis's local quadratic-fit Laplace–Beltrami) and
``discretization`` (the pieces handed to the shared integrator).
"""
