"""Conversion between the explicit (mesh) and implicit (level set) representations.

Submodules, each one job: ``grid`` (the voxel grid and its memory check),
``mesh_check`` (validation of the input mesh), ``distance`` (exact unsigned
distances, closest triangles and barycentric coordinates in a narrow band),
``rays`` (ray casting through Embree), ``sign`` (inside/outside tests),
``pipeline`` (mesh → level set → mesh end to end), ``marching_cubes`` and
``extract`` (the zero level set as a mesh), ``sample`` (band data at points),
``folds`` (voxels that see two sheets) and ``transfer`` (what a round trip
costs).  Import them directly, e.g.
``from meshlevel.convert.distance import band_distances``.
"""
