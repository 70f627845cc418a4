"""Matrix-free band operators of the Closest Point Method (compiled kernels, numpy fallbacks).

tricubic_runs(ls, points) -> starts (#P, 16) int32, frac (#P, 3) float64
    The tricubic Lagrange stencil of each world point as 16 runs of 4
    consecutive band positions (the band index is sorted, so voxels adjacent
    along the last axis are adjacent in band data) and the point's fractional
    position in its cell, from which the 1-D weights follow (axis_weights).
TricubicExtension(ls, cp)
    E with ``E @ U`` = the interpolant of U at cp[b] for every band voxel b:
    the closest-point extension, 160 bytes per row where a CSR matrix needs 768.
Laplacian7(ls) or None
    The flat 7-point Laplacian on the band, no flux out of it: ``L @ U``.
    Only for grids with orthogonal axes (None otherwise: use
    closest_point.flat_discretization, which handles any affine).
KERNELS : bool
    Whether the C kernels (meshlevel/implicit/_stencil.c) were built. Without
    them the same operators run through scipy.sparse and numpy
    (tests/test_stencil.py checks that both give the same numbers).

Why matrix-free: as a CSR product ``E @ U`` reads 64 nonzeros and their
column indices per row (768 bytes) and costs more than all the rest of a
closest-point step; the run form reads 16 starts and 12 weights.

See also: closest_point (the method, the error messages and band-width rules),
band (positions, neighbours).

References
----------
.. [1] S. J. Ruuth and B. Merriman, "A simple embedding method for solving
   partial differential equations on surfaces", J. Comput. Phys. 227(3),
   1943-1961, 2008.
"""

from __future__ import annotations

import math

import numpy as np

from .._kernels import load
from ..errors import DataError
from ..geometry.band_index import axis_neighbors, find_positions, position_map
from ..geometry.levelset import LevelSet

_stencil = load("meshlevel.implicit._stencil")
#: Whether the C kernels are loaded (tests set it False to run the numpy/scipy paths).
KERNELS = _stencil is not None

_CHUNK = 1 << 18


def ruuth_merriman_band(order: int, dim: int = 3) -> float:
    """Band half-width (voxels) Ruuth & Merriman require for interpolation of degree ``order``.

    √((d−1)(p+1)²/4 + (1+(p+1)/2)²): the farthest a degree-p interpolation
    stencil at the closest point of a node reached by a one-voxel stencil can be.
    """
    p = order
    return math.sqrt((dim - 1) * (p + 1) ** 2 / 4.0 + (1.0 + (p + 1) / 2.0) ** 2)


def axis_weights(s: np.ndarray, order: int) -> np.ndarray:
    """(#P, order+1) 1-D Lagrange weights at fraction s ∈ [0, 1) on nodes −1..2 (cubic) or 0..1 (linear)."""
    if order == 1:
        return np.stack([1.0 - s, s], axis=1)
    return np.stack(
        [
            -s * (s - 1.0) * (s - 2.0) / 6.0,
            (s + 1.0) * (s - 1.0) * (s - 2.0) / 2.0,
            -(s + 1.0) * s * (s - 2.0) / 2.0,
            (s + 1.0) * s * (s - 1.0) / 6.0,
        ],
        axis=1,
    )


def stencil_error(order: int, bad: int, off_grid: int, total: int, band: float) -> DataError:
    """The DataError for interpolation stencils that leave the grid or the band."""
    name = "tricubic" if order == 3 else "trilinear"
    need = ruuth_merriman_band(order)
    if off_grid:
        return DataError(
            f"{name} interpolation at {off_grid} of {total} points reads voxels outside the grid: the grid must "
            f"extend at least {need:.2f} voxels beyond the surface (pad the grid)"
        )
    if band < need:
        return DataError(
            f"{name} interpolation at {bad} of {total} closest points reads voxels outside the band: the band must "
            f"be at least {need:.2f} voxels (Ruuth–Merriman, √((d−1)(p+1)²/4 + (1+(p+1)/2)²) for p = {order}); "
            f"this one is {band:g}"
        )
    # wide enough for points on the surface: these points are not on it
    return DataError(
        f"{name} interpolation at {bad} of {total} closest points reads voxels outside the band of {band:g} voxels, "
        f"which covers every stencil at a point of the surface (≥ {need:.2f} needed): those points lie off the "
        "surface (closest points read off ψ where its gradient is unreliable: two sheets closer than the band, or "
        "wrong signs where parts pass through each other); smooth the mesh itself (its exact closest points) or "
        "use a finer grid"
    )


def band_gradient(pmap: np.ndarray, shape, band_index: np.ndarray, f0: np.ndarray, g: np.ndarray) -> np.ndarray:
    """The compiled pass of band.band_normals' difference formulas (needs the kernels).

    Parameters
    ----------
    pmap : (nx ny nz,) int32, band_index.position_map
    shape : 3 ints, the grid
    band_index : (#B,) int64, sorted flat indices of the band voxels
    f0 : (#B,) float64, ψ at the band voxels
    g : (#B, 3) float64, filled with ∂ψ/∂i, ∂ψ/∂j, ∂ψ/∂k (index coordinates)

    Returns
    -------
    lonely : (#B,) int8
        Bit ``a`` set where axis ``a`` had no band neighbour on either side:
        ``g[:, a]`` is left for the caller's fallback there.
    """
    lonely = np.empty(len(band_index), dtype=np.int8)
    _stencil.band_gradient(pmap, np.asarray(shape, dtype=np.int64), np.ascontiguousarray(band_index, dtype=np.int64),
                           f0, g, lonely)
    return lonely


def frac_weights(frac: np.ndarray) -> np.ndarray:
    """(#P, 12) wx | wy | wz: the tricubic Lagrange weights at fractional cell positions (#P, 3)."""
    return np.concatenate([axis_weights(frac[:, a], 3) for a in range(3)], axis=1)


def tricubic_runs(ls: LevelSet, points: np.ndarray, with_weights: bool = False):
    """Tricubic Lagrange stencils of world points as runs of band positions.

    Parameters
    ----------
    ls : LevelSet
    points : (#P, 3) float, world coordinates

    Returns
    -------
    starts : (#P, 16) int32
        Band position of voxel (i−1+a, j−1+b, k−1) for a, b = 0..3 (row-major
        in a, b); the run continues with the next three positions.
    frac : (#P, 3) float64
        Position in the cell, in [0, 1)³; with (wx | wy | wz) = frac_weights(frac)
        the interpolant is Σ wx[a] wy[b] wz[c] u[starts[4a+b] + c].
    weights : (#P, 12) float64, frac_weights(frac); only with ``with_weights``

    Raises
    ------
    DataError
        NaN points, or a stencil leaving the grid or the band.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        raise DataError("closest points contain NaN or inf")
    P = pts.shape[0]
    shape = np.array(ls.shape, dtype=np.int64)
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    a, b = np.meshgrid(np.arange(-1, 3), np.arange(-1, 3), indexing="ij")
    run_off = (a * strides[0] + b * strides[1] - 1).ravel()
    pmap = position_map(ls)
    starts = np.empty((P, 16), dtype=np.int32)
    frac = np.empty((P, 3))
    weights = np.empty((P, 12)) if with_weights else None
    bad = off_grid = 0
    for lo in range(0, P, _CHUNK):  # bounded temporaries
        t = ls.world_to_index(pts[lo : lo + _CHUNK])
        base = np.floor(t).astype(np.int64)
        s = t - base
        n = t.shape[0]
        frac[lo : lo + n] = s
        if KERNELS and pmap is not None:
            status = np.empty(n, dtype=np.int8)
            w = weights[lo : lo + n] if with_weights else np.empty((n, 12))
            _stencil.tricubic_starts(pmap, shape, np.ascontiguousarray(base), frac[lo : lo + n], starts[lo : lo + n],
                                     w, status)
            off_grid += int(np.count_nonzero(status == 1))
            bad += int(np.count_nonzero(status == 2))
            continue
        in_grid = np.all((base >= 1) & (base + 2 < shape), axis=1)
        flat = (np.where(in_grid[:, None], base, 1) @ strides)[:, None] + run_off[None, :]
        if pmap is not None:
            first, last = pmap[flat].astype(np.int64), pmap[flat + 3].astype(np.int64)
        else:
            valid = np.broadcast_to(in_grid[:, None], flat.shape)
            first, last = find_positions(ls.band_index, flat, valid), find_positions(ls.band_index, flat + 3, valid)
        # the run is whole iff its ends are 3 apart in the sorted band
        ok = np.all((first >= 0) & (last == first + 3), axis=1) & in_grid
        bad += int((~ok & in_grid).sum())
        off_grid += int((~in_grid).sum())
        starts[lo : lo + n] = np.where(ok[:, None], first, 0)
    if off_grid or bad:
        raise stencil_error(3, bad, off_grid, P, ls.band)
    if with_weights:
        if not (KERNELS and pmap is not None):
            weights = frac_weights(frac)
        return starts, frac, weights
    return starts, frac


def runs_to_csr(starts: np.ndarray, frac: np.ndarray, n_cols: int):
    """The CSR matrix (#P, n_cols) of tricubic runs (64 nonzeros per row)."""
    import scipy.sparse as sp

    P = starts.shape[0]
    weights = frac_weights(frac)
    idx = (starts.astype(np.int64)[:, :, None] + np.arange(4)[None, None, :]).reshape(P, 64)
    wx, wy, wz = weights[:, 0:4], weights[:, 4:8], weights[:, 8:12]
    data = np.einsum("pa,pb,pc->pabc", wx, wy, wz).reshape(P, 64)
    indptr = np.arange(0, 64 * P + 1, 64, dtype=np.int64)
    return sp.csr_matrix((data.ravel(), idx.ravel(), indptr), shape=(P, n_cols))


class TricubicExtension:
    """The closest-point extension E (#B × #B) in run form; ``E @ U`` for (#B,) or (#B, C) U.

    Parameters
    ----------
    ls : LevelSet
    cp : (#B, 3) float, the closest points of the band voxels

    Attributes
    ----------
    starts, frac : see tricubic_runs
    weights : (#B, 12) frac_weights(frac), what the kernel reads
    shape : (#B, #B)
    """

    def __init__(self, ls: LevelSet, cp: np.ndarray) -> None:
        self.starts, self.frac, self.weights = tricubic_runs(ls, cp, with_weights=True)
        self.shape = (self.starts.shape[0], ls.n_band)
        self._csr = None

    @property
    def nnz(self) -> int:
        return 64 * self.shape[0]

    def used(self) -> np.ndarray:
        """(#B,) bool: the band voxels some stencil reads (computed once, read-only)."""
        if getattr(self, "_used", None) is not None:
            return self._used
        first = np.zeros(self.shape[1] + 3, dtype=bool)
        first[self.starts.ravel()] = True
        # each run covers its start and the next three positions
        mask = first[: self.shape[1]].copy()
        for k in (1, 2, 3):
            mask[k:] |= first[: self.shape[1] - k]
        mask.setflags(write=False)
        self._used = mask
        return mask

    def tocsr(self):
        if self._csr is None:
            self._csr = runs_to_csr(self.starts, self.frac, self.shape[1])
        return self._csr

    def __matmul__(self, U: np.ndarray) -> np.ndarray:
        U = np.asarray(U, dtype=np.float64)
        if not KERNELS:
            return self.tocsr() @ U
        V = np.ascontiguousarray(U.reshape(U.shape[0], -1))
        out = np.empty((self.shape[0], V.shape[1]))
        _stencil.tricubic_apply(self.starts, self.weights, V, out, V.shape[1])
        return out.reshape((self.shape[0],) + U.shape[1:])


def orthogonal_axes(affine: np.ndarray) -> bool:
    """Whether the voxel axes of a 4×4 affine are orthogonal (the 7-point Laplacian is then exact)."""
    A = np.asarray(affine, dtype=np.float64)[:3, :3]
    G = A.T @ A
    return bool(np.all(np.abs(G - np.diag(np.diag(G))) <= 1e-9 * np.diag(G).max()))


class Laplacian7:
    """The 7-point Laplacian on the band voxels with no flux out of the band: ``L @ U``.

    (L u)[b] = Σ_axes Σ_± (u[b ± e_a] − u[b]) / h_a², over the neighbours that
    are band voxels. Equal to −Dᵀ W D / M of closest_point.flat_discretization
    on grids whose axes are orthogonal (tests/test_stencil.py).

    Build with Laplacian7.of(ls), which returns None for oblique grids.
    """

    def __init__(self, neighbors: np.ndarray, inv_h2: np.ndarray) -> None:
        self.neighbors = np.ascontiguousarray(neighbors, dtype=np.int32)
        self.inv_h2 = np.ascontiguousarray(inv_h2, dtype=np.float64)
        n = self.neighbors.shape[0]
        self.shape = (n, n)

    @classmethod
    def of(cls, ls: LevelSet) -> Laplacian7 | None:
        if not orthogonal_axes(ls.affine) or ls.n_band >= 2**31:
            return None
        A = np.asarray(ls.affine, dtype=np.float64)[:3, :3]
        G = A.T @ A
        plus, minus = axis_neighbors(ls, +1), axis_neighbors(ls, -1)
        nb = np.empty((ls.n_band, 6), dtype=np.int32)
        nb[:, 0::2] = plus
        nb[:, 1::2] = minus
        return cls(nb, 1.0 / np.diag(G))

    def cut_edges(self, ls: LevelSet, pos: np.ndarray, axis: np.ndarray) -> None:
        """Remove the edges (pos, +axis neighbour) in both directions (sheets.sheet_cuts' edges)."""
        a = axis.astype(np.int64)
        other = self.neighbors[pos, 2 * a].astype(np.int64)
        self.neighbors[pos, 2 * a] = -1
        self.neighbors[other, 2 * a + 1] = -1

    def cut_between_sheets(self, normals: np.ndarray, cp: np.ndarray, gap: float) -> int:
        """Drop the edges between neighbours that belong to two sheets of a folded surface.

        An edge (b, n) goes when ∇ψ points in opposite directions at its ends
        (it crosses a ridge of ψ: the medial surface between two sheets) and
        the closest points are more than ``gap`` apart. The band is then
        no-flux along the ridge: data stop flowing from one bank of a sulcus to
        the other through the 3-D stencil. Returns the number of edges cut
        (each counted once). The Gershgorin bound still holds (rows lose terms).
        """
        nb = self.neighbors
        cut = 0
        for j in range(0, 6, 2):  # the + neighbour of each axis: every edge once
            k = nb[:, j]
            has = k >= 0
            # opposed normals are rare (ridges only): test them first, the closest points only there
            flip = has & (np.einsum("bd,bd->b", normals, normals[np.where(has, k, 0)]) < 0)
            i = np.flatnonzero(flip)
            m = k[i].astype(np.int64)
            d = cp[i] - cp[m]
            bad = np.einsum("bd,bd->b", d, d) > gap * gap
            nb[i[bad], j] = -1
            nb[m[bad], j + 1] = -1
            cut += int(bad.sum())
        return cut

    def lambda_max_bound(self) -> float:
        """Gershgorin bound of the spectral radius of this operator as built: the largest row's
        2 Σ 1/h_a² over the neighbours it has (at most 4 Σ 1/h_a², less where edges are cut or the
        band ends)."""
        w = np.repeat(self.inv_h2, 2)  # columns +x, −x, +y, −y, +z, −z
        return float(2.0 * np.max((self.neighbors >= 0) @ w)) if self.shape[0] else 0.0

    def flow_rhs(self, code: tuple[int, float], U: np.ndarray) -> np.ndarray | None:
        """u_t of a scalar (#B, 1) U under the nonlinear flow with ``Flow.kernel_code()`` ``code`` on
        the same stencil (forward differences, no flux out of the band): what Problem.rhs gives on
        closest_point.flat_discretization, from the neighbour table alone. None without the kernel."""
        if not KERNELS or U.ndim != 2 or U.shape[1] != 1:
            return None
        kind, param = code
        V = np.ascontiguousarray(U, dtype=np.float64)
        work = self.__dict__.get("_flux_work")
        if work is None:  # reused across steps: fresh pages cost more than the pass itself
            work = self.__dict__["_flux_work"] = (np.empty((self.shape[0], 3)), np.empty(self.shape[0]))
        out = np.empty((self.shape[0], 1))
        _stencil.flat_flow_rhs(self.neighbors, self.inv_h2, V, work[0], work[1], out, int(kind), float(param))
        return out

    def __matmul__(self, U: np.ndarray) -> np.ndarray:
        U = np.asarray(U, dtype=np.float64)
        V = np.ascontiguousarray(U.reshape(U.shape[0], -1))
        if KERNELS:
            out = np.empty_like(V)
            _stencil.laplacian7(self.neighbors, self.inv_h2, V, out, V.shape[1])
        else:
            out = np.zeros_like(V)
            for j in range(6):
                nb = self.neighbors[:, j]
                has = nb >= 0
                out[has] += self.inv_h2[j >> 1] * (V[nb[has]] - V[has])
        return out.reshape(U.shape)
