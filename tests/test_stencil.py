"""Matrix-free CPM operators (meshlevel.implicit.stencil) against their sparse-matrix definitions.

The C kernels and the numpy fallbacks must give the same numbers as the CSR
extension matrix and −K/M of the flat discretization.
"""

import numpy as np
import pytest

from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.errors import DataError
from meshlevel.flows import Flow
from meshlevel.geometry.grid import grid_for_mesh
from meshlevel.geometry.levelset import LevelSet
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.implicit import stencil
from meshlevel.implicit.closest_point import closest_points, cpm_problem, extension_matrix
from meshlevel.implicit.stencil import Laplacian7, TricubicExtension
from meshlevel.options import GridSpec, TimeSpec


@pytest.fixture(scope="module")
def sphere_ls():
    V, F = icosphere(3)
    s = Surface(V, F, {"u": V[:, 2].copy()})
    ls, _ = mesh_to_levelset(s, ["u"], GridSpec(like=grid_for_mesh(V, F, resolution=40, band=5), band=5))
    return ls


@pytest.fixture(params=[pytest.param("kernel", marks=pytest.mark.needs_kernels), "numpy"])
def mode(request, monkeypatch):
    if request.param == "numpy":
        monkeypatch.setattr(stencil, "KERNELS", False)
    return request.param


def test_extension_equals_csr(sphere_ls, mode):
    ls = sphere_ls
    cp = closest_points(ls)
    E = extension_matrix(ls, cp)
    T = TricubicExtension(ls, cp)
    rng = np.random.default_rng(1)
    for U in (rng.standard_normal(ls.n_band), rng.standard_normal((ls.n_band, 3))):
        ref = E @ U
        assert np.abs(T @ U - ref).max() <= 1e-13 * np.abs(ref).max()
    # rows reproduce constants and linear functions exactly (tricubic Lagrange)
    X = ls.band_points()
    lin = X @ np.array([0.3, -1.2, 0.7]) + 2.0
    assert np.abs(T @ lin - (cp @ np.array([0.3, -1.2, 0.7]) + 2.0)).max() < 1e-12
    assert T.used().sum() == np.unique(E.indices).size


def test_laplacian_equals_flat_operator(sphere_ls, mode):
    ls = sphere_ls
    problem, _ = cpm_problem(ls, Flow("heat"), reach=0)
    L = Laplacian7.of(ls)
    assert L is not None
    K = problem.disc.stiffness()
    M = problem.disc.mass
    U = np.random.default_rng(2).standard_normal((ls.n_band, 2))
    ref = -(K @ U) / M[:, None]
    assert np.abs(L @ U - ref).max() <= 1e-10 * np.abs(ref).max()
    assert np.allclose(L @ np.ones(ls.n_band), 0.0, atol=1e-9)
    # the Gershgorin bound is the flat one, 12/h², and bounds the bound of K/M
    assert L.lambda_max_bound() == pytest.approx(12.0 / ls.h**2, rel=1e-12)
    assert L.lambda_max_bound() >= problem.disc.lambda_max_bound(K) * (1 - 1e-12)


def test_oblique_grid_has_no_7_point_laplacian(sphere_ls):
    ls = sphere_ls
    A = ls.affine.copy()
    A[0, 1] = 0.3 * A[0, 0]
    sheared = LevelSet(ls.psi, A, ls.band, ls.band_index, dict(ls.fields), dict(ls.kinds))
    assert Laplacian7.of(sheared) is None


def test_stencil_outside_band_is_refused(sphere_ls):
    ls = sphere_ls
    far = ls.band_points()[:5] + 20 * ls.h  # well off the surface: stencils leave the band
    with pytest.raises(DataError, match="outside the (band|grid)"):
        TricubicExtension(ls, far)


@pytest.mark.needs_kernels
def test_fused_chebyshev_equals_numpy_series(sphere_ls, monkeypatch):
    from meshlevel.integrate import integrate

    ls = sphere_ls
    cp = closest_points(ls)
    U0 = np.stack([ls.band_points()[:, 2], np.sin(3 * ls.band_points()[:, 0])], axis=1)
    out = {}
    for mode in ("kernel", "numpy"):
        if mode == "numpy":
            monkeypatch.setattr(stencil, "KERNELS", False)
        problem, project = cpm_problem(ls, Flow("heat"), cp=cp, reach=1)
        B, _ = problem.chebyshev_form()
        assert hasattr(B, "recurrence") == (mode == "kernel")
        out[mode], info = integrate(problem, project(U0), TimeSpec(time=0.05), project=project)
        assert info["integrator"] == "chebyshev" and info["tolerance"] == 1e-6
    assert np.abs(out["kernel"] - out["numpy"]).max() < 1e-12 * np.abs(out["numpy"]).max()


@pytest.mark.needs_kernels
def test_band_normals_kernel_equals_numpy(monkeypatch):
    import sys

    sys.path.insert(0, str(__import__("pathlib").Path(__file__).parent))
    from test_implicit import sphere_levelset

    from meshlevel.implicit import band

    for width in (5.0, 0.6):  # 0.6: a band one voxel thin, where neither neighbour is a band voxel
        ls = sphere_levelset(40, band=width)
        fast = band._band_normals(ls)
        monkeypatch.setattr(stencil, "KERNELS", False)
        slow = band._band_normals(ls)
        monkeypatch.setattr(stencil, "KERNELS", True)
        assert np.abs(fast - slow).max() <= 1e-14 * np.abs(slow).max()  # FMAs may round differently


@pytest.mark.needs_kernels
@pytest.mark.parametrize("flow", [Flow("tv", epsilon=0.05), Flow("perona-malik", kappa=0.7),
                                  Flow("perona-malik", kappa=0.7, pm_kind="rational"), Flow("beltrami", beta=0.3)])
def test_flat_flow_kernel_equals_flat_discretization(sphere_ls, flow):
    """The closest-point rhs of scalar nonlinear flows from the neighbour table equals Problem.rhs on
    flat_discretization, on the axis-aligned grid and on a rotated orthogonal anisotropic one."""
    from meshlevel.integrate import Problem

    rng = np.random.default_rng(8)
    R, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    rotated = LevelSet(psi=sphere_ls.psi, affine=sphere_ls.affine.copy(), band=sphere_ls.band,
                       band_index=sphere_ls.band_index, fields=dict(sphere_ls.fields))
    rotated.affine[:3, :3] = R @ np.diag([1.0, 1.3, 0.8]) * sphere_ls.h
    for ls in (sphere_ls, rotated):
        problem, _ = cpm_problem(ls, flow, reach=0)
        assert problem.laplacian is not None  # orthogonal axes: the kernel applies
        U = rng.standard_normal((ls.n_band, 1))
        got = problem.rhs(U)
        ref = Problem.rhs(problem, U)  # the generic path: gradient, flux, divergence on the stencils
        assert got.shape == ref.shape
        assert np.abs(got - ref).max() <= 1e-11 * np.abs(ref).max()
        assert np.abs(problem.rhs(np.full((ls.n_band, 1), 2.5))).max() < 1e-12  # constants are steady
