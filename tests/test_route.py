"""The route a smoothing run takes: integrators stable on the operator actually built, series that fall
back instead of failing, runs that cannot end refused up front, auto choosing among the routes that
accept the mesh, duplicated vertices merged, ``--backend both`` on auto's explicit route, the band
widened where the read-back needs it."""

import math
import os
import sys

import numpy as np
import pytest
from click.testing import CliRunner

import meshlevel.implicit.closest_point as cpm
import meshlevel.integrate as integrate_module
from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_surface
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.smooth import smooth_surface
from meshlevel.smooth_levelset import smooth_levelset
from meshlevel_cli.main import main

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
from bench_operators import split_near_edge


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
    (["--time", "1e300"], "--time 1e+300"),                       # the series would need 1e151 terms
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


@pytest.mark.parametrize("integrator", ["explicit", "semi-implicit"])
def test_a_step_count_given_beyond_the_cap_is_refused_as_the_request_is_read(tmp_path, integrator):
    """A step count the user fixes is refused by the TimeSpec itself (before the mesh is read), with
    the cap; counts the integrator derives are refused by its estimate (above)."""
    V, F = icosphere(2)
    p = tmp_path / "s.ply"
    write_surface(Surface(V, F, {"u": V[:, 0].copy()}), str(p))
    r = run_cli("smooth", p, tmp_path / "o.ply", "--field", "u", "--steps", "1000000000", "--time", "1",
                "--integrator", integrator)
    lines = error_lines(r)
    assert r.exit_code == 2 and lines == ["meshlevel: error: --steps 1000000000 is more than the 10000000 steps "
                                          "one run may take (each step passes over every node): use fewer, larger "
                                          "steps"], lines
    assert sorted(os.listdir(tmp_path)) == ["s.ply"]


# --------------------------------------------------------------------------- auto among the routes that accept

def airplane(seed: int = 0):
    """An open, irregular shell (obtuse triangles: 18 % non-Delaunay edges) with a fin on one inner edge:
    three triangles share that edge (one non-manifold edge)."""
    from helpers import random_mesh

    from meshlevel.geometry.edges import edges_unique

    V, F = random_mesh(seed, 12)
    e, fe = edges_unique(F, len(V))
    inner = np.flatnonzero(np.bincount(fe.ravel(), minlength=len(e)) == 2)
    a, b = e[inner[len(inner) // 2]]
    V = np.vstack([V, 0.5 * (V[a] + V[b]) + [0.0, 0.0, 0.15]])
    F = np.vstack([F, [[a, b, len(V) - 1]]])
    return V, F, np.random.default_rng(seed).standard_normal(len(V))


def test_auto_smooths_a_nonmanifold_open_shell_instead_of_refusing(tmp_path):
    """Auto takes the intrinsic-Delaunay Laplacian (which accepts non-manifold edges) for heat, with or
    without --allow-nonmanifold, never the cotangent operator and its negative weights; the cotangent
    operator, asked for, refuses it naming the flag as the command line spells it."""
    import json

    from meshlevel.backend_choice import choose_route, mesh_quality

    V, F, u = airplane()
    q = mesh_quality(V, F)
    assert q["nonmanifold_edges"] == 1 and q["boundary_edges"] > 0 and q["nondelaunay_fraction"] > 0.1
    p = tmp_path / "plane.ply"
    write_surface(Surface(V, F, {"u": u}), str(p))
    for extra in ([], ["--allow-nonmanifold"]):
        rep = tmp_path / "r.json"
        r = run_cli("smooth", p, tmp_path / "o.ply", "--field", "u", "--time", "0.001", "--report", rep, *extra)
        assert r.exit_code == 0, r.output
        got = json.loads(rep.read_text())
        assert (got["backend"], got["operator"]) == ("explicit", "intrinsic-delaunay"), extra
        chk = got["fields"]["u"]["result_check"]
        assert chk["monotone"] and chk["range_excess"] == 0.0 and chk["mass_change"] < 1e-12
        os.remove(tmp_path / "o.ply")
    before = sorted(os.listdir(tmp_path))
    r = run_cli("smooth", p, tmp_path / "o.ply", "--field", "u", "--time", "0.001", "--backend", "explicit")
    lines = error_lines(r)
    assert r.exit_code == 1 and len(lines) == 1, r.output
    assert "(--allow-nonmanifold)" in lines[0] and "allow_nonmanifold" not in lines[0]
    assert "--operator intrinsic-delaunay" in lines[0] and "--backend implicit" in lines[0]
    assert sorted(os.listdir(tmp_path)) == before
    # the nonlinear flows: the level set, or the cotangent operator when the user allows the mesh
    assert choose_route(q, linear=False)[:2] == ("implicit", None)
    assert choose_route(q, allow_nonmanifold=True, linear=False)[:2] == ("explicit", "cotan")


# --------------------------------------------------------------------------- duplicated vertices

def globe(n_lon: int = 36, n_lat: int = 18):
    """A UV sphere as many tools export it: each pole is n_lon duplicated vertices, the seam longitude is
    there twice (coordinates from cos/sin: the copies differ by round-off), the pole quads degenerate."""
    lon = np.linspace(0, 2 * np.pi, n_lon + 1)
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    LA, LO = np.meshgrid(lat, lon, indexing="ij")
    V = np.stack([np.cos(LA) * np.cos(LO), np.cos(LA) * np.sin(LO), np.sin(LA)], -1).reshape(-1, 3)
    idx = np.arange(V.shape[0]).reshape(n_lat + 1, n_lon + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, 1:], idx[1:, :-1]
    F = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)])
    return V, F


def test_duplicated_poles_and_seam_are_merged_before_either_backend():
    """The globe's field peaks at the north pole (8.91e9). Merged, both backends stay within the input's
    range at every one of the input's vertices (the copies of a pole carry one value), agree with each
    other, and the topology warning is gone (χ = 2 before and after: the crack was the mesh's)."""
    from meshlevel.chain import smooth_surface_implicit

    V, F = globe()
    u = 8.91e9 * (0.5 + 0.5 * V[:, 2]) ** 3
    s = Surface(V, F, {"u": u})
    exp, rep_e = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.01))
    imp, rep_i = smooth_surface_implicit(s, ["u"], Flow("heat"), TimeSpec(time=0.01), GridSpec(resolution=48))
    north = np.flatnonzero(V[:, 2] > 1 - 1e-12)
    assert north.size == 37
    for out, rep in ((exp, rep_e), (imp, rep_i)):
        x = out.fields["u"]
        assert x.shape == u.shape and u.min() <= x.min() and x.max() <= u.max()
        assert np.ptp(x[north]) == 0.0
        assert any(w.startswith("merged 89 duplicated vertices into 19") for w in rep["warnings"])
    assert not any("topology changed" in w for w in rep_i["warnings"])
    topo = rep_i["transfer"]["topology"]
    assert topo["before"]["euler_characteristic"] == topo["after"]["euler_characteristic"] == 2
    d = np.abs(imp.fields["u"] - exp.fields["u"]).max() / np.ptp(u)
    print(f"\nglobe: max {exp.fields['u'].max():.4g} (explicit), {imp.fields['u'].max():.4g} (implicit) "
          f"of {u.max():.4g}; they differ by {100 * d:.3g}% of the range")
    assert d < 0.02


# --------------------------------------------------------------------------- both = auto's explicit route

def test_both_runs_the_operator_auto_picks(tmp_path):
    """On a non-Delaunay sphere auto takes the intrinsic-Delaunay operator; --backend both's explicit side
    (the file it writes) is that same result, and the report names the operator and why."""
    import json

    from meshlevel.backend_choice import choose_route, mesh_quality
    from meshlevel.io import read_surface

    rng = np.random.default_rng(0)
    V, F = icosphere(3)
    V = V + 0.06 * rng.uniform(-1, 1, V.shape)
    V /= np.linalg.norm(V, axis=1)[:, None]
    assert choose_route(mesh_quality(V, F))[:2] == ("explicit", "intrinsic-delaunay")
    p = tmp_path / "s.ply"
    write_surface(Surface(V, F, {"u": rng.standard_normal(len(V))}), str(p))
    outs = {}
    for backend in ("auto", "both"):
        o, rep = tmp_path / f"{backend}.ply", tmp_path / f"{backend}.json"
        args = ["--resolution", "32"] if backend == "both" else []
        r = run_cli("smooth", p, o, "--field", "u", "--time", "0.01", "--backend", backend, "--report", rep, *args)
        assert r.exit_code == 0, r.output
        outs[backend] = (read_surface(str(o)).fields["u"], json.loads(rep.read_text()))
    assert outs["both"][1]["operator"] == "intrinsic-delaunay"
    assert "non-Delaunay" in outs["both"][1]["operator_reason"]
    np.testing.assert_array_equal(outs["both"][0], outs["auto"][0])


# --------------------------------------------------------------------------- the band's read-back

def test_closest_points_off_the_surface_are_replaced_and_the_band_message_is_true():
    """Parts pushed into each other spoil ∇ψ near their crossings: x − ψ∇ψ landed 6 voxels off the surface
    at the right distance, its tricubic stencil left the band of 5 voxels and the run stopped with "the band
    must be at least 4.12 voxels … this one is 5". With the mesh, such points take the mesh's exact closest
    point; without it, the message says what happened."""
    from meshlevel.chain import smooth_surface_implicit
    from meshlevel.implicit.stencil import stencil_error

    V, F, u = interpenetrating_parts(seed=1)
    out, rep = smooth_surface_implicit(Surface(V, F, {"u": u}), ["u"], Flow("heat"), TimeSpec(fwhm=1.0),
                                       GridSpec(resolution=64))
    x = out.fields["u"]
    assert u.min() <= x.min() and x.max() <= u.max()
    assert rep["smoothing"]["closest_points_from_mesh_on_ridges"] > 0
    msg = str(stencil_error(3, 1, 0, 100, 5.0))
    assert "must be at least" not in msg and "lie off the surface" in msg
    assert "must be at least 4.12 voxels" in str(stencil_error(3, 1, 0, 100, 3.0))


def test_smooth_data_takes_the_route_the_command_line_takes():
    """meshlevel.smooth_data's default is auto, as `meshlevel smooth`'s: the intrinsic-Delaunay operator for
    heat on a non-Delaunay sphere."""
    import meshlevel

    rng = np.random.default_rng(0)
    V, F = icosphere(3)
    V = V + 0.06 * rng.uniform(-1, 1, V.shape)
    V /= np.linalg.norm(V, axis=1)[:, None]
    u = rng.standard_normal(len(V))
    ref, _ = smooth_surface(Surface(V, F, {"u": u}), ["u"], Flow("heat"), TimeSpec(time=0.01),
                            operator="intrinsic-delaunay")
    np.testing.assert_array_equal(meshlevel.smooth_data(V, F, u, time=0.01), ref.fields["u"])


@pytest.mark.parametrize("mesh,backend,operator", [
    ("t-junctions", "implicit", None), ("non-delaunay", "explicit", "intrinsic-delaunay"),
    ("point-cloud", "explicit", "point-cloud"),
])
def test_smooth_data_with_its_defaults_gives_the_command_lines_bytes_and_route(tmp_path, mesh, backend, operator):
    """One route for the library and the command: meshlevel.smooth_data(V, F, u) with default arguments
    and `meshlevel smooth MESH OUT.npy --field-file u=u.npy` give the same bytes, and their reports name
    the same backend, operator and reason."""
    import json

    from realworld_meshes import field, non_delaunay

    import meshlevel
    from meshlevel.io import read_surface

    if mesh == "point-cloud":
        V, F = icosphere(3)[0], np.zeros((0, 3), dtype=np.int64)
    elif mesh == "t-junctions":  # a crack the mesh operators cannot see across: hanging vertices
        V, F = split_near_edge(3, hanging=True)
    else:
        V, F = non_delaunay()
    path = tmp_path / "mesh.ply"
    write_surface(Surface(V, F), str(path))
    s = read_surface(str(path))  # the coordinates as the file holds them
    u = field(s.vertices)
    np.save(tmp_path / "u.npy", u)
    r = run_cli("smooth", path, tmp_path / "out.npy", "--field-file", f"u={tmp_path / 'u.npy'}", "--fwhm", "0.3",
                "--report", tmp_path / "r.json", "-q")
    assert r.exit_code == 0, r.output
    got, rep = meshlevel.smooth_data(s.vertices, s.faces, u, fwhm=0.3, return_report=True)
    assert np.load(tmp_path / "out.npy").tobytes() == got.tobytes()
    cli = json.loads((tmp_path / "r.json").read_text())
    route = [(d["backend"], d["operator"], d["backend_reason"]) for d in (cli, rep)]
    print(f"{mesh}: {route[0]}")
    assert route[0] == route[1] and route[0][:2] == (backend, operator)
