"""Implicit backend: the projected scheme and the Closest Point Method on analytic level sets.

The unit sphere ψ = |x| − 1 is stored as the files store it (exact in the
band |ψ| ≤ Wh, ±(W+1)h outside) on grids of spacing h = 2.6/n with origin
−1.3; band data are the closest-point extension u₀(x/|x|) of
u₀ = z + (x² − y²) + 3xyz, whose heat flow on the sphere is
e^(−2t) z + e^(−6t)(x² − y²) + 3 e^(−12t) xyz. Errors are relative L2 at the
642 vertices of an icosphere, read from the band by tricubic interpolation
(O(h⁴), far below the schemes' errors).
"""

import numpy as np
import pytest
from helpers import sphere_exact, sphere_field

from meshlevel.errors import DataError, UsageError
from meshlevel.flows import Flow
from meshlevel.geometry.levelset import LevelSet
from meshlevel.geometry.shapes import icosphere
from meshlevel.implicit.band import band_normals
from meshlevel.implicit.closest_point import (
    closest_points,
    cpm_problem,
    extension_matrix,
    flat_discretization,
    interpolation_matrix,
    ruuth_merriman_band,
    semi_implicit_steps,
)
from meshlevel.implicit.projection import projection_discretization
from meshlevel.integrate import Problem, integrate
from meshlevel.options import TimeSpec

T = 0.05
FLOWS = [Flow("heat"), Flow("tv", epsilon=0.1), Flow("perona-malik", kappa=0.5), Flow("beltrami", beta=2.0)]


def sphere_levelset(n: int, band: float = 5.0, A: np.ndarray | None = None, shift=(0.0, 0.0, 0.0),
                    extent: float = 1.3) -> LevelSet:
    """ψ = |x| − 1 on the grid −e + h·i (h = 2e/n, e = 1.3), or on the lattice A·(i + shift) covering it.

    At n = 32 a band of 5 reaches radius 1.41: the box clips it along the axes (harmless for
    the CPM, whose reach check passes; one more no-flux edge for the projected scheme).
    """
    lo, L = -extent, 2.0 * extent
    if A is None:
        A3 = np.eye(3) * (L / n)
        shape = (n + 1,) * 3
        origin = np.full(3, lo)
    else:
        A3 = np.asarray(A, dtype=np.float64)
        corners = np.array([[a, b, c] for a in (lo, lo + L) for b in (lo, lo + L) for c in (lo, lo + L)])
        idx = corners @ np.linalg.inv(A3).T
        imin, imax = np.floor(idx.min(0)) - 1, np.ceil(idx.max(0)) + 1
        origin = A3 @ (imin + np.asarray(shift))
        shape = tuple((imax - imin + 1).astype(int))
    aff = np.eye(4)
    aff[:3, :3], aff[:3, 3] = A3, origin
    ijk = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), -1).reshape(-1, 3)
    d = np.linalg.norm(ijk @ A3.T + origin, axis=1) - 1.0
    h = np.linalg.norm(A3, axis=0).max()
    inside = np.abs(d) <= band * h
    psi = np.where(inside, d, np.sign(d) * (band + 1) * h).reshape(shape)  # as convert.pipeline stores it
    return LevelSet(psi=psi, affine=aff, band=band, band_index=np.flatnonzero(inside))


def small_sphere() -> LevelSet:
    """A coarse sphere whose band (5.5 voxels, to radius 1.71) the box does not clip."""
    return sphere_levelset(28, band=5.5, extent=1.8)


def exact_cp(ls: LevelSet) -> np.ndarray:
    X = ls.band_points()
    return X / np.linalg.norm(X, axis=1)[:, None]


@pytest.fixture(scope="module", autouse=True)
def one_blas_thread():
    # as the CLI does: OpenBLAS's spinning threads make CG's dot products ~20× slower on a
    # busy two-core machine (measured 560 ms against 30 ms for one 77 k-node solve)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@pytest.fixture(scope="module")
def surface_points():
    return icosphere(3)[0]


@pytest.fixture(scope="module")
def spheres():
    return {n: sphere_levelset(n) for n in (32, 48, 64)}


def surface_error(ls, u, S, t=T):
    ref = sphere_exact(S, t)
    return float(np.linalg.norm(interpolation_matrix(ls, S) @ u - ref) / np.linalg.norm(ref))


# -- accuracy on the sphere -------------------------------------------------------------------


def test_projection_scheme_does_not_converge(spheres, surface_points):
    # measured (band 5): 0.28 %, 0.40 %, 0.74 % at the surface (1.29 % at 96³); at the voxels
    # nearest the surface 1.1 %, 0.86 %, 0.95 %: no gain from 48³ to 96³. The band edge (no flux,
    # staircase) leaks in through the grid-scale normal coupling of P D₊, and the band (5h) thins as
    # h falls while T is fixed.
    errs, near_errs = [], []
    for ls in spheres.values():
        cp = exact_cp(ls)
        d = projection_discretization(ls)
        u, info = integrate(Problem(d, Flow("heat")), sphere_field(cp), TimeSpec(time=T, integrator="explicit"))
        errs.append(surface_error(ls, u, surface_points))
        near = np.abs(ls.psi.reshape(-1)[ls.band_index]) <= 0.5 * ls.h
        ref = sphere_exact(cp[near], T)
        near_errs.append(np.linalg.norm(u[near] - ref) / np.linalg.norm(ref))
    assert all(1.5e-3 < e < 1.2e-2 for e in errs), errs
    assert errs[2] > errs[1] > errs[0], errs  # it gets worse, not better
    assert all(5e-3 < e < 2e-2 for e in near_errs), near_errs


def test_projection_with_reextension_is_second_order(spheres, surface_points):
    # re-extending after every step removes both the drift of the shells and the band-edge
    # leak: measured 0.135 %, 0.060 %, 0.034 % (0.015 % at 96³)
    errs = []
    for ls in spheres.values():
        cp = exact_cp(ls)
        E = extension_matrix(ls, cp)
        d = projection_discretization(ls)
        u, _ = integrate(Problem(d, Flow("heat")), sphere_field(cp), TimeSpec(time=T, integrator="explicit"),
                         project=lambda U, E=E: E @ U)
        errs.append(surface_error(ls, u, surface_points))
    assert errs[0] < 2e-3 and errs[2] < 5e-4, errs
    assert 1.8 < errs[0] / errs[1] < 2.8 and 1.4 < errs[1] / errs[2] < 2.2, errs  # (3/2)² = 2.25, (4/3)² = 1.78


def test_closest_point_method_is_second_order(spheres, surface_points):
    # measured 0.034 %, 0.015 %, 0.0086 % (0.0038 % at 96³): 40–90 times the projection's accuracy
    errs = []
    for ls in spheres.values():
        cp = exact_cp(ls)
        problem, project = cpm_problem(ls, Flow("heat"), cp=cp)
        u, info = integrate(problem, project(sphere_field(cp)), TimeSpec(time=T, integrator="explicit"),
                            project=project)
        assert info["time"] == pytest.approx(T, rel=1e-12)
        errs.append(surface_error(ls, u, surface_points))
    assert errs[0] < 5e-4 and errs[2] < 1.3e-4, errs
    assert 1.8 < errs[0] / errs[1] < 2.8 and 1.4 < errs[1] / errs[2] < 2.2, errs


def test_closest_point_method_semi_implicit(spheres, surface_points):
    # implicit flat BDF2 steps (CG above 40 000 nodes), re-extended. Measured at 64³: dt = 0.3 h²
    # (101 steps, the semi_implicit_steps default) 6.3e-5, better than explicit's 8.6e-5 with
    # half the steps; 256 steps 1.3e-4 (every extension adds O(h⁴)); 19 steps 5.6e-4
    ls = spheres[64]
    cp = exact_cp(ls)
    problem, project = cpm_problem(ls, Flow("heat"), cp=cp, reach=0)
    steps = semi_implicit_steps(problem, T)
    assert steps == int(np.ceil(T / (0.3 * ls.h**2)))
    u, info = integrate(problem, sphere_field(cp), TimeSpec(time=T, steps=steps, integrator="semi-implicit"),
                        project=project)
    assert surface_error(ls, u, surface_points) < 8e-5


def test_trilinear_extension_is_inconsistent(spheres, surface_points):
    # the O(h²) interpolation error is divided by h² in every step: measured 7.2 % at every grid
    ls = spheres[32]
    cp = exact_cp(ls)
    problem, project = cpm_problem(ls, Flow("heat"), cp=cp, order=1)
    u, _ = integrate(problem, project(sphere_field(cp)), TimeSpec(time=T, integrator="explicit"), project=project)
    assert surface_error(ls, u, surface_points) > 0.03


def test_closest_points_from_psi(spheres, surface_points):
    ls = spheres[48]
    cp = closest_points(ls)
    err = np.linalg.norm(cp - exact_cp(ls), axis=1)
    dist = np.abs(ls.psi.reshape(-1)[ls.band_index]) / ls.h
    assert err.max() < 1.5e-3  # measured 8.3e-4 (band edge, one-sided differences)
    assert err[dist <= 3.5].max() < 5e-4  # measured 2.7e-4: O(ψh²) from central differences
    # and the heat result barely notices (measured 1.63e-4 against 1.51e-4 with exact closest points)
    problem, project = cpm_problem(ls, Flow("heat"))
    u, _ = integrate(problem, project(sphere_field(exact_cp(ls))), TimeSpec(time=T, integrator="explicit"),
                     project=project)
    assert surface_error(ls, u, surface_points) < 2.5e-4


def test_oblique_affine_matches_axis_aligned(surface_points):
    # a rotated, sheared, anisotropic lattice at an offset: same answers up to discretization error
    # (measured at h = 2.6/32: CPM 3.4e-4 axis, 3.9e-4 oblique, 3.5e-4 apart; projection
    # 2.8e-3 and 2.2e-3, 3.3e-3 apart)
    n = 32
    h = 2.6 / n
    ax = np.array([1.0, 2.0, 3.0]) / np.sqrt(14.0)
    K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
    R = np.eye(3) + np.sin(0.7) * K + (1 - np.cos(0.7)) * K @ K
    A = h * R @ np.array([[1, 0.25, 0], [0, 1, -0.15], [0, 0, 1]]) @ np.diag([1.0, 0.85, 0.95])
    out = {}
    for name, ls in (("axis", sphere_levelset(n, band=5.5)), ("oblique", sphere_levelset(n, 5.5, A, (0.3, 0.1, 0.6)))):
        cp = exact_cp(ls)
        u0 = sphere_field(cp)
        I = interpolation_matrix(ls, surface_points)
        up, _ = integrate(Problem(projection_discretization(ls), Flow("heat")), u0,
                          TimeSpec(time=T, integrator="explicit"))
        problem, project = cpm_problem(ls, Flow("heat"), cp=cp)
        uc, _ = integrate(problem, u0, TimeSpec(time=T, integrator="explicit"), project=project)
        out[name] = (I @ up, I @ uc)
    ref = sphere_exact(surface_points, T)
    rel = lambda a, b: np.linalg.norm(a - b) / np.linalg.norm(ref)  # noqa: E731
    for name in out:
        assert rel(out[name][0], ref) < 5e-3 and rel(out[name][1], ref) < 6e-4, name
    assert rel(out["oblique"][0], out["axis"][0]) < 6e-3
    assert rel(out["oblique"][1], out["axis"][1]) < 6e-4


# -- band width ---------------------------------------------------------------------------------


def test_band_too_thin_for_the_extension():
    # cubic stencils at a surface point reach up to 2√3 ≈ 3.46 voxels along the normal (3.43 here)
    ls = sphere_levelset(32, band=3.25)
    with pytest.raises(DataError, match=r"at least 4\.12 voxels"):
        extension_matrix(ls, exact_cp(ls))
    assert ruuth_merriman_band(3) == pytest.approx(np.sqrt(17.0))
    assert ruuth_merriman_band(1) == pytest.approx(np.sqrt(6.0))
    extension_matrix(ls, exact_cp(ls), order=1)  # trilinear needs √3 ≈ 1.73


def test_band_needed_by_the_step():
    # measured on this sphere: Euler's one-voxel reach is exact from a band of 4.25
    # (Ruuth–Merriman's 4.12), SSP-RK2's two-voxel reach from 5.0
    ls = sphere_levelset(32, band=4.5)
    with pytest.raises(DataError, match="widen the band"):
        cpm_problem(ls, cp=exact_cp(ls), reach=2)
    cpm_problem(ls, cp=exact_cp(ls), reach=1)
    # with enough band the result does not depend on it at all
    out = []
    for band in (5.0, 7.0):
        ls = sphere_levelset(32, band=band)
        cp = exact_cp(ls)
        problem, project = cpm_problem(ls, Flow("heat"), cp=cp)
        u, _ = integrate(problem, sphere_field(cp), TimeSpec(steps=20, dt=5e-4, integrator="explicit"), project=project)
        out.append(interpolation_matrix(ls, icosphere(2)[0]) @ u)
    assert np.abs(out[0] - out[1]).max() < 1e-13


# -- exactness ----------------------------------------------------------------------------------


def test_interpolation_reproduces_polynomials(spheres):
    ls = spheres[32]
    X = ls.band_points()
    rng = np.random.default_rng(0)
    P = exact_cp(ls)[rng.choice(ls.n_band, 500, replace=False)]
    cubic = lambda p: p[:, 0] ** 3 - 2 * p[:, 0] * p[:, 1] ** 2 + p[:, 2] ** 2 * p[:, 1] + 1  # noqa: E731
    linear = lambda p: 2 * p[:, 0] - p[:, 1] + 0.5 * p[:, 2] - 3  # noqa: E731
    E3, E1 = interpolation_matrix(ls, P, 3), interpolation_matrix(ls, P, 1)
    assert np.abs(E3 @ cubic(X) - cubic(P)).max() < 1e-12  # tricubic Lagrange; Catmull–Rom is not exact here
    assert np.abs(E1 @ linear(X) - linear(P)).max() < 1e-12
    for E in (E3, E1):
        assert np.abs(np.asarray(E.sum(axis=1)).ravel() - 1).max() < 1e-13


@pytest.mark.parametrize("flow", FLOWS, ids=lambda f: f.name)
@pytest.mark.parametrize("scheme", ["projection", "closest-point"])
def test_constants_are_in_the_kernel(flow, scheme):
    ls = small_sphere()
    c = 3.7
    if scheme == "projection":
        problem, project = Problem(projection_discretization(ls), flow), None
    else:
        problem, project = cpm_problem(ls, flow, cp=exact_cp(ls))
    for C in (1, 2):
        U = np.full((ls.n_band, C), c)
        assert np.abs(problem.rhs(U)).max() < 1e-9  # stencil entries ~1/h² ≈ 60, so rounding ~1e-12
        for sch in ("explicit", "semi-implicit"):
            V, _ = integrate(problem, U, TimeSpec(steps=3, dt=problem.dt_stable(), integrator=sch, order=1),
                             project=project)
            assert np.abs(V - c).max() < 1e-11, (sch, C)


@pytest.mark.parametrize("scheme", ["projection", "closest-point"])
def test_beltrami_small_beta_is_heat(scheme):
    ls = small_sphere()
    cp = exact_cp(ls)
    u0 = sphere_field(cp)
    res = []
    for flow in (Flow("heat"), Flow("beltrami", beta=1e-3)):
        if scheme == "projection":
            problem, project = Problem(projection_discretization(ls), flow), None
        else:
            problem, project = cpm_problem(ls, flow, cp=cp)
        u, _ = integrate(problem, u0, TimeSpec(steps=20, dt=1e-3, integrator="explicit"), project=project)
        res.append(u)
    diff = np.abs(res[0] - res[1]).max()
    assert diff < 1e-5 * np.abs(u0).max(), diff  # O(β²|∇u|²)
    assert diff > 0  # the nonlinear path really ran


def test_flat_plane_is_planar_heat_on_each_slice():
    # ψ = z on an anisotropic grid: N = e_z exactly, P = diag(1, 1, 0), so the projected scheme
    # is the 5-point heat on each z-slice with no flux through the slice's edges
    import scipy.sparse as sp

    hx, hy, hz = 0.1, 0.07, 0.05
    nx, ny, nz = 9, 7, 9
    aff = np.diag([hx, hy, hz, 1.0])
    aff[:3, 3] = [0.0, 0.0, -4 * hz]
    z = (np.arange(nz) - 4) * hz
    band = 1.0  # |z| ≤ h = hx: five slices
    inside = np.abs(z) <= band * hx + 1e-12
    psi = np.broadcast_to(np.where(inside, z, np.sign(z) * 2 * hx), (nx, ny, nz)).copy()
    bi = np.flatnonzero(np.broadcast_to(inside, (nx, ny, nz)))
    ls = LevelSet(psi=psi, affine=aff, band=band, band_index=bi)
    assert np.allclose(band_normals(ls), [0, 0, 1], atol=1e-12, rtol=0)
    d = projection_discretization(ls)
    L = sp.diags(1 / d.mass) @ d.stiffness()

    def neumann(m, h):
        D = sp.diags([-np.ones(m - 1), np.ones(m - 1)], [0, 1], shape=(m - 1, m)) / h
        return (D.T @ D).tocsr()

    ns = int(inside.sum())
    # band order is C-order (i, j, k), k fastest: slices interleave
    L2 = (sp.kron(sp.kron(neumann(nx, hx), sp.eye(ny)), sp.eye(ns))
          + sp.kron(sp.kron(sp.eye(nx), neumann(ny, hy)), sp.eye(ns)))
    assert abs(L - L2).max() < 1e-9 * abs(L2).max()
    # and the integrator on both gives the same numbers, slice by slice
    u0 = np.random.default_rng(3).standard_normal(ls.n_band)
    dt = 0.9 / abs(L2).sum(axis=1).max()
    u, _ = integrate(Problem(d, Flow("heat")), u0, TimeSpec(steps=50, dt=dt, integrator="explicit"))
    v, _ = integrate(Problem(linear=-L2.tocsr()), u0, TimeSpec(steps=50, dt=dt, integrator="explicit"))
    assert np.abs(u - v).max() < 1e-12
    # no flux between slices: each slice's mean is conserved on its own
    assert np.abs(u.reshape(nx * ny, ns).mean(axis=0) - u0.reshape(nx * ny, ns).mean(axis=0)).max() < 1e-12


# -- the integrator's contract ------------------------------------------------------------------


def test_cpm_chebyshev_heat_is_second_order_and_matches_explicit(spheres, surface_points):
    # one Chebyshev series of the stabilized operator, then one extension (measured 4.9e-4, 2.2e-4,
    # 1.2e-4 at 32³, 48³, 64³ in 48, 71, 93 products; explicit SSP-RK2 3.8e-4, 1.6e-4, 9.3e-5 in
    # 51, 114, 202 steps)
    errs, terms = [], []
    for n in (32, 48, 64):
        ls = spheres[n]
        cp = exact_cp(ls)
        problem, project = cpm_problem(ls, Flow("heat"), cp=cp, reach=1)
        u0 = project(sphere_field(cp))
        u, info = integrate(problem, u0, TimeSpec(time=T), project=project)
        assert info["integrator"] == "chebyshev"
        ue, inf_e = integrate(problem, u0, TimeSpec(time=T, integrator="explicit"), project=project)
        errs.append(surface_error(ls, u, surface_points))
        terms.append((info["chebyshev_terms"], inf_e["steps"]))
        assert errs[-1] < 1.6 * surface_error(ls, ue, surface_points)
    assert terms[2][0] < 0.6 * terms[2][1]  # the gain grows like h: 54/51, 77/114, 101/202
    assert errs[0] < 6e-4 and errs[2] < 1.5e-4
    assert errs[0] / errs[2] > 3.0  # second order: (64/32)² = 4


def test_cpm_chebyshev_needs_heat_and_auto_picks_a_stepper_otherwise():
    ls = small_sphere()
    cp = exact_cp(ls)
    problem, project = cpm_problem(ls, Flow("tv", epsilon=0.5), cp=cp)
    with pytest.raises(UsageError):
        integrate(problem, sphere_field(cp), TimeSpec(time=0.01, integrator="chebyshev"), project=project)
    _, info = integrate(problem, sphere_field(cp), TimeSpec(time=0.001), project=project)
    assert info["integrator"] == "explicit"
    # an oblique grid has no 7-point Laplacian: heat falls back to time stepping
    A = np.array([[1, 0.25, 0], [0, 1, -0.15], [0, 0, 1]]) * (3.6 / 28)
    ob = sphere_levelset(28, 5.5, A, extent=1.8)
    problem, project = cpm_problem(ob, Flow("heat"), cp=exact_cp(ob))
    assert problem.chebyshev_form() is None
    _, info = integrate(problem, sphere_field(exact_cp(ob)), TimeSpec(time=0.001), project=project)
    assert info["integrator"] == "explicit"


def test_projection_heat_conserves_weighted_mean_and_clamps():
    ls = small_sphere()
    d = projection_discretization(ls)
    rng = np.random.default_rng(4)
    u0 = rng.standard_normal(ls.n_band) + 2.0
    for sch in ("explicit", "semi-implicit"):
        u, _ = integrate(Problem(d, Flow("heat")), u0, TimeSpec(time=0.01, integrator=sch))
        assert abs(d.mass @ u - d.mass @ u0) < 1e-10 * d.mass.sum()
    u, info = integrate(Problem(d, Flow("tv", epsilon=0.5)), u0,
                        TimeSpec(steps=10, dt=Problem(d, Flow("tv", epsilon=0.5)).dt_stable(), integrator="explicit",
                                 clamp=True))
    assert info["clamp"] and u.min() >= u0.min() - 1e-12 and u.max() <= u0.max() + 1e-12


def test_explicit_cpm_is_stable_on_noise():
    ls = small_sphere()
    problem, project = cpm_problem(ls, Flow("heat"), cp=exact_cp(ls))
    u0 = project(np.random.default_rng(5).standard_normal(ls.n_band))
    u, info = integrate(problem, u0, TimeSpec(steps=400, dt=problem.dt_stable(), integrator="explicit"),
                        project=project)
    assert np.abs(u).max() < 0.05 * np.abs(u0).max()


def test_flat_discretization_is_the_7_point_laplacian(spheres):
    ls = spheres[32]
    d = flat_discretization(ls)
    h3 = ls.h**3
    assert np.allclose(d.mass, h3) and np.allclose(d.weights, h3)
    L = (d.stiffness() / h3).tocsr()
    L.sum_duplicates()
    L.eliminate_zeros()  # GᵀG couples a voxel's +x and +y neighbours with weight exactly 0
    rows = np.flatnonzero(np.diff(L.indptr) == 7)  # voxels with all six neighbours in the band
    assert 0.5 * ls.n_band < rows.size < ls.n_band  # the band's edge has fewer
    assert np.allclose(L.diagonal()[rows], 6 / ls.h**2)
    sub = L[rows]
    assert np.allclose(np.sort(sub.data.reshape(-1, 7), axis=1)[:, :6], -1 / ls.h**2)
    assert np.abs(np.asarray(L.sum(axis=1)).ravel()).max() < 1e-8 / ls.h**2


def test_bad_inputs():
    ls = small_sphere()
    with pytest.raises(UsageError):
        closest_points(ls, vertices=np.zeros((3, 3)))
    with pytest.raises(DataError, match="closest triangles"):
        closest_points(ls, vertices=np.zeros((3, 3)), faces=np.array([[0, 1, 2]]))
    with pytest.raises(UsageError):
        interpolation_matrix(ls, np.zeros((1, 3)), order=2)
    with pytest.raises(DataError):
        extension_matrix(ls, np.zeros((3, 3)))
    with pytest.raises(DataError):
        projection_discretization(ls, normals=np.zeros((2, 3)))
    with pytest.raises(DataError, match="outside the band"):
        interpolation_matrix(ls, np.array([[0.0, 0.0, 0.0]]))  # the centre: far from the band
    with pytest.raises(DataError, match="outside the grid"):
        interpolation_matrix(ls, np.array([[1.79, 0.0, 0.0]]))
    clipped = sphere_levelset(20, band=5.0)  # band to radius 1.65, box to 1.3
    with pytest.raises(DataError, match="grid box clips the band"):
        cpm_problem(clipped, cp=exact_cp(clipped))


def test_closest_points_from_the_mesh():
    # a plane z = 0 meshed by two triangles over the grid; each band voxel's record is its
    # vertical foot point, so the exact closest points are (x, y, 0)
    h = 0.1
    n = 11
    aff = np.diag([h, h, h, 1.0])
    aff[:3, 3] = [0.0, 0.0, -5 * h]
    z = (np.arange(n) - 5) * h
    inside = np.abs(z) <= 2 * h + 1e-12
    psi = np.broadcast_to(np.where(inside, z, np.sign(z) * 3 * h), (n, n, n)).copy()
    ls = LevelSet(psi=psi, affine=aff, band=2.0, band_index=np.flatnonzero(np.broadcast_to(inside, (n, n, n))))
    V = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2], [0, 2, 3]])
    X = ls.band_points()
    x, y = X[:, 0], X[:, 1]
    upper = y > x  # triangle (0, 2, 3)
    bary = np.where(upper[:, None], np.c_[1 - y, x, y - x], np.c_[1 - x, x - y, y])
    ls.closest_face, ls.closest_bary = upper.astype(np.int64), bary
    cp = closest_points(ls, V, F)
    assert np.abs(cp - np.c_[x, y, np.zeros_like(x)]).max() < 1e-14
    # and from ψ (exactly linear here) the same points
    assert np.abs(closest_points(ls) - cp).max() < 1e-14
