"""The frames of a time series: heat smooths all of them with one operator, each frame as if alone; the
nonlinear flows give each frame its own conductance unless --coupled asks for one over all frames."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import run

from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_surface

FRAMES = 6


@pytest.fixture(scope="module")
def series(tmp_path_factory):
    d = tmp_path_factory.mktemp("frames")
    V, F = icosphere(3)
    rng = np.random.default_rng(3)
    # frames of different contrast: a shared conductance would let the strong frames steer the weak
    data = rng.normal(size=(len(V), FRAMES)) * np.geomspace(0.05, 5.0, FRAMES) + V[:, [2]]
    mesh = d / "s.ply"
    write_surface(Surface(V, F), str(mesh))
    np.save(d / "bold.npy", data)
    for k in range(FRAMES):
        np.save(d / f"frame{k}.npy", data[:, k])
    return d, mesh, data


@pytest.mark.parametrize("flags", [("--fwhm", "0.3"), ("--flow", "tv", "--time", "0.002"),
                                   ("--beta", "2", "--time", "0.002")], ids=["heat", "tv", "beltrami"])
def test_each_frame_as_if_smoothed_alone(series, flags):
    d, mesh, data = series
    out = d / f"all_{flags[1]}.npy"
    rep = d / f"all_{flags[1]}.json"
    code, err = run("smooth", mesh, out, "--field-file", f"bold={d / 'bold.npy'}", *flags, "--report", rep, "-q")
    assert code == 0, err
    together = np.load(out)
    for k in (0, FRAMES - 1):
        alone_path = d / f"alone{k}_{flags[1]}.npy"
        code, err = run("smooth", mesh, alone_path, "--field-file", f"f={d / f'frame{k}.npy'}", *flags, "-q")
        assert code == 0, err
        alone = np.load(alone_path)
        if flags[0] == "--fwhm":  # one operator for every frame: the series' round-off only
            assert np.abs(together[:, k] - alone).max() <= 1e-6 * np.abs(alone).max()
        else:
            assert np.array_equal(together[:, k], alone)
    r = json.loads(rep.read_text())
    info = r["fields"]["bold"]["integrator"]
    assert info.get("channels") == (None if flags[0] == "--fwhm" else "independent")


def test_coupled_frames_share_one_conductance_and_say_so(series):
    d, mesh, data = series
    outs = {}
    for flag in ("--uncoupled", "--coupled"):
        out, rep = d / f"tv{flag}.npy", d / f"tv{flag}.json"
        code, err = run("smooth", mesh, out, "--field-file", f"bold={d / 'bold.npy'}", "--flow", "tv", "--time",
                        "0.002", flag, "--report", rep, "-q")
        assert code == 0, err
        outs[flag] = np.load(out)
        assert json.loads(rep.read_text())["fields"]["bold"]["integrator"]["channels"] == (
            "coupled" if flag == "--coupled" else "independent")
    weak = 0  # the lowest-contrast frame: under one conductance the strong frames decide its smoothing
    diff = np.abs(outs["--coupled"][:, weak] - outs["--uncoupled"][:, weak]).max() / np.std(data[:, weak])
    print(f"\nTV, weakest frame: coupled vs independent differ by {diff:.3g} of its std")
    assert diff > 0.05


def test_coupling_flags_on_heat_are_usage_errors(series):
    d, mesh, _ = series
    for flag in ("--coupled", "--uncoupled"):
        code, err = run("smooth", mesh, d / "x.npy", "--field-file", f"bold={d / 'bold.npy'}", "--fwhm", "0.3", flag)
        assert code == 2 and "nonlinear flows" in err and not (d / "x.npy").exists()


def test_heat_in_blocks_of_channels_gives_the_whole_series_numbers(monkeypatch):
    # the channels of a linear flow are advanced in blocks (bounded working set): the same numbers
    import meshlevel.fields as S
    from meshlevel.flows import Flow
    from meshlevel.options import TimeSpec
    from meshlevel.smooth import smooth_surface

    V, F = icosphere(3)
    u = np.random.default_rng(4).normal(size=(len(V), 10))
    s = Surface(V, F, {"u": u})
    whole, _ = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.01))
    monkeypatch.setattr(S, "CHANNEL_BLOCK", 3)
    blocks, rep = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.01))
    info = rep["fields"]["u"]["integrator"]
    assert info["channel_blocks"] == 4 and len(info["mass"]["before"]) == 10
    assert np.array_equal(blocks.fields["u"], whole.fields["u"])


def test_heat_series_follows_the_precision_the_output_keeps(series):
    # a GIfTI (float32) output: the series stops at float32's rounding unit, in fewer terms, and the stored
    # values are the float64 series' to within that rounding; a .npy (float64) output keeps 1e-12
    import nibabel as nib

    from meshlevel.integrate import CHEBYSHEV_TOL, FLOAT32_TOL

    d, mesh, data = series
    infos, values = {}, {}
    for name in ("p.func.gii", "p.npy"):
        rep = d / (name + ".json")
        code, err = run("smooth", mesh, d / name, "--field-file", f"bold={d / 'bold.npy'}", "--fwhm", "0.3",
                        "--report", rep, "-q")
        assert code == 0, err
        infos[name] = json.loads(rep.read_text())["fields"]["bold"]["integrator"]
    values["p.npy"] = np.load(d / "p.npy")
    values["p.func.gii"] = np.stack([a.data for a in nib.load(str(d / "p.func.gii")).darrays], 1).astype(np.float64)
    assert infos["p.func.gii"]["tolerance"] == FLOAT32_TOL and infos["p.npy"]["tolerance"] == CHEBYSHEV_TOL
    assert infos["p.func.gii"]["chebyshev_terms"] < infos["p.npy"]["chebyshev_terms"]
    scale = np.abs(values["p.npy"]).max()
    assert np.abs(values["p.func.gii"] - values["p.npy"]).max() <= 3 * FLOAT32_TOL * scale


def test_blocks_kept_in_float32_are_the_float64_result_rounded(monkeypatch):
    # heat on more channels than a block, for a float32 output (TimeSpec precision): the result is held in
    # float32, each value the float64 result of the same series rounded once; with one block it stays float64
    import meshlevel.fields as S
    from meshlevel.flows import Flow
    from meshlevel.options import TimeSpec
    from meshlevel.smooth import smooth_surface

    V, F = icosphere(3)
    u = np.random.default_rng(5).normal(size=(len(V), 10))
    s = Surface(V, F, {"u": u})
    timing = TimeSpec(time=0.01, precision="float32")
    whole, _ = smooth_surface(s, ["u"], Flow("heat"), timing)
    monkeypatch.setattr(S, "CHANNEL_BLOCK", 3)
    blocks, rep = smooth_surface(s, ["u"], Flow("heat"), timing)
    assert whole.fields["u"].dtype == np.float64 and blocks.fields["u"].dtype == np.float32
    assert np.array_equal(blocks.fields["u"], whole.fields["u"].astype(np.float32))
    after = rep["fields"]["u"]["after"]
    assert after["std"] == pytest.approx(float(whole.fields["u"].std()), rel=1e-6)
    assert after["mean"] == pytest.approx(float(whole.fields["u"].mean()), rel=1e-6, abs=1e-9)
