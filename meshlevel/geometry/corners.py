"""The geometry of a triangle's corners, read once for the operators and the quality checks.

corner_geometry(V, F) -> (area (#F,), cot (#F, 3), l2 (#F, 3), dots (#F, 3))
    Per face its area; per corner k the cotangent of its angle, the squared length of the edge
    opposite it and the dot product of the two edges leaving it. The cotangent Laplacian and the
    Voronoi mass (meshlevel.explicit) are sums of these; the needle, obtuse and Delaunay tests
    (meshlevel.geometry.quality) compare them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["corner_geometry"]


def corner_geometry(vertices: np.ndarray, faces: np.ndarray):
    """Per face: area (#F,), cotangent (#F, 3), squared length of the opposite edge (#F, 3) and
    the corner's dot product (#F, 3), from one gather of each coordinate (shared by mass and cotangent stiffness)."""
    # coordinate by coordinate: gathers of contiguous columns cost a fraction of vertices[faces];
    # dot products summed (x + z) + y, the order of numpy's einsum over three terms (same values)
    x, y, z = (np.ascontiguousarray(vertices[:, i]) for i in range(3))
    X = [(x[c], y[c], z[c]) for c in (np.ascontiguousarray(faces[:, k]) for k in range(3))]
    e = [tuple(p - q for p, q in zip(X[(k + 2) % 3], X[(k + 1) % 3])) for k in range(3)]

    def dot(u, w):
        return (u[0] * w[0] + u[2] * w[2]) + u[1] * w[1]

    l2 = np.stack([dot(ei, ei) for ei in e], axis=1)
    dots = np.stack([-dot(e[(i + 1) % 3], e[(i + 2) % 3]) for i in range(3)], axis=1)
    a, b = e[2], tuple(-c for c in e[1])
    cx = a[1] * b[2] - a[2] * b[1]
    cy = a[2] * b[0] - a[0] * b[2]
    cz = a[0] * b[1] - a[1] * b[0]
    dbl = np.sqrt(cx * cx + cy * cy + cz * cz)
    with np.errstate(invalid="ignore", divide="ignore"):
        cot = dots / dbl[:, None]
    return 0.5 * dbl, cot, l2, dots
