"""Heat on the unit sphere against spherical harmonics decaying as e^(−l(l+1)t)."""

import numpy as np
import pytest
from helpers import sphere_exact, sphere_field

from meshlevel.explicit.discretization import mesh_discretization
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.integrate import Problem, integrate
from meshlevel.options import TimeSpec
from meshlevel.smooth import smooth_surface

T = 0.05


def rel_l2(u, ref, M):
    return float(np.sqrt(np.sum(M * (u - ref) ** 2) / np.sum(M * ref**2)))


@pytest.fixture(scope="module")
def meshes():
    return {k: icosphere(k) for k in (3, 4, 5)}


@pytest.mark.parametrize("scheme", ["explicit", "semi-implicit", "auto"])
def test_default_time_is_accurate(meshes, scheme):
    V, F = meshes[5]
    s = Surface(V, F, {"u": sphere_field(V)})
    out, rep = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=T, integrator=scheme))
    M = mesh_discretization(V, F).mass
    err = rel_l2(out.fields["u"], sphere_exact(V, T), M)
    assert err < 1e-3, err  # measured 1.3e-4 (explicit), 1.5e-4 (semi-implicit)
    assert rep["fields"]["u"]["integrator"]["time"] == pytest.approx(T, rel=1e-12)


@pytest.mark.parametrize("scheme", ["explicit", "semi-implicit"])
def test_error_falls_fourfold_per_subdivision(meshes, scheme):
    errs = []
    for k in (3, 4, 5):
        V, F = meshes[k]
        d = mesh_discretization(V, F)
        u, _ = integrate(Problem(d, Flow("heat")), sphere_field(V), TimeSpec(time=T, integrator=scheme))
        errs.append(rel_l2(u, sphere_exact(V, T), d.mass))
    r = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(3.3 < x < 4.8 for x in r), (errs, r)  # measured ≈ 4.1, 4.0


def test_one_backward_euler_step_is_not_accurate(meshes):
    # the reason the default is not a single implicit step
    V, F = meshes[5]
    d = mesh_discretization(V, F)
    u, _ = integrate(Problem(d, Flow("heat")), sphere_field(V),
                     TimeSpec(time=T, steps=1, integrator="semi-implicit", order=1))
    err = rel_l2(u, sphere_exact(V, T), d.mass)
    assert 0.02 < err < 0.06, err


def test_heat_preserves_mass_weighted_mean(meshes):
    V, F = meshes[4]
    d = mesh_discretization(V, F)
    rng = np.random.default_rng(1)
    u0 = rng.standard_normal(len(V)) + 3.0
    for scheme, order in (("explicit", 1), ("explicit", 2), ("semi-implicit", 1), ("semi-implicit", 2)):
        u, _ = integrate(Problem(d, Flow("heat")), u0, TimeSpec(time=0.3, integrator=scheme, order=order))
        m0, m1 = d.mass @ u0 / d.mass.sum(), d.mass @ u / d.mass.sum()
        assert abs(m1 - m0) < 1e-10, (scheme, order, m1 - m0)
        assert u.std() < 0.2 * u0.std()


def test_parametric_operator_heat(meshes):
    V, F = meshes[5]
    s = Surface(V, F, {"u": sphere_field(V)})
    out, _ = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=T), operator="parametric")
    err = rel_l2(out.fields["u"], sphere_exact(V, T), mesh_discretization(V, F).mass)
    assert err < 1e-3, err  # measured 8.5e-5


def test_fwhm_is_heat_time():
    from meshlevel.options import fwhm_to_time

    t = fwhm_to_time(9.4)
    assert abs(4 * np.sqrt(np.log(2) * t) - 9.4) < 1e-12


def test_chebyshev_is_exact_in_time(meshes):
    # against the matrix exponential of the same discretization: only the spatial error remains
    import scipy.sparse as sp
    from scipy.sparse.linalg import expm_multiply

    V, F = meshes[3]
    d = mesh_discretization(V, F)
    rng = np.random.default_rng(2)
    u0 = sphere_field(V) + 0.3 * rng.standard_normal(len(V))  # noise: high modes too
    A = sp.diags(1 / d.mass) @ d.stiffness()
    for t in (1e-4, 0.05, 2.0):
        ref = expm_multiply(-t * A, u0)
        u, info = integrate(Problem(d, Flow("heat")), u0, TimeSpec(time=t))
        assert info["integrator"] == "chebyshev"
        assert np.abs(u - ref).max() < 1e-9 * np.abs(u0).max(), t


def test_a_float32_result_sums_the_series_to_float32_rounding(meshes):
    # precision "float32": the series stops at 2^-24 (fewer terms); against the exact solution of the same
    # discretization (the dense generalized eigenproblem K φ = λ M φ) the result moves by at most 2^-24 of the
    # data in the mass-weighted norm, which is what the float32 rounding of the stored result adds anyway; the
    # error against the spherical harmonics' exact decay is the float64 run's to 1e-7 of the data
    import scipy.linalg as la

    from meshlevel.integrate import CHEBYSHEV_TOL, FLOAT32_TOL

    V, F = meshes[3]
    d = mesh_discretization(V, F)
    rng = np.random.default_rng(5)
    u0 = (sphere_field(V) + 0.3 * rng.standard_normal(len(V))).astype(np.float32).astype(np.float64)
    K = d.stiffness().toarray()
    lam, phi = la.eigh(K, np.diag(d.mass))
    norm = np.sqrt(np.sum(d.mass * u0 ** 2))
    for t in (1e-4, 0.05, 2.0):
        ref = phi @ (np.exp(-lam * t) * (phi.T @ (d.mass * u0)))
        u32, i32 = integrate(Problem(d, Flow("heat")), u0, TimeSpec(time=t, precision="float32"))
        u64, i64 = integrate(Problem(d, Flow("heat")), u0, TimeSpec(time=t))
        assert (i32["tolerance"], i64["tolerance"]) == (FLOAT32_TOL, CHEBYSHEV_TOL)
        assert i32["chebyshev_terms"] < i64["chebyshev_terms"], t
        err32 = np.sqrt(np.sum(d.mass * (u32 - ref) ** 2)) / norm
        err64 = np.sqrt(np.sum(d.mass * (u64 - ref) ** 2)) / norm
        print(f"\nt = {t:g}: {i32['chebyshev_terms']} terms, error {err32:.2e} (float64: "
              f"{i64['chebyshev_terms']} terms, {err64:.2e})")
        assert err32 <= FLOAT32_TOL + 1e-12 and err64 <= 1e-10, (t, err32, err64)
    t = T
    s32 = integrate(Problem(d, Flow("heat")), sphere_field(V), TimeSpec(time=t, precision="float32"))[0]
    s64 = integrate(Problem(d, Flow("heat")), sphere_field(V), TimeSpec(time=t))[0]
    exact = sphere_exact(V, t)
    scale = np.sqrt(np.sum(d.mass * exact ** 2))
    e32, e64 = (np.sqrt(np.sum(d.mass * (s - exact) ** 2)) / scale for s in (s32, s64))
    assert abs(e32 - e64) <= 1e-7 and e64 < 1e-2, (e32, e64)


def test_float32_data_given_to_smooth_data_are_smoothed_to_float32_precision(meshes):
    # the API's float32 data take the float32 series (as the CLI does for a GIfTI output): within 2^-24 of
    # the float64 series' result, relative to the data, and not identical to it
    import meshlevel
    from meshlevel.integrate import FLOAT32_TOL

    V, F = meshes[3]
    u = (sphere_field(V) + 0.3 * np.random.default_rng(6).standard_normal(len(V))).astype(np.float32)
    a = meshlevel.smooth_data(V, F, u, time=0.05, backend="explicit")
    b = meshlevel.smooth_data(V, F, u.astype(np.float64), time=0.05, backend="explicit")
    assert a.dtype == np.float64 and not np.array_equal(a, b)
    assert np.abs(a - b).max() <= 4 * FLOAT32_TOL * np.abs(b).max()
