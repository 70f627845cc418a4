"""fsaverage5 (nilearn's package data, not copied here): real cortex, real sulcal depth."""

import os

import numpy as np
import pytest

from meshlevel.explicit.discretization import mesh_discretization
from meshlevel.flows import Flow
from meshlevel.io import read_field, read_surface
from meshlevel.options import TimeSpec
from meshlevel.smooth import smooth_surface


@pytest.fixture(scope="module")
def pial():
    nilearn = pytest.importorskip("nilearn")
    d = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
    s = read_surface(os.path.join(d, "pial_left.gii.gz"))
    s.add_field("sulc", read_field(os.path.join(d, "sulc_left.gii.gz"), n_vertices=s.n_vertices))
    return s


def test_fsaverage5_heat_schemes_agree_and_conserve(pial):
    M = mesh_discretization(pial.vertices, pial.faces).mass
    u0 = pial.fields["sulc"]
    res = {}
    for scheme in ("chebyshev", "explicit", "semi-implicit"):
        out, rep = smooth_surface(pial, ["sulc"], Flow("heat"), TimeSpec(fwhm=9.4, integrator=scheme))
        u = out.fields["sulc"]
        assert abs(M @ u - M @ u0) < 1e-10 * abs(M @ np.abs(u0))
        res[scheme] = u
    ref = res["chebyshev"]
    for scheme in ("explicit", "semi-implicit"):
        rel = np.linalg.norm(res[scheme] - ref) / np.linalg.norm(ref)
        assert rel < 2e-4, (scheme, rel)  # time discretization only: measured 1e-5
    assert ref.std() < 0.9 * u0.std()


def test_fsaverage5_nonlinear_flows_conserve_and_obey_the_maximum_principle(pial):
    """TV and Perona–Malik are in divergence form with no flux out of a closed surface: the mass-weighted
    mean is kept to rounding (1e-10, as heat above); Beltrami's prefactor ψ = 1/√det G breaks that, so
    only the maximum principle is checked for it."""
    M = mesh_discretization(pial.vertices, pial.faces).mass
    u0 = pial.fields["sulc"]
    for flow in (Flow("beltrami", beta=1.0), Flow("tv", epsilon=0.1), Flow("perona-malik", kappa=0.5)):
        out, rep = smooth_surface(pial, ["sulc"], flow, TimeSpec(time=2.0))
        u = out.fields["sulc"]
        assert np.all(np.isfinite(u))
        # maximum principle (up to time-discretization error)
        assert u.max() <= u0.max() + 1e-6 and u.min() >= u0.min() - 1e-6
        assert u.std() < 0.99 * u0.std(), flow.name  # it smoothed at all
        if flow.name != "beltrami":
            assert abs(M @ u - M @ u0) < 1e-10 * abs(M @ np.abs(u0)), flow.name


def test_fsaverage5_nonlinear_flows_tend_to_heat(pial):
    """Independent answer: with Perona–Malik's K and Beltrami's 1/β far above the gradients, Φ and ψ are 1 to
    O(s²/K²) and O(β² s²) (~1e-6 here), so both flows are the heat flow, which the Chebyshev series computes
    by another route; they must agree to the time-discretization error of the explicit steps (measured for
    heat above: 1e-5; bound 2e-4)."""
    u0 = pial.fields["sulc"]
    heat, _ = smooth_surface(pial, ["sulc"], Flow("heat"), TimeSpec(time=2.0, integrator="chebyshev"))
    ref = heat.fields["sulc"]
    for flow in (Flow("perona-malik", kappa=1e3), Flow("beltrami", beta=1e-3)):
        out, _ = smooth_surface(pial, ["sulc"], flow, TimeSpec(time=2.0))
        rel = np.linalg.norm(out.fields["sulc"] - ref) / np.linalg.norm(ref - u0)
        print(f"\n{flow.name} in its heat limit against Chebyshev heat: relative difference {rel:.2e} of the change")
        assert rel < 2e-4, (flow.name, rel)
