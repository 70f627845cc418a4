"""The edges of a triangle mesh: each undirected edge once, and the half-edges grouped by edge.

edge_groups(F, n) -> (edges, he_edge, order)
    edges (#E, 2) sorted, he_edge (3#F,) the edge of each half-edge, order (3#F,) half-edges by edge.
edges_unique(F, n) -> (edges, face_edges)
    edges (#E, 2), face_edges (#F, 3): the edge opposite each corner.

Half-edge ``3 f + k`` runs from ``F[f, (k + 1) % 3]`` to ``F[f, (k + 2) % 3]``: it is the side of
face f opposite its corner k (the convention of the gradient and cotangent formulas).
"""

from __future__ import annotations

import numpy as np

from .._kernels import load
from .check import check_faces

_graph = load("meshlevel._graph")  # counting sort of the edges in C (meshlevel/_graph.c); the argsort below otherwise

__all__ = ["edge_groups", "edges_unique"]


def edge_groups(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique edges, the edge of each half-edge, and half-edges grouped by edge.

    Half-edge ``3 f + k`` runs from ``faces[f, (k+1) % 3]`` to
    ``faces[f, (k+2) % 3]`` (opposite corner k).  ``order`` lists half-edge
    indices so that those of one edge are contiguous, edges in row order;
    returning it spares callers a second sort.
    """
    if _graph is not None and len(faces):
        # compiled: a counting sort by the smaller vertex instead of an argsort of 3#F keys
        H = 3 * len(faces)
        edges = np.empty((H, 2), dtype=np.int64)
        he_edge = np.empty(H, dtype=np.int64)
        order = np.empty(H, dtype=np.int64)
        n_edges = _graph.edge_groups(np.ascontiguousarray(faces, dtype=np.int64), int(n), edges, he_edge, order)
        return edges[:n_edges].copy(), he_edge, order
    start = faces[:, [1, 2, 0]].ravel()
    end = faces[:, [2, 0, 1]].ravel()
    # One int64 key per pair makes the sort 1-D (not a lexicographic sort of rows);
    # lo * n + hi is increasing in (lo, hi), so edges come out lexsorted.
    keys = np.minimum(start, end) * n + np.maximum(start, end)
    order = np.argsort(keys)
    sorted_keys = keys[order]
    new = np.empty(len(keys), dtype=bool)
    new[:1] = True
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=new[1:])
    uniq = sorted_keys[new]
    he_edge = np.empty(len(keys), dtype=np.int64)
    he_edge[order] = np.cumsum(new) - 1
    return np.stack([uniq // n, uniq % n], axis=1), he_edge, order


def edges_unique(faces: np.ndarray, n_vertices: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The undirected edges of a triangle mesh and each face's three edges.

    Parameters
    ----------
    faces : (#F, 3) int
        Triangles as vertex indices.
    n_vertices : int, optional
        Number of vertices (default: largest index + 1); only used to encode
        edge pairs as single integers.

    Returns
    -------
    edges : (#E, 2) int64
        Each edge once, as ``(lo, hi)`` with ``lo <= hi``, rows sorted
        lexicographically.
    face_edges : (#F, 3) int64
        ``face_edges[f, k]`` is the row of ``edges`` holding the edge
        *opposite* corner k, i.e. between ``faces[f, (k + 1) % 3]`` and
        ``faces[f, (k + 2) % 3]`` -- the convention of the gradient and
        cotangent formulas, where edge e_k faces vertex k.
    """
    faces = check_faces(faces)
    if len(faces) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros((0, 3), dtype=np.int64)
    n = int(faces.max()) + 1 if n_vertices is None else max(int(n_vertices), int(faces.max()) + 1)
    edges, he_edge, _ = edge_groups(faces, n)
    return edges, he_edge.reshape(-1, 3)
