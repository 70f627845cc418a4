"""The experiments' runner on two fast experiments (``--quick``), their numbers checked against exact answers.

estimators: the thesis's area-average Laplacian (its eq. 3.3) is exactly 2/3 of the cotangent one with
barycentric mass at every vertex, so their ratio is 2/3 to rounding; the cotangent and parametric
estimators converge on icospheres (quick levels 1–3: cotangent errors 0.14 → 0.043 → 0.014, parametric
0.10 → 0.029 → 0.0091). connectivity: on a grid of right isosceles triangles the cotangent
weight of every diagonal is 0, so heat with the cotangent operator is the same 5-point operator on
both meshings and their results agree to rounding, and a Gaussian spot spreads isotropically
(λmax/λmin − 1 below 1e-12); TV, whose per-face gradients see the diagonal, differs by more than 1 %.
"""

import json
import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
EXP = os.path.join(os.path.dirname(HERE), "experiments")
sys.path.insert(0, EXP)

import run as experiments_run  # noqa: E402


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("experiments")
    assert experiments_run.main(["--only", "estimators", "connectivity", "--quick", "--out", str(out)]) == 0
    res = {}
    for name in ("estimators", "connectivity"):
        d = out / name
        with open(d / "results.json") as f:
            res[name] = json.load(f)
        assert (d / "table.md").read_text().startswith("# ")
        for p in res[name]["pictures"]:
            size = os.path.getsize(d / p)
            assert 1000 < size <= 300_000
    return res


def test_estimators_quick_numbers(results):
    r = results["estimators"]
    cols = r["columns"]
    rows = r["rows"]
    assert [row[0] for row in rows] == [1, 2, 3]
    ratio = [row[cols.index("thesis / cotan")] for row in rows]
    assert ratio == pytest.approx([2 / 3] * 3, abs=1e-9)
    cot = [row[cols.index("cotan (Voronoi) error")] for row in rows]
    par = [row[cols.index("parametric fit error")] for row in rows]
    thesis = [row[cols.index("thesis area average error")] for row in rows]
    print("\ncotan errors", cot, "parametric", par, "thesis", thesis)
    assert cot[0] > cot[1] > cot[2] and cot[2] < 0.02
    assert par[0] > par[1] > par[2] and par[2] < 0.012
    # 2/3 of a converging operator: the error tends to 1/3
    assert abs(thesis[2] - 1 / 3) < 0.02
    assert r["verdict"] in ("holds", "partly holds", "does not hold")
    assert "Rule:" in r["why"]


def test_connectivity_quick_numbers(results):
    r = results["connectivity"]
    aniso = {(row[0], row[1]): row[2] for row in r["rows"]}
    gap = dict(r["tables"][0]["rows"])
    print("\nanisotropy − 1", aniso, "\nlargest difference", gap)
    assert abs(aniso[("biased", "heat, cotan")]) < 1e-12
    assert abs(aniso[("symmetric", "heat, cotan")]) < 1e-12
    assert gap["heat, cotan"] < 1e-12
    assert gap["TV ε = 1, cotan"] > 0.01
    assert "heat, cotan" in r["why"].split("blind:")[1]
