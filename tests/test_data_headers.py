"""A data file's header survives smoothing: GIfTI intents and metadata, MGH repetition time and geometry,
``.time.gii`` outputs, and label files are refused by the flows (one line, exit 1, no output)."""

from __future__ import annotations

import nibabel as nib
import numpy as np
import pytest
from click.testing import CliRunner
from helpers import run

from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_field_and_header, write_field, write_surface
from meshlevel_cli.main import main

FRAMES = 4


@pytest.fixture
def files(tmp_path):
    V, F = icosphere(3)
    rng = np.random.default_rng(0)
    mesh = tmp_path / "lh.surf.gii"
    write_surface(Surface(V, F), str(mesh))
    data = rng.normal(size=(len(V), FRAMES)).astype(np.float32)
    arrays = [nib.gifti.GiftiDataArray(data[:, k], intent="NIFTI_INTENT_TIME_SERIES", datatype="NIFTI_TYPE_FLOAT32",
                                       meta=nib.gifti.GiftiMetaData({"Name": f"frame {k}", "TimeStep": "2000"}))
              for k in range(FRAMES)]
    meta = nib.gifti.GiftiMetaData({"AnatomicalStructurePrimary": "CortexLeft", "TimeStep": "2000.000000"})
    gii = tmp_path / "bold.func.gii"
    nib.save(nib.gifti.GiftiImage(darrays=arrays, meta=meta), str(gii))
    mgh = tmp_path / "bold.mgh"
    img = nib.MGHImage(data.reshape(len(V), 1, 1, FRAMES), np.eye(4))
    img.header["tr"], img.header["te"], img.header["flip_angle"] = 2000.0, 30.0, 1.2
    img.to_filename(str(mgh))
    return mesh, gii, mgh, data


def test_gifti_intents_and_metadata_survive_smoothing(files, tmp_path):
    mesh, gii, _, data = files
    out = tmp_path / "bold.s.func.gii"
    code, err = run("smooth", mesh, out, "--field-file", f"bold={gii}", "--fwhm", 0.1, "-q")
    assert code == 0, err
    a, b = nib.load(str(gii)), nib.load(str(out))
    assert dict(b.meta) == dict(a.meta)
    assert [d.intent for d in b.darrays] == [d.intent for d in a.darrays] == [2001] * FRAMES
    assert [dict(d.meta) for d in b.darrays] == [dict(d.meta) for d in a.darrays]
    assert all(d.data.dtype == np.float32 and d.data.shape == (data.shape[0],) for d in b.darrays)
    smoothed = np.stack([d.data for d in b.darrays], 1)
    assert 0.2 < np.std(smoothed) / np.std(data) < 0.99  # smoothed, not copied


def test_mgh_repetition_time_and_geometry_survive_smoothing(files, tmp_path):
    mesh, _, mgh, _ = files
    out = tmp_path / "bold.s.mgh"
    code, err = run("smooth", mesh, out, "--field-file", f"bold={mgh}", "--fwhm", 0.1, "-q")
    assert code == 0, err
    a, b = nib.load(str(mgh)).header, nib.load(str(out)).header
    for key in ("tr", "te", "flip_angle", "ti", "Mdc", "Pxyz_c", "delta", "dims"):
        assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key
    assert float(b["tr"]) == 2000.0


def test_a_time_series_output_without_a_header_is_a_time_series(files, tmp_path):
    mesh, _, mgh, _ = files
    out = tmp_path / "bold.s.time.gii"
    code, err = run("smooth", mesh, out, "--field-file", f"bold={mgh}", "--fwhm", 0.1, "-q")
    assert code == 0, err
    b = nib.load(str(out))
    assert [d.intent for d in b.darrays] == [2001] * FRAMES


def test_a_header_of_another_shape_is_not_forced_on_the_output(files, tmp_path):
    _, gii, _, data = files
    values, header = read_field_and_header(str(gii))
    assert header is not None and header.columns == FRAMES and header.describe()["intents"] == [2001]
    out = tmp_path / "one.func.gii"
    write_field(values[:, 0], str(out), header=header)  # one column: the four-array layout does not apply
    b = nib.load(str(out))
    assert len(b.darrays) == 1 and b.darrays[0].intent == 0 and not dict(b.meta)
    np.testing.assert_array_equal(b.darrays[0].data, data[:, 0])


def test_label_files_are_refused_by_the_flows(files, tmp_path):
    mesh, _, _, data = files
    n = data.shape[0]
    table = nib.gifti.GiftiLabelTable()
    for key in range(3):
        lab = nib.gifti.GiftiLabel(key=key, red=key / 3, green=0.5, blue=0.5, alpha=1.0)
        lab.label = f"area {key}"
        table.labels.append(lab)
    keys = nib.gifti.GiftiDataArray((np.arange(n) % 3).astype(np.int32), intent="NIFTI_INTENT_LABEL",
                                    datatype="NIFTI_TYPE_INT32")
    lab_path = tmp_path / "lh.aparc.label.gii"
    nib.save(nib.gifti.GiftiImage(darrays=[keys], labeltable=table), str(lab_path))
    for backend in ("explicit", "implicit"):
        out = tmp_path / f"s_{backend}.func.gii"
        code, err = run("smooth", mesh, out, "--field-file", f"parc={lab_path}", "--fwhm", 0.1, "--backend", backend)
        assert code == 1, err
        assert err.strip().splitlines() == [
            "meshlevel: error: field 'parc' holds labels (the integer keys of a label table): smoothing would mix "
            "keys into values that name no label"]
        assert not out.exists()


def test_info_counts_frames_and_frames_of_different_lengths_are_refused(files, tmp_path):
    mesh, gii, _, data = files
    r = CliRunner().invoke(main, ["info", str(mesh), "--field-file", f"bold={gii}"])
    assert r.exit_code == 0 and f"bold: {FRAMES} frames, range" in r.output, r.output
    arrays = [nib.gifti.GiftiDataArray(data[: len(data) - k, 0].copy(), intent="NIFTI_INTENT_TIME_SERIES",
                                       datatype="NIFTI_TYPE_FLOAT32") for k in (0, 7)]
    ragged = tmp_path / "ragged.func.gii"
    nib.save(nib.gifti.GiftiImage(darrays=arrays), str(ragged))
    out = tmp_path / "r.func.gii"
    code, err = run("smooth", mesh, out, "--field-file", ragged, "--fwhm", 0.1)
    assert code == 1 and err.strip().splitlines() == [
        f"meshlevel: error: {ragged}: its data arrays have different lengths ({len(data) - 7}, {len(data)} values)"]
    assert not out.exists()
