"""Band-voxel bookkeeping: where each voxel of the grid sits in the band data.

lookup(ls, ijk) -> (...,) int64
    Position in ``ls.band_index`` of each voxel index triple (..., 3), −1 for
    voxels outside the band or outside the grid.
position_map(ls) -> (nx ny nz,) int32 or None
    The dense box → band-position map (−1 outside the band), cached on the
    level set; None when it would exceed DENSE_MAP_MAX_BYTES (boxes above
    256³): then the block table answers.
block_table(ls) -> (table, blocks)
    The box → band-position map by blocks of 8³ voxels: ``table`` (one int32
    per block of the box, −1 for a block without band voxels) and
    ``blocks`` (#occupied blocks, 512) int32 positions, −1 outside the band.
    Memory ≈ 4 B per 512 box voxels plus 2 KiB per occupied block (a thin
    band fills a good share of the blocks it crosses: a few bytes per band
    voxel), cached on the level set.
find_positions(band_index, flat, valid) -> int64
    The same by binary search in the sorted band index (no dense map).
shifted(ls, axis, step) -> (#B,) int32
    Band position of the voxel ``step`` voxels along ``axis``, −1 if absent.
axis_neighbors(ls, sign), forward_neighbors(ls) -> (#B, 3) int32
    Band position of the ±1 neighbour along each voxel axis, −1 if absent
    (cached on the level set, read-only).

lookup and shifted use the dense map when it exists and the block table
otherwise; both give the same positions (tests/test_band_storage.py).

Band data are stored in the order of the sorted flat C-order voxel indices
``ls.band_index``, so these maps are all the implicit operators need to find
a voxel's neighbours.  Cached tables live in the level set's ``__dict__``,
keyed by the ``band_index`` array they were built for (a new band
invalidates them).

See also: band (normals, the forward-difference gradient), stencil,
closest_point, meshlevel.geometry.levelset.LevelSet.
"""

from __future__ import annotations

import numpy as np

from .levelset import LevelSet

__all__ = [
    "DENSE_MAP_MAX_BYTES",
    "lookup",
    "position_map",
    "find_positions",
    "block_table",
    "block_positions",
    "cached_on_levelset",
    "shifted",
    "axis_neighbors",
    "forward_neighbors",
]

#: The dense position map is built only when it takes at most this many bytes (4 per box voxel): a
#: 256³ box; beyond it the block table's few bytes per band voxel replace the map's 4 per box voxel.
DENSE_MAP_MAX_BYTES = 1 << 26
#: log2 of the block edge of block_table (8 voxels).
BLOCK_BITS = 3
#: Rows per piece of lookup and block_table on long inputs.
CHUNK = 1 << 20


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
    if ijk.ndim == 2 and ijk.shape[0] > CHUNK:  # in pieces: the temporaries stay a few MB
        return np.concatenate([lookup(ls, ijk[i:i + CHUNK]) for i in range(0, ijk.shape[0], CHUNK)])
    shape = np.array(ls.shape, dtype=np.int64)
    inside = np.all((ijk >= 0) & (ijk < shape), axis=-1)
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    flat = np.where(inside, ijk @ strides, 0)
    pmap = position_map(ls)
    if pmap is not None:
        return np.where(inside, pmap[flat], -1).astype(np.int64)
    return block_positions(ls, flat, inside).astype(np.int64)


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


def block_table(ls: LevelSet) -> tuple[np.ndarray, np.ndarray]:
    """The box → band-position map by blocks of 8³ voxels (module header), cached on the level set.

    Returns
    -------
    table : (#blocks of the box,) int32
        Row of each block in ``blocks``, −1 for a block without band voxels.
    blocks : (#occupied, 512) int32
        Band position of each voxel of an occupied block (local index
        ((i mod 8) · 8 + j mod 8) · 8 + k mod 8), −1 outside the band.
    """

    def make():
        nb = [-(-int(s) // (1 << BLOCK_BITS)) for s in ls.shape]
        n_blocks = nb[0] * nb[1] * nb[2]
        table = np.zeros(n_blocks, dtype=np.int32)
        pieces = range(0, ls.n_band, CHUNK)  # the band in pieces: no (#B,) int64 temporaries
        for i in pieces:
            table[_block_of(ls, ls.band_index[i:i + CHUNK])[0]] = 1
        occupied = np.flatnonzero(table)
        table[:] = -1
        table[occupied] = np.arange(occupied.size, dtype=np.int32)
        blocks = np.full((occupied.size, 1 << (3 * BLOCK_BITS)), -1, dtype=np.int32)
        for i in pieces:
            bid, local = _block_of(ls, ls.band_index[i:i + CHUNK])
            blocks[table[bid], local] = np.arange(i, i + bid.size, dtype=np.int32)
        table.setflags(write=False)
        blocks.setflags(write=False)
        return table, blocks

    if ls.n_band >= 2**31:
        raise ValueError("block_table: a band of 2³¹ voxels or more")
    hit = ls.__dict__.get("_block_table")
    if hit is not None and hit[0] is ls.band_index:
        return hit[1]
    value = make()
    ls.__dict__["_block_table"] = (ls.band_index, value)
    return value


def _block_of(ls: LevelSet, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Block number and local index (block_table's) of flat voxel indices."""
    nx, ny, nz = ls.shape
    nby, nbz = -(-ny >> BLOCK_BITS), -(-nz >> BLOCK_BITS)
    m = (1 << BLOCK_BITS) - 1
    i, rem = np.divmod(flat, ny * nz)
    j, k = np.divmod(rem, nz)
    bid = ((i >> BLOCK_BITS) * nby + (j >> BLOCK_BITS)) * nbz + (k >> BLOCK_BITS)
    local = (((i & m) << BLOCK_BITS) | (j & m)) << BLOCK_BITS | (k & m)
    return bid, local


def block_positions(ls: LevelSet, flat: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(...) int32 positions of flat voxel indices in the band by the block table, −1 where absent or not valid.

    Parameters
    ----------
    ls : LevelSet
    flat : (...) int64 flat C-order voxel indices (any value where not valid)
    valid : (...) bool, broadcastable to ``flat``
    """
    table, blocks = block_table(ls)
    flat = np.where(valid, flat, 0)
    bid, local = _block_of(ls, flat)
    row = table[bid]
    ok = valid & (row >= 0)
    return np.where(ok, blocks[np.where(ok, row, 0), local], np.int32(-1))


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

    With the dense position map this is one gather per voxel, with the block
    table two (no index triples, no search); the neighbour tables, normals and
    fold checks all go through it.
    """
    pmap = position_map(ls)
    stride = int(np.prod(ls.shape[axis + 1 :]))
    # the voxel's index along the axis, by arithmetic on the flat index: no (#B, 3) table of index triples
    column = cached_on_levelset(ls, f"_ijk{axis}", lambda: (ls.band_index // stride % ls.shape[axis]).astype(np.int32))
    valid = (column >= -step) & (column < ls.shape[axis] - step)
    flat = ls.band_index + step * stride
    if pmap is None:
        return block_positions(ls, flat, valid)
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


