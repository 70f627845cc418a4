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
