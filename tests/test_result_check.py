"""Every smoothing result is checked before it is returned: finite, within the input's range (maximum
principle; vectors by their norm, chromaticity on the unit sphere), heat's integral conserved; a
result that fails is an error naming the route, never an output."""

import os

import numpy as np
import pytest
from click.testing import CliRunner

import meshlevel.integrate as integrate_module
from meshlevel.chain import smooth_surface_implicit
from meshlevel.errors import DataError
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import grid, icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_surface
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.result_check import GUARD, ROUNDOFF, ResultError, Route, check_result
from meshlevel.smooth import smooth_surface
from meshlevel_cli.main import main

ROUTE = Route("explicit", "cotan", "explicit", ("--integrator semi-implicit",))


def overlapping_spheres(n: int = 3, k: int = 2, seed: int = 3):
    """n closed icospheres (radius 0.5) pushed into each other along x, one file: the parts interpenetrate."""
    V0, F0 = icosphere(k, radius=0.5)
    V = np.concatenate([V0 + [0.45 * i, 0.1 * (i % 2), 0.0] for i in range(n)])
    F = np.concatenate([F0 + i * len(V0) for i in range(n)])
    u = np.random.default_rng(seed).standard_normal(len(V))
    return V, F, u


def unstable(monkeypatch, factor: float = 3.0):
    """Make every explicit step `factor` times the stable one (an integrator bound that is wrong for
    the operator built: the class of bug the check exists for)."""
    stable = integrate_module.Problem.dt_stable
    monkeypatch.setattr(integrate_module.Problem, "dt_stable", lambda self: factor * stable(self))


def run_cli(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def error_lines(r) -> list[str]:
    err = r.stderr if hasattr(r, "stderr") else r.output
    return [ln for ln in err.strip().splitlines() if ln.strip()]


@pytest.mark.parametrize("backend", ["explicit", "implicit"])
def test_unstable_explicit_run_exits_1_with_one_line_and_no_output(tmp_path, monkeypatch, backend):
    """A run whose explicit step is unstable for the operator it runs on would write values far outside
    the input's range with exit 0; it is refused (exit 1), one line naming the route and what to try,
    and nothing is written."""
    V, F, u = overlapping_spheres()
    mesh = tmp_path / "parts.ply"
    write_surface(Surface(V, F, {"u": u}), str(mesh))
    out = tmp_path / "out.ply"
    unstable(monkeypatch)
    args = ["smooth", mesh, out, "--field", "u", "--fwhm", "1.0", "--integrator", "explicit", "--backend", backend]
    if backend == "implicit":
        args += ["--resolution", "32"]
    before = sorted(os.listdir(tmp_path))
    r = run_cli(*args)
    lines = error_lines(r)
    print(f"\n{backend}: exit {r.exit_code}: {lines[-1] if lines else ''}")
    assert r.exit_code == 1, r.output
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: the smoothed field 'u'"), lines
    scheme = "scheme closest-point" if backend == "implicit" else "operator cotan"
    assert f"backend {backend}, {scheme}, integrator explicit" in lines[0]
    assert "--integrator semi-implicit" in lines[0]
    if backend == "implicit":
        assert "--backend explicit" in lines[0]
    assert sorted(os.listdir(tmp_path)) == before


def test_tolerance_is_round_off_where_the_scheme_has_a_maximum_principle():
    """A monotone scheme (info["monotone"]) is held to ROUNDOFF of the range: 1e-5 of it beyond the
    maximum is refused; a scheme without one gets GUARD ranges: 0.5 passes, 1.5 does not."""
    rng = np.random.default_rng(0)
    u = rng.uniform(-1.0, 3.0, 200)
    R = float(np.ptp(u))
    ok = 0.5 * (u - u.mean()) + u.mean()
    rep = check_result(u, ok, {"monotone": True, "steps": 10}, ROUTE, name="u")
    assert rep["range_excess"] == 0.0 and rep["tolerance"] == pytest.approx(ROUNDOFF, rel=1e-3)
    bump = ok.copy()
    bump[7] = u.max() + 1e-5 * R
    with pytest.raises(ResultError, match=r"leaves the input.s range .* at 1 of 200 vertices: the route \(backend "
                                          r"explicit, operator cotan, integrator explicit\) has a discrete maximum"):
        check_result(u, bump, {"monotone": True}, ROUTE, name="u")
    bump[7] = u.max() + 0.5 * R
    assert check_result(u, bump, {"monotone": False}, ROUTE, name="u")["range_excess"] == pytest.approx(0.5)
    bump[7] = u.min() - (GUARD + 0.5) * R
    with pytest.raises(ResultError, match=r"is unstable on this input \(beyond any overshoot of its scheme\); "
                                          r"try --integrator semi-implicit"):
        check_result(u, bump, {"monotone": False}, ROUTE, name="u")
    bump[7] = np.nan
    with pytest.raises(DataError, match="NaN or inf values at 1 of 200"):
        check_result(u, bump, {"monotone": True}, ROUTE, name="u")


def test_vectors_by_their_norm_and_chromaticity_on_the_unit_sphere():
    rng = np.random.default_rng(1)
    U = rng.standard_normal((100, 3))
    W = np.array([[1.0, 0.0, 0.0], [0.0, 0.5, 0.0]])
    turned = 0.99 * np.sqrt(0.5) * np.array([[1.0, 1.0, 0.0], [-0.5, 0.5, 0.0]])  # both turned by 45 degrees:
    assert turned[:, 1].max() > W[:, 1].max()               # a channel leaves its range, the norms do not
    assert check_result(W, turned, {"monotone": True}, ROUTE, name="v", kind="vector")["range_excess"] == 0.0
    grown = U.copy()
    grown[3] *= np.linalg.norm(U, axis=1).max() / np.linalg.norm(U[3]) * 1.001
    with pytest.raises(ResultError, match="norm of the smoothed field 'v' exceeds"):
        check_result(U, grown, {"monotone": True}, ROUTE, name="v", kind="vector")
    C = U / np.linalg.norm(U, axis=1, keepdims=True)
    assert check_result(C, C, {}, ROUTE, name="rgb", kind="unit")["unit_deviation"] < 1e-12
    with pytest.raises(ResultError, match="off the unit sphere"):
        check_result(C, 1.01 * C, {}, ROUTE, name="rgb", kind="unit")


@pytest.mark.parametrize("closed", [True, False])
def test_heat_conserves_the_integral_and_the_check_reads_it(closed):
    """Heat on the cotangent operator conserves Σ m u (natural boundary: the open grid too), to round-off
    on every integrator; a changed integral is refused."""
    V, F = icosphere(3) if closed else grid(12, 12, spacing=1.0 / 11)
    u = np.sin(5 * V[:, 0]) + V[:, 1] ** 2
    for integrator in ("chebyshev", "explicit", "semi-implicit"):
        _, rep = smooth_surface(Surface(V, F, {"u": u}), ["u"], Flow("heat"),
                                TimeSpec(time=0.01, integrator=integrator))
        chk = rep["fields"]["u"]["result_check"]
        assert chk["mass_change"] < 1e-12, (integrator, chk)
    info = {"monotone": True, "mass": {"before": [1.0], "after": [1.001], "scale": [2.0], "tolerance": 1e-12}}
    with pytest.raises(ResultError, match="heat changed the integral of 'u' from 1 to 1.001"):
        check_result(u, u, info, ROUTE, name="u")


def test_honest_overshoot_of_schemes_without_a_maximum_principle_passes():
    """What the guard is for: the cotangent TV flow on a non-Delaunay grid and the chained closest-point
    heat of a step overshoot honestly (tricubic and negative weights), by well under one range; both
    are reported non-monotone and accepted."""
    rng = np.random.default_rng(0)
    V, F = grid(20, 20, spacing=1.0 / 19, triangulation="symmetric")
    V = V + np.c_[rng.uniform(-0.3, 0.3, (len(V), 2)) / 19, rng.uniform(-0.2, 0.2, len(V))]
    step = (V[:, 0] > np.median(V[:, 0])).astype(float)
    _, rep = smooth_surface(Surface(V, F, {"u": step}), ["u"], Flow("tv"), TimeSpec(time=0.1))
    tv = rep["fields"]["u"]["result_check"]
    Vs, Fs = icosphere(4)
    s_step = (Vs[:, 0] > 0.3).astype(float)
    _, rep = smooth_surface_implicit(Surface(Vs, Fs, {"u": s_step}), ["u"], Flow("heat"), TimeSpec(time=1e-4),
                                     GridSpec(resolution=32))
    cpm = rep["fields"]["u"]["result_check_on_mesh"]
    print(f"\nhonest overshoot: cotan TV on a step {100 * tv['range_excess']:.3g}% of the range, "
          f"chained closest-point heat of a step {100 * cpm['range_excess']:.3g}%")
    assert not tv["monotone"] and 0.05 < tv["range_excess"] < GUARD
    assert not cpm["monotone"] and 0.01 < cpm["range_excess"] < GUARD
