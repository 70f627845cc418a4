"""Band-voxel bookkeeping shared by the implicit discretizations.

lookup(ls, ijk) -> (...,) int64
    Position in ``ls.band_index`` of each voxel index triple (..., 3), −1 for
    voxels outside the band or outside the grid.
shifted(ls, axis, step) -> (#B,) int32
    Band position of the voxel ``step`` voxels along ``axis``, −1 if absent.
axis_neighbors(ls, sign), forward_neighbors(ls) -> (#B, 3) int32
    Band position of the ±1 neighbour along each voxel axis, −1 if absent
    (cached on the level set, read-only).
band_normals(ls) -> (#B, 3) float64
    N = ∇ψ in world coordinates at the band voxels, by central differences
    where both axis neighbours are in the band, second-order one-sided
    differences where only one side is.
forward_discretization(ls, normals, project) -> Discretization
    The forward-difference gradient on the band, optionally projected on the
    level sets (P = I − N Nᵀ/|N|²): the common core of
    projection.projection_discretization and closest_point.flat_discretization.

Why one-sided differences at the band edge: the files (and
convert.pipeline) store ψ as exactly ±(W+1)h outside the band, not the true
distance, so a central difference reaching outside would be off by up to
0.35 in N there (and the closest points x − ψN/|N|² by a third of a voxel).

See also: projection, closest_point, meshlevel.levelset.LevelSet.

Known bugs: at a kink of ψ inside the band (medial axis, e.g. the centre of
a sphere when the band is wider than its radius) N may vanish; |N| is then
floored at MIN_NORM and P taken as the identity there.
"""

from __future__ import annotations

import numpy as np

from ..discretization import Discretization
from ..levelset import LevelSet

MIN_NORM = 1e-2  # |∇ψ| ≈ 1 for a distance; below this the voxel sits on a kink of ψ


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
    pmap = _position_map(ls)
    if pmap is not None:
        return np.where(inside, pmap[flat], -1).astype(np.int64)
    return _find(ls.band_index, flat, inside)


DENSE_MAP_MAX_BYTES = 1 << 30


def _position_map(ls: LevelSet):
    """A dense box → band-position map (int32, −1 outside the band), cached on the level set.

    One gather per lookup instead of a binary search into the band index: the
    searches were half the set-up time of the closest-point operators (8.7 s of
    17.5 s at 2.7M band voxels). Skipped (None) when the box would need more than
    DENSE_MAP_MAX_BYTES.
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


def _find(band_index: np.ndarray, flat: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Positions of flat voxel indices in the sorted band index (−1: absent or not valid)."""
    if band_index.size == 0:
        return np.full(flat.shape, -1, dtype=np.int64)
    pos = np.minimum(np.searchsorted(band_index, flat), band_index.size - 1)
    return np.where(valid & (band_index[pos] == flat), pos, -1).astype(np.int64)


def _cached(ls: LevelSet, key: str, make):
    """A per-level-set cache entry, valid while ``ls.band_index`` is the same array."""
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
    pmap = _position_map(ls)
    stride = int(np.prod(ls.shape[axis + 1 :]))
    # the voxel's index along the axis, by arithmetic on the flat index (unravel_index and stack of
    # the whole (#B, 3) table cost 0.6 s at 2.3 M voxels)
    column = _cached(ls, f"_ijk{axis}", lambda: (ls.band_index // stride % ls.shape[axis]).astype(np.int32))
    if pmap is None:
        e = np.zeros(3, dtype=np.int64)
        e[axis] = step
        return lookup(ls, ls.band_ijk() + e)
    valid = (column >= -step) & (column < ls.shape[axis] - step)
    flat = ls.band_index + step * stride
    return np.where(valid, pmap[np.where(valid, flat, 0)], np.int32(-1))


def axis_neighbors(ls: LevelSet, sign: int) -> np.ndarray:
    """(#B, 3) band positions (int32, read-only, cached) of the ``sign`` (±1) neighbour along each axis, −1 if absent."""

    def make():
        return np.stack([shifted(ls, a, sign) for a in range(3)], axis=1).astype(np.int32)

    return _cached(ls, f"_axis_neighbors{sign:+d}", make)


def forward_neighbors(ls: LevelSet) -> np.ndarray:
    """(#B, 3) band positions of the +1 neighbour along each voxel axis, −1 if absent."""
    return axis_neighbors(ls, +1)


def band_normals(ls: LevelSet) -> np.ndarray:
    """∇ψ at the band voxels, computed once per level set (the distance check, the closest points
    and the projection all need it; 3.8 s each at 2.3M voxels)."""
    cached = ls.__dict__.get("_normals")
    if cached is not None and cached[0] is ls.band_index and cached[1] is ls.psi:
        return cached[2]
    N = _band_normals(ls)
    ls.__dict__["_normals"] = (ls.band_index, ls.psi, N)
    return N


def _band_normals(ls: LevelSet) -> np.ndarray:
    """N = ∇ψ (world coordinates) at the band voxels, shape (#B, 3).

    Per axis: central differences where both neighbours are band voxels;
    second-order one-sided ones (−3f₀ + 4f₁ − f₂)/2 where only one side has
    two band voxels; first-order where it has one; the stored (clamped)
    volume as a last resort (a band one voxel thin). No formula reads ψ
    outside the band, where the files store ±(W+1)h instead of a distance.
    """
    psi = ls.psi.reshape(-1)
    f0 = np.ascontiguousarray(psi[ls.band_index], dtype=np.float64)
    shape = np.array(ls.shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    g = np.empty((ls.n_band, 3))
    pmap = _position_map(ls)
    from . import stencil

    if stencil.KERNELS and pmap is not None:  # the same formulas in one compiled pass
        lonely = np.empty(ls.n_band, dtype=np.int8)
        stencil._stencil.band_gradient(pmap, shape.astype(np.int64), np.ascontiguousarray(ls.band_index, dtype=np.int64),
                                       f0, g, lonely)
        for a in range(3):
            sel = np.flatnonzero(lonely & (1 << a))
            if sel.size:
                col = ls.band_index[sel] // strides[a] % shape[a]
                ip, im = np.minimum(col + 1, shape[a] - 1), np.maximum(col - 1, 0)
                base = ls.band_index[sel] - col * strides[a]
                g[sel, a] = (psi[base + ip * strides[a]] - psi[base + im * strides[a]]) / np.maximum(ip - im, 1)
        return g @ np.linalg.inv(ls.affine[:3, :3])
    for a in range(3):  # three axes, each vectorized over the band
        nb = {s: shifted(ls, a, s) for s in (-2, -1, 1, 2)}
        f = {s: np.where(p >= 0, f0[np.maximum(p, 0)], 0.0) for s, p in nb.items()}
        has = {s: p >= 0 for s, p in nb.items()}
        col = ls.band_index // strides[a] % shape[a]
        ip = np.minimum(col + 1, shape[a] - 1)
        im = np.maximum(col - 1, 0)
        base = ls.band_index - col * strides[a]
        fallback = (psi[base + ip * strides[a]] - psi[base + im * strides[a]]) / np.maximum(ip - im, 1)
        # from the least to the most accurate formula: later ones overwrite where they apply
        d = fallback
        d = np.where(has[-1], f0 - f[-1], d)
        d = np.where(has[1], f[1] - f0, d)
        d = np.where(has[-1] & has[-2], 0.5 * (3.0 * f0 - 4.0 * f[-1] + f[-2]), d)
        d = np.where(has[1] & has[2], 0.5 * (-3.0 * f0 + 4.0 * f[1] - f[2]), d)
        g[:, a] = np.where(has[1] & has[-1], 0.5 * (f[1] - f[-1]), d)
    # ∇_world = A^{-T} ∇_index; for row vectors that is g @ A^{-1}
    return g @ np.linalg.inv(ls.affine[:3, :3])


def voxel_volume(ls: LevelSet) -> float:
    return float(abs(np.linalg.det(ls.affine[:3, :3])))


_BLOCK = 8192  # rows per block of forward_discretization's (#B, 3, 4) assembly


def forward_discretization(ls: LevelSet, normals: np.ndarray | None = None, project: bool = True) -> Discretization:
    """Forward-difference gradient on the band, projected on the level sets or not.

    Parameters
    ----------
    ls : LevelSet
    normals : (#B, 3) float or None
        N = ∇ψ in world coordinates (default: band_normals(ls)); only its
        direction enters P, its length the weights.
    project : bool
        True: gradient P D₊u, weights = mass = |N| × voxel volume (the
        thesis's scheme). False: D₊u, weights = mass = voxel volume (the
        flat 3-D operator of the Closest Point Method).

    Returns
    -------
    Discretization
        cols (#B, 4): the voxel itself, then its +x, +y, +z neighbours (the
        voxel itself again, with zero weight, where that neighbour is not a
        band voxel: no flux leaves the band); grad (#B, 3, 4); avg None;
        neighbors: the closed 6-neighbourhood in the band.
    """
    n = ls.n_band
    nb = forward_neighbors(ls)
    has = nb >= 0
    me = np.arange(n, dtype=np.int64)
    cols = np.empty((n, 4), dtype=np.int64)
    cols[:, 0] = me
    for a in range(3):  # column by column: a (#B, 3) where with a broadcast costs 5x more
        cols[:, 1 + a] = np.where(has[:, a], nb[:, a], me)
    # column a of A^{-T}: the world gradient of a unit step of u along index axis a
    BT = np.linalg.inv(ls.affine[:3, :3]).T
    vol = voxel_volume(ls)
    grad = np.empty((n, 3, 4))
    if project:
        N = band_normals(ls) if normals is None else np.asarray(normals, dtype=np.float64)
        norm = np.sqrt(np.einsum("ij,ij->i", N, N))
        ok = norm >= MIN_NORM
        scale = np.where(ok, 1.0 / np.where(ok, norm, 1.0), 0.0)
        hasf = has.astype(np.float64)
        # in blocks that stay in cache: nine strided passes over the whole (#B, 3, 4) array cost 1 s at 2.7 M
        for b0 in range(0, n, _BLOCK):
            b1 = min(n, b0 + _BLOCK)
            u = N[b0:b1] * scale[b0:b1, None]
            # P_q A^{-T} = A^{-T} − n (nᵀ A^{-T}), zero where the neighbour is missing
            Cb = BT[None, :, :] - u[:, :, None] * (u @ BT)[:, None, :]
            np.multiply(Cb, hasf[b0:b1, None, :], out=grad[b0:b1, :, 1:])
        w = np.maximum(norm, MIN_NORM) * vol
    else:
        np.multiply(BT[None, :, :], has[:, None, :], out=grad[:, :, 1:])
        w = np.full(n, vol)
    # rows of D annihilate constants exactly (up to rounding); three adds, not a strided sum (1.2 s at 2.7 M)
    g0 = grad[:, :, 0]
    np.add(grad[:, :, 1], grad[:, :, 2], out=g0)
    g0 += grad[:, :, 3]
    np.negative(g0, out=g0)

    def neighbors():
        import scipy.sparse as sp

        i, a = np.nonzero(has)
        j = nb[i, a]
        r = np.concatenate([i, j, me])
        c = np.concatenate([j, i, me])
        return sp.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))

    return Discretization(cols=cols, grad=grad, weights=w, mass=w.copy(), avg=None, neighbors=neighbors, iterative=True)
