"""Conversion between the explicit (mesh) and implicit (level set) representations.

Submodules: ``grid`` (the voxel grid and its memory check), ``distance``
(exact unsigned distances, closest triangles and barycentric coordinates
in a narrow band), ``sign`` (inside/outside tests).  Import them directly,
e.g. ``from meshlevel.convert.distance import band_distances``.
"""
