"""Validation of a triangle mesh before conversion.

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

__all__ = ["check_mesh"]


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
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise DataError(f"vertices must be #V by 3, got shape {v.shape}")
    if f.size == 0 or len(v) == 0:
        raise DataError("the mesh is empty (no faces): there is no surface to convert")
    if f.ndim != 2 or f.shape[1] != 3:
        raise DataError(f"faces must be triangles (#F by 3), got shape {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.all(np.isfinite(f)) or np.any(f != np.round(f)):
            raise DataError("face indices must be integers")
    f = f.astype(np.int64, copy=False)
    if f.min() < 0 or f.max() >= len(v):
        raise DataError(
            f"faces refer to vertex {int(f.max()) if f.max() >= len(v) else int(f.min())} "
            f"but the mesh has {len(v)} vertices"
        )
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if not np.all(np.isfinite(v[used])):
        bad = int(np.count_nonzero(~np.all(np.isfinite(v[used]), axis=1)))
        raise DataError(f"vertex coordinates contain NaN or infinity ({bad} vertices)")
    return v, f
