"""Operators of the level-set (implicit) backend: data on the narrow band of a level set.

``projection`` (the thesis's projected-gradient scheme, P D₊ with |N|
weights), ``closest_point`` (closest points, the closest-point extension
matrix, the flat band operator and the Closest Point Method as a Problem
for the shared integrator), ``stencil`` (its matrix-free band operators),
``band`` (normals and the forward-difference construction both schemes
share) and ``band_index`` (where each voxel sits in the band data).

See also: meshlevel.explicit (the mesh backend), meshlevel.integrate.
"""
