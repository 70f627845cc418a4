"""The Closest Point Method on a narrow band (Ruuth & Merriman 2008; Macdonald & Ruuth 2009).

closest_points(ls, vertices=None, faces=None) -> cp (#B, 3)
    Closest point on the surface of every band voxel: exact from the mesh
    (``ls.closest_face``/``closest_bary``) when the mesh is given, else one
    Newton step cp = x − ψ(x) ∇ψ/|∇ψ|² (= x − ψ∇ψ for a distance).
interpolation_matrix(ls, points, order=3) -> sparse (#P, #B)
    Tensor-product interpolation weights at world points in terms of
    band-voxel values: order 3 tricubic Lagrange (4³ voxels), order 1
    trilinear (2³).
extension_matrix(ls, cp, order=3) -> sparse (#B, #B)
    interpolation_matrix at the closest points: u ← E u is the
    closest-point extension (constant along normals).
flat_discretization(ls) -> Discretization
    The plain 3-D operator on the band: forward differences along the
    voxel axes (world coordinates through the affine), no projection,
    weights = mass = voxel volume, no flux out of the band.
cpm_problem(ls, flow, cp=None, order=3, ...) -> (Problem, project)
    The flat operator as a Problem and the re-extension ``project(U) = E @ U``:
    ``integrate(problem, E @ U0, TimeSpec(time=T, integrator="explicit"), project=project)``
    is the explicit Closest Point Method (step in 3-D, then re-extend);
    ``integrator="semi-implicit"`` steps implicitly with the flat operator, then
    re-extends (with ``steps=semi_implicit_steps(problem, T)``). For heat on
    a grid with orthogonal axes ``integrator="chebyshev"`` (and ``auto``) computes
    E exp(T (L E − γ (I − E))) u₀ in one series (ClosestPointProblem.chebyshev_form);
    pass ``reach=1`` and ``cut_folds=True`` for it (see below).
semi_implicit_steps(problem, time) -> int
    The step count for the semi-implicit variant (dt ≈ 0.3 h²).

Why it works: for u constant along normals the flat 3-D Laplacian equals
the Laplace–Beltrami operator on the surface, so a short flat step followed
by re-extension is a step of the surface flow. The same holds for every flow
of the family, because on such data |∇u| = |∇_S u|.

Heat in one series: the stabilized operator L E − γ (I − E) of Macdonald,
Brandman & Ruuth (2011) is the surface Laplacian on extended data and damps
the rest, and its spectrum lies along [−1.03 λ̄_L, 0] (see chebyshev_form):
the integrator's Chebyshev expansion of the exponential then needs ≈ √(Tλ̄)
products where explicit steps need ≈ Tλ̄.

Sheets: where two sheets of the surface come closer than the band is wide
(the banks of a sulcus, the strands of a knot) the 3-D stencils join voxels
that are far apart along the surface, and heat crosses the gap. Given the
mesh's sheet decision (``sheets=``, implicit.sheets) the Laplacian, the flat
discretization and E are cut between sheets, for every integrator: no edge
and no interpolation weight joins voxels whose closest triangles are far
apart along the mesh (tests/test_sheets.py). Without the mesh, the
one-series heat scheme still cuts the Laplacian's edges across ridges of ψ
(Laplacian7.cut_between_sheets: opposed ∇ψ and closest points 2.5 voxels
apart), which leaves E uncut; stepped schemes then run uncut.

E and the Laplacian are matrix-free C kernels (stencil.py, _stencil.c) on
16 runs of 4 band positions per row, no sparse matrix.

Interpolation: tricubic *Lagrange*, because the extension's interpolation
error ε enters the operator divided by h² (it is applied before every
Laplacian), so the scheme is O(h²) only if ε = O(h⁴): cubic Lagrange is
fourth-order accurate, Catmull–Rom only third order (the method would be
first order), trilinear not even consistent (offered for measurement only).

Band width: interpolation of degree p at a point of the surface reads voxels
up to (p+1)/2·√d voxels from it along the normal, and each step's stencil
one (Euler) or two (SSP-RK2) voxels beyond those before the next
re-extension. Ruuth–Merriman's bound for degree p and a one-voxel stencil is
√((d−1)(p+1)²/4 + (1+(p+1)/2)²) voxels: 4.12 for p = 3, 2.45 for p = 1
(d = 3); SSP-RK2 (the integrator's default) needs a band of 5.
extension_matrix raises a DataError naming the bound when a stencil leaves
the band; cpm_problem checks the step's reach too.

Accuracy: the explicit scheme is second order in h. Every re-extension adds
an O(h⁴) interpolation error, so the error grows like (number of steps)·h⁴
as dt shrinks at fixed h (Ruuth–Merriman's O(h^{p+1}/dt)): use the largest
stable step, never a smaller one. The semi-implicit variant (implicit flat
step, then re-extension, BDF2) is second order when dt ∝ h²;
semi_implicit_steps picks dt ≈ 0.3 h². The measured errors of each variant
and grid are in benchmarks/README.md ("The Closest Point Method, measured").

See also: projection.projection_discretization, band, meshlevel.integrate,
meshlevel.convert.sample (Catmull–Rom sampling for output, where O(h³) is
plenty).

Known bugs: ``integrator="chebyshev"`` would skip the re-extension, so the
returned problem reports itself as not symmetric-linear and the integrator
refuses it (``auto`` then picks explicit or semi-implicit). The closest
point from ψ is one Newton step with a finite-difference ∇ψ: its error is
O(ψ·h²), larger at the band edge, where the differences are one-sided.
``project`` is taken by the re-extension: chromaticity renormalization must
be composed with it (``lambda U: renormalize(E @ U)``).
E is not a projection (E² ≠ E): each application also damps grid-scale
content, so on data rough at the voxel scale the result depends on the
number of steps as well as on T — the method's numerical diffusion; on
smooth data it is the O(h⁴) per step above.

References
----------
.. [1] S. J. Ruuth and B. Merriman, "A simple embedding method for solving
   partial differential equations on surfaces", J. Comput. Phys. 227(3),
   1943-1961, 2008.
.. [2] C. B. Macdonald and S. J. Ruuth, "The implicit closest point method for
   the numerical solution of partial differential equations on surfaces",
   SIAM J. Sci. Comput. 31(6), 4330-4350, 2009.
.. [3] C. B. Macdonald, J. Brandman and S. J. Ruuth, "Solving eigenvalue
   problems on curved surfaces using the Closest Point Method", J. Comput.
   Phys. 230(22), 7944-7956, 2011.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .._kernels import load
from ..discretization import Discretization
from ..errors import DataError, UsageError
from ..flows import Flow
from ..geometry.band_index import axis_neighbors, find_positions, position_map
from ..geometry.levelset import LevelSet
from ..integrate import SAFETY, Problem
from . import stencil
from .band import band_normals, forward_discretization
from .sheets import SheetExtension, Sheets, cut_discretization, interface_mask, sheet_cuts
from .stencil import Laplacian7, TricubicExtension, axis_weights, ruuth_merriman_band, stencil_error

_stencil = load("meshlevel.implicit._stencil")  # the fused Chebyshev step; stencil.KERNELS decides its use

ORDERS = (1, 3)
SEMI_IMPLICIT_STEP = 2.0  # semi-implicit dt over the explicit one: the measured optimum (semi_implicit_steps)
CHEBYSHEV_GAMMA = 0.25  # stabilization γ / λ̄_L (Macdonald et al.'s 2d/h² is 0.5; benchmarks/README.md)
FOLD_CUT = 2.5  # closest points this many voxels apart, normals opposed: neighbours on two sheets
CHEBYSHEV_MARGIN = 1.15
CHEBYSHEV_TOL_CPM = 1e-6  # spectral interval of the stabilized operator over λ̄_L (1.03 measured)
_CHUNK = 1 << 15  # points per block: bounds the (#P, 64) index arrays to a few tens of MB


def closest_points(ls: LevelSet, vertices: np.ndarray | None = None, faces: np.ndarray | None = None,
                   rows: np.ndarray | None = None) -> np.ndarray:
    """Closest points on the surface of the band voxels.

    Parameters
    ----------
    ls : LevelSet
    vertices : (#V, 3) float or None
    faces : (#F, 3) int or None
        The mesh the level set was built from. With it, the exact closest
        point Σ_i bary_i V[F[face, i]] from ``ls.closest_face`` and
        ``ls.closest_bary``; without it, cp = x − ψ(x) N/|N|² with N = ∇ψ by
        central differences (one Newton step towards ψ = 0; x − ψ∇ψ for a
        distance, and still right for a scaled distance).

    rows : (#R,) int or None
        Only these band voxels (exact closest points from the mesh only).

    Returns
    -------
    cp : (#B, 3) float64 (or (#R, 3) with ``rows``), world coordinates.

    Raises
    ------
    UsageError
        Only one of vertices, faces given, or rows without them.
    DataError
        The mesh is given but the level set has no closest-face records, or
        they do not index the mesh.
    """
    if (vertices is None) != (faces is None):
        raise UsageError("closest_points needs both vertices and faces, or neither")
    if vertices is not None:
        if ls.closest_face is None or ls.closest_bary is None:
            raise DataError("the level set records no closest triangles: pass no mesh to use ψ instead")
        V = np.asarray(vertices, dtype=np.float64)
        F = np.asarray(faces, dtype=np.int64)
        face = np.asarray(ls.closest_face, dtype=np.int64)
        if face.shape[0] != ls.n_band or (face.size and (face.min() < 0 or face.max() >= F.shape[0])):
            raise DataError("the level set's closest-triangle records do not match this mesh")
        bary = np.asarray(ls.closest_bary, dtype=np.float64)
        if rows is not None:
            face, bary = face[rows], bary[rows]
        return np.einsum("bk,bkd->bd", bary, V[F[face]])
    if rows is not None:
        raise UsageError("closest_points: rows need the mesh (vertices and faces)")
    N = band_normals(ls)
    n2 = np.einsum("bd,bd->b", N, N)
    psi = ls.psi_band
    with np.errstate(divide="ignore", invalid="ignore"):
        step = np.where(n2 > 0, psi / n2, 0.0)
    return ls.band_points() - step[:, None] * N


_axis_weights = axis_weights


def interpolation_matrix(ls: LevelSet, points: np.ndarray, order: int = 3):
    """Tensor-product interpolation from band voxels to world points.

    Parameters
    ----------
    ls : LevelSet
    points : (#P, 3) float
        World coordinates.
    order : {3, 1}
        3: tricubic Lagrange on the 4³ voxels around each point (exact for
        tricubic polynomials, error O(h⁴)); 1: trilinear on 2³.

    Returns
    -------
    E : scipy.sparse.csr_matrix (#P, #B)
        Rows sum to one (up to rounding); (E @ u)[p] is the interpolant at
        points[p].

    Raises
    ------
    UsageError
        An order other than 1 or 3.
    DataError
        A stencil voxel is not in the band (or not in the grid): the message
        gives Ruuth–Merriman's band width for the order.
    """
    import scipy.sparse as sp

    if order not in ORDERS:
        raise UsageError(f"interpolation order must be 1 (trilinear) or 3 (tricubic), got {order}")
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        raise DataError("closest points contain NaN or inf")
    k = order + 1
    lo = -1 if order == 3 else 0
    off = np.arange(lo, lo + k)
    shape = np.array(ls.shape, dtype=np.int64)
    strides = np.array([shape[1] * shape[2], shape[2], 1], dtype=np.int64)
    # flat offsets of the k³ stencil, in the order of the weights' outer product
    oi, oj, ok = np.meshgrid(off, off, off, indexing="ij")
    flat_off = (oi * strides[0] + oj * strides[1] + ok * strides[2]).ravel()
    P = pts.shape[0]
    indices = np.empty((P, k**3), dtype=np.int64)
    data = np.empty((P, k**3))
    bad = 0
    off_grid = 0
    for start in range(0, P, _CHUNK):  # blocks of points, to bound memory
        t = ls.world_to_index(pts[start : start + _CHUNK])
        base = np.floor(t).astype(np.int64)
        s = t - base
        w = [_axis_weights(s[:, a], order) for a in range(3)]
        data[start : start + t.shape[0]] = np.einsum("pa,pb,pc->pabc", w[0], w[1], w[2]).reshape(-1, k**3)
        in_grid = np.all((base + lo >= 0) & (base + lo + k - 1 < shape), axis=1)
        flat = (np.where(in_grid[:, None], base, 0) @ strides)[:, None] + flat_off[None, :]
        pmap = position_map(ls)
        if pmap is not None:  # one gather per stencil voxel (see band_index.position_map)
            pos = np.where(in_grid[:, None], pmap[np.where(in_grid[:, None], flat, 0)], -1).astype(np.int64)
        else:
            pos = find_positions(ls.band_index, flat, in_grid[:, None])
        missing = np.any(pos < 0, axis=1)
        bad += int(missing.sum())
        off_grid += int((~in_grid).sum())
        indices[start : start + t.shape[0]] = np.maximum(pos, 0)
    if off_grid or bad:
        raise stencil_error(order, bad, off_grid, P, ls.band)
    indptr = np.arange(0, P * k**3 + 1, k**3, dtype=np.int64)
    return sp.csr_matrix((data.ravel(), indices.ravel(), indptr), shape=(P, ls.n_band))


def extension_matrix(ls: LevelSet, cp: np.ndarray, order: int = 3):
    """Closest-point extension E (#B × #B): (E u)[b] = interpolant of u at cp[b].

    Parameters
    ----------
    ls : LevelSet
    cp : (#B, 3) float
        Closest points of the band voxels (closest_points).
    order : {3, 1}
        See interpolation_matrix.

    Returns
    -------
    E : scipy.sparse.csr_matrix (#B, #B)

    Raises
    ------
    DataError
        cp of the wrong shape, or a stencil leaving the band.
    """
    cp = np.asarray(cp, dtype=np.float64)
    if cp.shape != (ls.n_band, 3):
        raise DataError(f"closest points must be (#B, 3) = ({ls.n_band}, 3), got {cp.shape}")
    return interpolation_matrix(ls, cp, order)


def flat_discretization(ls: LevelSet) -> Discretization:
    """The flat 3-D operator on the band voxels (the Closest Point Method's).

    Forward differences along the voxel axes, to world coordinates through
    A^{-T}; weights = mass = voxel volume; a forward neighbour outside the
    band contributes no difference (no flux leaves the band). On an
    axis-aligned grid Dᵀ W D / M is the 7-point Laplacian.

    Parameters
    ----------
    ls : LevelSet

    Returns
    -------
    Discretization
        cols (#B, 4), grad (#B, 3, 4), weights = mass (#B,), avg None.
    """
    if ls.n_band == 0:
        raise DataError("the level set has no band voxels")
    return forward_discretization(ls, project=False)


class ClosestPointProblem(Problem):
    """A Problem on the flat band operator that must be re-extended after every step.

    Identical to Problem except that it never claims to be symmetric-linear
    (the symmetric Chebyshev scheme jumps to the final time in one go and would
    never call ``project``, so the integrator refuses it), and that heat on a
    grid with orthogonal axes runs on the matrix-free 7-point Laplacian
    (stencil.Laplacian7, ``laplacian``): same numbers as −K/M, and neither K
    nor D is assembled (benchmarks/README.md has the costs).
    """

    laplacian = None
    extension = None

    def __init__(self, flow: Flow, levelset: LevelSet) -> None:
        """A problem of ``flow`` on ``levelset``'s band; its flat discretization is built on first use."""
        self._band = levelset
        super().__init__(None, flow)
    sheet_cuts = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int8))  # sheets.sheet_cuts: no flux there

    @property
    def disc(self):  # type: ignore[override]
        # heat on the 7-point Laplacian never needs D: built on first use
        if self._disc is None and self._band is not None:
            self._disc = cut_discretization(flat_discretization(self._band), *self.sheet_cuts)
        return self._disc

    @disc.setter
    def disc(self, value) -> None:
        self._disc = value

    @property
    def n_nodes(self) -> int:  # type: ignore[override]
        return self._band.n_band if self._disc is None and self._band is not None else super().n_nodes

    @property
    def symmetric_linear(self) -> bool:  # type: ignore[override]
        return False

    def chebyshev_form(self):
        """Heat as u_t = −B u with B u = −(L E u − γ (u − E u)), γ = λ̄_L/4 (Macdonald, Brandman &
        Ruuth 2011's stabilized operator, with the measured best γ): exp(−T B) in one Chebyshev
        series, then E once (integrate's ``project``).

        Why it is safe: on extended data (u = E u) B is the surface Laplacian; the γ term damps what
        is not constant along normals. The spectrum of B measured on unit spheres (24³, dense
        eigenvalues) lies in [0, 1.03 λ̄_L] with |Im| ≤ 0.036 λ̄_L and no negative real part, where
        the unstabilized E L has 505 eigenvalues on the wrong side; CHEBYSHEV_MARGIN covers the
        1.03. Accuracy (sphere, t = 0.05): 1.3–1.5× the explicit scheme's error, second order,
        with ≈ 3× fewer products (32³ … 96³: 4.9e-4, 2.2e-4, 1.2e-4, 5.5e-5 in 48, 71, 93, 139
        products against 51, 114, 202, 455 explicit steps). Only the voxels the stencils read
        must see all six neighbours (reach 1): the band edge enters nothing else.
        """
        if self.laplacian is None or not self.flow.linear or self.extension is None:
            return None
        rho = self.laplacian.lambda_max_bound()
        gamma = CHEBYSHEV_GAMMA * rho
        E, L = self.extension, self.laplacian

        def B(V: np.ndarray) -> np.ndarray:
            W = E @ V
            out = L @ W
            out += gamma * (W - V)
            out *= -1.0
            return out

        # the method's own error is ≥ 1e-5 of the data (sphere, 96³: 5.5e-5): a 1e-6 series tail needs
        # 30 % fewer terms than 1e-12 (pial: 67 against 96)
        B.tolerance = CHEBYSHEV_TOL_CPM
        if stencil.KERNELS and _stencil is not None and isinstance(E, TricubicExtension):
            # only the voxels some stencil reads (U) carry information: the recurrence runs on U, the
            # extension on U and its neighbours (what L reads); pial at 0.56 mm: 62 % and 75 % of the band.
            # The other rows of v, v_prev and out go stale, and nothing reads them but the final E.
            used = E.used()
            need = used.copy()
            nb = L.neighbors
            sub = nb[used]
            need[sub[sub >= 0]] = True
            rows_u = np.flatnonzero(used).astype(np.int32)
            rows_e = np.flatnonzero(need).astype(np.int32)
            work: dict = {}

            patch = E.apply_patch if isinstance(E, SheetExtension) else None

            def recurrence(v, v_prev, out, ck, alpha):
                C = 1 if v.ndim == 1 else v.shape[1]
                W = work.get(C)
                if W is None:
                    W = work[C] = np.zeros(v.shape)
                _stencil.tricubic_apply(E.starts, E.weights, v, W, C, rows_e)
                if patch is not None:  # the rows that read only their own sheet (sheets.SheetExtension)
                    patch(v.reshape(v.shape[0], -1), W.reshape(W.shape[0], -1))
                _stencil.chebyshev_step(nb, L.inv_h2, W, v, v_prev, out, C, alpha, gamma, ck, rows_u)

            B.recurrence = recurrence
            B.rows = (rows_u.size, rows_e.size)
        return B, CHEBYSHEV_MARGIN * rho

    def rhs(self, U: np.ndarray) -> np.ndarray:
        if self.laplacian is not None and self.flow.linear:
            return self.laplacian @ U
        if self.laplacian is not None and (not getattr(self, "cut_edges", 0) or self.sheet_cuts[0].size) \
                and U.shape[1] == 1:
            # scalar nonlinear flows on the neighbour table: the flat discretization's numbers, a
            # quarter of its memory traffic (its stencils are the same for every voxel)
            code = self.flow.kernel_code()
            out = self.laplacian.flow_rhs(code, U) if code is not None else None
            if out is not None:
                return out
        return super().rhs(U)

    def compute_lambda_bound(self) -> float:
        if self.laplacian is not None and self.flow.linear:
            return self.laplacian.lambda_max_bound()
        return super().compute_lambda_bound()

    def monotone(self, plan, channels: int = 1) -> bool:
        """Never: the tricubic extension's weights are partly negative (no discrete maximum principle)."""
        return False

    @property
    def conserving(self) -> bool:
        """No: the re-extension E does not conserve Σ m u."""
        return False

    def fallback_steps(self, time: float) -> int:
        return semi_implicit_steps(self, time)


def semi_implicit_steps(problem: Problem, time: float, ratio: float = SEMI_IMPLICIT_STEP) -> int:
    """Number of semi-implicit CPM steps to reach ``time``: dt ≈ ``ratio`` × the explicit heat step.

    The semi-implicit CPM has two errors pulling dt in opposite directions:
    each re-extension adds an O(h⁴) interpolation error (so fewer steps are
    better) and each implicit flat step drifts away from normal-constant data
    by more the larger dt/h² is. Measured on the sphere (BDF2, 48³ and 64³)
    the best dt is ≈ 0.3 h², twice the explicit step 0.15 h², where the
    error is 1.1e-4 and 6.3e-5 (explicit: 1.5e-4, 8.6e-5, twice the steps).

    Parameters
    ----------
    problem : Problem (cpm_problem's)
    time : float, ≥ 0
    ratio : float
        dt as a multiple of the explicit heat step 1.8/λ̄ (λ̄ the Gershgorin
        bound of the flat operator; 0.15 h² on an isotropic grid).

    Returns
    -------
    steps : int, ≥ 1
    """
    dt = ratio * 2.0 * SAFETY / problem.lambda_bound()
    n = time / dt
    # T / dt beyond every float (a time no run could reach): the largest int64, which the integrator's
    # cost estimate refuses
    return max(1, math.ceil(n - 1e-9)) if math.isfinite(n) else 2**63 - 1


def _reach_leaves(ls: LevelSet, mask: np.ndarray, layers: int) -> str | None:
    """Grow a band mask by ``layers`` 6-neighbour layers: None if it stays in the band, else "grid" or "band".

    "grid" when some missing neighbour lies outside the grid box (a wider
    band would not help), "band" otherwise.
    """
    nbs = (axis_neighbors(ls, +1), axis_neighbors(ls, -1))
    shape = np.array(ls.shape)
    where = None
    for layer in range(layers):
        grown = mask.copy() if layer + 1 < layers else None  # the last layer's growth is never used
        for sign, nb in zip((1, -1), nbs):
            for a in range(3):
                col = nb[:, a]
                miss = mask & (col < 0)
                if miss.any():
                    step = ls.band_ijk()[miss, a] + sign
                    where = "grid" if np.any((step < 0) | (step >= shape[a])) else (where or "band")
                if grown is not None:
                    t = col[mask]
                    grown[t[t >= 0]] = True
        if grown is not None:
            mask = grown
    return where


def cpm_problem(
    ls: LevelSet,
    flow: Flow | None = None,
    cp: np.ndarray | None = None,
    order: int = 3,
    vertices: np.ndarray | None = None,
    faces: np.ndarray | None = None,
    reach: int = 2,
    strict_reach: bool = True,
    cut_folds: bool = False,
    sheets: Sheets | None = None,
) -> tuple[ClosestPointProblem, Callable[[np.ndarray], np.ndarray]]:
    """The Closest Point Method as a Problem for the shared integrator, and its re-extension.

    Parameters
    ----------
    ls : LevelSet
    flow : Flow, default heat
    cp : (#B, 3) float or None
        Closest points; None computes them (closest_points(ls, vertices, faces)).
    order : {3, 1}
        Interpolation order of the extension (3 is the consistent one).
    vertices, faces : the source mesh, for exact closest points.
    reach : int
        How many voxels the time step's stencil reaches beyond the
        interpolation stencils before the next re-extension: 1 for Euler
        (``order=1`` in integrate), 2 for SSP-RK2 (its default). Voxels
        within that reach must be band voxels, or the no-flux band edge
        leaks into the result; 0 skips the check (semi-implicit steps reach
        everywhere anyway, with an effect that decays like e^{−d²/4dt}).

    cut_folds : bool
        Without ``sheets``: cut the Laplacian's edges across ridges of ψ
        (Laplacian7.cut_between_sheets; for the one-series heat scheme).
    sheets : sheets.Sheets or None
        The mesh's sheet decision (needs ``ls.closest_face``): the Laplacian,
        the flat discretization and the extension E then never connect
        voxels of two sheets (sheets.sheet_cuts, sheets.SheetExtension);
        ``problem.sheet_cuts`` holds the cut edges, ``problem.cut_edges``
        their number. Without any cut the operators are the uncut ones.

    Returns
    -------
    problem : ClosestPointProblem
        The flow on flat_discretization(ls); ``problem.extension`` is E.
    project : callable (#B, C) -> (#B, C)
        U ↦ E @ U; pass it as integrate's ``project``, and start from an
        extended U0 (E @ U0, or data already constant along normals).

    Raises
    ------
    DataError
        The extension stencils, or the step's reach beyond them, leave the
        band; the message says how wide the band must be.

    Examples
    --------
    >>> problem, project = cpm_problem(ls, Flow("heat"))          # doctest: +SKIP
    >>> U, info = integrate(problem, project(U0), time=0.05, scheme="explicit", project=project)  # doctest: +SKIP
    """
    flow = Flow("heat") if flow is None else flow
    if cp is None:
        cp = closest_points(ls, vertices, faces)
    cuts = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int8))
    if sheets is not None:
        if ls.closest_face is None:
            raise DataError("sheets need the level set's closest triangles (closest_face)")
        if order != 3:
            raise UsageError("sheets: the sheet-aware extension is tricubic (order 3)")
        cuts = sheet_cuts(ls, sheets)
    if cuts[0].size:
        E = SheetExtension(ls, cp, sheets, interface_mask(ls, *cuts))
    else:
        E = TricubicExtension(ls, cp) if order == 3 else extension_matrix(ls, cp, order)
    warnings: list[str] = []
    if reach > 0:
        if order == 3:
            used = E.used()
        else:
            used = np.zeros(ls.n_band, dtype=bool)
            used[E.indices] = True
        leaves = _reach_leaves(ls, used, reach)
        if leaves and not strict_reach:
            # folded surfaces (sulci) leave the band here and there; the no-flux edge then costs
            # accuracy locally, which a user smoothing a cortex would rather be told than stopped by
            warnings.append(f"the closest-point step reaches past the {'grid box' if leaves == 'grid' else 'band'} "
                            f"within {reach} voxel(s) of some interpolation stencils (band {ls.band:g}; "
                            f"≥ {ruuth_merriman_band(order) + reach - 1:.2f} needed where the surface is folded): "
                            "no-flux edge there")
            leaves = None
        if leaves == "grid":
            raise DataError(
                f"the closest-point step reads voxels outside the grid within {reach} voxel(s) of the "
                "interpolation stencils: the grid box clips the band; pad the grid"
            )
        if leaves:
            raise DataError(
                f"the closest-point step reads voxels outside the band within {reach} voxel(s) of the "
                f"interpolation stencils: widen the band (≥ {ruuth_merriman_band(order) + reach - 1:.2f} voxels "
                f"for order {order} and a {reach}-voxel reach, Ruuth–Merriman's bound plus one voxel per extra "
                f"stage; this one is {ls.band:g}), or, for Euler steps, pass reach=1"
            )
    problem = ClosestPointProblem(flow, ls)
    problem.extension = E
    problem.sheet_cuts = cuts
    problem.laplacian = Laplacian7.of(ls)
    if problem.laplacian is not None and cuts[0].size:
        problem.laplacian.cut_edges(ls, *cuts)
    if problem.laplacian is None or not flow.linear:
        problem.disc = cut_discretization(flat_discretization(ls), *cuts)
    problem.cut_edges = int(cuts[0].size)
    if sheets is None and cut_folds and problem.laplacian is not None:
        problem.cut_edges = problem.laplacian.cut_between_sheets(band_normals(ls), cp, FOLD_CUT * ls.h)
    problem.warnings = warnings

    def project(U: np.ndarray) -> np.ndarray:
        return E @ U

    return problem, project
