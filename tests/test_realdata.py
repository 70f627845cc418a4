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


def test_fsaverage5_nonlinear_flows_run(pial):
    for flow in (Flow("beltrami", beta=1.0), Flow("tv", epsilon=0.1), Flow("perona-malik", kappa=0.5)):
        out, rep = smooth_surface(pial, ["sulc"], flow, TimeSpec(time=2.0))
        u = out.fields["sulc"]
        assert np.all(np.isfinite(u))
        # maximum principle (up to time-discretization error)
        assert u.max() <= pial.fields["sulc"].max() + 1e-6 and u.min() >= pial.fields["sulc"].min() - 1e-6
