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

See also: meshlevel.levelset.LevelSet, extract.
"""

from __future__ import annotations

import numpy as np

from ..levelset import LevelSet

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


def sample_band(ls: LevelSet, values: np.ndarray, points: np.ndarray, interp: str = "linear") -> np.ndarray:
    """Interpolate band data at world points (see module header)."""
    if interp not in ("linear", "cubic"):
        raise ValueError(f"interp must be 'linear' or 'cubic', got {interp!r}")
    squeeze = values.ndim == 1
    ijk = ls.world_to_index(np.asarray(points, dtype=np.float64))
    layers = 2 if interp == "linear" else 3
    vol, _ = extend_band(ls, values, layers)
    shape = np.array(ls.shape)
    base = np.floor(ijk).astype(np.int64)
    frac = ijk - base
    if interp == "linear":
        offs = np.array([0, 1])
        w = [np.stack([1 - frac[:, a], frac[:, a]], axis=1) for a in range(3)]
    else:
        offs = np.array([-1, 0, 1, 2])
        w = [_keys_weights(frac[:, a]) for a in range(3)]
    out = np.zeros((ijk.shape[0], vol.shape[3]))
    for a, oa in enumerate(offs):  # the k³ stencil offsets, vectorized over points
        for b, ob in enumerate(offs):
            for c, oc in enumerate(offs):
                idx = base + np.array([oa, ob, oc])
                inside = np.all((idx >= 0) & (idx < shape), axis=1)
                idx = np.clip(idx, 0, shape - 1)
                val = vol[idx[:, 0], idx[:, 1], idx[:, 2]]
                val[~inside] = np.nan
                out += (w[0][:, a] * w[1][:, b] * w[2][:, c])[:, None] * val
    return out[:, 0] if squeeze else out
