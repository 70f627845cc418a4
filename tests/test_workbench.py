"""Agreement with Connectome Workbench on a real cortex: fsaverage5 left pial, sulcal depth, FWHM 9.4 mm.

``meshlevel smooth pial.surf.gii out.func.gii --field-file sulc.func.gii --fwhm 9.4``
against ``wb_command -metric-smoothing pial.surf.gii sulc.func.gii 9.4 wb.func.gii -fwhm``
must correlate to r >= 0.999 (area-weighted, as ``meshlevel compare`` reports it).
Agreement only: the timing half of the requirement is benchmarks/bench_explicit.py.
Skips when wb_command (apt-get install connectome-workbench) or nilearn is missing; under CI a skip
fails the run (tests/conftest.py), and .ci/run installs connectome-workbench from Debian first.
"""

import gzip
import json
import os
import shutil
import subprocess

import numpy as np
import pytest

WB = shutil.which("wb_command")

pytestmark = pytest.mark.skipif(WB is None, reason="wb_command not installed (apt-get install connectome-workbench)")


def _gunzip(src, dst):
    with gzip.open(src, "rb") as fi, open(dst, "wb") as fo:
        shutil.copyfileobj(fi, fo)


def _cli(*args):
    from click.testing import CliRunner

    from meshlevel_cli.main import main

    res = CliRunner().invoke(main, [str(a) for a in args], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return res


def _values(path):
    import nibabel as nib

    return np.asarray(nib.load(str(path)).darrays[0].data, dtype=np.float64)


def test_fsaverage5_heat_fwhm_matches_wb_command(fsaverage5, tmp_path):
    surf, sulc = tmp_path / "pial.surf.gii", tmp_path / "sulc.func.gii"
    _gunzip(os.path.join(fsaverage5, "pial_left.gii.gz"), surf)
    _gunzip(os.path.join(fsaverage5, "sulc_left.gii.gz"), sulc)
    wb_out, ours = tmp_path / "wb.func.gii", tmp_path / "out.func.gii"

    proc = subprocess.run([WB, "-metric-smoothing", str(surf), str(sulc), "9.4", str(wb_out), "-fwhm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    _cli("smooth", surf, ours, "--field-file", sulc, "--fwhm", "9.4", "-q")

    # the inputs were smoothed at all, and both sides kept one value per vertex
    u, a, b = _values(sulc), _values(wb_out), _values(ours)
    assert u.shape == a.shape == b.shape == (10242,)
    assert b.std() < 0.95 * u.std()

    res = json.loads(_cli("compare", wb_out, ours, "--mesh", surf, "--json").output)
    assert res["area_weighted"] is True
    assert res["pearson_r"] >= 0.999, res
    # cross-check without the CLI: plain (unweighted) correlation of the two results
    assert np.corrcoef(a, b)[0, 1] >= 0.999


def test_fsaverage5_heat_inside_a_cortex_mask_matches_wb_command_roi(fsaverage5, tmp_path):
    # a mask standing for the cortex (the medial wall's side cut away), as a 0/1 GIfTI for both tools and
    # as a FreeSurfer label file for us: inside, r >= 0.999 against -roi; outside, the input bit for bit
    import nibabel as nib

    surf, sulc = tmp_path / "pial.surf.gii", tmp_path / "sulc.func.gii"
    _gunzip(os.path.join(fsaverage5, "pial_left.gii.gz"), surf)
    _gunzip(os.path.join(fsaverage5, "sulc_left.gii.gz"), sulc)
    V = np.asarray(nib.load(str(surf)).darrays[0].data, dtype=np.float64)
    inside = V[:, 0] < -12.0
    roi = tmp_path / "roi.func.gii"
    nib.save(nib.gifti.GiftiImage(darrays=[nib.gifti.GiftiDataArray(
        inside.astype(np.float32), intent="NIFTI_INTENT_NONE", datatype="NIFTI_TYPE_FLOAT32")]), str(roi))
    label = tmp_path / "lh.cortex.label"
    idx = np.flatnonzero(inside)
    label.write_text("#!ascii label, from a test\n" + f"{idx.size}\n" + "".join(
        f"{i} {V[i, 0]:.3f} {V[i, 1]:.3f} {V[i, 2]:.3f} 0.0000000000\n" for i in idx))
    wb_out, ours, ours_label = tmp_path / "wb.func.gii", tmp_path / "out.func.gii", tmp_path / "label.func.gii"
    proc = subprocess.run([WB, "-metric-smoothing", str(surf), str(sulc), "6", str(wb_out), "-fwhm", "-roi", str(roi)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    _cli("smooth", surf, ours, "--field-file", sulc, "--fwhm", "6", "--roi", roi, "-q")
    _cli("smooth", surf, ours_label, "--field-file", sulc, "--fwhm", "6", "--roi", label, "-q")
    u, a, b, c = _values(sulc), _values(wb_out), _values(ours), _values(ours_label)
    r = np.corrcoef(a[inside], b[inside])[0, 1]
    print(f"\nfsaverage5 FWHM 6 inside a mask of {inside.sum()} vertices: r = {r:.6f} against wb_command -roi")
    assert r >= 0.999
    assert np.array_equal(b[~inside], u[~inside].astype(np.float32))
    assert np.array_equal(b, c)
    assert b[inside].std() < 0.95 * u[inside].std()


def test_a_600_frame_float32_run_matches_wb_command_frame_by_frame(fsaverage5, tmp_path):
    # the shape of a BOLD run on fsaverage5: 600 float32 frames, one DataArray each (TIME_SERIES, TimeStep),
    # FWHM 6: every frame r >= 0.9995 against wb_command; a frame smoothed alone gives the run's frame to 1e-6;
    # intents and metadata as the input's
    import nibabel as nib

    surf = tmp_path / "pial.surf.gii"
    _gunzip(os.path.join(fsaverage5, "pial_left.gii.gz"), surf)
    V = np.asarray(nib.load(str(surf)).darrays[0].data, dtype=np.float64)
    rng = np.random.default_rng(0)
    frames = 600
    slow = np.sin(V[:, [1]] / 9.0 + np.linspace(0, 6, frames)[None, :])
    data = (100.0 + 5.0 * slow + rng.normal(size=(len(V), frames))).astype(np.float32)
    meta = {"TimeStep": "800", "AnatomicalStructurePrimary": "CortexLeft"}
    arrays = [nib.gifti.GiftiDataArray(data[:, k], intent="NIFTI_INTENT_TIME_SERIES", datatype="NIFTI_TYPE_FLOAT32")
              for k in range(frames)]
    bold = tmp_path / "bold.func.gii"
    nib.save(nib.gifti.GiftiImage(darrays=arrays, meta=nib.gifti.GiftiMetaData(meta)), str(bold))
    wb_out, ours = tmp_path / "wb.func.gii", tmp_path / "out.func.gii"
    proc = subprocess.run([WB, "-metric-smoothing", str(surf), str(bold), "6", str(wb_out), "-fwhm"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    _cli("smooth", surf, ours, "--field-file", bold, "--fwhm", "6", "-q")
    img = nib.load(str(ours))
    assert dict(img.meta) == meta and len(img.darrays) == frames
    assert all(d.intent == 2001 and d.data.dtype == np.float32 for d in img.darrays)
    b = np.stack([d.data for d in img.darrays], 1).astype(np.float64)
    copy = tmp_path / "copy.func.gii"  # wb_command reads our GIfTI to the values nibabel reads
    proc = subprocess.run([WB, "-metric-math", "x", str(copy), "-var", "x", str(ours)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    np.testing.assert_array_equal(np.stack([d.data for d in nib.load(str(copy)).darrays], 1), b.astype(np.float32))
    a = np.stack([d.data for d in nib.load(str(wb_out)).darrays], 1).astype(np.float64)
    r = np.array([np.corrcoef(a[:, k], b[:, k])[0, 1] for k in range(frames)])
    print(f"\n600 frames, FWHM 6: r against wb_command min {r.min():.6f}, median {np.median(r):.6f}")
    assert r.min() >= 0.9995
    k = 417
    one = tmp_path / "one.func.gii"
    nib.save(nib.gifti.GiftiImage(darrays=[nib.gifti.GiftiDataArray(data[:, k], intent="NIFTI_INTENT_TIME_SERIES",
                                                                     datatype="NIFTI_TYPE_FLOAT32")]), str(one))
    alone = tmp_path / "alone.func.gii"
    _cli("smooth", surf, alone, "--field-file", one, "--fwhm", "6", "-q")
    c = _values(alone)
    assert np.abs(c - b[:, k]).max() <= 1e-6 * np.abs(c).max()
