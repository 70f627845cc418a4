"""Every flag given is used or refused; flow parameters select their flow; time options never crash;
no smoothed field is dropped by a geometry-only OUTPUT."""

import itertools
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_surface, write_field, write_surface
from meshlevel_cli.main import main


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def one_line_error(r, code):
    assert r.exit_code == code, r.output
    assert "Traceback" not in r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: "), r.stderr
    return lines[0]


@pytest.fixture
def sphere(tmp_path):
    V, F = icosphere(2)
    rgb = np.clip(0.5 + 0.4 * V, 0, 1)
    write_surface(Surface(V, F, {"u": V[:, 2] + 0.1 * np.sin(7 * V[:, 0]), "rgb": rgb}, {"rgb": "rgb"}),
                  str(tmp_path / "s.ply"))
    return tmp_path / "s.ply"


def report(tmp_path, *args):
    rep = tmp_path / "rep.json"
    r = run(*args, "--report", rep)
    assert r.exit_code == 0, r.output
    return json.load(open(rep))


@pytest.mark.parametrize("flag,value,flow", [("--beta", "0.1", "beltrami"), ("--epsilon", "0.05", "tv"),
                                             ("--kappa", "2", "perona-malik"),
                                             ("--pm-kind", "rational", "perona-malik")])
def test_a_flow_parameter_alone_selects_its_flow(sphere, tmp_path, flag, value, flow):
    d = report(tmp_path, "smooth", sphere, tmp_path / "o.ply", "--field", "u", "--time", "0.001", flag, value)
    assert d["flow"]["flow"] == flow
    if flag == "--beta":
        assert d["flow"]["beta"] == pytest.approx(0.1)


@pytest.mark.parametrize("args", [["--flow", "tv", "--beta", "0.1"], ["--flow", "heat", "--epsilon", "0.1"],
                                  ["--flow", "beltrami", "--kappa", "1"], ["--beta", "1", "--epsilon", "0.1"],
                                  ["--uncoupled"], ["--coupled"]])
def test_contradicting_flow_parameters_are_usage_errors(sphere, tmp_path, args):
    out = tmp_path / "o.ply"
    msg = one_line_error(run("smooth", sphere, out, "--field", "u", "--time", "0.001", *args), 2)
    assert "--" in msg
    assert not out.exists()


def test_steps_alone_is_one_line(sphere, tmp_path):
    msg = one_line_error(run("smooth", sphere, tmp_path / "o.ply", "--field", "u", "--steps", "5"), 2)
    assert "--steps" in msg and "--dt" in msg


@pytest.mark.parametrize("combo", [c for k in range(5) for c in itertools.combinations(
    [("--time", "0.001"), ("--fwhm", "0.05"), ("--steps", "3"), ("--dt", "0.0002")], k)])
@pytest.mark.parametrize("integrator", ["auto", "explicit", "semi-implicit", "chebyshev"])
def test_every_combination_of_time_options_runs_or_says_one_line(sphere, tmp_path, combo, integrator):
    out = tmp_path / "o.ply"
    args = [a for pair in combo for a in pair]
    r = run("smooth", sphere, out, "--field", "u", "--integrator", integrator, *args)
    if r.exit_code == 0:
        assert out.exists()
    else:
        one_line_error(r, 2)
        assert not out.exists()


@pytest.mark.parametrize("name", ["o.obj", "o.off", "o.stl", "o.surf.gii", "lh.pial"])
def test_geometry_only_output_is_refused_with_a_hint(sphere, tmp_path, name):
    out = tmp_path / name
    msg = one_line_error(run("smooth", sphere, out, "--field", "u", "--time", "0.001"), 2)
    assert "geometry only" in msg and ".ply" in msg and "u" in msg
    assert not out.exists()
    one_line_error(run("noise", sphere, out, "--field", "u", "--sigma", "0.1"), 2)


def test_fields_of_a_level_set_into_geometry_only_mesh(sphere, tmp_path):
    ls = tmp_path / "s.npz"
    assert run("convert", sphere, ls, "--field", "u", "--resolution", "24", "-q").exit_code == 0
    one_line_error(run("convert", ls, tmp_path / "m.obj", "--field", "u"), 2)
    r = run("convert", ls, tmp_path / "m.obj")  # geometry asked for: written, the dropped field named
    assert r.exit_code == 0 and "not written" in r.stderr and (tmp_path / "m.obj").exists()


def test_grid_option_selects_the_implicit_backend(sphere, tmp_path):
    d = report(tmp_path, "smooth", sphere, tmp_path / "o.ply", "--field", "u", "--time", "0.001",
               "--resolution", "24")
    assert d["backend"] == "implicit" and "--resolution" in d["backend_reason"]


@pytest.mark.parametrize("args,where", [
    (["--backend", "explicit", "--voxel-size", "0.1"], "--backend explicit"),
    (["--backend", "explicit", "--scheme", "projection"], "--backend explicit"),
    (["--backend", "implicit", "--mass", "barycentric"], "--backend implicit"),
    (["--resolution", "24", "--operator", "parametric"], "implicit"),
    (["--outside", "zero"], "--surface"),
    (["--integrator", "chebyshev", "--order", "1"], "chebyshev"),
    (["--integrator", "semi-implicit", "--clamp"], "semi-implicit"),
    (["--color-mode", "chromaticity"], "rgb"),
])
def test_flags_that_would_be_ignored_are_refused(sphere, tmp_path, args, where):
    out = tmp_path / "o.ply"
    msg = one_line_error(run("smooth", sphere, out, "--field", "u", "--time", "0.001", *args), 2)
    assert where in msg, msg
    assert not out.exists()


def test_flags_ignored_on_a_level_set_or_by_other_commands(sphere, tmp_path):
    ls = tmp_path / "s.npz"
    assert run("convert", sphere, ls, "--field", "u", "--resolution", "24", "-q").exit_code == 0
    for args in (["--mass", "barycentric"], ["--voxel-size", "0.1"], ["--backend", "explicit"],
                 ["--field-file", "u=" + str(sphere)], ["--allow-nonmanifold"]):
        msg = one_line_error(run("smooth", ls, tmp_path / "o.npz", "--time", "0.001", *args), 2)
        assert "level-set INPUT" in msg or "volume INPUT" in msg, msg
    one_line_error(run("convert", ls, tmp_path / "b.ply", "--onto", sphere, "--level", "0.1"), 2)
    one_line_error(run("convert", ls, tmp_path / "b.ply", "--resolution", "32"), 2)
    one_line_error(run("convert", sphere, tmp_path / "x.npz", "--interp", "cubic"), 2)
    one_line_error(run("info", ls, "--field-file", str(sphere)), 2)
    write_field(np.zeros(162), str(tmp_path / "a.npy"))
    one_line_error(run("compare", sphere, tmp_path / "a.npy", "--field", "u", "--mesh", sphere), 2)


def test_directory_as_input_is_one_line(tmp_path):
    (tmp_path / "d.ply").mkdir()
    r = run("smooth", tmp_path / "d.ply", tmp_path / "o.ply", "--time", "0.1")
    assert r.exit_code in (1, 2) and "Traceback" not in r.output
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr


def test_parameter_errors_name_the_flag(sphere, tmp_path):
    msg = one_line_error(run("smooth", sphere, tmp_path / "o.ply", "--field", "u", "--time", "-1"), 2)
    assert msg.startswith("meshlevel: error: --time ")
    msg = one_line_error(run("smooth", sphere, tmp_path / "o.ply", "--field", "u", "--time", "0.1",
                             "--voxel-size", "-2"), 2)
    assert "--voxel-size" in msg


def test_smoothed_ply_keeps_other_fields(sphere, tmp_path):
    out = tmp_path / "o.ply"
    assert run("smooth", sphere, out, "--field", "u", "--beta", "0.5", "--time", "0.001").exit_code == 0
    s = read_surface(str(out))
    assert set(s.fields) == {"u", "rgb"}
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".meshlevel-tmp-")]
