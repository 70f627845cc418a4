"""Signs of the voxels outside the narrow band, recomputed from the band's own signs.

fill_signs(shape, band_index, band_sign, value=None, use_kernel=True) -> (nx, ny, nz)
    ±1 (int8) for every voxel of the box: band voxels their own sign, every
    other voxel the majority sign of the band voxels touching its region of
    non-band voxels (6-connected); with ``value``, float64 ±value instead
    (the clamped ψ outside the band, in one pass).
row_signs(shape, band_index, band_sign, flat) -> (#Q,) int8
    The same question answered along one grid row only, for any set of flat
    voxel indices and without a box-sized array: a non-band voxel takes the
    sign of the band voxel before it in its row (along axis 2), or after it
    when none is before, or +1 in a row without band voxels.
band_planes(shape, band_index, psi_band, value, i0, i1) -> (i1 - i0, ny, nz)
    Planes i0 .. i1 - 1 of the dense ψ with the row rule outside the band
    (±value there): what marching cubes by slabs reads.

Why recomputed rather than stored: the band's signs decide the outside
completely (this is how meshlevel.convert.pipeline built ψ), so a level set
needs no box-sized sign array in memory or on disk; the dense ψ is expanded
only when a dense consumer asks (LevelSet.psi: the NIfTI writer, tests).

The two rules agree wherever the band's signs are consistent (a band voxel
next to a non-band voxel has its region's sign) and every row starts outside
(the grid's margin is outside the mesh): with exact distances and a band
wider than √3 voxels, the sign of ψ cannot change between a band voxel and
its non-band neighbour. They can differ where a broken mesh gives the band
contradictory signs; ``row_signs`` is only used where the value of a
non-band voxel cannot create a zero crossing of its own (marching cubes by
slabs, convert.extract).

See also: meshlevel.geometry.levelset.LevelSet, pipeline.mesh_to_levelset.
"""

from __future__ import annotations

import numpy as np

from .._kernels import load

__all__ = ["fill_signs", "row_signs", "band_signs", "band_planes"]

_graph = load("meshlevel._graph")  # compiled region fill (meshlevel/_graph.c); scipy.ndimage.label otherwise


def band_signs(psi_band: np.ndarray) -> np.ndarray:
    """(#B,) int8 ±1 signs of band values; a zero keeps the sign it was stored with (−0.0 is inside)."""
    return np.where(np.signbit(psi_band), np.int8(-1), np.int8(1))


def fill_signs(shape, band_index: np.ndarray, band_sign: np.ndarray, value: float | None = None,
               use_kernel: bool = True) -> np.ndarray:
    """(nx, ny, nz) ±1 (int8) for every voxel: band voxels their own, others their region's.

    Parameters
    ----------
    shape : 3 ints
    band_index : (#B,) int64 sorted flat C-order indices of the band voxels
    band_sign : (#B,) int8 ±1
    value : float or None
        None: int8 signs. A float: float64 ±value (band voxels included:
        the caller overwrites them with the exact band values).
    use_kernel : bool
        False takes the scipy.ndimage path even when the compiled fill is loaded
        (the two are equal array for array: tests/test_kernels.py).

    Each region of non-band voxels (6-connected) takes the majority sign of
    the band voxels touching it; a region touching no band voxel is outside.
    Memory: 1 byte per box voxel for the signs, plus the result.
    """
    shape = tuple(int(s) for s in shape)
    if use_kernel and _graph is not None and shape[2] < 2**31 - 1:
        # compiled run-based union-find: the same rule without importing scipy.ndimage
        signs = np.zeros(int(np.prod(shape)), dtype=np.int8)
        signs[band_index] = band_sign
        full = np.empty(signs.shape, dtype=np.int8 if value is None else np.float64)
        _graph.fill_signs(signs, *shape, full, 1.0 if value is None else float(value))
        return full.reshape(shape)
    from scipy import ndimage

    inband = np.zeros(shape, dtype=bool)
    inband.reshape(-1)[band_index] = True
    labels, n = ndimage.label(~inband)
    sign_vol = np.zeros(int(np.prod(shape)), dtype=np.int8)
    sign_vol[band_index] = band_sign
    sign_vol = sign_vol.reshape(shape)
    votes = np.zeros(n + 1)
    for axis in range(3):  # band/non-band neighbours along each axis, both ways
        for a, b in ((slice(None, -1), slice(1, None)), (slice(1, None), slice(None, -1))):
            sa = [slice(None)] * 3
            sb = [slice(None)] * 3
            sa[axis], sb[axis] = a, b
            la = labels[tuple(sa)]
            sbv = sign_vol[tuple(sb)]
            touch = (la > 0) & inband[tuple(sb)]
            votes += np.bincount(la[touch], weights=sbv[touch].astype(np.float64), minlength=n + 1)
    region_sign = np.where(votes >= 0, 1, -1).astype(np.int8)  # a region touching no band: outside
    full = region_sign[labels]
    full.reshape(-1)[band_index] = band_sign
    if value is not None:
        out = full.astype(np.float64)
        out *= value
        return out
    return full


def row_signs(shape, band_index: np.ndarray, band_sign: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """(#Q,) int8 ±1 sign of each voxel ``flat`` by the row rule (module header), by binary search.

    Parameters
    ----------
    shape : 3 ints
    band_index : (#B,) int64 sorted
    band_sign : (#B,) int8 ±1
    flat : (#Q,) int64 flat C-order voxel indices (band voxels answer their own sign)
    """
    flat = np.asarray(flat, dtype=np.int64)
    nz = int(shape[2])
    out = np.ones(flat.shape, dtype=np.int8)
    if band_index.size == 0:
        return out
    row = flat // nz
    pos = np.searchsorted(band_index, flat, side="right") - 1  # the band voxel at or before each
    before = pos >= 0
    pb = np.maximum(pos, 0)
    same = before & (band_index[pb] // nz == row)
    out[same] = band_sign[pb[same]]
    nxt = np.minimum(pos + 1, band_index.size - 1)
    after = ~same & (pos + 1 < band_index.size) & (band_index[nxt] // nz == row)
    out[after] = band_sign[nxt[after]]
    return out


def band_planes(shape, band_index: np.ndarray, psi_band: np.ndarray, value: float, i0: int, i1: int) -> np.ndarray:
    """(i1 - i0, ny, nz) float64 planes of ψ: band values, ±value by the row rule elsewhere (module header).

    Parameters
    ----------
    shape : 3 ints, the box
    band_index : (#B,) int64 sorted; psi_band : (#B,) float64
    value : float, |ψ| outside the band ((W+1)h)
    i0, i1 : the planes along axis 0, 0 <= i0 < i1 <= nx

    Memory: the 8 bytes per voxel of the result, and a few per band voxel; nothing of the rest of the box.
    """
    _, ny, nz = (int(s) for s in shape)
    P = ny * nz
    lo, hi = np.searchsorted(band_index, [i0 * P, i1 * P])
    idx = band_index[lo:hi] - i0 * P
    vals = psi_band[lo:hi]
    rows = (i1 - i0) * ny
    n = rows * nz
    sb = band_signs(vals)
    # the sign along the planes changes only at events: at each row start the row's first band sign (+1
    # in a row without band voxels), at each band voxel its own; each holds up to the next event
    brow = idx // nz
    starts = np.flatnonzero(np.r_[True, brow[1:] != brow[:-1]]) if idx.size else np.zeros(0, dtype=np.int64)
    row_sign = np.ones(rows, dtype=np.int8)
    row_sign[brow[starts]] = sb[starts]
    keep = idx % nz != 0  # a band voxel at a row start is that row's start event already
    pos = np.concatenate([np.arange(rows, dtype=np.int64) * nz, idx[keep]])
    val = np.concatenate([row_sign, sb[keep]])
    order = np.argsort(pos, kind="stable")
    pos, val = pos[order], val[order]
    out = np.repeat(val * float(value), np.diff(pos, append=n))  # each event's sign up to the next event
    out[idx] = vals
    return out.reshape(i1 - i0, ny, nz)
