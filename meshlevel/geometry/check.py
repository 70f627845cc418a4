"""Validation of a triangle mesh: the one place "#V by 3" and "#F by 3" are checked.

check_vertices(V, where) -> V
    V as (#V, 3) float64, or DataError.
check_faces(F, n_vertices) -> F
    F as (#F, 3) int64 with indices in range (an empty F as (0, 3)), or DataError.
check_mesh(V, F) -> (V, F)
    V : #V by 3 vertex positions, F : #F by 3 vertex indices.
    Returns V as float64 and F as int64 (no copies when they already are),
    or raises :class:`~meshlevel.errors.DataError` for an empty mesh,
    non-triangle faces, non-integer or out-of-range indices, or NaN/inf
    coordinates on a vertex some face uses (unreferenced vertices may hold
    anything: they never enter a distance).

See also: grid.grid_for_mesh, distance.band_distances, sign.signs (its callers).
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError

__all__ = ["check_faces", "check_mesh", "check_vertices"]


def check_vertices(vertices, where: str | None = None) -> np.ndarray:
    """The (#V, 3) float64 vertex array, or DataError (its message begins with ``where``: a file)."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        head = f"{where}: " if where else ""
        raise DataError(f"{head}vertices must be #V by 3, got shape {v.shape}")
    return v


def check_faces(faces: np.ndarray, n_vertices: int | None = None) -> np.ndarray:
    """The (#F, 3) int64 faces (an empty array as (0, 3)), or DataError: another shape, non-integer
    or negative indices, an index ``>= n_vertices`` when that is given."""
    faces = np.asarray(faces)
    if faces.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise DataError(f"faces must be triangles (#F by 3), got shape {faces.shape}")
    if not np.issubdtype(faces.dtype, np.integer) and (
            not np.all(np.isfinite(faces)) or np.any(faces != np.round(faces))):
        raise DataError("face indices must be integers")
    faces = faces.astype(np.int64, copy=False)
    if faces.min() < 0:
        raise DataError(f"faces contain a negative vertex index ({int(faces.min())})")
    if n_vertices is not None and faces.max() >= n_vertices:
        raise DataError(
            f"faces refer to vertex {int(faces.max())} but the mesh has only {n_vertices} vertices"
        )
    return faces


def check_mesh(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validated float64 vertices and int64 faces of a triangle mesh.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int (or float holding integers)

    Returns
    -------
    vertices : (#V, 3) float64
    faces : (#F, 3) int64

    Raises
    ------
    DataError
        Empty mesh, wrong shapes, non-integer or out-of-range face indices,
        NaN or infinite coordinates of a used vertex.

    Examples
    --------
    >>> import numpy as np
    >>> v, f = check_mesh(np.eye(3), [[0, 1, 2]])
    >>> f.dtype
    dtype('int64')
    """
    v = check_vertices(vertices)
    if np.asarray(faces).size == 0 or len(v) == 0:
        raise DataError("the mesh is empty (no faces): there is no surface to convert")
    f = check_faces(faces, len(v))
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if not np.all(np.isfinite(v[used])):
        bad = int(np.count_nonzero(~np.all(np.isfinite(v[used]), axis=1)))
        raise DataError(f"vertex coordinates contain NaN or infinity ({bad} vertices)")
    return v, f
