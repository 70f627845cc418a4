"""Normals and the forward-difference gradient on the band, shared by the implicit discretizations.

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

See also: band_index (positions, neighbours), projection, closest_point,
meshlevel.geometry.levelset.LevelSet.

Known bugs: at a kink of ψ inside the band (medial axis, e.g. the centre of
a sphere when the band is wider than its radius) N may vanish; |N| is then
floored at MIN_NORM and P taken as the identity there.

References
----------
.. [1] M. López-Pérez, *Regularisation of images defined on non-flat
   surfaces*, PhD thesis, 2006.
"""

from __future__ import annotations

import numpy as np

from ..discretization import Discretization
from ..geometry.band_index import axis_neighbors, forward_neighbors, lookup, position_map, shifted
from ..geometry.levelset import LevelSet
from . import stencil

__all__ = ["MIN_NORM", "band_normals", "neighbor_pattern", "voxel_volume", "forward_discretization",
           # re-exported from band_index, where they live
           "lookup", "shifted", "axis_neighbors", "forward_neighbors"]

MIN_NORM = 1e-2  # |∇ψ| ≈ 1 for a distance; below this the voxel sits on a kink of ψ


def neighbor_pattern(has: np.ndarray, nb: np.ndarray):
    """The Discretization's ``neighbors`` callable: the #n by #n symmetric sparsity pattern (self
    included) of the forward neighbours ``nb`` (#n by 3 positions) where ``has`` (#n by 3 bool).
    Built only when called (the semi-implicit integrator asks for it)."""
    n = has.shape[0]

    def neighbors():
        import scipy.sparse as sp

        me = np.arange(n, dtype=np.int64)
        i, a = np.nonzero(has)
        j = nb[i, a]
        r = np.concatenate([i, j, me])
        c = np.concatenate([j, i, me])
        return sp.csr_matrix((np.ones(r.size), (r, c)), shape=(n, n))

    return neighbors


def band_normals(ls: LevelSet) -> np.ndarray:
    """∇ψ at the band voxels, computed once per level set (the distance check, the closest points
    and the projection all need it). Cached in ``ls.__dict__`` while band_index and psi are the same arrays."""
    cached = ls.__dict__.get("_normals")
    if cached is not None and cached[0] is ls.band_index and cached[1] is ls.psi_band:
        return cached[2]
    N = _band_normals(ls)
    ls.__dict__["_normals"] = (ls.band_index, ls.psi_band, N)
    return N


def _band_normals(ls: LevelSet) -> np.ndarray:
    """N = ∇ψ (world coordinates) at the band voxels, shape (#B, 3).

    Per axis: central differences where both neighbours are band voxels;
    second-order one-sided ones (−3f₀ + 4f₁ − f₂)/2 where only one side has
    two band voxels; first-order where it has one; as a last resort (a band
    one voxel thin along the axis) the difference of ψ outside the band:
    the dense ψ when the level set has one in memory, else ±(W+1)h with the
    voxel's own sign (the sign the outside has next to a band voxel, whose
    |ψ| > (W−1)h there: geometry.outside). No other formula reads ψ outside
    the band, where the files store ±(W+1)h instead of a distance. Reads
    ``ls.psi_band`` only (no dense ψ).
    """
    f0 = np.ascontiguousarray(ls.psi_band, dtype=np.float64)
    shape = np.array(ls.shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    g = np.empty((ls.n_band, 3))
    clamp = (ls.band + 1.0) * ls.h

    def lonely_difference(sel: np.ndarray, a: int) -> np.ndarray:
        col = ls.band_index[sel] // strides[a] % shape[a]
        ip, im = np.minimum(col + 1, shape[a] - 1), np.maximum(col - 1, 0)
        base = ls.band_index[sel] - col * strides[a]
        if ls.has_dense:
            psi = ls.psi.reshape(-1)
            fp, fm = psi[base + ip * strides[a]], psi[base + im * strides[a]]
        else:
            out = np.where(np.signbit(f0[sel]), -clamp, clamp)
            fp = np.where(ip == col, f0[sel], out)  # the grid's edge: the voxel itself
            fm = np.where(im == col, f0[sel], out)
        return (fp - fm) / np.maximum(ip - im, 1)

    pmap = position_map(ls)
    if stencil.KERNELS and pmap is not None:  # the same formulas in one compiled pass
        lonely = stencil.band_gradient(pmap, ls.shape, ls.band_index, f0, g)
        for a in range(3):
            sel = np.flatnonzero(lonely & (1 << a))
            if sel.size:
                g[sel, a] = lonely_difference(sel, a)
        return g @ np.linalg.inv(ls.affine[:3, :3])
    for a in range(3):  # three axes, each vectorized over the band
        nb = {s: shifted(ls, a, s) for s in (-2, -1, 1, 2)}
        f = {s: np.where(p >= 0, f0[np.maximum(p, 0)], 0.0) for s, p in nb.items()}
        has = {s: p >= 0 for s, p in nb.items()}
        # from the least to the most accurate formula: later ones overwrite where they apply
        d = np.zeros(ls.n_band)
        sel = np.flatnonzero(~(has[-1] | has[1]))
        if sel.size:
            d[sel] = lonely_difference(sel, a)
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
    for a in range(3):  # column by column: no broadcast (#B, 3) temporaries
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
        # in blocks that stay in cache, not nine strided passes over the whole (#B, 3, 4) array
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
    # rows of D annihilate constants exactly (up to rounding); three contiguous adds, not a strided sum
    g0 = grad[:, :, 0]
    np.add(grad[:, :, 1], grad[:, :, 2], out=g0)
    g0 += grad[:, :, 3]
    np.negative(g0, out=g0)

    neighbors = neighbor_pattern(has, nb)

    return Discretization(cols=cols, grad=grad, weights=w, mass=w.copy(), avg=None, neighbors=neighbors, iterative=True)
