"""Normals of a triangle mesh.

vertex_normals(V, F) -> (#V, 3) unit area-weighted normals (zero at vertices of no face)
"""

from __future__ import annotations

import numpy as np

__all__ = ["vertex_normals"]


def vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals, #V by 3 (zero at vertices of no face)."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])  # length 2A: area weights
    corners = F.ravel()
    N = np.stack([np.bincount(corners, weights=np.repeat(fn[:, j], 3), minlength=len(V)) for j in range(3)], axis=1)
    norm = np.linalg.norm(N, axis=1, keepdims=True)
    return np.divide(N, norm, out=np.zeros_like(N), where=norm > 0)
