"""Operators of the implicit backend: data on the narrow band of a level set.

``projection`` (the thesis's projected-gradient scheme, P D₊ with |N|
weights), ``closest_point`` (closest points, the closest-point extension
matrix, the flat band operator and the Closest Point Method as a Problem
for the shared integrator) and ``band`` (band-voxel lookup, normals, the
forward-difference construction both share).

See also: meshlevel.explicit (the mesh backend), meshlevel.integrate.
"""
