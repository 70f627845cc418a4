"""Conversion between the explicit (mesh) and implicit (level set) representations.

Submodules, each one job: ``distance`` (exact unsigned distances, closest
triangles and barycentric coordinates in a narrow band), ``sign``
(inside/outside tests),
``pipeline`` (mesh → level set → mesh end to end), ``marching_cubes`` and
``extract`` (the zero level set as a mesh), ``sample`` (band data at points),
``folds`` (voxels that see two sheets) and ``transfer`` (what a round trip
costs).  Import them directly, e.g.
``from meshlevel.convert.distance import band_distances``.  The voxel grid,
ray casting, the mesh checks and the outside signs are geometry
(``meshlevel.geometry``).
"""
