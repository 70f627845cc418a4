"""Geometry of triangle meshes and voxel grids, one concept a module (libigl style).

The containers (:class:`~meshlevel.geometry.surface.Surface`, :class:`~meshlevel.geometry.levelset.LevelSet`)
live on this floor because the readers and writers (meshlevel.io) return them; everything here imports
only the base modules (errors, vocabulary, the kernel loader).
"""
