"""Face areas and the faces that have none (a repeated vertex, or an area at round-off).

face_areas(V, F) -> (#F,)
repeated_vertex(F) -> (#F,) bool
degenerate_face_mask(V, F, rel_area, mean_edge_length) -> (#F,) bool
"""

from __future__ import annotations

import numpy as np

from .check import check_faces

__all__ = ["DEGENERATE_REL_AREA", "degenerate_face_mask", "face_areas", "repeated_vertex", "row_norms"]

#: A face is degenerate when its area is at most this times the squared mean
#: edge length: relative, so that the test means the same in mm and in metres.
DEGENERATE_REL_AREA = 1e-12


def row_norms(x: np.ndarray) -> np.ndarray:
    """(n,) Euclidean norms of the rows of an (n, 3) array (one einsum pass, no (n, 3) temporary)."""
    return np.sqrt(np.einsum("ij,ij->i", x, x))


def repeated_vertex(faces: np.ndarray) -> np.ndarray:
    """(#F,) bool: the faces that name one vertex twice (a segment or a point: no area)."""
    f = faces
    return (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int

    Returns
    -------
    (#F,) float64
        Half the norm of the cross product of two edge vectors.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = check_faces(faces, len(v))
    return 0.5 * row_norms(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]))


def degenerate_face_mask(
    vertices: np.ndarray,
    faces: np.ndarray,
    rel_area: float = DEGENERATE_REL_AREA,
    mean_edge_length: float | None = None,
) -> np.ndarray:
    """Faces that cannot carry a gradient: a repeated vertex or (near) zero area.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    rel_area : float
        A face is degenerate when ``area <= rel_area * mean_edge_length**2``.
    mean_edge_length : float, optional
        The length scale; by default the mean over all face edges (interior
        edges counted twice, which changes nothing that matters here).

    Returns
    -------
    (#F,) bool
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = check_faces(faces, len(v))
    if len(f) == 0:
        return np.zeros(0, dtype=bool)
    if mean_edge_length is None:
        mean_edge_length = float(
            np.mean([row_norms(v[f[:, i]] - v[f[:, j]]).mean() for i, j in ((1, 2), (2, 0), (0, 1))])
        )
    return repeated_vertex(f) | (face_areas(v, f) <= rel_area * mean_edge_length**2)
