"""The route a smoothing run takes: integrators stable on the operator actually built, series that fall
back instead of failing, runs that cannot end refused up front, auto choosing among the routes that
accept the mesh, duplicated vertices merged, ``--backend both`` on auto's explicit route, the band
widened where the read-back needs it."""

import math
import os

import numpy as np
import pytest
from click.testing import CliRunner

import meshlevel.implicit.closest_point as cpm
import meshlevel.integrate as integrate_module
from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.flows import Flow
from meshlevel.io import write_surface
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.shapes import icosphere
from meshlevel.smooth import smooth_surface
from meshlevel.smooth_levelset import smooth_levelset
from meshlevel.surface import Surface
from meshlevel_cli.main import main


def run_cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def error_lines(r) -> list[str]:
    err = r.stderr if hasattr(r, "stderr") else r.output
    return [ln for ln in err.strip().splitlines() if ln.strip()]


def interpenetrating_parts(seed: int = 4, n: int = 5):
    """n closed icospheres (radii 3–6) pushed into each other, as a scan of several parts comes: one file."""
    rng = np.random.default_rng(seed)
    Vs, Fs, off = [], [], 0
    for _ in range(n):
        V0, F0 = icosphere(1, radius=rng.uniform(3, 6))
        Vs.append(V0 + rng.uniform(-6, 6, 3))
        Fs.append(F0 + off)
        off += len(V0)
    V, F = np.concatenate(Vs), np.concatenate(Fs)
    return V, F, rng.standard_normal(len(V))


@pytest.fixture(scope="module")
def parts_levelset():
    V, F, u = interpenetrating_parts()
    ls, _ = mesh_to_levelset(Surface(V, F, {"u": u}), ["u"], GridSpec(resolution=56))
    return ls, V, F


# --------------------------------------------------------------------------- stable on the operator built

@pytest.mark.parametrize("integrator,fwhm", [("explicit", 4.5), ("auto", 9.0)])
def test_closest_point_integrators_stay_in_range_on_sheet_cut_parts(parts_levelset, integrator, fwhm):
    """Closed parts pushed into each other: the band is cut between sheets and the interpolation rows
    next to the cuts are patched. Explicit steps at the stable step (the bound) and the one-series heat
    (auto) stay within the data's range and agree; with the renormalised tricubic patch the extension
    amplified (explicit steps left the range, the series diverged)."""
    ls, V, F = parts_levelset
    u = ls.fields["u"]
    out, rep = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(fwhm=fwhm, integrator=integrator), vertices=V,
                               faces=F)
    info = rep["fields"]["u"]["integrator"]
    x = out.fields["u"]
    print(f"\n{integrator}: {info['integrator']}, {info['steps']} steps, {rep['stencil_edges_cut_between_sheets']} "
          f"edges cut; band data [{u.min():.3f}, {u.max():.3f}] -> [{x.min():.4f}, {x.max():.4f}]")
    assert rep["stencil_edges_cut_between_sheets"] > 1000
    assert info["integrator"] == ("explicit" if integrator == "explicit" else "chebyshev")
    if integrator == "explicit":
        assert info["dt"] <= info["dt_stable_explicit"] * (1 + 1e-12) and info["steps"] == math.ceil(
            info["time"] / info["dt_stable_explicit"] - 1e-9)
    assert u.min() < x.min() and x.max() < u.max()
    assert x.std() < 0.5 * u.std()


def test_explicit_mesh_steps_at_the_bound_keep_the_maximum_principle():
    """The cotangent operator's step bound is Gershgorin of the assembled M⁻¹K: at exactly that step
    (dt = the stable step) on a Delaunay sphere, noise stays in its range to round-off and the scheme is
    reported monotone (its Euler stages have non-negative coefficients)."""
    V, F = icosphere(3)
    u = np.random.default_rng(0).standard_normal(len(V))
    s = Surface(V, F, {"u": u})
    _, rep0 = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.01, integrator="explicit"))
    dt = rep0["fields"]["u"]["integrator"]["dt_stable_explicit"]
    out, rep = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(dt=dt, steps=40, integrator="explicit"))
    chk, x = rep["fields"]["u"]["result_check"], out.fields["u"]
    assert chk["monotone"] and chk["range_excess"] == 0.0
    assert u.min() <= x.min() and x.max() <= u.max()
    with pytest.raises(Exception, match="unstable for the explicit integrator"):
        smooth_surface(s, ["u"], Flow("heat"), TimeSpec(dt=1.01 * dt, steps=40, integrator="explicit"))


# --------------------------------------------------------------------------- Chebyshev falls back

def test_a_diverging_chebyshev_series_falls_back_to_semi_implicit_steps(monkeypatch):
    """A series whose spectral bound is too small for the operator diverges; the run falls back by itself
    to the semi-implicit integrator with a warning, and gives what that integrator gives."""
    V, F = icosphere(4)
    u = V[:, 2] + 0.2 * np.random.default_rng(1).standard_normal(len(V))
    ls, _ = mesh_to_levelset(Surface(V, F, {"u": u}), ["u"], GridSpec(resolution=24))
    ref, _ = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(time=0.05, integrator="semi-implicit"), vertices=V,
                             faces=F)
    monkeypatch.setattr(cpm, "CHEBYSHEV_MARGIN", 0.05)   # a bound far below the stabilized operator's spectrum
    out, rep = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(time=0.05), vertices=V, faces=F)
    info = rep["fields"]["u"]["integrator"]
    assert info["integrator"] == "semi-implicit"
    assert any("Chebyshev heat series diverged" in w and "semi-implicit" in w for w in rep["warnings"])
    np.testing.assert_allclose(out.fields["u"], ref.fields["u"], atol=1e-8)


def test_the_mesh_series_falls_back_too(monkeypatch):
    V, F = icosphere(3)
    u = np.random.default_rng(2).standard_normal(len(V))
    s = Surface(V, F, {"u": u})
    ref, _ = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.05, integrator="semi-implicit"))
    bound = integrate_module.Problem.lambda_bound
    monkeypatch.setattr(integrate_module.Problem, "lambda_bound", lambda self: 0.2 * bound(self))
    out, rep = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.05))
    assert rep["fields"]["u"]["integrator"]["integrator"] == "semi-implicit"
    assert any("diverged" in w for w in rep["warnings"])
    np.testing.assert_allclose(out.fields["u"], ref.fields["u"], atol=1e-10)


# --------------------------------------------------------------------------- runs that cannot end

@pytest.mark.parametrize("args,flag", [
    (["--time", "1e300", "--integrator", "explicit"], "--time 1e+300"),
    (["--steps", "1000000000", "--time", "1"], "--steps 1000000000"),
    (["--time", "1e300"], "--time 1e+300"),                       # the series would need 1e151 terms
    (["--steps", "1000000000", "--time", "1", "--integrator", "semi-implicit"], "--steps 1000000000"),
    (["--time", "1e300", "--backend", "implicit", "--resolution", "24", "--integrator", "semi-implicit"],
     "--time 1e+300"),
])
def test_runs_that_cannot_end_are_refused_before_work_with_the_estimate(tmp_path, args, flag):
    V, F = icosphere(2)
    p = tmp_path / "s.ply"
    write_surface(Surface(V, F, {"u": V[:, 0].copy()}), str(p))
    before = sorted(os.listdir(tmp_path))
    r = run_cli("smooth", p, tmp_path / "o.ply", "--field", "u", *args)
    lines = error_lines(r)
    assert r.exit_code == 2, r.output
    assert len(lines) == 1 and lines[0].startswith(f"meshlevel: error: {flag} asks for "), lines
    assert "hours, more than the 2 hours a run may be estimated at" in lines[0]
    assert ("--integrator semi-implicit" in lines[0]) != ("semi-implicit steps" in lines[0])
    assert sorted(os.listdir(tmp_path)) == before
