"""The experiments' runner and measures: provenance, the refusal to write committed results from a dirty tree,
quick runs kept apart, the interval rule, the stopping rule solved by bisection, the staircasing measure net
of residual noise, the README's claims generated from the results, and two experiments' numbers that could
fail (estimators on jittered spheres: the cotangent estimator stalls where the parametric fit converges;
heat on a noisy vector field at the rate of the continuous heat kernel).
"""

import json
import math
import os
import re
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.join(os.path.dirname(HERE), "experiments")
sys.path.insert(0, EXP)

import common  # noqa: E402
import metrics  # noqa: E402
import run as experiments_run  # noqa: E402

from meshlevel.geometry.shapes import grid  # noqa: E402


@pytest.fixture(scope="module")
def estimators_result(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiments")
    assert experiments_run.main(["--only", "estimators", "--quick", "--jobs", "1", "--out", str(out)]) == 0
    d = out / "estimators"
    with open(d / "results.json") as f:
        res = json.load(f)
    assert (d / "table.md").read_text().startswith("# ")
    for p in res["pictures"]:
        assert 1000 < os.path.getsize(d / p) <= 300_000
    return res


def test_results_record_commit_command_seeds_machine(estimators_result):
    p = estimators_result["provenance"]
    print("\nprovenance:", {k: p[k] for k in ("commit", "dirty", "command", "seeds")}, p["machine"]["cpu"])
    assert re.fullmatch(r"[0-9a-f]{40}", p["commit"])
    assert p["command"].startswith("python experiments/run.py --only estimators --quick")
    assert p["seeds"] == [0, 1] and len(estimators_result["trials"]) == 2
    assert [t["_seed"] for t in estimators_result["trials"]] == [0, 1]
    assert p["machine"]["cores"] >= 1 and p["machine"]["python"].count(".") == 2
    assert ("diff_sha256" in p) == p["dirty"]


def test_estimators_cotangent_stalls_on_jittered_spheres(estimators_result):
    """On icospheres jittered in proportion to their edges, the cotangent estimator's error stops falling (no
    pointwise convergence on irregular meshes) while the parametric fit's keeps falling at about first order."""
    r = estimators_result
    cols, rows = r["columns"], r["rows"]
    order = {n: rows[-1][cols.index(f"{n} error") + 1]["mean"] for n in ("cotan (Voronoi)", "parametric fit")}
    err = {n: [row[cols.index(f"{n} error")]["mean"] for row in rows] for n in ("cotan (Voronoi)", "parametric fit")}
    print("\nerrors", err, "orders at the finest pair", order)
    assert order["cotan (Voronoi)"] < 0.4
    assert order["parametric fit"] > 0.8
    assert err["parametric fit"][-1] < 0.5 * err["cotan (Voronoi)"][-1]
    c = r["claims"][0]
    assert c["verdict"] == "does not hold"  # it neither converges nor is the most accurate
    assert "does not converge" in c["headline"]


def test_every_rule_is_stated_in_its_experiments_docstring():
    for name in experiments_run.NAMES:
        mod = experiments_run.module(name)
        doc = " ".join(mod.__doc__.split())
        for key, rule in mod.RULES.items():
            assert f"Rule ({key}), stated before the run: {' '.join(rule.split())}" in doc, (name, key)


def test_quick_runs_do_not_replace_the_full_results():
    assert experiments_run.output_dir(True, None) == os.path.abspath(experiments_run.QUICK_RESULTS)
    assert experiments_run.output_dir(False, None) == os.path.abspath(experiments_run.RESULTS)
    assert experiments_run.output_dir(True, experiments_run.RESULTS) == os.path.abspath(experiments_run.RESULTS)


def test_dirty_tree_refused_unless_allowed(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(experiments_run, "RESULTS", str(tmp_path / "results"))
    monkeypatch.setattr(experiments_run, "dirty_paths", lambda: ["meshlevel/flows.py"])
    monkeypatch.setattr(experiments_run, "diff_sha256", lambda paths: "ab" * 32)
    argv = ["--only", "estimators", "--quick", "--seeds", "1", "--jobs", "1", "--out", str(tmp_path / "results"),
            "--no-pages"]
    assert experiments_run.main(argv) == 2
    assert "uncommitted changes (meshlevel/flows.py)" in capsys.readouterr().err
    assert not (tmp_path / "results" / "estimators").exists()
    assert experiments_run.main(argv + ["--allow-dirty"]) == 0
    with open(tmp_path / "results" / "estimators" / "results.json") as f:
        p = json.load(f)["provenance"]
    assert p["dirty"] and p["diff_sha256"] == "ab" * 32 and p["dirty_paths"] == ["meshlevel/flows.py"]


def test_interval_rule_and_printing():
    a, b = common.stat([10.0, 10.2, 9.8]), common.stat([9.0, 9.1, 8.9])
    assert common.compare(a, b) == "better" and common.compare(b, a) == "worse"
    assert common.compare(a, b, higher_is_better=False) == "worse"
    c = common.stat([9.5, 10.5, 9.9])  # mean 9.97 ± 0.50: its interval overlaps a's
    assert common.compare(a, c) == "tie" and common.compare(c, a) == "tie"
    assert common.pm(a) == "10.00 ± 0.20" and common.pm(common.stat([1234.0, 1250.0])) == "1242 ± 11"
    assert common.criteria_verdict(["met", "met"]) == "holds"
    assert common.criteria_verdict(["tie", "tie"]) == "ties"
    assert common.criteria_verdict(["tie", "not met"]) == "does not hold"
    assert common.criteria_verdict(["met", "tie"]) == "partly holds"


def test_equal_noise_time_solved_by_bisection():
    """A 'flow' whose std decays as e^{−t}: the equal-noise time is ln(std₀ / target), found to 1 % of the target."""
    U0 = np.random.default_rng(0).normal(0.0, 1.0, 1000)
    s0 = float(np.std(U0))

    def measure(U):  # the time recovered from the std; the "PSNR" a parabola in log t with its top at t = 1.2
        s = float(np.std(U))
        return {"flat_std": s, "psnr": -(math.log(max(math.log(s0 / s), 1e-9)) - math.log(1.2)) ** 2}
    r = common.run_flow(lambda U, dt: U * math.exp(-dt), U0, measure, common.geometric_times(10.0, 5), 0.05)
    print(f"\nequal noise at t = {r['equal']['time']:.4f} (exact {math.log(s0 / 0.05):.4f}), std "
          f"{r['equal']['flat_std']:.4f}, {r['bisection_steps']} bisection steps; best t = {r['best']['time']:.4f} "
          "(exact 1.2)")
    assert abs(r["equal"]["flat_std"] - 0.05) <= 0.01 * 0.05
    assert r["equal"]["time"] == pytest.approx(math.log(s0 / 0.05), rel=0.01)
    assert 0 < r["bisection_steps"] <= common.BISECTION_STEPS
    # the best time refined by the parabola through the series' best and its neighbours: exact for a parabola
    assert r["best"]["time"] == pytest.approx(1.2, rel=1e-6)
    never = common.run_flow(lambda U, dt: U * math.exp(-dt), U0, measure, common.geometric_times(1.0, 3), 0.05)
    assert never["equal"] is None


def test_staircasing_measure_is_net_of_residual_noise():
    V, F = grid(60, 60, 1.0, "symmetric")
    clean = 2.0 * V[:, 0]
    region = np.ones(len(V), dtype=bool)
    rng = np.random.default_rng(0)
    from scipy.ndimage import gaussian_filter

    for s in (2.0, 10.0, 40.0):
        noisy = clean + rng.normal(0.0, s, len(V))
        smoothed = clean + gaussian_filter(rng.normal(0.0, s, (60, 60)), 2.0, mode="wrap").ravel()
        assert abs(metrics.plateau_excess(noisy, clean, F, region)) < 0.01
        assert abs(metrics.plateau_excess(smoothed, clean, F, region)) < 0.01, s
    stairs = np.floor(clean / 10.0) * 10.0
    assert metrics.plateau_excess(stairs, clean, F, region) > 0.7
    assert metrics.plateau_excess(stairs + rng.normal(0.0, 0.3, len(V)), clean, F, region) > 0.4
    noisy = clean + rng.normal(0.0, 10.0, len(V))  # the plain flat share counts residual noise as flat steps
    assert metrics.plateau_fraction(noisy, clean, F, region) > 0.015


def test_image_masks_flat_and_ramp_differ():
    V, F = grid(40, 40, 1.0, "symmetric")
    x = V[:, 0]
    clean = np.where(x < 20, 60.0, 3.0 * x)  # flat, then a linear ramp
    m = common.image_masks(F, clean, flat_max=2.0, ramp_min=2.0)
    assert m["flat"].any() and m["ramp"].any() and not (m["flat"] & m["ramp"]).any()
    assert np.all(x[m["flat"]] < 20) and np.all(x[m["ramp"]] >= 20)


def test_vectors_heat_follows_the_heat_kernel():
    import vectors

    V, F = vectors.sphere(True)
    from meshlevel.explicit.massmatrix import massmatrix

    noise = np.random.default_rng(3).normal(0.0, vectors.SIGMA, (len(V), 3))
    clean = np.tile([1.0, 0.0, 0.0], (len(V), 1))
    t = 3.0
    u = common.smooth_mesh(V, F, clean + noise, vectors.FLOWS[0][1], t, kind="vector")
    measured = float(metrics.angle_deg(u, clean).mean())
    area, radius = float(massmatrix(V, F, "voronoi").mean()), float(np.linalg.norm(V, axis=1).mean())
    pred = vectors.predicted_angle_deg(t, area, radius)
    print(f"\nheat at t = {t}: mean angle {measured:.3f}° measured, {pred:.3f}° predicted")
    assert measured == pytest.approx(pred, rel=0.1)
    # the thesis's operator (2/3 of ours) at the same time is off by √(3/2)
    u23 = common.smooth_mesh(V, F, clean + noise, vectors.FLOWS[0][1], 2 * t / 3, kind="vector")
    assert float(metrics.angle_deg(u23, clean).mean()) > 1.15 * pred


def test_connectivity_regular_grid_cotangent_identity():
    """On the regular grid both meshings give the cotangent operator the same 5-point stencil (diagonal weight 0)."""
    import connectivity

    V, faces = connectivity.points(21, None)
    spot = 255.0 * np.exp(-((V[:, :2] - 10.0) ** 2).sum(axis=1) / 4.0)
    from meshlevel.flows import Flow

    u = {tri: common.smooth_mesh(V, F, spot, Flow("heat"), 3.0) for tri, F in faces.items()}
    p = {tri: common.smooth_mesh(V, F, spot, Flow("heat"), 3.0, operator="parametric") for tri, F in faces.items()}
    assert np.abs(u["biased"] - u["symmetric"]).max() < 1e-9 * spot.max()
    assert np.abs(p["biased"] - p["symmetric"]).max() > 1e-3 * spot.max()  # the parametric operator sees it


def test_readme_claims_generated_from_the_results():
    """The README's paragraph is front_page() of the committed results, word for word, and the experiments
    README carries the same paragraph; claims that fail or tie come first."""
    results = experiments_run.load_all()
    with open(experiments_run.README) as f:
        block = experiments_run.readme_block(f.read())
    assert block == experiments_run.front_page(results)
    if results:
        with open(os.path.join(EXP, "README.md")) as f:
            assert block in f.read()
    fake = [{"name": "a", "quick": False, "provenance": {"dirty": False},
             "claims": [{"key": "k", "verdict": v, "headline": f"H{i}."} for i, v in enumerate(["holds"])]},
            {"name": "torus", "quick": False, "provenance": {"dirty": False},
             "claims": [{"key": "middle-beta", "verdict": "does not hold", "headline": "T."}]},
            {"name": "knot", "quick": False, "provenance": {"dirty": False},
             "claims": [{"key": "strands", "verdict": "holds", "headline": "K."}]}]
    text = experiments_run.front_page(fake)
    assert text.index("does not hold") < text.index("holds. K.")
