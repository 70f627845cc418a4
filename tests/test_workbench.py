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
