"""Every command's --report (and the batch's report and records) validates against
docs/report.schema.json, and the schema rejects what is not a report of its version."""

import copy
import json
import os
import subprocess
import sys

import jsonschema
import numpy as np
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ML = os.path.join(os.path.dirname(sys.executable), "meshlevel")
with open(os.path.join(REPO, "docs", "report.schema.json")) as f:
    SCHEMA = json.load(f)
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def errors(report: dict) -> list[str]:
    return [f"{'/'.join(map(str, e.absolute_path))}: {e.message[:200]}" for e in VALIDATOR.iter_errors(report)]


def test_the_schema_is_valid_draft_2020_12():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    assert SCHEMA["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert SCHEMA["properties"]["schema"]["const"] == "meshlevel-report/1"
    from meshlevel.report import REPORT_SCHEMA

    assert REPORT_SCHEMA == SCHEMA["properties"]["schema"]["const"]


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """The --report of smooth (mesh on each backend, both, a level set, volume data along a surface),
    convert (both ways), and a batch's report and item records: name -> dict."""
    import nibabel as nib
    import trimesh

    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    d = tmp_path_factory.mktemp("reports")
    m = trimesh.creation.icosphere(subdivisions=3)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    mesh = str(d / "sphere.ply")
    write_surface(Surface(V, F, {"u": V[:, 2] + 0.1 * np.random.default_rng(0).standard_normal(len(V))}), mesh)
    A = np.diag([0.1, 0.1, 0.1, 1.0])
    A[:3, 3] = -1.5
    nib.save(nib.Nifti1Image(np.random.default_rng(1).standard_normal((31, 31, 31, 2)).astype(np.float32), A),
             str(d / "bold.nii.gz"))
    runs = {
        "smooth_explicit": ["smooth", mesh, d / "e.ply", "--field", "u", "--time", "0.01", "--backend", "explicit"],
        "smooth_implicit": ["smooth", mesh, d / "i.ply", "--field", "u", "--time", "0.01", "--backend", "implicit",
                            "--resolution", "48"],
        "smooth_both": ["smooth", mesh, d / "b.ply", "--field", "u", "--time", "0.01", "--backend", "both",
                        "--resolution", "48"],
        "convert_to_levelset": ["convert", mesh, d / "c.npz", "--field", "u", "--resolution", "48"],
        "smooth_levelset": ["smooth", d / "c.npz", d / "cs.npz", "--time", "0.01"],  # chained on the level set
        "convert_to_mesh": ["convert", d / "cs.npz", d / "back.ply", "--onto", mesh],
        "smooth_volume": ["smooth", d / "bold.nii.gz", d / "bold_s.nii.gz", "--surface", mesh, "--time", "0.01"],
    }
    out = {}
    for name, args in runs.items():
        path = d / f"{name}.json"
        subprocess.run([ML, *map(str, args), "--report", str(path), "-q"], check=True, capture_output=True)
        out[name] = json.loads(path.read_text())
    bad = d / "bad.ply"
    bad.write_text("ply\n")
    batch = d / "batch"
    p = subprocess.run([ML, "batch", "smooth", mesh, str(bad), "-d", str(batch), "--field", "u", "--time", "0.01",
                        "-j", "1"], capture_output=True, text=True)
    assert p.returncode == 1, p.stderr
    out["batch"] = json.loads((batch / "batch-report.json").read_text())
    for n in ("sphere.smoothed.ply", "bad.smoothed.ply"):
        out[f"record {n}"] = json.loads((batch / ".meshlevel-batch" / f"{n}.json").read_text())
    out["batch item's command report"] = json.loads((batch / ".meshlevel-batch" / "sphere.smoothed.ply.report.json")
                                                    .read_text())
    subprocess.run([ML, "batch", "smooth", mesh, str(bad), "-d", str(batch), "--field", "u", "--time", "0.01"],
                   capture_output=True)
    out["batch_rerun"] = json.loads((batch / "batch-report.json").read_text())
    return out


NAMES = ["smooth_explicit", "smooth_implicit", "smooth_both", "convert_to_levelset", "smooth_levelset",
         "convert_to_mesh", "smooth_volume", "batch", "record sphere.smoothed.ply", "record bad.smoothed.ply",
         "batch_rerun", "batch item's command report"]


@pytest.mark.parametrize("name", NAMES)
def test_every_report_validates(reports, name):
    rep = reports[name]
    assert rep["schema"] == "meshlevel-report/1" and list(rep)[0] == "schema"
    assert errors(rep) == []


def test_batch_report_carries_the_items_transfer_and_status(reports):
    items = {e["id"]: e for e in reports["batch"]["items"]}
    assert items["sphere.smoothed.ply"]["status"] == "ok" and items["bad.smoothed.ply"]["exit_code"] == 1
    with open(items["sphere.smoothed.ply"]["report"]) as f:
        assert json.load(f)["command"] == "smooth"
    assert items["bad.smoothed.ply"]["report"] is None and items["sphere.smoothed.ply"]["transfer"] is None
    assert [e["status"] for e in reports["batch_rerun"]["items"]] == ["skipped", "skipped"]


def test_schema_rejects_what_is_not_a_report(reports):
    """The schema can fail: a missing input list, another version, a wrong type, a bad status."""
    rep = copy.deepcopy(reports["smooth_implicit"])
    del rep["inputs"]
    assert any("'inputs' is a required property" in e for e in errors(rep))
    rep = dict(reports["convert_to_mesh"], schema="meshlevel-report/2")
    assert errors(rep)
    rep = copy.deepcopy(reports["convert_to_levelset"])
    rep["transfer"]["data"]["u"]["relative_rms"] = "large"
    assert errors(rep)
    rep = copy.deepcopy(reports["smooth_both"])
    del rep["difference"]
    assert errors(rep)
    rep = copy.deepcopy(reports["batch"])
    rep["items"][0]["status"] = "done"
    assert errors(rep)
    rep = copy.deepcopy(reports["batch"])
    rep["items"][0]["options_hash"] = "xyz"
    assert errors(rep)
