"""Folds: band voxels whose closest points lie on two different sheets of the surface.

count_folds(ls, vertices, faces) -> dict
    Where two sheets (the banks of a sulcus, the strands of a knot) are
    closer than the band is wide, their bands overlap: a voxel and its grid
    neighbour take their data from opposite sheets, and any 3-D stencil
    leaks data across the gap. A band-voxel pair (6-neighbours) is a fold
    when the normals of their closest triangles point against each other
    (n_i · n_j < 0) while their closest points are more than a voxel apart —
    a crease of one sheet turns its normal but keeps its closest points
    adjacent.

Returns the number of fold voxels, their fraction of the band, the
narrowest gap seen (distance between the two closest points) and the
largest voxel size that would separate the bands there:
h_max = gap / (2W + 1), W the band half-width in voxels. The implicit
schemes given the mesh cut their stencils between sheets
(meshlevel.implicit.sheets), so that voxel size matters only for a level
set smoothed without its mesh.

See also: meshlevel.geometry.levelset.LevelSet (closest_face, closest_bary).
"""

from __future__ import annotations

import numpy as np

from .._kernels import load
from ..geometry.band_index import axis_neighbors
from ..geometry.levelset import LevelSet

_folds = load("meshlevel.convert._folds")  # compiled pair scan (convert/_folds.c); the numpy scan below otherwise


def count_folds(ls: LevelSet, vertices: np.ndarray, faces: np.ndarray) -> dict:
    """Fold voxels of a level set built from (vertices, faces); see module header."""
    if ls.closest_face is None or ls.n_band == 0:
        return {"fold_voxels": None, "reason": "no closest-triangle table (level set not built from a mesh)"}
    # face normals (unnormalized: only the sign of their dot products is used)
    n = np.cross(vertices[faces[:, 1]] - vertices[faces[:, 0]], vertices[faces[:, 2]] - vertices[faces[:, 0]])
    face = np.asarray(ls.closest_face, dtype=np.int64)
    if _folds is not None:
        # the neighbours by merges over the sorted band, in the kernel: no (#B, 3) neighbour table
        fold = np.empty(ls.n_band, dtype=np.uint8)
        _, narrowest = _folds.fold_pairs(
            np.ascontiguousarray(ls.band_index, dtype=np.int64), np.asarray(ls.shape, dtype=np.int64),
            np.ascontiguousarray(face),
            np.ascontiguousarray(ls.closest_vw, dtype=np.float64), np.ascontiguousarray(vertices, dtype=np.float64),
            np.ascontiguousarray(faces, dtype=np.int64), np.ascontiguousarray(n),
            np.asarray(ls.spacing, dtype=np.float64), fold)
        return _summary(ls, fold.astype(bool), np.array([narrowest]) if np.isfinite(narrowest) else np.zeros(0))
    forward = axis_neighbors(ls, +1)
    fold = np.zeros(ls.n_band, dtype=bool)
    gaps = []
    for axis in range(3):  # + neighbour along each axis covers every pair once
        j_all = forward[:, axis]
        has = j_all >= 0
        fi = face
        fj = face[np.where(has, j_all, 0)]
        # opposed normals are rare: find those pairs first, closest points only for them
        cand = np.flatnonzero(has & (fi != fj))
        opp = np.einsum("bd,bd->b", n[fi[cand]], n[fj[cand]]) < 0
        i = cand[opp]
        j = j_all[i].astype(np.int64)
        cpi = np.einsum("bk,bkd->bd", ls.closest_bary[i], vertices[faces[face[i]]])
        cpj = np.einsum("bk,bkd->bd", ls.closest_bary[j], vertices[faces[face[j]]])
        sep = np.linalg.norm(cpi - cpj, axis=1)
        bad = sep > ls.spacing[axis]
        fold[i[bad]] = True
        fold[j[bad]] = True
        gaps.append(sep[bad])
    return _summary(ls, fold, np.concatenate(gaps) if gaps else np.zeros(0))


def _summary(ls: LevelSet, fold: np.ndarray, gaps: np.ndarray) -> dict:
    out = {
        "fold_voxels": int(fold.sum()),
        "fold_fraction": float(fold.mean()),
        "band_voxels": ls.n_band,
    }
    if gaps.size:
        g = float(gaps.min())
        out["narrowest_gap"] = g
        out["voxel_size_to_avoid"] = g / (2 * ls.band + 1)
    return out
