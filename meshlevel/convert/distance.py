"""Exact unsigned distances from the voxels of a narrow band to a triangle mesh.

band_distances(V, F, grid, band=3.0, engine="auto") -> BandDistance
    V : #V by 3 float, F : #F by 3 int, grid : Grid.
    BandDistance.index : (nb,) int64, sorted flat C-order voxel indices of the
        band B = {voxels with distance <= band * grid.h};
    .distance : (nb,) float64 exact point-triangle distance (world units);
    .face : (nb,) int64 closest triangle; .bary : (nb, 3) barycentric
        coordinates of the closest point on it; .closest : (nb, 3) the point.
closest_points_on_triangles(P, A, B, C) -> (d2, bary, closest)
    Row-wise exact closest points (Ericson's region method [2]_), degenerate
    triangles handled as the union of their edges.

Engines
-------
``"octree"``: the closest point transform of the thesis [1]_: every triangle
scatters exact distances to the voxels near it and each voxel keeps the
minimum, so the distance of each band voxel is the minimum over all
triangles within ``r = band h``, with no approximation.  Two implementations,
which return bit-identical arrays (tests/test_distance.py):

* the compiled kernel (convert/_pointtri.c, C + OpenMP; ``KERNELS`` says
  whether it is loaded).  A triangle visits the voxels of its index-space
  bounding box dilated by r (half-widths ``r |row a of A^-1|``, so oblique and
  anisotropic grids get the ellipsoid's box), in columns along the grid axis
  closest to its normal, each column cut to the slab ``|n . (x - a)| <= r`` and
  to the ball of radius ``R + r`` around the centroid (R its farthest corner).
  The work is split into slabs of ``SLAB_PLANES`` grid planes along axis 0;
  each voxel belongs to one slab and so to one thread's dense buffer (no locks,
  no atomics, no array the size of the box).  A pair is skipped without its
  exact distance when a lower bound (the plane's distance, then the plane's
  and the in-plane distance to the triangle's circumscribed disc) already
  exceeds the voxel's best: this cannot change the result, not even a tie
  (``stats['pairs_skipped_by_bound']`` counts them).
* numpy, vectorized (the fallback).  For a chunk of triangles the same
  columns are enumerated (cut to the slab only), the exact distance of every
  (triangle, voxel) pair is computed, and the minimum per voxel is kept in a
  sparse two-level structure (8³ bricks allocated when a band voxel falls in
  them), so memory follows the band, not the box.

Both repeat the same floating-point operations in the same order (the kernel
is compiled without contraction into fused multiply-adds) and break exact ties
towards the smallest face index, so the result depends neither on the
implementation nor on the number of threads or the slab size.

``"igl"``: the numpy octree's candidate voxels (its enumeration without the
distances), then libigl's AABB-tree point-mesh distance on them in flat-index
order; the closest face is re-evaluated with :func:`closest_points_on_triangles`
for the barycentric coordinates, so both engines return bit-identical results
when they pick the same face.

``"auto"``: the compiled octree whenever it is loaded (it was the fastest on
every mesh measured: benchmarks/README.md).  Without it, a cost model per
candidate pair and per candidate voxel (``OCTREE_NS_PER_PAIR``,
``ENUM_NS_PER_PAIR``, ``IGL_NS_PER_QUERY_LOG2F``, fitted on the development
machine) picks the numpy octree when triangles are not much smaller than the
band and igl on meshes of many tiny triangles; ``stats['auto']`` says what was
chosen and why.

Degenerate triangles (``2 A <= DEGENERATE_REL L^2``, L the longest edge) are
measured as the union of their three edges: the interior formula is
ill-conditioned there, the segments are exact, and the two differ by at most
the sliver's width.

See also: grid.Grid, sign.sign_band (uses ``bary`` and ``closest``),
pipeline.mesh_to_levelset.

signed_band(V, F, grid, band, face_edges, n_edges) -> SignedBand
    The compiled octree with each slab's voxels signed by pseudonormals in the
    same pass (sign.pseudonormal_band's rule), kept as the level set keeps
    them: index, ψ, int32 closest face and the weights (v, w), 36 bytes per
    band voxel, no closest points. The same numbers, bit for bit, as
    band_distances then the pseudonormal signs (tests/test_signed_band.py).

Known bugs: the band must fit in memory as ~84 bytes per band voxel (~70 in
the result; signed_band 36, in its slabs' blocks and then in the result, the
blocks given back as the result fills); the kernel adds 12 bytes per thread
per voxel of ``SLAB_PLANES`` planes of the mesh's dilated box and ~100 bytes
per face, the numpy octree 4 bytes per 512 voxels of the box (the numpy path
is taken when the kernel's share does not fit under ``max_memory_bytes``).  Meshes of triangles much
smaller than the voxels still visit ~50 candidate pairs per band voxel:
coarsen such meshes or raise the voxel size.

References
----------
.. [1] M. López-Pérez, *Regularisation of images defined on non-flat
   surfaces*, PhD thesis, 2006 (the closest point transform of a mesh on a
   narrow band).
.. [2] C. Ericson, *Real-Time Collision Detection*, Morgan Kaufmann, 2005,
   section 5.1.5 (closest point on a triangle to a point).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from .._kernels import load
from ..errors import UsageError
from ..geometry.check import check_mesh
from ..geometry.grid import Grid, default_max_memory, format_bytes, refuse_if_needed
from ..threads import held_signals

_pointtri = load("meshlevel.convert._pointtri")
#: Whether the compiled kernel (meshlevel/convert/_pointtri.c) is loaded;
#: without it the "octree" engine runs in numpy (tests set it False to compare).
KERNELS = _pointtri is not None

__all__ = ["BandDistance", "SignedBand", "band_distances", "signed_band", "closest_points_on_triangles", "ENGINES"]

ENGINES = ("octree", "igl", "auto")
#: Degenerate when twice the area <= this times the squared longest edge.
DEGENERATE_REL = 1e-8
#: Candidate (triangle, voxel) pairs per chunk: small enough for the ~40
#: temporaries of the closest-point routine to stay in the L2 cache.
PAIRS_PER_CHUNK = 1 << 15
#: Cost model of "auto" without the kernel (ns, fitted on the 2-core development machine):
#: octree per candidate pair, enumeration alone per pair, and libigl per
#: query per log2(#faces).
OCTREE_NS_PER_PAIR = 135.0
ENUM_NS_PER_PAIR = 55.0
IGL_NS_PER_QUERY_LOG2F = 120.0
#: Pairs per group of triangles (the unit of work of a thread); bounds memory.
GROUP_PAIRS = 1 << 20
#: Grid planes along axis 0 per slab of the compiled kernel: a thread's unit
#: of work and the depth of its dense buffer (12 bytes per voxel of a plane).
SLAB_PLANES = 8
#: Bytes per band voxel of the compiled paths: band_distances' outputs with the slabs' lists
#: (index, distance, face, bary, closest and index, face), and signed_band's (index, psi, face, vw, in
#: the slabs' blocks and then in the results, the blocks given back as the results fill).
LAYOUT_BYTES = 72 + 12
SIGNED_BYTES = 2 * 36
_BRICK_SHIFT = 3
_NO_FACE = np.iinfo(np.int64).max
_BRICK = 1 << _BRICK_SHIFT
_MASK = _BRICK - 1


@dataclass(eq=False)
class BandDistance:
    """Unsigned distances of the band voxels, with their closest points on the mesh.

    Attributes
    ----------
    index : (nb,) int64
        Flat C-order indices of the band voxels, sorted increasingly.
    distance : (nb,) float64
        Exact distance from each voxel centre to the mesh (world units).
    face : (nb,) int64
        Closest triangle (one of them on ties).
    bary : (nb, 3) float64
        Barycentric coordinates of the closest point on ``face``, in the order
        of the face's corners; exact zeros on edges and at vertices (the
        region method assigns them), which the pseudonormal sign relies on.
    closest : (nb, 3) float64
        The closest point itself.
    grid : Grid
    band : float
        Half-width in voxels; band voxels have ``distance <= band * grid.h``.
    engine : str
        The engine that computed it.
    stats : dict
        Timings (s), pair counts, throughput.
    """

    index: np.ndarray
    distance: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    closest: np.ndarray
    grid: Grid
    band: float
    engine: str
    stats: dict[str, Any] = field(default_factory=dict)
    _points: np.ndarray | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        return int(self.index.shape[0])

    def ijk(self) -> np.ndarray:
        """(nb, 3) int64 voxel indices of the band voxels."""
        return self.grid.flat_to_ijk(self.index)

    @property
    def computed_points(self) -> np.ndarray | None:
        """The (nb, 3) voxel centres if :meth:`points` has computed them already, else None (no work)."""
        if self._points is None or self._points.shape[0] != self.index.shape[0]:
            return None
        return self._points

    def release_points(self) -> None:
        """Drop the closest points and the computed voxel centres (48 B per band voxel) once the signs are known."""
        self.closest = None
        self._points = None

    def points(self) -> np.ndarray:
        """(nb, 3) world positions of the band voxel centres (computed once, read-only)."""
        if self._points is None or self._points.shape[0] != self.index.shape[0]:
            self._points = self.grid.points(self.index)
            self._points.setflags(write=False)
        return self._points


# ---------------------------------------------------------------- closest points
class _Triangles:
    """Per-face constants of the region method (structure of arrays)."""

    def __init__(self, v: np.ndarray, f: np.ndarray) -> None:
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        ab, ac, bcv = b - a, c - a, c - b
        self.a = a
        self.ab, self.ac = ab, ac
        # Written out (not einsum / np.cross) so that the compiled kernel can
        # repeat the same operations in the same order: bit-identical constants.
        self.aa = _dot(ab, ab)
        self.bc = _dot(ab, ac)
        self.cc = _dot(ac, ac)
        self.ee = _dot(bcv, bcv)
        n = np.stack([
            ab[:, 1] * ac[:, 2] - ab[:, 2] * ac[:, 1],
            ab[:, 2] * ac[:, 0] - ab[:, 0] * ac[:, 2],
            ab[:, 0] * ac[:, 1] - ab[:, 1] * ac[:, 0],
        ], axis=1)
        self.D = _dot(n, n)  # (2A)^2 = aa cc - bc^2, without the cancellation
        L2 = np.maximum(np.maximum(self.aa, self.cc), self.ee)
        self.degenerate = np.sqrt(self.D) <= DEGENERATE_REL * L2
        with np.errstate(invalid="ignore", divide="ignore"):
            self.normal = np.where(self.degenerate[:, None], 0.0, n / np.sqrt(self.D)[:, None])


def _dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Row-wise dot product of (n, 3) arrays, summed left to right."""
    return x[:, 0] * y[:, 0] + x[:, 1] * y[:, 1] + x[:, 2] * y[:, 2]


def _segment(apx, apy, apz, ex, ey, ez, ee):
    """Closest parameter t in [0, 1] on segments a + t e, and the squared distance."""
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (apx * ex + apy * ey + apz * ez) / ee
    t = np.where(ee > 0, np.clip(t, 0.0, 1.0), 0.0)
    dx, dy, dz = apx - t * ex, apy - t * ey, apz - t * ez
    return t, dx * dx + dy * dy + dz * dz


@dataclass(frozen=True)
class _PairConstants:
    """The triangle constants of each (point, triangle) pair, 1-D arrays of one length: the edge
    vectors ab and ac by component, aa = ab·ab, bc = ab·ac, cc = ac·ac, ee = |c − b|², D = |ab × ac|²
    (the fields of :class:`_Triangles`, gathered per pair)."""

    abx: np.ndarray
    aby: np.ndarray
    abz: np.ndarray
    acx: np.ndarray
    acy: np.ndarray
    acz: np.ndarray
    aa: np.ndarray
    bc: np.ndarray
    cc: np.ndarray
    ee: np.ndarray
    D: np.ndarray


def _closest_core(ap, tri: _PairConstants, degenerate=None, want_u=False):
    """Ericson's closest point on triangle, vectorized over pairs (all 1-D arrays).

    ``ap = p - a`` as its three components (1-D arrays); ``tri`` the triangle
    constants of each pair. Returns ``(d2, v, w)``: squared distance and the
    barycentric weights of b and c, with exact 0/1 in the vertex and edge
    regions; with ``want_u`` also the weight of a, ``1 - v - w`` but exactly 0
    on edge BC.
    """
    apx, apy, apz = ap
    abx, aby, abz, acx, acy, acz = tri.abx, tri.aby, tri.abz, tri.acx, tri.acy, tri.acz
    aa, bc, cc, ee, D = tri.aa, tri.bc, tri.cc, tri.ee, tri.D
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    d3 = d1 - aa          # ab . (p - b)
    d4 = d2 - bc          # ac . (p - b)
    d5 = d1 - bc          # ab . (p - c)
    d6 = d2 - cc          # ac . (p - c)
    vb = cc * d1 - bc * d2
    vc = aa * d2 - bc * d1
    va = D - vb - vc
    with np.errstate(invalid="ignore", divide="ignore"):
        # Interior first, then the regions in reverse order of Ericson's tests
        # so that the first test that holds has the last word.
        v = vb / D
        w = vc / D
        m = (va <= 0) & (d4 >= d3) & (d5 >= d6)             # edge BC
        t = (d4 - d3) / ee
        v = np.where(m, 1.0 - t, v)
        w = np.where(m, t, w)
        on_bc = m
        m = (vb <= 0) & (d2 >= 0) & (d6 <= 0)               # edge AC
        v = np.where(m, 0.0, v)
        w = np.where(m, d2 / cc, w)
        m = (d6 >= 0) & (d5 <= d6)                          # vertex C
        v = np.where(m, 0.0, v)
        w = np.where(m, 1.0, w)
        m = (vc <= 0) & (d1 >= 0) & (d3 <= 0)               # edge AB
        v = np.where(m, d1 / aa, v)
        w = np.where(m, 0.0, w)
        m = (d3 >= 0) & (d4 <= d3)                          # vertex B
        v = np.where(m, 1.0, v)
        w = np.where(m, 0.0, w)
        m = (d1 <= 0) & (d2 <= 0)                           # vertex A
        v = np.where(m, 0.0, v)
        w = np.where(m, 0.0, w)
    if want_u:
        # Edge BC is the only region where 1 - v - w must be an exact 0 but
        # need not round to one; the later regions all set v or w exactly.
        on_bc = on_bc & (v + w > 0) & (v != 0) & (w != 0) & (v != 1) & (w != 1)
    dx = apx - v * abx - w * acx
    dy = apy - v * aby - w * acy
    dz = apz - v * abz - w * acz
    dist2 = dx * dx + dy * dy + dz * dz
    if degenerate is not None and degenerate.any():
        k = np.flatnonzero(degenerate)
        px, py, pz = apx[k], apy[k], apz[k]
        bx, by, bz, cx, cy, cz = abx[k], aby[k], abz[k], acx[k], acy[k], acz[k]
        t1, q1 = _segment(px, py, pz, bx, by, bz, aa[k])
        t2, q2 = _segment(px, py, pz, cx, cy, cz, cc[k])
        t3, q3 = _segment(px - bx, py - by, pz - bz, cx - bx, cy - by, cz - bz, ee[k])
        best = np.minimum(np.minimum(q1, q2), q3)
        v_, w_ = np.where(q1 == best, t1, 0.0), np.zeros(len(k))
        s2 = (q2 == best) & (q1 != best)
        v_, w_ = np.where(s2, 0.0, v_), np.where(s2, t2, w_)
        s3 = (q3 == best) & (q1 != best) & (q2 != best)
        v_, w_ = np.where(s3, 1.0 - t3, v_), np.where(s3, t3, w_)
        dist2[k], v[k], w[k] = best, v_, w_
        if want_u:
            on_bc[k] = s3
    if want_u:
        u = np.where(on_bc, 0.0, 1.0 - v - w)
        return dist2, u, v, w
    return dist2, v, w


def closest_points_on_triangles(
    points: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact closest point on triangle (a, b, c) to each point, row by row.

    Parameters
    ----------
    points, a, b, c : (n, 3) float
        Query point and triangle corners of each row.

    Returns
    -------
    d2 : (n,) float64
        Squared distance.
    bary : (n, 3) float64
        Barycentric coordinates (weights of a, b, c) of the closest point;
        exact zeros when it lies on an edge or at a vertex.
    closest : (n, 3) float64
    """
    p = np.asarray(points, dtype=np.float64)
    a, b, c = (np.asarray(x, dtype=np.float64) for x in (a, b, c))
    v = np.concatenate([a, b, c])
    n = len(p)
    f = np.arange(3 * n, dtype=np.int64).reshape(3, n).T
    tri = _Triangles(v, f)
    return _closest_rows(tri, np.arange(n), p)


def _closest_rows(tri: _Triangles, face: np.ndarray, p: np.ndarray, chunk: int = 1 << 15):
    """(d2, bary, closest) of points ``p`` on faces ``face`` (gathers the constants), in chunks."""
    n = len(face)
    d2 = np.empty(n)
    bary = np.empty((n, 3))
    closest = np.empty((n, 3))
    for s0 in range(0, n, chunk):
        sl = slice(s0, min(n, s0 + chunk))
        fc = face[sl]
        a = tri.a[fc]
        ap = p[sl] - a
        ab, ac = tri.ab[fc], tri.ac[fc]
        consts = _PairConstants(ab[:, 0], ab[:, 1], ab[:, 2], ac[:, 0], ac[:, 1], ac[:, 2],
                                tri.aa[fc], tri.bc[fc], tri.cc[fc], tri.ee[fc], tri.D[fc])
        d2[sl], u, v, w = _closest_core((ap[:, 0], ap[:, 1], ap[:, 2]), consts, tri.degenerate[fc], want_u=True)
        bary[sl, 0], bary[sl, 1], bary[sl, 2] = u, v, w
        closest[sl] = a + v[:, None] * ab + w[:, None] * ac
    return d2, bary, closest


# ---------------------------------------------------------------- candidate enumeration
def _repeat_ranges(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For runs of the given lengths: the run of each element and its offset in the run."""
    total = int(counts.sum())
    run = np.repeat(np.arange(len(counts)), counts)
    starts = np.cumsum(counts) - counts
    offset = np.arange(total, dtype=np.int64) - np.repeat(starts, counts)
    return run, offset


_OTHER = ((1, 2), (0, 2), (0, 1))


class _Setup:
    """Everything about the triangles and the grid that the chunks share."""

    def __init__(self, v: np.ndarray, f: np.ndarray, grid: Grid, band: float) -> None:
        self.grid = grid
        self.r = float(band) * grid.h
        self.tri = tri = _Triangles(v, f)
        self.any_degenerate = bool(tri.degenerate.any())
        self.nbricks = [(int(n) + _BRICK - 1) >> _BRICK_SHIFT for n in grid.shape]
        inv = grid.inverse
        self.lin = grid.linear
        self.org = grid.origin
        self.aligned = grid.axis_aligned
        # Contiguous per-face constants (gathers from 1-D arrays are the fastest).
        self.soa = [np.ascontiguousarray(x) for x in (
            tri.ab[:, 0], tri.ab[:, 1], tri.ab[:, 2], tri.ac[:, 0], tri.ac[:, 1], tri.ac[:, 2],
            tri.aa, tri.bc, tri.cc, tri.ee, tri.D,
        )]
        vi = v @ inv[:3, :3].T + inv[:3, 3]          # vertices in index space
        x = vi[f]                                      # (m, 3 corners, 3)
        dil = self.r * np.sqrt(np.sum(inv[:3, :3] ** 2, axis=1))  # index-space half-width of the r-ball
        shape = np.array(grid.shape)
        lo = np.ceil(x.min(axis=1) - dil - 1e-9).astype(np.int64)
        hi = np.floor(x.max(axis=1) + dil + 1e-9).astype(np.int64)
        self.lo = np.maximum(lo, 0)
        self.hi = np.minimum(hi, shape - 1)
        self.empty = np.any(self.hi < self.lo, axis=1)
        # Slab: n . (x - a) = g . ijk + c0 with g = M^T n (M the linear part);
        # columns run along the index axis of largest |g|, the shortest cut.
        # (written out, in the kernel's order: the column axis must be the same
        # when two components of g are equal in exact arithmetic)
        nrm = tri.normal
        self.g = np.stack([nrm[:, 0] * self.lin[0, a] + nrm[:, 1] * self.lin[1, a] + nrm[:, 2] * self.lin[2, a]
                           for a in range(3)], axis=1)
        self.c0 = np.einsum("ij,ij->i", tri.normal, self.org - tri.a)
        ag = np.abs(self.g)
        self.axis = np.argmax(ag, axis=1)
        self.axis[tri.degenerate] = 2
        ext = self.hi - self.lo + 1
        rows = np.arange(len(f))
        p_ax = np.array([o[0] for o in _OTHER])[self.axis]
        q_ax = np.array([o[1] for o in _OTHER])[self.axis]
        cols = ext[rows, p_ax].astype(np.float64) * ext[rows, q_ax]
        gk = ag[rows, self.axis]
        kext = ext[rows, self.axis]
        with np.errstate(divide="ignore"):
            slab = np.where(tri.degenerate | (gk == 0), kext, 2.0 * self.r / gk + 1.0)
        self.cost = np.where(self.empty, 0.0, cols * np.minimum(slab, kext))
        self.ncols = np.where(self.empty, 0.0, cols)


def _triangle_groups(s: _Setup):
    """Groups of triangles (same column axis) with about GROUP_PAIRS pairs (or columns) each."""
    for axis in range(3):
        tris = np.flatnonzero((s.axis == axis) & ~s.empty)
        if len(tris) == 0:
            continue
        w = np.maximum(s.cost[tris], s.ncols[tris])
        csum = np.cumsum(w)
        cut = np.searchsorted(csum, np.arange(1, int(csum[-1] // GROUP_PAIRS) + 1) * GROUP_PAIRS)
        edges = np.unique(np.concatenate([[0], cut + 1, [len(tris)]]))
        edges = edges[edges <= len(tris)]
        for a, b in zip(edges[:-1], edges[1:]):
            if b > a:
                yield axis, tris[a:b]


def _group_pairs(s: _Setup, tris: np.ndarray, axis: int):
    """Candidate pairs of triangles ``tris`` (all with column axis ``axis``), in chunks.

    Yields ``(t, (i, j, k), (apx, apy, apz))``: triangle of each pair, voxel
    index along axes 0, 1, 2, and the voxel centre minus the triangle's first
    corner; at most about PAIRS_PER_CHUNK pairs at a time.
    """
    pa, qa = _OTHER[axis]
    lo, hi = s.lo[tris], s.hi[tris]
    n_p = hi[:, pa] - lo[:, pa] + 1
    n_q = hi[:, qa] - lo[:, qa] + 1
    col_t, off = _repeat_ranges(n_p * n_q)
    nq_c = n_q[col_t]
    cp = lo[col_t, pa] + off // nq_c
    cq = lo[col_t, qa] + off % nq_c
    del off, nq_c
    tg = tris[col_t]
    g = s.g[tg]
    gk = g[:, axis]
    use_slab = ~s.tri.degenerate[tg] & (gk != 0)
    klo, khi = lo[col_t, axis], hi[col_t, axis]
    with np.errstate(divide="ignore", invalid="ignore"):
        base = -(g[:, pa] * cp + g[:, qa] * cq + s.c0[tg]) / gk
        half = s.r / np.abs(gk)
        k0 = np.where(use_slab, np.maximum(klo, np.ceil(base - half - 1e-9)), klo).astype(np.int64)
        k1 = np.where(use_slab, np.minimum(khi, np.floor(base + half + 1e-9)), khi).astype(np.int64)
    cnt = np.maximum(k1 - k0 + 1, 0)
    keep = cnt > 0
    tg, cp, cq, k0, cnt = tg[keep], cp[keep], cq[keep], k0[keep], cnt[keep]
    if len(cnt) == 0:
        return
    # Per column: the part of (voxel - a) that does not depend on k.
    lin, org, a = s.lin, s.org, s.tri.a
    colbase = [org[c] + cp * lin[c, pa] + cq * lin[c, qa] - a[tg, c] for c in range(3)]
    step = [lin[c, axis] for c in range(3)]
    csum = np.cumsum(cnt)
    total = int(csum[-1])
    bounds = np.searchsorted(csum, np.arange(PAIRS_PER_CHUNK, total, PAIRS_PER_CHUNK), side="left")
    edges = np.unique(np.concatenate([[0], bounds + 1, [len(cnt)]]))
    edges = edges[edges <= len(cnt)]
    for c0, c1 in zip(edges[:-1], edges[1:]):
        run, koff = _repeat_ranges(cnt[c0:c1])
        run += c0
        k = k0[run] + koff
        kf = k.astype(np.float64)
        ap = [colbase[c][run] + kf * step[c] if step[c] != 0.0 else colbase[c][run] for c in range(3)]
        ijk: list = [None, None, None]
        ijk[pa], ijk[qa], ijk[axis] = cp[run], cq[run], k
        yield tg[run], ijk, ap


def _pair_d2(s: _Setup, t: np.ndarray, ap: list) -> np.ndarray:
    """Squared distance of every (triangle, voxel) pair."""
    consts = _PairConstants(*(np.take(x, t) for x in s.soa))
    deg = s.tri.degenerate[t] if s.any_degenerate else None
    d2, _, _ = _closest_core(ap, consts, degenerate=deg)
    return d2


def _group_work(s: _Setup, axis: int, tris: np.ndarray, with_d2: bool = True):
    """One group's pairs within the band: (n_pairs, t, brick id, local offset, d2).

    Without ``with_d2`` every candidate pair is returned (t and d2 empty).
    """
    r2 = s.r * s.r
    nb = s.nbricks
    out_t, out_b, out_l, out_d = [], [], [], []
    n_pairs = 0
    for t, (i, j, k), ap in _group_pairs(s, tris, axis):
        n_pairs += len(t)
        if with_d2:
            d2 = _pair_d2(s, t, ap)
            keep = d2 <= r2
            t, i, j, k = t[keep], i[keep], j[keep], k[keep]
            out_t.append(t)
            out_d.append(d2[keep])
        out_b.append(((i >> _BRICK_SHIFT) * nb[1] + (j >> _BRICK_SHIFT)) * nb[2] + (k >> _BRICK_SHIFT))
        out_l.append((((i & _MASK) << _BRICK_SHIFT) | (j & _MASK)) << _BRICK_SHIFT | (k & _MASK))

    def cat(xs, dt):
        return np.concatenate(xs) if xs else np.zeros(0, dt)

    return n_pairs, cat(out_t, np.int64), cat(out_b, np.int64), cat(out_l, np.int64), cat(out_d, np.float64)


def _run_groups(s: _Setup, with_d2: bool, threads: int):
    """Results of _group_work for every group, computed by a small thread pool, in order."""
    groups = list(_triangle_groups(s))
    if threads <= 1 or len(groups) <= 1:
        for axis, tris in groups:
            yield _group_work(s, axis, tris, with_d2)
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=threads) as pool:
        pending = []
        it = iter(groups)
        with held_signals():  # the pool's workers start as it is given work: all of them here
            for axis, tris in it:
                pending.append(pool.submit(_group_work, s, axis, tris, with_d2))
                if len(pending) >= threads + 1:
                    break
        for axis, tris in it:
            yield pending.pop(0).result()
            pending.append(pool.submit(_group_work, s, axis, tris, with_d2))
        while pending:
            yield pending.pop(0).result()


# ---------------------------------------------------------------- sparse band store
class _Bricks:
    """Voxels of the band in 8³ bricks, allocated on first use (a two-level tree)."""

    def __init__(self, grid: Grid, dtype=np.float64, fill=np.inf, with_face: bool = True) -> None:
        self.shape = np.array(grid.shape, dtype=np.int64)
        self.nb = (self.shape + _BRICK - 1) >> _BRICK_SHIFT
        nbt = int(np.prod(self.nb))
        self.table = np.full(nbt, -1, dtype=np.int32 if nbt < 2**31 else np.int64)
        self.bricks = np.zeros(0, dtype=np.int64)          # brick id of each slot block
        self.fill = fill
        self.value = np.zeros(0, dtype=dtype)
        self.face = np.zeros(0, dtype=np.int64) if with_face else None
        self.n_used = 0

    def slots(self, bid: np.ndarray, local: np.ndarray) -> np.ndarray:
        """Storage slot of each voxel (brick id, offset in the brick), allocating bricks as needed."""
        sl = self.table[bid]
        new = sl < 0
        if new.any():
            fresh = np.unique(bid[new])
            self.table[fresh] = np.arange(self.n_used, self.n_used + len(fresh))
            self.n_used += len(fresh)
            self.bricks = np.concatenate([self.bricks, fresh])
            need = self.n_used << (3 * _BRICK_SHIFT)
            if need > len(self.value):
                cap = max(need, 2 * len(self.value))
                self.value = np.concatenate([self.value, np.full(cap - len(self.value), self.fill, self.value.dtype)])
                if self.face is not None:
                    self.face = np.concatenate([self.face, np.full(cap - len(self.face), -1, np.int64)])
            sl = self.table[bid]
        return (sl.astype(np.int64) << (3 * _BRICK_SHIFT)) | local

    def voxels(self, slots: np.ndarray) -> np.ndarray:
        """Flat grid indices of storage slots."""
        b = self.bricks[slots >> (3 * _BRICK_SHIFT)]
        local = slots & ((1 << (3 * _BRICK_SHIFT)) - 1)
        nb = self.nb
        bk = b % nb[2]
        bj = (b // nb[2]) % nb[1]
        bi = b // (nb[1] * nb[2])
        i = (bi << _BRICK_SHIFT) | (local >> (2 * _BRICK_SHIFT))
        j = (bj << _BRICK_SHIFT) | ((local >> _BRICK_SHIFT) & (_BRICK - 1))
        k = (bk << _BRICK_SHIFT) | (local & (_BRICK - 1))
        return (i * self.shape[1] + j) * self.shape[2] + k


# ---------------------------------------------------------------- engines
def _octree(s: _Setup, stats: dict, threads: int) -> tuple[np.ndarray, np.ndarray]:
    store = _Bricks(s.grid)
    n_pairs = n_near = 0
    for n, t, bid, local, d2 in _run_groups(s, True, threads):
        n_pairs += n
        n_near += len(t)
        sl = store.slots(bid, local)
        value, face = store.value, store.face    # after slots(): they may have grown
        before = value[sl]
        np.minimum.at(value, sl, d2)
        after = value[sl]
        # Ties go to the smallest face index (as in the compiled kernel),
        # whatever the order of the groups: a voxel whose minimum dropped
        # forgets its face, then takes the smallest of this chunk's winners.
        face[sl[after < before]] = _NO_FACE
        win = d2 == after
        np.minimum.at(face, sl[win], t[win])
    stats["pairs"] = n_pairs
    stats["pairs_within_band"] = n_near
    stats["bricks"] = store.n_used
    filled = np.flatnonzero(store.value <= s.r * s.r)
    index = store.voxels(filled)
    order = np.argsort(index)
    return index[order], store.face[filled[order]]


def _candidates(s: _Setup, stats: dict, threads: int) -> np.ndarray:
    """Sorted flat indices of the voxels some triangle's slab-cut box contains."""
    store = _Bricks(s.grid, dtype=np.bool_, fill=False, with_face=False)
    n_pairs = 0
    for n, _, bid, local, _ in _run_groups(s, False, threads):
        n_pairs += n
        sl = store.slots(bid, local)
        store.value[sl] = True                   # look store.value up after slots(): it may grow
    stats["pairs"] = n_pairs
    stats["bricks"] = store.n_used
    return np.sort(store.voxels(np.flatnonzero(store.value)))


def _igl_available() -> bool:
    try:
        import igl  # noqa: F401
    except ImportError:
        return False
    return True


def _igl(s: _Setup, v: np.ndarray, f: np.ndarray, stats: dict, threads: int) -> tuple[np.ndarray, np.ndarray]:
    """Band voxels and closest faces: libigl's AABB tree on the octree's candidate voxels.

    The candidates are the voxels of the slab-cut boxes (the octree engine's
    enumeration without the distances), queried in flat-index order, which
    keeps neighbouring queries close in the tree.
    """
    import igl

    t0 = time.perf_counter()
    cand = _candidates(s, stats, threads)
    stats["candidates"] = int(len(cand))
    stats["time_candidates"] = time.perf_counter() - t0
    p = s.grid.points(cand)
    t0 = time.perf_counter()
    d2, face, _ = igl.point_mesh_squared_distance(p, v, f)
    stats["time_igl"] = time.perf_counter() - t0
    keep = d2 <= (s.r * (1 + 1e-12)) ** 2
    return cand[keep], face[keep].astype(np.int64)


def _kernel_bytes(grid: Grid, lo: np.ndarray, hi: np.ndarray, n_faces: int, r: float, est_band: float,
                  threads: int, per_voxel: int = LAYOUT_BYTES) -> int:
    """Memory of the compiled kernel: per-thread slab buffers (12 bytes per voxel of SLAB_PLANES
    planes), ~100 bytes per face (boxes, the Morton order, the slabs' lists, the pseudonormals),
    ``per_voxel`` bytes per band voxel (LAYOUT_BYTES or SIGNED_BYTES).

    ``lo``, ``hi`` are the corners of the mesh's world box; the buffers span the
    planes of its index-space box dilated by r (the 8 corners of the world box
    mapped to index space: an upper bound on oblique grids).
    """
    box = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    ijk = grid.world_to_index(box)
    dil = r * np.sqrt(np.sum(grid.inverse[:3, :3] ** 2, axis=1))
    shape = np.array(grid.shape)
    first = np.clip(np.floor(ijk.min(axis=0) - dil), 0, shape - 1)
    last = np.clip(np.ceil(ijk.max(axis=0) + dil), 0, shape - 1)
    n = last - first + 1
    return int(12 * SLAB_PLANES * n[1] * n[2] * threads + 100 * n_faces + per_voxel * est_band)


def _kernel(v: np.ndarray, f: np.ndarray, grid: Grid, r: float, stats: dict, threads: int):
    """The band by the compiled scatter: (index, distance, face, bary, closest), sorted by index."""
    t0 = time.perf_counter()
    # the gather recomputes each closest triangle's constants from these (the scatter does not keep
    # #F of them beside the outputs)
    v, f = np.ascontiguousarray(v, dtype=np.float64), np.ascontiguousarray(f, dtype=np.int64)
    res, nb, pairs, within, nslab, skipped, _, _, _ = _pointtri.scatter(
        v, f,
        np.ascontiguousarray(grid.linear), np.ascontiguousarray(grid.origin),
        np.ascontiguousarray(grid.inverse[:3]), np.asarray(grid.shape, dtype=np.int64),
        float(r), float(DEGENERATE_REL), int(SLAB_PLANES), int(threads),
    )
    t1 = time.perf_counter()
    index = np.empty(nb, dtype=np.int64)
    dist = np.empty(nb)
    face = np.empty(nb, dtype=np.int64)
    bary = np.empty((nb, 3))
    closest = np.empty((nb, 3))
    _pointtri.gather(res, v, f, index, dist, face, bary, closest, int(threads))  # frees each slab's list once copied
    del res
    stats.update(
        implementation=f"C kernel, {threads} threads", pairs=int(pairs), pairs_within_band=int(within),
        pairs_skipped_by_bound=int(skipped),
        slabs=int(nslab), time_scatter=t1 - t0, time_gather=time.perf_counter() - t1,
    )
    return index, dist, face, bary, closest


def _choose_engine(s: _Setup, n_faces: int, est_band: float) -> tuple[str, str]:
    """octree or igl from the cost model fitted on the development machine (see the module header)."""
    if not _igl_available():
        return "octree", "libigl is not installed"
    pairs = float(s.cost.sum())
    cand = 1.3 * est_band
    t_oct = OCTREE_NS_PER_PAIR * pairs
    t_igl = ENUM_NS_PER_PAIR * pairs + IGL_NS_PER_QUERY_LOG2F * math.log2(max(n_faces, 2)) * cand
    pick = "octree" if t_oct <= t_igl else "igl"
    return pick, (f"{pick}: ~{pairs:.3g} candidate pairs for ~{cand:.3g} candidate voxels, "
                  f"estimated octree {t_oct * 1e-9:.2g} s vs igl {t_igl * 1e-9:.2g} s")


@dataclass(frozen=True)
class _Plan:
    """What both compiled paths and the numpy octree need to know before they start: the checked mesh
    (``v`` #V by 3 float64, ``f`` #F by 3 int64), the thread count, the memory limit (bytes), the band's
    estimated size (voxels), the numpy octree's brick table (bytes), and the corners of the mesh's
    world box (for the compiled kernel's slab buffers)."""

    v: np.ndarray
    f: np.ndarray
    grid: Grid
    r: float
    threads: int
    limit: int
    est_band: float
    table: int
    lo: np.ndarray
    hi: np.ndarray

    def kernel_bytes(self, per_voxel: int) -> int:
        """:func:`_kernel_bytes` of this mesh and grid."""
        return _kernel_bytes(self.grid, self.lo, self.hi, len(self.f), self.r, self.est_band, self.threads,
                             per_voxel)




def _mesh_area(v: np.ndarray, f: np.ndarray, chunk: int = 1 << 16) -> float:
    """Total area of the triangles, corner by corner and component by component, in chunks of faces
    (np.cross over (#F, 3, 3) temporaries would cost several times the arithmetic, and whole-mesh
    temporaries 18 doubles per face)."""
    area = 0.0
    for s0 in range(0, len(f), chunk):
        fc = f[s0:s0 + chunk]
        a = v[fc[:, 0]]
        e1, e2 = v[fc[:, 1]] - a, v[fc[:, 2]] - a
        cx = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
        cy = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
        cz = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        area += 0.5 * float(np.sqrt(cx * cx + cy * cy + cz * cz).sum())
    return area


def _plan(vertices, faces, grid, band, engine, max_memory_bytes, threads) -> _Plan:
    """The arguments of :func:`band_distances` checked (UsageError, DataError) and its memory estimated."""
    if engine not in ENGINES:
        raise UsageError(f"unknown distance engine {engine!r}; choose one of {', '.join(ENGINES)}")
    if not (isinstance(band, (int, float, np.floating)) and band > 0 and math.isfinite(band)):
        raise UsageError(f"the band half-width must be a positive number of voxels, got {band}")
    if not isinstance(grid, Grid):
        raise UsageError("band_distances needs a Grid (see meshlevel.geometry.grid)")
    v, f = check_mesh(vertices, faces)
    if threads is None:
        threads = min(8, os.cpu_count() or 1)
    threads = max(1, int(threads))
    limit = default_max_memory() if max_memory_bytes is None else int(max_memory_bytes)
    # Memory: the brick table over the box, and the band itself (an estimate
    # from the surface area: 2 r A / h^3 voxels, ~100 bytes each with the
    # bricks' slack and the outputs).
    table = 4 * int(np.prod([(s + _BRICK - 1) // _BRICK for s in grid.shape]))
    area = _mesh_area(v, f)
    # the box of all vertices (strays only enlarge the estimate, which is clipped to the grid), each
    # coordinate reduced as a contiguous row
    vt = np.ascontiguousarray(v.T)
    lo, hi = vt.min(axis=1), vt.max(axis=1)
    del vt
    vox = float(np.prod(grid.spacing))
    est_band = min(grid.n_voxels, 2.0 * band * grid.h * area / vox + len(f))
    return _Plan(v, f, grid, float(band) * grid.h, threads, limit, est_band, table, lo, hi)


def band_distances(
    vertices: np.ndarray,
    faces: np.ndarray,
    grid: Grid,
    band: float = 3.0,
    engine: Literal["octree", "igl", "auto"] = "auto",
    max_memory_bytes: int | None = None,
    threads: int | None = None,
) -> BandDistance:
    """Exact unsigned distances, closest faces and points for the voxels of a narrow band.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    grid : Grid
    band : float
        Half-width in voxels: the band is every voxel whose centre lies within
        ``band * grid.h`` (world units) of the mesh.
    engine : {"octree", "igl", "auto"}
        See the module header.
    max_memory_bytes : int, optional
        Refuse (DataError) if the estimated memory exceeds this; default half
        the physical memory.
    threads : int, optional
        OpenMP threads of the compiled kernel, or worker threads of the numpy
        enumeration and distances (numpy releases the GIL); default
        ``os.cpu_count()``, at most 8.  The result does not depend on it.

    Returns
    -------
    BandDistance

    Raises
    ------
    DataError
        Empty mesh, NaN coordinates, out-of-range faces, memory.
    UsageError
        Unknown engine, non-positive band.
    """
    plan = _plan(vertices, faces, grid, band, engine, max_memory_bytes, threads)
    v, f, threads, limit = plan.v, plan.f, plan.threads, plan.limit
    if KERNELS and engine in ("octree", "auto") and plan.kernel_bytes(LAYOUT_BYTES) <= limit:
        t_start = time.perf_counter()
        stats: dict[str, Any] = {}
        if engine == "auto":
            stats["auto"] = "octree: the compiled kernel is available"
        stats["engine"] = "octree"
        index, dist, face, bary, closest = _kernel(v, f, grid, float(band) * grid.h, stats, threads)
        return _finish(index, dist, face, bary, closest, grid, band, stats, t_start)
    kernel_need, est_band, table = plan.kernel_bytes(LAYOUT_BYTES), plan.est_band, plan.table
    dims = "×".join(str(s) for s in grid.shape)
    refuse_if_needed(
        int(table + 100 * est_band + 100 * GROUP_PAIRS * (threads + 2)), limit,
        f"the band of the grid {dims} (~{est_band:.3g} voxels)", "use a larger --voxel-size",
    )
    t_start = time.perf_counter()
    s = _Setup(v, f, grid, band)
    stats = {"implementation": "numpy"}
    if KERNELS and engine in ("octree", "auto"):
        # only a grid with huge planes gets here: its slab buffers would not fit
        stats["implementation"] = f"numpy (the compiled kernel would need {format_bytes(kernel_need)})"
    if engine == "auto":
        engine, stats["auto"] = _choose_engine(s, len(f), est_band)
    stats["engine"] = engine
    if engine == "octree":
        index, face = _octree(s, stats, threads)
    else:
        index, face = _igl(s, v, f, stats, threads)
    p = grid.points(index)
    d2, bary, closest = _closest_rows(s.tri, face, p)
    if engine == "igl":
        keep = d2 <= s.r * s.r
        index, face, d2, bary, closest, p = index[keep], face[keep], d2[keep], bary[keep], closest[keep], p[keep]
    return _finish(index, np.sqrt(d2), face, bary, closest, grid, band, stats, t_start)


def _finish(index, dist, face, bary, closest, grid: Grid, band: float, stats: dict, t_start: float) -> BandDistance:
    """The BandDistance, with the total time and throughput in its stats."""
    elapsed = time.perf_counter() - t_start
    stats.update(
        band_voxels=int(len(index)), seconds=elapsed,
        points_per_second=float(len(index) / elapsed) if elapsed > 0 else float("inf"),
    )
    return BandDistance(index, dist, face, bary, closest, grid, float(band), stats["engine"], stats)


@dataclass(eq=False)
class SignedBand:
    """Signed exact distances of the band voxels and their closest points, in the level set's types.

    Attributes
    ----------
    index : (nb,) int64
        Flat C-order indices of the band voxels, sorted increasingly.
    psi : (nb,) float64
        The exact distance (as :class:`BandDistance`'s ``distance``) with the sign of the angle-weighted
        pseudonormal rule (negative inside; a zero distance inside is −0.0): bit for bit
        ``sign._pseudonormal_signs(...) * distance`` of the same band.
    face : (nb,) int32
        Closest triangle (the smallest index on exact ties).
    vw : (nb, 2) float64
        Barycentric weights of the closest point on ``face`` of its second and third corners.
    u : (nb,) float64 or None
        The first corner's weight (an exact 0 on the edge opposite it), when asked for.
    grid, band, engine, stats
        As :class:`BandDistance`.
    sign_counts : dict
        Voxels whose closest point lies inside a face, on an edge, at a vertex (``at_faces``,
        ``at_edges``, ``at_vertices``).
    """

    index: np.ndarray
    psi: np.ndarray
    face: np.ndarray
    vw: np.ndarray
    u: np.ndarray | None
    grid: Grid
    band: float
    engine: str
    stats: dict[str, Any] = field(default_factory=dict)
    sign_counts: dict[str, int] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.index.shape[0])

    def bary(self) -> np.ndarray:
        """(nb, 3) float64 barycentric coordinates (u, v, w); needs ``u`` (``with_u=True``)."""
        if self.u is None:
            raise ValueError("this signed band was computed without u (signed_band(..., with_u=True))")
        out = np.empty((self.n, 3))
        out[:, 0] = self.u
        out[:, 1:] = self.vw
        return out


def signed_band(
    vertices: np.ndarray,
    faces: np.ndarray,
    grid: Grid,
    band: float,
    face_edges: np.ndarray,
    n_edges: int,
    *,
    with_u: bool = False,
    engine: Literal["octree", "igl", "auto"] = "auto",
    max_memory_bytes: int | None = None,
    threads: int | None = None,
) -> SignedBand | None:
    """:func:`band_distances` and the pseudonormal signs of its voxels in one compiled pass.

    Each slab of the scatter, once its triangles are done, recomputes its band voxels' closest points
    (as the gather does) and signs them by the pseudonormal of the feature holding the closest point
    (as ``sign._pseudonormal_signs`` with exact zeros in the barycentric coordinates); the band is
    kept only as the level set stores it: 36 bytes per voxel (index, ψ, int32 face, the weights
    (v, w)), 8 more with ``with_u``, and no closest points (48 bytes per voxel in
    :class:`BandDistance`).

    Parameters
    ----------
    vertices, faces, grid, band, max_memory_bytes, threads
        As :func:`band_distances` (the engine must allow the compiled octree: "octree" or "auto").
    face_edges : (#F, 3) int
        The edge opposite each corner (``diagnostics.edges_unique`` numbering), and ``n_edges`` the
        number of edges: the edges whose pseudonormals are summed.
    with_u : bool
        Keep the first corner's weight as well (what a field carried by barycentric interpolation needs).

    Returns
    -------
    SignedBand, or None when the compiled kernel is not loaded, ``engine`` is "igl", or the kernel's
    memory does not fit under ``max_memory_bytes``: then band_distances and sign.sign_band answer.
    """
    plan = _plan(vertices, faces, grid, band, engine, max_memory_bytes, threads)
    if not KERNELS or engine not in ("octree", "auto") or plan.kernel_bytes(SIGNED_BYTES) > plan.limit:
        return None
    v, f, threads = plan.v, plan.f, plan.threads
    fe = np.ascontiguousarray(face_edges, dtype=np.int64)
    if fe.shape != f.shape:
        raise UsageError(f"face_edges must be #F by 3 ({f.shape}), got {fe.shape}")
    t_start = time.perf_counter()
    stats: dict[str, Any] = {"engine": "octree"}
    if engine == "auto":
        stats["auto"] = "octree: the compiled kernel is available"
    res, nb, pairs, within, nslab, skipped, at_faces, at_edges, at_vertices = _pointtri.scatter(
        v, f,
        np.ascontiguousarray(grid.linear), np.ascontiguousarray(grid.origin),
        np.ascontiguousarray(grid.inverse[:3]), np.asarray(grid.shape, dtype=np.int64),
        float(band) * grid.h, float(DEGENERATE_REL), int(SLAB_PLANES), int(threads), fe, int(n_edges), bool(with_u),
    )
    t1 = time.perf_counter()
    index = np.empty(nb, dtype=np.int64)
    psi = np.empty(nb)
    face = np.empty(nb, dtype=np.int32)
    vw = np.empty((nb, 2))
    u = np.empty(nb) if with_u else None
    _pointtri.gather_signed(res, index, psi, face, vw, u, int(threads))  # gives each slab's block back once copied
    del res
    elapsed = time.perf_counter() - t_start
    stats.update(
        implementation=f"C kernel, {threads} threads, signed by pseudonormals in the same pass", pairs=int(pairs),
        pairs_within_band=int(within), pairs_skipped_by_bound=int(skipped), slabs=int(nslab),
        time_scatter=t1 - t_start, time_gather=time.perf_counter() - t1, band_voxels=int(nb), seconds=elapsed,
        points_per_second=float(nb / elapsed) if elapsed > 0 else float("inf"),
    )
    return SignedBand(index, psi, face, vw, u, grid, float(band), "octree", stats,
                      {"at_faces": int(at_faces), "at_edges": int(at_edges), "at_vertices": int(at_vertices)})
