"""Sheets of a folded surface in a narrow band: which band voxels may exchange data.

Sheets(vertices, faces, h) -> the sheet decision
    ``same(f, g)``: whether triangles f and g lie on one sheet of the
    surface, i.e. within a few rings of each other along the mesh
    (decided by the surface, never by 3-D distance).
sheet_cuts(ls, sheets) -> (pos (#C,) int64, axis (#C,) int8)
    The 6-neighbour band edges (pos, its +axis neighbour) whose voxels'
    closest triangles lie on two sheets: the 3-D stencils must not use them.
sheet_rows(ls, starts, weights, rows_face, sheets, interface) -> (rows, patch)
    Tricubic interpolation rows (tricubic_runs form) that read voxels of
    another sheet than their own, reweighted to read only their own sheet's
    voxels: ``patch`` (#R by #B, CSR) replaces those rows.
SheetExtension(ls, cp, sheets)
    The closest-point extension E of stencil.TricubicExtension, with the
    rows of sheet_rows patched: ``E @ U`` never reads across a gap.
cut_discretization(disc, pos, axis) -> disc
    A forward-difference band discretization (flat or projected) without
    the cut edges.
sheet_interpolation_matrix(ls, points, point_faces, sheets) -> CSR (#P by #B)
    stencil/closest_point tricubic interpolation at world points lying on
    known triangles (mesh vertices), reading only voxels of their sheet.
vertex_interpolation_matrix(ls, vertices, faces) -> CSR (#V by #B)
    The same at a mesh's vertices (what the chain samples back with).
SheetBand(ls, sheets, normals)
    The multi-valued band of the projected-gradient scheme (volume data):
    a voxel between two sheets carries one value per sheet, each sheet's
    nodes connect only among themselves, and ``combine`` merges the copies.

Why: where two sheets of a surface (the banks of a sulcus, the strands of a
knot) come closer than the band is wide, a 3-D stencil connects voxels whose
closest points are far apart along the surface, and heat crosses the gap
(Cheung, Ling & Ruuth 2015 discuss the same failure for meshless
closest-point discretizations of folded surfaces). Each band voxel knows its
closest triangle (``ls.closest_face``); two voxels belong to one sheet when
their closest triangles are within SHEET_RADIUS voxel sizes of each other
along the mesh, measured in rings of the vertex-sharing face adjacency
(K = ⌈SHEET_RADIUS h / ē⌉ rings, ē the median edge length: between about
0.5 and 2 × SHEET_RADIUS h of geodesic distance). The stencils of the
Closest Point Method span at most 2√3 h ≈ 3.5 h around a closest point, so
the closest points of voxels of one sheet in one stencil are well within
that radius, while the two banks of a gap are as far apart along the
surface as the gap is deep on both sides.

How the band is cut (option (b) of the two measured in tests/test_sheets.py):
the 7-point Laplacian loses its edges between voxels of two sheets (no flux
across the medial surface between them), and an interpolation row that would
read a voxel of another sheet is replaced by trilinear weights on the kept
voxels of its central cell, renormalised to sum to one; where no voxel of
the central cell is kept, by the nearest kept voxel of the stencil, then by
the voxel itself. Why not the tricubic weights of the kept voxels,
renormalised: cut off on one side they are an extrapolation, with weights
above one and rows whose absolute sum reaches 2, and such rows next to each
other make E amplify (closed spheres pushed into each other: spectral
radius of E 1.21, the stabilized heat operator of the one-series scheme
with eigenvalues of negative real part, and every integrator of the
Closest Point Method blowing up; tests/test_route.py). A trilinear row has
non-negative weights summing to one: it never amplifies, at the price of
second- instead of fourth-order interpolation on those rows only (the
chained pial sulc agrees with the mesh (explicit) backend as closely either way).

Cost: each distinct pair of closest triangles met by a 6-neighbour edge, or
by an interpolation row next to a cut edge, is looked up once in the K-ring
adjacency grown from its first triangle (sparse products). No shortcut by
normals: the two lips of a sulcus face the same way and are two sheets.
Without any cut edge (a sphere, say) the operators are exactly the uncut
ones.

Known bugs: a voxel between two banks belongs to the sheet of its closest
triangle only: the other sheet loses it (one value per voxel; the band of
the other sheet is thinner there and its interpolation one-sided). Where the
walls touch (gap below a voxel) a sheet may keep no voxel of the central
cell and reads the nearest kept voxel (first order) there. Level sets without their mesh
(``closest_face`` and the mesh absent) cannot be cut by sheets: the callers
keep their former behaviour (smooth_levelset: the ridge cut of
Laplacian7.cut_between_sheets for heat series).

References
----------
.. [1] K. C. Cheung, L. Ling and S. J. Ruuth, "A localized meshless method
   for diffusion on folded surfaces", J. Comput. Phys. 297, 194-206, 2015.
.. [2] S. J. Ruuth and B. Merriman, "A simple embedding method for solving
   partial differential equations on surfaces", J. Comput. Phys. 227(3),
   1943-1961, 2008.
"""

from __future__ import annotations

import math
import os

import numpy as np

from .._kernels import load
from ..discretization import Discretization
from ..errors import DataError
from ..geometry.band_index import axis_neighbors
from ..geometry.levelset import LevelSet
from . import stencil
from .band import neighbor_pattern
from .stencil import TricubicExtension

__all__ = ["SHEET_RADIUS", "NEIGHBOUR_RADIUS", "Sheets", "sheet_cuts",
           "interface_mask", "rows_touching", "sheet_rows", "SheetExtension", "cut_discretization",
           "sheet_interpolation_matrix", "vertex_interpolation_matrix", "SheetBand"]

SHEET_RADIUS = 6.0   # one sheet: closest triangles within this many voxel sizes along the mesh (tricubic rows)
NEIGHBOUR_RADIUS = 2.0  # the same for schemes whose stencils reach one voxel only (SheetBand)
MAX_RINGS = 64       # bound on the ring count (a mesh far finer than the grid)
_CHUNK = 1 << 16

_graph = load("meshlevel._graph")  # within_rings by breadth-first search (meshlevel/_graph.c)
_stencil = load("meshlevel.implicit._stencil")  # rows_apply: the patched rows of SheetExtension


class Sheets:
    """The sheet decision of a mesh at voxel size h: ``same(f, g)`` for triangle index arrays.

    Parameters
    ----------
    vertices : #V by 3 float
    faces : #F by 3 int
    h : float > 0, the voxel size (world units)
    radius : float, SHEET_RADIUS: the geodesic radius of one sheet, in voxel sizes

    Attributes
    ----------
    normals : #F by 3 unit face normals (zero for degenerate triangles)
    rings : int, K (module header)

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> s = Sheets(V, F, h=0.05)
    >>> bool(s.same(np.array([0]), np.array([0]))[0])
    True
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, h: float, radius: float = SHEET_RADIUS) -> None:
        V = np.asarray(vertices, dtype=np.float64)
        F = np.asarray(faces, dtype=np.int64)
        if F.ndim != 2 or F.shape[1] != 3 or (F.size and (F.min() < 0 or F.max() >= V.shape[0])):
            raise DataError("sheets: faces must be #F by 3 indices into the vertices")
        self.vertices, self.faces = V, F
        n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
        ln = np.linalg.norm(n, axis=1)
        self.normals = n / np.where(ln > 0, ln, 1.0)[:, None]
        edges = np.linalg.norm(V[F] - V[np.roll(F, 1, axis=1)], axis=2)
        e = float(np.median(edges)) if edges.size else 1.0
        self.rings = int(min(MAX_RINGS, max(1, math.ceil(radius * h / max(e, 1e-300)))))
        self._adjacency = None
        self._vertex_faces = None

    def vertex_faces(self) -> tuple[np.ndarray, np.ndarray]:
        """The faces of each vertex as CSR: (ptr (#V+1,) int64, idx (3#F,) int64), built on first use."""
        if self._vertex_faces is None:
            nV = self.vertices.shape[0]
            flat = self.faces.ravel()
            idx = (np.argsort(flat, kind="stable") // 3).astype(np.int64)
            ptr = np.zeros(nV + 1, dtype=np.int64)
            np.cumsum(np.bincount(flat, minlength=nV), out=ptr[1:])
            self._vertex_faces = (ptr, idx)
        return self._vertex_faces

    def adjacency(self):
        """#F by #F CSR of the faces sharing a vertex (self included), built on first use."""
        import scipy.sparse as sp  # loaded when a band is built: meshlevel --help stays light

        if self._adjacency is None:
            nF, nV = self.faces.shape[0], self.vertices.shape[0]
            M = sp.csr_matrix((np.ones(3 * nF, dtype=np.int8), (np.repeat(np.arange(nF), 3), self.faces.ravel())),
                              shape=(nF, nV))
            A = (M @ M.T).tocsr()
            A.data[:] = 1
            self._adjacency = A
        return self._adjacency

    def within_rings(self, f: np.ndarray, g: np.ndarray) -> np.ndarray:
        """(#P,) bool: whether g[i] lies within ``rings`` rings of f[i] (ring 0: f itself; ring k + 1:
        the faces sharing a vertex with rings ≤ k).

        Compiled (meshlevel/_graph.c ``within_rings``): a breadth-first search from each f that stops
        at the ring where g appears, reused by the next pair with the same f, so list pairs with the
        same f together. Otherwise :meth:`within_rings_sparse`, the same answers.
        """
        f = np.ascontiguousarray(f, dtype=np.int64)
        g = np.ascontiguousarray(g, dtype=np.int64)
        if _graph is None or f.size == 0:
            return self.within_rings_sparse(f, g)
        ptr, idx = self.vertex_faces()
        out = np.empty(f.size, dtype=np.int8)
        _graph.within_rings(ptr, idx, np.ascontiguousarray(self.faces), f, g, int(self.rings), out,
                            int(min(8, os.cpu_count() or 1)))
        return out.view(bool)

    def within_rings_sparse(self, f: np.ndarray, g: np.ndarray) -> np.ndarray:
        """:meth:`within_rings` by sparse products (the fallback of the compiled search).

        Vectorized breadth-first growth from the unique f, one ring at a time; a pair is settled
        as soon as g[i] is reached, and a source whose pairs are all settled stops growing. Pairs on
        one sheet are reached after about (their distance) / (edge length) rings, well before
        ``rings``, so only the sources of pairs on two sheets grow to the full radius (the cost of
        growing every source to ``rings`` rings is quadratic in rings).
        """
        import scipy.sparse as sp  # loaded when a band is built: meshlevel --help stays light

        f = np.asarray(f, dtype=np.int64)
        g = np.asarray(g, dtype=np.int64)
        out = np.zeros(f.size, dtype=bool)
        if f.size == 0:
            return out
        src, row = np.unique(f, return_inverse=True)
        A = self.adjacency()
        nF = A.shape[0]
        live = np.arange(src.size)          # the sources still growing: row r of S is source live[r]
        S = sp.csr_matrix((np.ones(src.size, dtype=np.int8), (np.arange(src.size), src)), shape=(src.size, nF))
        todo = np.arange(f.size)            # the pairs not reached yet
        for step in range(self.rings + 1):
            if step:
                S = S @ A
                S.data[:] = 1
            S.sort_indices()
            # membership of (row, g) among S's nonzeros: one sorted key array, one binary search
            keys = np.repeat(np.arange(S.shape[0], dtype=np.int64), np.diff(S.indptr)) * nF + S.indices
            q = np.searchsorted(live, row[todo]).astype(np.int64) * nF + g[todo]
            pos = np.minimum(np.searchsorted(keys, q), keys.size - 1)
            hit = keys[pos] == q
            out[todo[hit]] = True
            todo = todo[~hit]
            if todo.size == 0:
                break
            keep = np.unique(row[todo])
            if keep.size < live.size:
                S = S[np.searchsorted(live, keep)]
                live = keep
        return out

    def same(self, f: np.ndarray, g: np.ndarray) -> np.ndarray:
        """(#P,) bool: triangles f[i] and g[i] lie on one sheet (module header).

        Every pair of distinct triangles is looked up along the mesh, once per distinct pair:
        no shortcut by normals (the two lips of a sulcus, or two boxes side by side, face the same
        way and are still two sheets).
        """
        f = np.asarray(f, dtype=np.int64)
        g = np.asarray(g, dtype=np.int64)
        if _graph is not None:  # the compiled search takes the pairs as they come (within_rings)
            return self.within_rings(f, g)
        out = f == g
        rest = np.flatnonzero(~out)
        if rest.size:
            nF = self.faces.shape[0]
            keys, inv = np.unique(f[rest] * nF + g[rest], return_inverse=True)
            out[rest] = self.within_rings(keys // nF, keys % nF)[inv]
        return out


def sheet_cuts(ls: LevelSet, sheets: Sheets) -> tuple[np.ndarray, np.ndarray]:
    """6-neighbour band edges between two sheets.

    Parameters
    ----------
    ls : LevelSet with ``closest_face`` (#B,)
    sheets : Sheets of the mesh the level set was built from

    Returns
    -------
    pos : (#C,) int64, band positions b
    axis : (#C,) int8, the edge is (b, +axis neighbour of b)
    """
    face = np.asarray(ls.closest_face, dtype=np.int64)
    plus = axis_neighbors(ls, +1)
    out_p, out_a = [], []
    for a in range(3):
        k = plus[:, a]
        has = np.flatnonzero(k >= 0)
        fi, fj = face[has], face[k[has]]
        cand = fi != fj
        b = has[cand]
        diff = ~sheets.same(fi[cand], fj[cand])
        out_p.append(b[diff])
        out_a.append(np.full(int(diff.sum()), a, dtype=np.int8))
    return np.concatenate(out_p).astype(np.int64), np.concatenate(out_a)


def interface_mask(ls: LevelSet, pos: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """(#B,) bool: the voxels at either end of the cut edges (sheet_cuts)."""
    plus = axis_neighbors(ls, +1)
    m = np.zeros(ls.n_band, dtype=bool)
    m[pos] = True
    m[plus[pos, axis.astype(np.int64)]] = True
    return m


def _tensor(weights: np.ndarray) -> np.ndarray:
    """(#R, 64) tricubic weights wx[a] wy[b] wz[c] in run order (4a + b, then c) from (#R, 12)."""
    wx, wy, wz = weights[:, 0:4], weights[:, 4:8], weights[:, 8:12]
    return np.einsum("pa,pb,pc->pabc", wx, wy, wz).reshape(-1, 64)


def _reweight(keep: np.ndarray, frac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Non-negative weights on the kept voxels of each row, as the module header says.

    keep : (#R, 64) bool, the stencil voxels (run order) of the row's own sheet
    frac : (#R, 3), the point's position in its cell

    Returns (weights (#R, 64), each row non-negative and summing to one unless ``alone``;
    alone (#R,) bool: rows that kept no stencil voxel at all).
    """
    # trilinear on the central cell (stencil nodes 0 and 1 of −1..2 are indices 1 and 2)
    lin = [np.stack([np.zeros_like(frac[:, d]), 1.0 - frac[:, d], frac[:, d], np.zeros_like(frac[:, d])], axis=1)
           for d in range(3)]
    out = np.einsum("pa,pb,pc->pabc", lin[0], lin[1], lin[2]).reshape(-1, 64)
    out = np.where(keep, out, 0.0)
    s = out.sum(axis=1)
    good = s > 1e-12
    out[good] /= s[good, None]
    out[~good] = 0.0
    rest = np.flatnonzero(~good)
    alone = np.zeros(keep.shape[0], dtype=bool)
    if rest.size:
        # nearest kept stencil voxel to the point (index-space distance)
        off = np.arange(-1, 3, dtype=np.float64)
        gx, gy, gz = np.meshgrid(off, off, off, indexing="ij")
        nodes = np.stack([gx.ravel(), gy.ravel(), gz.ravel()], axis=1)  # (64, 3) in run order
        d2 = ((nodes[None, :, :] - frac[rest][:, None, :]) ** 2).sum(axis=2)
        d2 = np.where(keep[rest], d2, np.inf)
        j = np.argmin(d2, axis=1)
        has = np.isfinite(d2[np.arange(rest.size), j])
        out[rest[has], j[has]] = 1.0
        alone[rest[~has]] = True
    return out, alone


def rows_touching(starts: np.ndarray, flags: np.ndarray) -> np.ndarray:
    """(#R,) bool: the rows whose stencil (16 runs of 4 band positions from ``starts``, #R by 16 int32)
    holds a voxel with ``flags`` (#B,) set. Compiled (implicit/_stencil.c ``runs_touch``) or numpy."""
    m = np.ascontiguousarray(flags, dtype=np.uint8)
    st = np.ascontiguousarray(starts, dtype=np.int32)
    if stencil.KERNELS and _stencil is not None:
        out = np.empty(st.shape[0], dtype=np.uint8)
        _stencil.runs_touch(st, m, out)
        return out.view(bool)
    run = m.astype(bool)  # run[p]: the run of 4 positions from p holds a flagged voxel
    for k in (1, 2, 3):
        run[:-k] |= m[k:].astype(bool)
    out = np.empty(st.shape[0], dtype=bool)
    for lo in range(0, st.shape[0], _CHUNK):
        out[lo:lo + _CHUNK] = run[st[lo:lo + _CHUNK]].any(axis=1)
    return out


def sheet_rows(ls: LevelSet, starts: np.ndarray, frac: np.ndarray, weights: np.ndarray, row_face: np.ndarray,
               sheets: Sheets, interface: np.ndarray, self_pos: np.ndarray | None = None):
    """Interpolation rows that read another sheet's voxels, reweighted to read only their own sheet.

    Parameters
    ----------
    ls : LevelSet with ``closest_face``
    starts, frac, weights : (#P, 16) int32, (#P, 3), (#P, 12): stencil.tricubic_runs(..., with_weights=True)
    row_face : (#P,) int, the triangle each point lies on (its sheet)
    sheets : Sheets
    interface : (#B,) bool, interface_mask: only rows whose stencil holds such a voxel are examined
    self_pos : (#P,) int or None, the band position of each row's own voxel (the last fallback);
        None: a row that keeps no voxel keeps its tricubic weights (points off the band)

    Returns
    -------
    rows : (#R,) int64, the rows that changed
    patch : CSR (#R by #B), their new weights
    n_fallback : int, rows that left tricubic interpolation (every row returned: module header)
    """
    import scipy.sparse as sp  # loaded when a band is built: meshlevel --help stays light

    face = np.asarray(ls.closest_face, dtype=np.int64)
    touch = rows_touching(starts, interface)
    P = starts.shape[0]
    rows_all, cols_all, data_all = [], [], []
    fallback = 0
    for lo in range(0, P, _CHUNK):
        st = starts[lo:lo + _CHUNK]
        hit = np.flatnonzero(touch[lo:lo + _CHUNK])
        if hit.size == 0:
            continue
        pos = (st[hit].astype(np.int64)[:, :, None] + np.arange(4)).reshape(-1, 64)
        rf = np.asarray(row_face[lo + hit], dtype=np.int64)
        keep = sheets.same(np.repeat(rf, 64), face[pos].ravel()).reshape(-1, 64)
        cut = ~keep.all(axis=1)
        if not cut.any():
            continue
        hit, pos, keep = hit[cut], pos[cut], keep[cut]
        nw, alone = _reweight(keep, frac[lo + hit])
        fallback += int(hit.size)
        if alone.any():
            if self_pos is not None:
                r = np.flatnonzero(alone)
                pos[r] = np.asarray(self_pos)[lo + hit[r]][:, None]
                nw[r] = 0.0
                nw[r, 0] = 1.0
            else:
                nw[alone] = _tensor(weights[lo + hit[alone]])
        rows_all.append(lo + hit)
        cols_all.append(pos)
        data_all.append(nw)
    if not rows_all:
        return np.zeros(0, dtype=np.int64), sp.csr_matrix((0, ls.n_band)), 0
    rows = np.concatenate(rows_all)
    cols = np.concatenate(cols_all)
    data = np.concatenate(data_all)
    indptr = np.arange(0, 64 * rows.size + 1, 64, dtype=np.int64)
    patch = sp.csr_matrix((data.ravel(), cols.ravel(), indptr), shape=(rows.size, ls.n_band))
    patch.sum_duplicates()
    return rows, patch, fallback


class SheetExtension(TricubicExtension):
    """The closest-point extension whose rows read only voxels of their own sheet (module header).

    ``E @ U`` is TricubicExtension's product with the rows ``patch_rows``
    replaced by ``patch @ U``; ``used()`` includes the voxels the patch reads.

    Parameters
    ----------
    ls : LevelSet with ``closest_face``
    cp : #B by 3 closest points
    sheets : Sheets
    interface : (#B,) bool, interface_mask of sheet_cuts
    """

    def __init__(self, ls: LevelSet, cp: np.ndarray, sheets: Sheets, interface: np.ndarray) -> None:
        super().__init__(ls, cp)
        self.patch_rows, self.patch, self.fallback_rows = sheet_rows(
            ls, self.starts, self.frac, self.weights, ls.closest_face, sheets, interface,
            self_pos=np.arange(ls.n_band))
        self.patch_cols = self.patch_weights = self.patch_dest = None
        if stencil.KERNELS and _stencil is not None:
            self.fixed_width_patch()

    def fixed_width_patch(self) -> None:
        """The patch as rows of one width for the compiled rows_apply: each row padded with zero
        weights on its own first column (every row has one), in CSR order, so the sums are the CSR
        product's."""
        P = self.patch
        count = np.diff(P.indptr)
        width = int(count.max()) if count.size else 1
        at = np.arange(P.nnz) - np.repeat(P.indptr[:-1], count)
        row = np.repeat(np.arange(P.shape[0]), count)
        first = P.indices[P.indptr[:-1]] if P.nnz else np.zeros(P.shape[0], dtype=np.int64)
        self.patch_cols = np.repeat(first.astype(np.int32)[:, None], width, axis=1)
        self.patch_cols[row, at] = P.indices
        self.patch_weights = np.zeros((P.shape[0], width))
        self.patch_weights[row, at] = P.data
        self.patch_dest = self.patch_rows.astype(np.int32)

    def used(self) -> np.ndarray:
        mask = self.__dict__.get("_sheet_used")
        if mask is None:
            mask = super().used().copy()
            mask[self.patch.indices] = True
            mask.setflags(write=False)
            self.__dict__["_sheet_used"] = mask
        return mask

    def tocsr(self):
        import scipy.sparse as sp  # loaded when a band is built: meshlevel --help stays light

        M = self.__dict__.get("_sheet_csr")
        if M is None:
            keep = np.ones(self.shape[0])
            keep[self.patch_rows] = 0.0
            P = sp.csr_matrix((np.ones(self.patch_rows.size), (self.patch_rows, np.arange(self.patch_rows.size))),
                              shape=(self.shape[0], self.patch_rows.size))
            M = self.__dict__["_sheet_csr"] = (sp.diags(keep) @ super().tocsr() + P @ self.patch).tocsr()
        return M

    def apply_patch(self, U: np.ndarray, out: np.ndarray) -> None:
        """Overwrite the patched rows of ``out`` (= the run form's E @ U) by patch @ U.

        U, out : #B by C float64, C-contiguous.
        """
        if not self.patch_rows.size:
            return
        if stencil.KERNELS and _stencil is not None:
            _stencil.rows_apply(self.patch_cols, self.patch_weights, self.patch_cols.shape[1], self.patch_dest,
                                U, out, U.shape[1])
        else:
            out[self.patch_rows] = self.patch @ U

    def __matmul__(self, U: np.ndarray) -> np.ndarray:
        U = np.asarray(U, dtype=np.float64)
        if not stencil.KERNELS:
            return self.tocsr() @ U
        out = super().__matmul__(U)
        V = U.reshape(U.shape[0], -1)
        o = out.reshape(out.shape[0], -1)
        self.apply_patch(V, o)
        return out


def cut_discretization(disc: Discretization, pos: np.ndarray, axis: np.ndarray) -> Discretization:
    """A forward-difference band discretization with the forward edges (pos, +axis) removed: no flux through them.

    Parameters
    ----------
    disc : Discretization of band.forward_discretization (flat or projected; cols (#B, 4): self, +x, +y, +z)
    pos, axis : (#C,) the edges, as sheets.sheet_cuts returns them

    Returns
    -------
    disc, changed in place (its gradient column for each edge zeroed and the
    row's self column re-balanced so rows still annihilate constants).
    """
    if pos.size == 0:
        return disc
    a = axis.astype(np.int64)
    disc.cols[pos, 1 + a] = pos
    disc.grad[pos, :, 1 + a] = 0.0
    disc.grad[pos, :, 0] = -disc.grad[pos, :, 1:].sum(axis=2)
    return disc


def sheet_interpolation_matrix(ls: LevelSet, points: np.ndarray, point_faces: np.ndarray, sheets: Sheets,
                               interface: np.ndarray | None = None):
    """Tricubic interpolation at points on known triangles, reading only voxels of their sheet.

    Parameters
    ----------
    ls : LevelSet with ``closest_face``
    points : #P by 3 world points (mesh vertices, say)
    point_faces : (#P,) int, a triangle each point lies on (for a vertex: any incident one)
    sheets : Sheets
    interface : (#B,) bool or None; None examines every row

    Returns
    -------
    W : CSR (#P by #B), rows summing to one

    Examples
    --------
    >>> W = sheet_interpolation_matrix(ls, V, vertex_faces, Sheets(V, F, ls.h))   # doctest: +SKIP
    """
    import scipy.sparse as sp  # loaded when a band is built: meshlevel --help stays light

    starts, frac, weights = stencil.tricubic_runs(ls, points, with_weights=True)
    base = stencil.runs_to_csr(starts, frac, ls.n_band)
    if interface is None:
        interface = np.ones(ls.n_band, dtype=bool)
    rows, patch, _ = sheet_rows(ls, starts, frac, weights, point_faces, sheets, interface)
    if rows.size == 0:
        return base
    keep = np.ones(base.shape[0])
    keep[rows] = 0.0
    P = sp.csr_matrix((np.ones(rows.size), (rows, np.arange(rows.size))), shape=(base.shape[0], rows.size))
    return (sp.diags(keep) @ base + P @ patch).tocsr()


def vertex_interpolation_matrix(ls: LevelSet, vertices: np.ndarray, faces: np.ndarray):
    """Tricubic interpolation at a mesh's vertices, each reading only voxels of its own sheet.

    Parameters
    ----------
    ls : LevelSet built from (vertices, faces) (``closest_face`` indexes ``faces``); without
        ``closest_face`` the plain interpolation (closest_point.interpolation_matrix's numbers)
    vertices : #V by 3 float
    faces : #F by 3 int

    Returns
    -------
    W : CSR (#V by #B); a vertex on no triangle reads its plain tricubic stencil

    See also: sheet_interpolation_matrix (the rows), Sheets (the decision).

    Examples
    --------
    >>> W = vertex_interpolation_matrix(ls, V, F)   # doctest: +SKIP
    >>> u_at_vertices = W @ ls.fields["u"]          # doctest: +SKIP
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    if ls.closest_face is None:
        starts, frac = stencil.tricubic_runs(ls, V)
        return stencil.runs_to_csr(starts, frac, ls.n_band)
    sheets = Sheets(V, F, ls.h)
    vf = np.full(V.shape[0], -1, dtype=np.int64)
    vf[F.ravel()] = np.repeat(np.arange(F.shape[0]), 3)  # one incident triangle per vertex
    on = vf >= 0
    # every row is examined (64 pairs a vertex: fewer than the band's edges that sheet_cuts would look up)
    if not on.all():
        # vertices on no triangle have no sheet: their rows stay plain
        starts, frac = stencil.tricubic_runs(ls, V)
        W = stencil.runs_to_csr(starts, frac, ls.n_band).tolil()
        W[np.flatnonzero(on)] = sheet_interpolation_matrix(ls, V[on], vf[on], sheets)
        return W.tocsr()
    return sheet_interpolation_matrix(ls, V, vf, sheets)


class SheetBand:
    """A band whose voxels between two sheets carry one value per sheet (the projected-gradient scheme).

    Nodes 0 … #B−1 are the band voxels, each on the sheet of its closest
    triangle; nodes #B … #B+#K−1 are copies: every voxel at the end of a cut
    edge (sheet_cuts) gets one copy on the sheet across that edge (its
    representative triangle is the closest triangle of the neighbour over
    the cut). Forward neighbours connect only nodes of one sheet: a voxel's
    +axis neighbour is the neighbour voxel itself when on the same sheet,
    else that voxel's copy when the copy is on the same sheet, else none (no
    flux). So each bank smooths on its own, and a voxel between two banks
    gives its value to each bank's copy.

    Parameters
    ----------
    ls : LevelSet with ``closest_face``
    sheets : Sheets of the mesh ls was built from
    normals : (#B, 3) ∇ψ at the band voxels (band.band_normals)

    Attributes
    ----------
    copy_pos : (#K,) int64, the band position each copy duplicates
    copy_src : (#K,) int64, the band position across the cut edge that named the copy's sheet
    copy_face : (#K,) int64, its representative triangle (closest_face of copy_src)
    n_nodes : #B + #K
    cuts : sheet_cuts(ls, sheets)

    Known bugs: one copy per voxel: where three sheets meet at a voxel the
    third gets none (it keeps its no-flux edge there).
    """

    def __init__(self, ls: LevelSet, sheets: Sheets, normals: np.ndarray) -> None:
        self.ls, self.sheets = ls, sheets
        self.normals = np.asarray(normals, dtype=np.float64)
        self.cuts = sheet_cuts(ls, sheets)
        pos, axis = self.cuts
        a = axis.astype(np.int64)
        plus = axis_neighbors(ls, +1)
        other = plus[pos, a].astype(np.int64)
        face = np.asarray(ls.closest_face, dtype=np.int64)
        # both ends of a cut edge get a copy on the sheet across it (the first such edge decides)
        ends = np.concatenate([pos, other])
        across = np.concatenate([other, pos])
        self.copy_pos, first = np.unique(ends, return_index=True)
        self.copy_src = across[first]
        self.copy_face = face[self.copy_src]
        self.n_band = ls.n_band
        self.n_nodes = ls.n_band + self.copy_pos.size

    def node_faces(self) -> np.ndarray:
        """(#N,) the triangle that names each node's sheet."""
        return np.concatenate([np.asarray(self.ls.closest_face, dtype=np.int64), self.copy_face])

    def node_normals(self) -> np.ndarray:
        """(#N, 3) normals: ∇ψ at the voxels, the representative triangle's unit normal at the copies."""
        return np.concatenate([self.normals, self.sheets.normals[self.copy_face]])

    def forward_nodes(self) -> np.ndarray:
        """(#N, 3) int64: the +axis neighbour node of every node on its own sheet, −1 if none."""
        ls, B = self.ls, self.n_band
        plus = axis_neighbors(ls, +1).astype(np.int64)
        copy_of = np.full(B, -1, dtype=np.int64)
        copy_of[self.copy_pos] = B + np.arange(self.copy_pos.size)
        nf = self.node_faces()
        vox = np.concatenate([np.arange(B), self.copy_pos])
        out = np.empty((self.n_nodes, 3), dtype=np.int64)
        for a in range(3):
            t = plus[vox, a]
            col = np.where(t >= 0, t, -1)
            # primary nodes: the plain neighbour unless the edge is cut
            pos, axis = self.cuts
            cut_p = pos[axis == a]
            test = np.concatenate([cut_p, np.arange(B, self.n_nodes)])  # cut primaries and every copy
            tt = t[test]
            has = tt >= 0
            res = np.full(test.size, -1, dtype=np.int64)
            i = np.flatnonzero(has)
            same_p = self.sheets.same(nf[test[i]], nf[tt[i]])
            res[i[same_p]] = tt[i[same_p]]
            j = i[~same_p]
            cj = copy_of[tt[j]]
            k = cj >= 0
            ok = np.zeros(j.size, dtype=bool)
            ok[k] = self.sheets.same(nf[test[j[k]]], nf[cj[k]])
            res[j[ok]] = cj[ok]
            col[test] = res
            out[:, a] = col
        return out

    def discretization(self, affine: np.ndarray) -> Discretization:
        """The projected forward-difference scheme (projection.projection_discretization's formulas) on the nodes.

        Weights = mass = |N| × voxel volume (1 × voxel volume at the copies).
        """
        nb = self.forward_nodes()
        n = self.n_nodes
        has = nb >= 0
        me = np.arange(n, dtype=np.int64)
        cols = np.empty((n, 4), dtype=np.int64)
        cols[:, 0] = me
        cols[:, 1:] = np.where(has, nb, me[:, None])
        A = np.asarray(affine, dtype=np.float64)[:3, :3]
        BT = np.linalg.inv(A).T
        vol = float(abs(np.linalg.det(A)))
        N = self.node_normals()
        norm = np.sqrt(np.einsum("ij,ij->i", N, N))
        ok = norm >= 1e-2  # band.MIN_NORM: a kink of ψ, no projection there
        u = N * np.where(ok, 1.0 / np.where(ok, norm, 1.0), 0.0)[:, None]
        grad = np.empty((n, 3, 4))
        grad[:, :, 1:] = (BT[None, :, :] - u[:, :, None] * (u @ BT)[:, None, :]) * has[:, None, :]
        grad[:, :, 0] = -grad[:, :, 1:].sum(axis=2)
        w = np.maximum(norm, 1e-2) * vol

        return Discretization(cols=cols, grad=grad, weights=w, mass=w.copy(), avg=None,
                              neighbors=neighbor_pattern(has, nb),
                              iterative=True)

    def spread(self, u: np.ndarray, measured: bool = True) -> np.ndarray:
        """(#B, ...) voxel values → (#N, ...) node values.

        measured=True (volume data: the voxel measured both banks): each copy starts with its voxel's
        value. measured=False (surface data extended along the normals of each voxel's own sheet): each
        copy starts with the value of the voxel across the cut edge, which lies on the copy's sheet.
        """
        return np.concatenate([u, u[self.copy_pos if measured else self.copy_src]])

    def combine(self, U: np.ndarray) -> np.ndarray:
        """(#N, ...) node values → (#B, ...) voxel values: a voxel with a copy gets the mean of its two
        sheets' values weighted by 1 / (d + h/2), d its distance to each sheet (|ψ| for its own, the
        distance to the plane of the copy's triangle for the other).

        Why: a voxel between two banks samples both (partial volume); the nearer bank dominates what it
        measured, and a voxel midway between them holds as much of one as of the other.
        """
        ls, B = self.ls, self.n_band
        out = np.array(U[:B], copy=True)
        if self.copy_pos.size == 0:
            return out
        p = self.copy_pos
        d_own = np.abs(ls.psi_band[p])
        V, F = self.sheets.vertices, self.sheets.faces
        x = ls.band_points()[p]
        d_other = np.abs(np.einsum("kd,kd->k", self.sheets.normals[self.copy_face], x - V[F[self.copy_face, 0]]))
        w_own, w_other = 1.0 / (d_own + 0.5 * ls.h), 1.0 / (d_other + 0.5 * ls.h)
        shape = (-1,) + (1,) * (U.ndim - 1)
        out[p] = ((w_own.reshape(shape) * U[p] + w_other.reshape(shape) * U[B:])
                  / (w_own + w_other).reshape(shape))
        return out
