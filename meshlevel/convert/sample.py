"""Sampling band data at arbitrary points: trilinear, or tricubic after extension.

sample_band(ls, values, points, interp) -> (#P,) or (#P, C)
    values : (#B,) or (#B, C) data on the band voxels of ``ls``
    points : (#P, 3) world coordinates

"linear" reads the 8 voxels around each point, "cubic" the 64 of a
Catmull–Rom (Keys, a = −½) tricubic: local and interpolating, so unlike a
B-spline it needs no global prefilter that would ring on the band's edge.
Voxels a stencil needs outside the band are first filled by extension
(`extend_band`): a few passes giving each empty voxel the mean of its
filled 6-neighbours — the data are constant along normals near the surface,
so this continues them in the direction they already do not change.

Points whose stencil still touches an empty voxel get NaN: the caller
reports them rather than inventing values.

See also: meshlevel.geometry.levelset.LevelSet, extract.
"""

from __future__ import annotations

import numpy as np

from ..geometry.band_index import lookup
from ..geometry.levelset import LevelSet

_OFFSETS6 = ((1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1))


def extend_band(ls: LevelSet, values: np.ndarray, layers: int) -> tuple[np.ndarray, np.ndarray]:
    """Dense volume of ``values`` extended ``layers`` voxels beyond the band.

    Returns (volume (nx, ny, nz, C) with NaN where still empty, filled mask).
    """
    shape = ls.shape
    V = values.reshape(values.shape[0], -1)
    C = V.shape[1]
    vol = np.full((int(np.prod(shape)), C), np.nan)
    vol[ls.band_index] = V
    vol = vol.reshape(shape + (C,))
    filled = np.zeros(shape, dtype=bool)
    filled.reshape(-1)[ls.band_index] = True
    for _ in range(layers):
        acc = np.zeros(shape + (C,))
        cnt = np.zeros(shape)
        src = np.where(filled[..., None], vol, 0.0)
        for off in _OFFSETS6:  # six neighbours, each a whole-array shift
            sl_dst = tuple(slice(max(o, 0), s + min(o, 0)) for o, s in zip(off, shape))
            sl_src = tuple(slice(max(-o, 0), s + min(-o, 0)) for o, s in zip(off, shape))
            acc[sl_dst] += src[sl_src]
            cnt[sl_dst] += filled[sl_src]
        new = (~filled) & (cnt > 0)
        vol[new] = acc[new] / cnt[new][:, None]
        filled |= new
    return vol, filled


def _keys_weights(t: np.ndarray) -> np.ndarray:
    """(#P, 4) Catmull–Rom weights for offsets −1, 0, 1, 2 at fraction t."""
    t2, t3 = t * t, t * t * t
    return np.stack(
        [-0.5 * t3 + t2 - 0.5 * t, 1.5 * t3 - 2.5 * t2 + 1.0, -1.5 * t3 + 2.0 * t2 + 0.5 * t, 0.5 * t3 - 0.5 * t2],
        axis=1,
    )


def extended_values(ls: LevelSet, values: np.ndarray, flat: np.ndarray, layers: int) -> np.ndarray:
    """(#Q, C) values of :func:`extend_band`'s volume at flat voxel indices, without the dense volume.

    A voxel filled by pass t of the extension holds the mean of its 6-neighbours filled before (all of
    pass t − 1: its layer is one more than its nearest band neighbour's), summed in extend_band's order,
    so the values are the same number for number; NaN where ``layers`` passes do not reach. Each query
    outside the band asks for its neighbours one layer down: work and memory follow the queries.
    """
    V = values.reshape(values.shape[0], -1)
    shape = np.array(ls.shape, dtype=np.int64)
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    flat = np.asarray(flat, dtype=np.int64)
    ijk = np.stack([flat // strides[0], flat // strides[1] % shape[1], flat % shape[2]], axis=1)
    pos = lookup(ls, ijk)
    out = np.full((flat.size, V.shape[1]), np.nan)
    hit = pos >= 0
    out[hit] = V[pos[hit]]
    miss = np.flatnonzero(~hit)
    if layers <= 0 or miss.size == 0:
        return out
    q = ijk[miss]
    # the neighbour x − o for o in extend_band's offsets, in its order of addition
    nb = q[:, None, :] - np.array(_OFFSETS6)[None, :, :]
    ok = np.all((nb >= 0) & (nb < shape), axis=2)
    nflat = np.where(ok, nb @ strides, -1)
    uniq, inv = np.unique(nflat[ok], return_inverse=True)
    below = extended_values(ls, V, uniq, layers - 1)
    have = np.zeros(nflat.shape, dtype=bool)
    nval = np.zeros(nflat.shape + (V.shape[1],))
    have[ok] = np.isfinite(below[inv, 0])
    nval[ok] = np.where(np.isfinite(below[inv]), below[inv], 0.0)
    # layers of the neighbours: only those filled one pass before this voxel count (extend_band's snapshot)
    nlayer = np.full(nflat.shape, layers + 1)
    nlayer[ok] = _layers(ls, uniq, layers - 1)[inv]
    top = np.where(have, nlayer, layers + 1).min(axis=1)
    use = have & (nlayer == top[:, None])
    acc = np.zeros((miss.size, V.shape[1]))
    for o in range(6):
        acc += np.where(use[:, o, None], nval[:, o], 0.0)
    cnt = use.sum(axis=1)
    filled = cnt > 0
    out[miss[filled]] = acc[filled] / cnt[filled][:, None].astype(np.float64)
    return out


def _layers(ls: LevelSet, flat: np.ndarray, layers: int) -> np.ndarray:
    """(#Q,) extension pass that fills each voxel (0 in the band), layers + 1 beyond ``layers``."""
    shape = np.array(ls.shape, dtype=np.int64)
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    ijk = np.stack([flat // strides[0], flat // strides[1] % shape[1], flat % shape[2]], axis=1)
    out = np.where(lookup(ls, ijk) >= 0, 0, layers + 1)
    miss = np.flatnonzero(out > 0)
    if layers <= 0 or miss.size == 0:
        return out
    nb = ijk[miss][:, None, :] - np.array(_OFFSETS6)[None, :, :]
    ok = np.all((nb >= 0) & (nb < shape), axis=2)
    uniq, inv = np.unique((nb @ strides)[ok], return_inverse=True)
    nl = np.full(ok.shape, layers + 1)
    nl[ok] = _layers(ls, uniq, layers - 1)[inv]
    out[miss] = np.minimum(nl.min(axis=1) + 1, layers + 1)
    return out


def sample_band(ls: LevelSet, values: np.ndarray, points: np.ndarray, interp: str = "linear") -> np.ndarray:
    """Interpolate band data at world points (see module header).

    Reads the stencil voxels through the band's maps (:func:`extended_values`): nothing the size of
    the box, the same numbers as interpolating :func:`extend_band`'s volume.
    """
    if interp not in ("linear", "cubic"):
        raise ValueError(f"interp must be 'linear' or 'cubic', got {interp!r}")
    squeeze = values.ndim == 1
    ijk = ls.world_to_index(np.asarray(points, dtype=np.float64))
    layers = 2 if interp == "linear" else 3
    shape = np.array(ls.shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    base = np.floor(ijk).astype(np.int64)
    frac = ijk - base
    if interp == "linear":
        offs = np.array([0, 1])
        w = [np.stack([1 - frac[:, a], frac[:, a]], axis=1) for a in range(3)]
    else:
        offs = np.array([-1, 0, 1, 2])
        w = [_keys_weights(frac[:, a]) for a in range(3)]
    V = values.reshape(values.shape[0], -1)
    stencil = [np.array([oa, ob, oc]) for oa in offs for ob in offs for oc in offs]

    def at(d: np.ndarray):
        idx = base + d
        inside = np.all((idx >= 0) & (idx < shape), axis=1)
        idx = np.clip(idx, 0, shape - 1)
        return idx, inside, lookup(ls, idx)

    # voxels outside the band that a stencil reads: their extension values once, by binary search after
    missing = [idx[pos < 0] @ strides for idx, _, pos in map(at, stencil)]
    extra = np.unique(np.concatenate(missing)) if missing else np.zeros(0, dtype=np.int64)
    extra_val = extended_values(ls, V, extra, layers) if extra.size else np.zeros((0, V.shape[1]))
    out = np.zeros((ijk.shape[0], V.shape[1]))
    k = 0
    for a in range(len(offs)):  # the k³ stencil offsets, vectorized over points
        for b in range(len(offs)):
            for c in range(len(offs)):
                idx, inside, pos = at(stencil[k])
                k += 1
                val = V[np.maximum(pos, 0)]
                miss = np.flatnonzero(pos < 0)
                if miss.size:
                    val[miss] = extra_val[np.searchsorted(extra, idx[miss] @ strides)]
                val[~inside] = np.nan
                out += (w[0][:, a] * w[1][:, b] * w[2][:, c])[:, None] * val
    return out[:, 0] if squeeze else out
