"""The command line: happy paths, reports, and bad inputs."""

import hashlib
import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_field, read_surface, write_surface
from meshlevel_cli.main import main


def run(*args):
    res = CliRunner().invoke(main, [str(a) for a in args])
    return res


def digest(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


@pytest.fixture
def sphere(tmp_path):
    V, F = icosphere(2)
    s = Surface(V, F, {"u": V[:, 2] + 0.1 * np.sin(7 * V[:, 0]), "w": V[:, 0].copy()})
    p = tmp_path / "sphere.ply"
    write_surface(s, str(p))
    return p


def test_version_and_help():
    assert run("--version").exit_code == 0
    assert "0.1.0" in run("--version").output
    for cmd in ([], ["smooth"], ["info"], ["noise"], ["compare"]):
        r = run(*cmd, "--help")
        assert r.exit_code == 0 and "Usage" in r.output


def test_smooth_writes_mesh_and_report(sphere, tmp_path):
    out, rep = tmp_path / "out.vtk", tmp_path / "rep.json"
    before = digest(sphere)
    r = run("smooth", sphere, out, "--field", "u", "--time", "0.05", "--report", rep)
    assert r.exit_code == 0, r.output
    assert digest(sphere) == before
    s = read_surface(str(out))
    assert set(s.fields) >= {"u", "w"}
    assert np.array_equal(s.fields["w"], read_surface(str(sphere)).fields["w"])  # untouched field kept
    d = json.load(open(rep))
    f = d["fields"]["u"]
    assert f["integrator"]["time"] == pytest.approx(0.05)
    assert f["after"]["std"] < f["before"]["std"]
    assert d["inputs"][0]["sha256"] == before
    assert {"numpy", "scipy", "meshlevel"} <= set(d["versions"])
    assert {"read", "write", "wall", "operators"} <= set(d["timings"])


def test_smooth_to_data_file_and_sidecar(sphere, tmp_path):
    side = tmp_path / "thick.npy"
    n = read_surface(str(sphere)).n_vertices
    np.save(side, np.linspace(0, 1, n))
    out = tmp_path / "thick_s.txt"
    r = run("smooth", sphere, out, "--field-file", side, "--fwhm", "0.3")
    assert r.exit_code == 0, r.output
    v = read_field(str(out))
    assert v.shape == (n,) and v.std() < np.linspace(0, 1, n).std()


def test_noise_is_reproducible_and_compare(sphere, tmp_path):
    a, b = tmp_path / "a.ply", tmp_path / "b.ply"
    assert run("noise", sphere, a, "--field", "u", "--sigma", "0.1", "--seed", "3").exit_code == 0
    assert run("noise", sphere, b, "--field", "u", "--sigma", "0.1", "--seed", "3").exit_code == 0
    assert np.array_equal(read_surface(str(a)).fields["u"], read_surface(str(b)).fields["u"])
    r = run("compare", sphere, a, "--field", "u", "--json")
    d = json.loads(r.output)
    assert r.exit_code == 0 and 0.08 < d["rmse"] < 0.12 and d["pearson_r"] > 0.9


def test_info(sphere):
    r = run("info", sphere)
    assert r.exit_code == 0
    assert "Euler characteristic 2" in r.output and "u:" in r.output


def _no_outputs(tmp_path, before):
    return sorted(os.listdir(tmp_path)) == before


@pytest.mark.parametrize(
    "case,code",
    [
        ("missing", 2), ("format", 2), ("field", 2), ("length", 1), ("nan", 1), ("beta", 2), ("time", 2),
        ("dt", 2), ("folder", 2), ("nonmanifold", 1), ("twofields", 2), ("unreached", 1), ("epsilon", 2),
    ],
)
def test_bad_input(sphere, tmp_path, case, code):
    out = tmp_path / "out.ply"
    n = read_surface(str(sphere)).n_vertices
    args = ["smooth", sphere, out, "--field", "u", "--time", "0.01"]
    if case == "missing":
        args[1] = tmp_path / "nope.ply"
    elif case == "format":
        bad = tmp_path / "mesh.xyz"
        bad.write_text("1 2 3\n")
        args[1] = bad
    elif case == "field":
        args[4] = "nope"
    elif case == "length":
        np.save(tmp_path / "short.npy", np.zeros(n - 1))
        args = ["smooth", sphere, out, "--field-file", tmp_path / "short.npy", "--time", "0.01"]
    elif case == "nan":
        v = np.zeros(n)
        v[5] = np.nan
        np.save(tmp_path / "nan.npy", v)
        args = ["smooth", sphere, out, "--field-file", tmp_path / "nan.npy", "--time", "0.01"]
    elif case == "beta":
        args += ["--flow", "beltrami", "--beta", "-1"]
    elif case == "epsilon":
        args += ["--flow", "tv", "--epsilon", "0"]
    elif case == "time":
        args[6] = "-0.5"
    elif case == "dt":
        args = ["smooth", sphere, out, "--field", "u", "--steps", "3", "--dt", "10", "--scheme", "explicit"]
    elif case == "folder":
        args[2] = tmp_path / "no_such_dir" / "out.ply"
    elif case == "nonmanifold":
        V, F = icosphere(1)
        V2 = np.vstack([V, [[3.0, 3.0, 3.0]]])
        F2 = np.vstack([F, [[F[0, 0], F[0, 1], len(V)]]])  # a fin on an existing edge
        p = tmp_path / "fin.ply"
        write_surface(Surface(V2, F2, {"u": V2[:, 0].copy()}), str(p))
        args[1] = p
        args += ["--backend", "explicit"]  # the cotangent operator refuses it; auto takes one that accepts it
    elif case == "twofields":
        args = ["smooth", sphere, tmp_path / "out.npy", "--time", "0.01"]
    elif case == "unreached":
        np.savetxt(tmp_path / "region.txt", np.arange(20), fmt="%d")
        args = ["smooth", sphere, out, "--field", "u", "--until-std", "0", "--region", tmp_path / "region.txt",
                "--time", "1e-4"]
    inputs = [a for a in args if isinstance(a, os.PathLike) and os.path.exists(a)]
    hashes = [digest(p) for p in inputs]
    before = sorted(os.listdir(tmp_path))
    r = run(*args)
    assert r.exit_code == code, (case, r.output)
    err = r.stderr if hasattr(r, "stderr") else r.output
    assert "Traceback" not in r.output
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) >= 1 and ("error" in lines[-1].lower() or "Error" in err), err
    assert _no_outputs(tmp_path, before), os.listdir(tmp_path)
    assert [digest(p) for p in inputs] == hashes


def test_nonmanifold_allowed_and_degenerate_repaired(tmp_path):
    V, F = icosphere(1)
    V2 = np.vstack([V, [[3.0, 3.0, 3.0]], V[0:1] * 1.0])
    F2 = np.vstack([F, [[F[0, 0], F[0, 1], len(V)]], [[0, 1, len(V) + 1]]])  # a fin, and a zero-area sliver
    p = tmp_path / "fin.ply"
    write_surface(Surface(V2, F2, {"u": V2[:, 0].copy()}), str(p))
    r = run("smooth", p, tmp_path / "o.ply", "--time", "0.01", "--allow-nonmanifold", "--backend", "explicit")
    assert r.exit_code == 0, r.output
    assert "non-manifold" in r.stderr and "degenerate" in r.stderr


def test_region_until_std(sphere, tmp_path):
    np.savetxt(tmp_path / "region.txt", np.arange(0, 100), fmt="%d")
    out, rep = tmp_path / "o.ply", tmp_path / "r.json"
    r = run("smooth", sphere, out, "--field", "u", "--until-std", "0.05", "--region", tmp_path / "region.txt",
            "--report", rep)
    assert r.exit_code == 0, r.output
    u = read_surface(str(out)).fields["u"][:100]
    assert u.std() <= 0.05 + 1e-12
    assert json.load(open(rep))["fields"]["u"]["integrator"]["std_end"] <= 0.05
