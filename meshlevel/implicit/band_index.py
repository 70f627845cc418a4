"""Band-voxel bookkeeping: where each voxel of the grid sits in the band data.

lookup(ls, ijk) -> (...,) int64
    Position in ``ls.band_index`` of each voxel index triple (..., 3), −1 for
    voxels outside the band or outside the grid.
position_map(ls) -> (nx ny nz,) int32 or None
    The dense box → band-position map (−1 outside the band), cached on the
    level set; None when it would exceed DENSE_MAP_MAX_BYTES.
find_positions(band_index, flat, valid) -> int64
    The same by binary search in the sorted band index (no dense map).
shifted(ls, axis, step) -> (#B,) int32
    Band position of the voxel ``step`` voxels along ``axis``, −1 if absent.
axis_neighbors(ls, sign), forward_neighbors(ls) -> (#B, 3) int32
    Band position of the ±1 neighbour along each voxel axis, −1 if absent
    (cached on the level set, read-only).

Band data are stored in the order of the sorted flat C-order voxel indices
``ls.band_index``, so these maps are all the implicit operators need to find
a voxel's neighbours.  Cached tables live in the level set's ``__dict__``,
keyed by the ``band_index`` array they were built for (a new band
invalidates them).

See also: band (normals, the forward-difference gradient), stencil,
closest_point, meshlevel.levelset.LevelSet.
"""

from __future__ import annotations

import numpy as np

from ..levelset import LevelSet

__all__ = [
    "DENSE_MAP_MAX_BYTES",
    "lookup",
    "position_map",
    "find_positions",
    "cached_on_levelset",
    "shifted",
    "axis_neighbors",
    "forward_neighbors",
]

#: The dense position map is built only when it takes at most this many bytes (4 per box voxel).
DENSE_MAP_MAX_BYTES = 1 << 30


def lookup(ls: LevelSet, ijk: np.ndarray) -> np.ndarray:
    """Band positions of voxel indices.

    Parameters
    ----------
    ls : LevelSet
    ijk : (..., 3) int
        Voxel index triples (may lie outside the grid).

    Returns
    -------
    pos : (...,) int64
        Index into ``ls.band_index`` (and so into band data), −1 when the
        voxel is not a band voxel.
    """
    ijk = np.asarray(ijk, dtype=np.int64)
    shape = np.array(ls.shape, dtype=np.int64)
    inside = np.all((ijk >= 0) & (ijk < shape), axis=-1)
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    flat = np.where(inside, ijk @ strides, 0)
    pmap = position_map(ls)
    if pmap is not None:
        return np.where(inside, pmap[flat], -1).astype(np.int64)
    return find_positions(ls.band_index, flat, inside)


def position_map(ls: LevelSet) -> np.ndarray | None:
    """A dense box → band-position map, cached on the level set.

    Returns
    -------
    (nx ny nz,) int32 or None
        ``pmap[flat] = position`` in ``ls.band_index``, −1 outside the band;
        None when it would need more than DENSE_MAP_MAX_BYTES (or the band
        has 2³¹ voxels or more): callers then use :func:`find_positions`.

    Why: one gather per lookup instead of a binary search into the band
    index, in the set-up of every closest-point operator (benchmarks/README.md).
    """
    n = int(np.prod(ls.shape))
    if 4 * n > DENSE_MAP_MAX_BYTES or ls.n_band >= 2**31:
        return None
    cached = ls.__dict__.get("_position_map")
    if cached is not None and cached[0] is ls.band_index:
        return cached[1]
    pmap = np.full(n, -1, dtype=np.int32)
    pmap[ls.band_index] = np.arange(ls.n_band, dtype=np.int32)
    ls.__dict__["_position_map"] = (ls.band_index, pmap)
    return pmap


def find_positions(band_index: np.ndarray, flat: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Positions of flat voxel indices in the sorted band index.

    Parameters
    ----------
    band_index : (#B,) int64, sorted
    flat : (...) int64 flat C-order voxel indices
    valid : (...) bool, broadcastable to ``flat``; False entries answer −1

    Returns
    -------
    (...) int64
        Position in ``band_index``, −1 where absent or not valid.
    """
    if band_index.size == 0:
        return np.full(flat.shape, -1, dtype=np.int64)
    pos = np.minimum(np.searchsorted(band_index, flat), band_index.size - 1)
    return np.where(valid & (band_index[pos] == flat), pos, -1).astype(np.int64)


def cached_on_levelset(ls: LevelSet, key: str, make):
    """``make()`` computed once per level set and band: a cache entry in ``ls.__dict__[key]``.

    The entry is valid while ``ls.band_index`` is the same array object;
    arrays are returned read-only, since every caller shares them.
    """
    hit = ls.__dict__.get(key)
    if hit is not None and hit[0] is ls.band_index:
        return hit[1]
    value = make()
    if isinstance(value, np.ndarray):
        value.setflags(write=False)  # shared by every caller
    ls.__dict__[key] = (ls.band_index, value)
    return value


def shifted(ls: LevelSet, axis: int, step: int) -> np.ndarray:
    """(#B,) band positions of the voxels ``step`` voxels along ``axis`` from each band voxel, −1 if absent.

    With the dense position map this is one gather per voxel (no index triples,
    no search); the neighbour tables, normals and fold checks all go through it.
    """
    pmap = position_map(ls)
    stride = int(np.prod(ls.shape[axis + 1 :]))
    # the voxel's index along the axis, by arithmetic on the flat index: no (#B, 3) table of index triples
    column = cached_on_levelset(ls, f"_ijk{axis}", lambda: (ls.band_index // stride % ls.shape[axis]).astype(np.int32))
    if pmap is None:
        e = np.zeros(3, dtype=np.int64)
        e[axis] = step
        return lookup(ls, ls.band_ijk() + e)
    valid = (column >= -step) & (column < ls.shape[axis] - step)
    flat = ls.band_index + step * stride
    return np.where(valid, pmap[np.where(valid, flat, 0)], np.int32(-1))


def axis_neighbors(ls: LevelSet, sign: int) -> np.ndarray:
    """(#B, 3) band positions (int32, read-only, cached) of the ``sign`` (±1) neighbour along each axis.

    −1 where that neighbour is not a band voxel or lies outside the grid.
    """

    def make():
        return np.stack([shifted(ls, a, sign) for a in range(3)], axis=1).astype(np.int32)

    return cached_on_levelset(ls, f"_axis_neighbors{sign:+d}", make)


def forward_neighbors(ls: LevelSet) -> np.ndarray:
    """(#B, 3) band positions of the +1 neighbour along each voxel axis, −1 if absent."""
    return axis_neighbors(ls, +1)


