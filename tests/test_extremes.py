"""Numeric extremes and degenerate inputs are refused before any work, in one line that names the
user's flag: times, steps, voxel sizes, bands, memory sizes and flow parameters beyond floating
point or beyond what a run can finish; grids too coarse to hold a surface; gradients of meshes
without triangles of positive area; library parameter names spelled as the command's flags."""

import re

import click
import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel.geometry.shapes import icosphere, torus
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_surface
from meshlevel_cli.main import main


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("extremes")
    V, F = icosphere(1)
    fields = {"u": V[:, 2] + 0.1 * V[:, 0], "pa": np.arctan2(V[:, 1], V[:, 0]), "ecc": 1.5 + V[:, 2]}
    write_surface(Surface(V, F, fields), str(d / "s.ply"))
    Vt, Ft = torus(1.0, 0.5, 48, 16)  # its tube as thick as a voxel of 4 across its longest side (3)
    write_surface(Surface(Vt, Ft, {"u": Vt[:, 0].copy()}), str(d / "torus.ply"))
    write_surface(Surface(V, np.zeros((0, 3), np.int64), fields), str(d / "cloud.ply"))
    flat = np.c_[V[:, 0], V[:, 0], V[:, 0]]  # every triangle collapsed onto one line
    write_surface(Surface(flat, F, fields), str(d / "line.ply"))
    r = run("convert", d / "s.ply", d / "s.npz", "--field", "u", "--resolution", 32, "-q")
    assert r.exit_code == 0, r.output
    return d


@pytest.fixture
def no_work(monkeypatch):
    """Any time integration fails the test: a refusal must come before the work."""
    import meshlevel.integrate

    def started(*a, **k):
        raise AssertionError("the work started")

    # resolve_plan, looked up in the module by every integrate() call (integrate itself is imported by name)
    monkeypatch.setattr(meshlevel.integrate, "resolve_plan", started)


def one_line(r, code):
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == code and isinstance(r.exception, SystemExit), r.output
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: ") and "Traceback" not in r.output, r.output
    return lines[0][len("meshlevel: error: "):]


#: Arguments with which each command reaches its float options (the option under test is appended).
BASE = {
    "smooth": ["{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "0.01"],
    "convert": ["{d}/s.ply", "{o}/o.npz", "--field", "u"],
    "convert back": ["{d}/s.npz", "{o}/o.ply"],
    "noise": ["{d}/s.ply", "{o}/o.ply", "--field", "u", "--sigma", "0.1"],
    "render": ["{d}/s.ply", "{d}/s.ply", "{o}/o.gif", "--field", "u", "--size", "64x48"],
    "vfs": ["{d}/s.ply", "{o}/o.npy", "--polar-angle", "pa", "--eccentricity", "ecc", "--time", "0.01"],
}
#: Mesh → level set reads the grid options, level set → mesh --level.
FLOAT_OPTIONS = [(name, max(p.opts, key=len)) for name in BASE for p in main.get_command(None, name.split()[0]).params
                 if isinstance(p, click.Option) and (isinstance(p.type, click.types.FloatParamType)
                                                     or p.name == "max_memory")
                 and (p.name == "level") == (name == "convert back")]


def test_every_float_option_is_covered():
    assert len(FLOAT_OPTIONS) >= 20
    assert {("smooth", "--until-std"), ("convert back", "--level"), ("render", "--fps"), ("smooth", "--max-memory"),
            ("vfs", "--kappa")} <= set(FLOAT_OPTIONS)


@pytest.mark.parametrize("command,flag", FLOAT_OPTIONS, ids=[f"{c} {f}" for c, f in FLOAT_OPTIONS])
def test_non_finite_values_of_every_float_option_are_refused_naming_the_flag(command, flag, files, tmp_path, no_work):
    args = [a.format(d=files, o=tmp_path) for a in BASE[command]]
    if flag in ("--time", "--fwhm") and "--time" in args:
        del args[args.index("--time"):args.index("--time") + 2]
    for value in ("nan", "inf", "-inf"):
        message = one_line(run(command.split()[0], *args, flag, value), 2)
        assert message.startswith(flag + " ") or f"{flag} " in message, message
    assert list(tmp_path.iterdir()) == []


#: (arguments, exit code, words the message must hold)
EXTREMES = [
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--fwhm", "1e300"], 2, ["--fwhm 1e+300", "too large"]),
    (["vfs", "{d}/s.ply", "{o}/o.npy", "--polar-angle", "pa", "--eccentricity", "ecc", "--fwhm", "1e300"], 2,
     ["--fwhm"]),
    (["convert", "{d}/s.ply", "{o}/o.npz", "--voxel-size", "1e-300"], 1, ["GiB", "--voxel-size", "e+900 voxels"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "0.01", "--voxel-size", "1e-300"], 1, ["GiB"]),
    (["convert", "{d}/s.ply", "{o}/o.npz", "--voxel-size", "1e300"], 2, ["--voxel-size 1e+300 is too large"]),
    (["convert", "{d}/s.ply", "{o}/o.npz", "--band", "1e300"], 1, ["GiB", "--band"]),
    (["convert", "{d}/s.ply", "{o}/o.npz", "--resolution", "1000000000000"], 1, ["GiB", "1e+12×1e+12×1e+12"]),
    (["convert", "{d}/s.ply", "{o}/o.npz", "--max-memory", "1e999"], 2, ["--max-memory", "1e999"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "0.01", "--max-memory", "1e999"], 2,
     ["--max-memory"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "0.01", "--beta", "1e300"], 2, ["--beta"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "0.01", "--epsilon", "1e300"], 2, ["--epsilon"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "0.01", "--kappa", "1e-300"], 2, ["--kappa"]),
    (["vfs", "{d}/s.ply", "{o}/o.npy", "--polar-angle", "pa", "--eccentricity", "ecc", "--time", "0.01",
      "--kappa", "1e300"], 2, ["--kappa"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--steps", "1000000000", "--dt", "1e-9"], 2,
     ["--steps 1000000000", "10000000 steps"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "1", "--dt", "1e-12"], 2,
     ["--dt 1e-12", "1e+12 steps"]),
    (["smooth", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--time", "1e300", "--dt", "1e-300"], 2, ["--dt"]),
    (["vfs", "{d}/s.ply", "{o}/o.npy", "--polar-angle", "pa", "--eccentricity", "ecc", "--steps", "100000000",
      "--dt", "1e-9"], 2, ["--steps"]),
    (["render", "{d}/s.ply", "{d}/s.ply", "{o}/o.gif", "--field", "u", "--fps", "1e-300"], 2, ["--fps"]),
    (["render", "{d}/s.ply", "{d}/s.ply", "{o}/o.gif", "--field", "u", "--fps", "1e300"], 2, ["--fps"]),
    (["noise", "{d}/s.ply", "{o}/o.ply", "--field", "u", "--sigma", "0.1", "--seed", "-1"], 2, ["--seed"]),
]


@pytest.mark.parametrize("template,code,words", EXTREMES, ids=[" ".join(t[0:1] + t[-2:]) for t, _, _ in EXTREMES])
def test_numeric_extremes_are_refused_before_work(template, code, words, files, tmp_path, no_work):
    message = one_line(run(*[a.format(d=files, o=tmp_path) for a in template]), code)
    for w in words:
        assert w in message, message
    assert list(tmp_path.iterdir()) == []


def test_the_stated_minimum_resolution_works(files, tmp_path):
    # the minimum puts 4 voxels across the longest side: a sphere, and a torus whose tube is no thinner
    # than such a voxel; thinner parts need a finer grid whatever the minimum
    message = one_line(run("convert", files / "s.ply", tmp_path / "o.npz", "--resolution", 16), 2)
    minimum = int(re.match(r"--resolution must be at least (\d+) with a margin of 7 voxels", message).group(1))
    assert minimum > 16
    for mesh in ("s.ply", "torus.ply"):
        r = run("convert", files / mesh, tmp_path / f"{mesh}.npz", "--resolution", minimum, "-q")
        assert r.exit_code == 0, r.output
        rms = float(re.search(r"round-trip relative RMS ([0-9.]+)%", r.stderr).group(1))
        assert rms < 25.0  # a surface was found and its data carried (coarse: a few voxels across)


@pytest.mark.parametrize("command", [["gradient", "--field", "u"],
                                     ["vfs", "--polar-angle", "pa", "--eccentricity", "ecc"],
                                     ["vfs", "--polar-angle", "pa", "--eccentricity", "ecc", "--time", "0.01"]],
                         ids=["gradient", "vfs", "vfs smoothed"])
@pytest.mark.parametrize("mesh,words", [("cloud.ply", "no triangles (a point cloud)"),
                                        ("line.ply", "degenerate (zero area)")], ids=["point cloud", "degenerate"])
def test_gradients_need_triangles_of_positive_area(command, mesh, words, files, tmp_path, no_work):
    name, *options = command
    message = one_line(run(name, files / mesh, tmp_path / "g.npy", *options), 1)
    assert words in message
    assert list(tmp_path.iterdir()) == []


def test_library_parameters_are_spelled_as_flags(files, tmp_path):
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -1, 0.0], [1, 1, 1.0]])
    F = np.array([[0, 1, 2], [0, 1, 3], [0, 1, 4], [1, 2, 5]])  # edge 0-1 shared by three triangles
    write_surface(Surface(V, F, {"u": V[:, 0].copy()}), str(tmp_path / "fin.ply"))
    message = one_line(run("smooth", tmp_path / "fin.ply", tmp_path / "o.ply", "--field", "u", "--time", "0.01",
                           "--backend", "explicit"), 1)
    assert "(--allow-nonmanifold)" in message and "allow_nonmanifold" not in message
    r = run("smooth", tmp_path / "fin.ply", tmp_path / "o.ply", "--field", "u", "--time", "0.01",
            "--backend", "explicit", "--allow-nonmanifold", "-q")
    assert r.exit_code == 0, r.output
    assert r.stderr.splitlines()[0].endswith("smoothing anyway (non-manifold meshes allowed)")
    assert "allow_nonmanifold" not in r.stderr


def test_parameter_names_of_other_spellings_are_the_flags(files, tmp_path, monkeypatch):
    import meshlevel.snapshots

    monkeypatch.setattr(meshlevel.snapshots, "MAX_FRAMES", 3)
    (tmp_path / "frames").mkdir()
    message = one_line(run("smooth", files / "s.ply", tmp_path / "o.ply", "--field", "u", "--steps", 6, "--dt",
                           0.001, "--snapshot-every", 1, "--snapshot-dir", tmp_path / "frames"), 2)
    assert message == "--snapshot-every gives 7 frames (at most 3): take frames less often"


def test_click_usage_errors_are_one_line(files, tmp_path):
    message = one_line(run("smooth", files / "s.ply", tmp_path / "o.ply", "--order", 0, "--time", 1), 2)
    assert message.startswith("Invalid value for '--order'") and "--help" in message
    message = one_line(run("smooth", files / "s.ply", tmp_path / "o.ply", "--no-such-flag"), 2)
    assert message.startswith("No such option '--no-such-flag'")
    assert list(tmp_path.iterdir()) == []
