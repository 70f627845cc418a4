"""`smooth --snapshot-every K --snapshot-dir DIR`: numbered frames of the evolution, through the CLI.

Frame k holds the fields after k·K steps (the last after all of them), equal to one run of that many
steps; OUTPUT is the last frame; the report is the smoother's with the whole run's steps and time;
the frames' paths are checked against the command's other paths in time linear in their number.
"""

import json
import os

import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_field, read_surface, write_surface
from meshlevel.options import TimeSpec
from meshlevel.smooth import smooth_surface
from meshlevel_cli.main import main


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture
def sphere(tmp_path):
    V, F = icosphere(2)
    s = Surface(V, F, {"u": V[:, 2] + np.sin(4 * V[:, 0]), "w": V[:, 1].copy()})
    write_surface(s, str(tmp_path / "s.ply"))
    (tmp_path / "frames").mkdir()
    return s


def test_frames_hold_the_evolution(sphere, tmp_path):
    r = run("smooth", tmp_path / "s.ply", tmp_path / "out.ply", "--field", "u", "--steps", 7, "--dt", 0.002,
            "--integrator", "explicit", "--snapshot-every", 3, "--snapshot-dir", tmp_path / "frames",
            "--report", tmp_path / "rep.json")
    assert r.exit_code == 0, r.output
    frames = sorted(os.listdir(tmp_path / "frames"))
    assert frames == [f"frame_{i:04d}.ply" for i in range(4)]
    for k, steps in enumerate([0, 3, 6, 7]):
        one, _ = smooth_surface(sphere, ["u"], Flow("heat"), TimeSpec(steps=steps, dt=0.002, integrator="explicit"))
        frame = read_surface(str(tmp_path / "frames" / frames[k]))
        assert np.abs(frame.fields["u"] - one.fields["u"]).max() < 1e-6
        assert np.array_equal(frame.fields["w"], read_surface(str(tmp_path / "s.ply")).fields["w"])
    last = read_surface(str(tmp_path / "frames" / frames[-1])).fields["u"]
    assert np.array_equal(read_surface(str(tmp_path / "out.ply")).fields["u"], last)
    rep = json.load(open(tmp_path / "rep.json"))
    u = rep["fields"]["u"]
    assert u["integrator"]["steps"] == 7 and u["integrator"]["time"] == pytest.approx(0.014)
    assert u["before"]["std"] == pytest.approx(float(sphere.fields["u"].std()))
    assert u["after"]["std"] == pytest.approx(float(last.std()), rel=1e-6) and u["after"]["std"] < u["before"]["std"]
    assert rep["frames"] == 4 and rep["every"] == 3 and rep["warnings"] == []
    assert "meshlevel: warning" not in r.stderr and "7 steps of dt=0.002 to t=0.014" in r.stderr


def test_frames_of_one_field_as_data_files(sphere, tmp_path):
    r = run("smooth", tmp_path / "s.ply", tmp_path / "u.npy", "--field", "u", "--time", 0.01, "--steps", 4,
            "--integrator", "semi-implicit", "--order", 1, "--snapshot-every", 2, "--snapshot-dir", tmp_path / "frames",
            "-q")
    assert r.exit_code == 0, r.output
    assert sorted(os.listdir(tmp_path / "frames")) == ["frame_0000.npy", "frame_0001.npy", "frame_0002.npy"]
    for k in range(3):
        one, _ = smooth_surface(sphere, ["u"], Flow("heat"),
                                TimeSpec(steps=2 * k, dt=0.0025, integrator="semi-implicit", order=1))
        assert np.abs(read_field(str(tmp_path / "frames" / f"frame_{k:04d}.npy")) - one.fields["u"]).max() < 1e-12
    assert np.array_equal(read_field(str(tmp_path / "u.npy")), read_field(str(tmp_path / "frames" / "frame_0002.npy")))


def test_a_frame_that_is_an_input_is_refused(sphere, tmp_path):
    os.symlink(tmp_path / "s.ply", tmp_path / "frames" / "frame_0001.ply")
    r = run("smooth", tmp_path / "s.ply", tmp_path / "out.ply", "--field", "u", "--steps", 2, "--dt", 0.001,
            "--snapshot-every", 1, "--snapshot-dir", tmp_path / "frames")
    assert r.exit_code == 2
    assert r.stderr.strip().endswith("is the INPUT " + str(tmp_path / "s.ply") + ": inputs are never modified")
    assert os.path.islink(tmp_path / "frames" / "frame_0001.ply") and not os.path.exists(tmp_path / "out.ply")


def test_the_frames_check_is_linear_in_their_number(sphere, tmp_path, monkeypatch):
    calls = [0]
    real = os.path.realpath

    def counted(path, *a, **k):
        calls[0] += 1
        return real(path, *a, **k)

    monkeypatch.setattr(os.path, "realpath", counted)
    n = 150
    r = run("smooth", tmp_path / "s.ply", tmp_path / "u.npy", "--field", "u", "--steps", n, "--dt", 1e-4,
            "--integrator", "semi-implicit", "--snapshot-every", 1, "--snapshot-dir", tmp_path / "frames", "-q")
    assert r.exit_code == 0, r.output
    assert len(os.listdir(tmp_path / "frames")) == n + 1
    assert calls[0] < 4 * (n + 1)  # a few resolutions a frame; the pairwise check makes n²/2 of them


def test_frame_paths_are_refused_before_they_are_listed(tmp_path):
    from meshlevel.errors import ParameterError, UsageError
    from meshlevel.io import OutputPlan
    from meshlevel.snapshots import declare_frames, frame_paths

    with pytest.raises(ParameterError, match=r"^every gives 10000001 frames \(at most 10000\)"):
        frame_paths(str(tmp_path), TimeSpec(steps=10_000_000, dt=1e-9), 1, ".ply")
    paths = frame_paths(str(tmp_path), TimeSpec(steps=5, dt=0.1), 2, ".npy")
    assert [os.path.basename(p) for p in paths] == ["frame_0000.npy", "frame_0001.npy", "frame_0002.npy",
                                                    "frame_0003.npy"]
    plan = OutputPlan()
    plan.read("INPUT", str(tmp_path / "in.ply"))
    plan.write("OUTPUT", str(tmp_path / "frame_0002.npy"))
    with pytest.raises(UsageError, match="frame_0002.npy is the OUTPUT"):
        declare_frames(plan, "frame", paths)


def test_angle_frames_are_angles_and_the_report_is_one_runs(tmp_path):
    from meshlevel.angles import smooth_angles, wrap

    V, F = icosphere(2)
    s = Surface(V, F, {"phase": np.arctan2(V[:, 1], V[:, 0] + 0.3)})
    write_surface(s, str(tmp_path / "s.ply"))
    (tmp_path / "frames").mkdir()
    r = run("smooth", tmp_path / "s.ply", tmp_path / "out.ply", "--angle", "phase", "--steps", 4, "--dt", 0.002,
            "--integrator", "explicit", "--snapshot-every", 2, "--snapshot-dir", tmp_path / "frames",
            "--report", tmp_path / "rep.json", "-q")
    assert r.exit_code == 0, r.output
    one, rep_one = smooth_angles(s, ["phase"], Flow("heat"), TimeSpec(steps=4, dt=0.002, integrator="explicit"))
    last = read_surface(str(tmp_path / "frames" / "frame_0002.ply")).fields["phase"]
    assert np.abs(wrap(last - one.fields["phase"], "radians")).max() < 1e-5
    rep = json.load(open(tmp_path / "rep.json"))
    for key in ("before", "after"):
        assert rep["fields"]["phase"][key]["std"] == pytest.approx(rep_one["fields"]["phase"][key]["std"], rel=1e-9)
    assert rep["angles"]["phase"]["resultant_mean"] == pytest.approx(rep_one["angles"]["phase"]["resultant_mean"],
                                                                     rel=1e-9)
