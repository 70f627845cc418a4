"""CIFTI-2 grayordinates: a dense time series of two fsaverage5 hemispheres (a medial-wall-like side cut
from each) and two touching subcortical structures on a 2 mm grid, smoothed structure by structure.

Against ``wb_command -cifti-smoothing in 4 4 COLUMN out -fwhm -left-surface L -right-surface R``: every
frame r ≥ 0.999 on each surface structure and on the volume part; the output's axes, metadata and header
bytes are the input's; nothing crosses a structure border (nor, on the surfaces, the medial wall) unless
``--merged-volume``. A one-map dscalar by TV and Beltrami; each bad input one line, no output; the API
gives the command's bytes; ``info`` and ``batch smooth`` on CIFTI.

Skips without wb_command (apt-get install connectome-workbench) or nilearn; under CI a skip fails.
"""

import gzip
import json
import os
import shutil
import subprocess

import numpy as np
import pytest
from helpers import run

WB = shutil.which("wb_command")
FRAMES = 100
AFFINE = np.array([[2.0, 0, 0, -20], [0, 2.0, 0, -12], [0, 0, 2.0, -12], [0, 0, 0, 1]])


def gunzip(src, dst):
    with gzip.open(src, "rb") as fi, open(dst, "wb") as fo:
        shutil.copyfileobj(fi, fo)


def thalami():
    """Two touching 8 × 10 × 10 voxel blocks (800 voxels each) on a 20 × 12 × 12 grid: left and right."""
    mask = np.zeros((20, 12, 12), bool)
    mask[2:18, 1:11, 1:11] = True
    left = mask.copy()
    left[10:] = False
    return left, mask & ~left


def hemispheres(fsaverage5, folder):
    """fsaverage5's white surfaces as GIfTI, and each one's cortex: the 90 % of vertices farthest from the
    midline (the medial side cut away, as a medial wall)."""
    import nibabel as nib

    L, R = os.path.join(folder, "L.white.surf.gii"), os.path.join(folder, "R.white.surf.gii")
    gunzip(os.path.join(fsaverage5, "white_left.gii.gz"), L)
    gunzip(os.path.join(fsaverage5, "white_right.gii.gz"), R)
    VL, VR = (np.asarray(nib.load(p).darrays[0].data, dtype=np.float64) for p in (L, R))
    return L, R, VL, VR, VL[:, 0] < np.quantile(VL[:, 0], 0.9), VR[:, 0] > np.quantile(VR[:, 0], 0.1)


def brain_models(inL, inR, left, right, affine=AFFINE):
    from nibabel import cifti2

    return (cifti2.BrainModelAxis.from_mask(inL, name="CortexLeft")
            + cifti2.BrainModelAxis.from_mask(inR, name="CortexRight")
            + cifti2.BrainModelAxis.from_mask(left, name="ThalamusLeft", affine=affine)
            + cifti2.BrainModelAxis.from_mask(right, name="ThalamusRight", affine=affine))


def save(path, data, maps, models, intent):
    from nibabel import cifti2

    img = cifti2.Cifti2Image(np.asarray(data, dtype=np.float32), header=(maps, models))
    img.nifti_header.set_intent(intent)
    img.header.matrix.metadata = cifti2.Cifti2MetaData({"Provenance": "meshlevel tests", "RepetitionTime": "0.72"})
    img.to_filename(str(path))


def bold_like(VL, VR, inL, inR, left, right, frames=FRAMES, seed=0):
    """(frames, grayordinates) float32: 100 + a travelling wave of amplitude 5 + unit noise, the shape of a
    BOLD run (its grayordinates in the file's order: left cortex, right cortex, the two thalami)."""
    ijk = np.concatenate([np.argwhere(left), np.argwhere(right)])
    xyz = np.concatenate([VL[inL], VR[inR], ijk * 2.0 + AFFINE[:3, 3]])
    phase = np.linspace(0, 6, frames)[:, None]
    wave = np.sin(xyz[None, :, 1] / 9.0 + xyz[None, :, 0] / 7.0 + phase)
    rng = np.random.default_rng(seed)
    return (100.0 + 5.0 * wave + rng.standard_normal((frames, xyz.shape[0]))).astype(np.float32)


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    """The two hemispheres, the CIFTI dtseries and the brain models (built once for the module)."""
    from nibabel import cifti2

    nilearn = pytest.importorskip("nilearn")  # as conftest's fsaverage5, once for the module
    fsaverage5 = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
    d = str(tmp_path_factory.mktemp("cifti"))
    L, R, VL, VR, inL, inR = hemispheres(fsaverage5, d)
    left, right = thalami()
    models = brain_models(inL, inR, left, right)
    data = bold_like(VL, VR, inL, inR, left, right)
    path = os.path.join(d, "in.dtseries.nii")
    save(path, data, cifti2.SeriesAxis(start=0.0, step=0.72, size=FRAMES, unit="SECOND"), models, "ConnDenseSeries")
    return {"dir": d, "L": L, "R": R, "dtseries": path, "models": models, "data": data, "VL": VL, "VR": VR,
            "inL": inL, "inR": inR, "left": left, "right": right}


@pytest.fixture(scope="module")
def smoothed(layout):
    """``meshlevel smooth`` of the dtseries at FWHM 4 (surfaces and volume), with its report."""
    d = layout["dir"]
    out, rep = os.path.join(d, "ours.dtseries.nii"), os.path.join(d, "ours.json")
    code, err = run("smooth", layout["dtseries"], out, "--left-surface", layout["L"], "--right-surface", layout["R"],
                    "--fwhm", "4", "--report", rep, "-q")
    assert code == 0, err
    with open(rep) as f:
        return out, json.load(f)


def wb_smooth(layout, out, *extra):
    if WB is None:
        pytest.skip("wb_command not installed (apt-get install connectome-workbench)")
    proc = subprocess.run([WB, "-cifti-smoothing", layout["dtseries"], "4", "4", "COLUMN", out, "-fwhm",
                           "-left-surface", layout["L"], "-right-surface", layout["R"], *extra],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def frame_r(a, b):
    """(frames,) Pearson r of each row of a and b."""
    a = a - a.mean(axis=1, keepdims=True)
    b = b - b.mean(axis=1, keepdims=True)
    return (a * b).sum(axis=1) / np.sqrt((a * a).sum(axis=1) * (b * b).sum(axis=1))


def columns(img, volume: bool):
    """The brain-model axis's columns of the surface structures (by name) or of the whole volume part."""
    axis = img.header.get_axis(1)
    parts = {str(name): np.arange(len(axis))[sl] for name, sl, _ in axis.iter_structures()}
    if volume:
        return np.flatnonzero(axis.volume_mask)
    return {n: c for n, c in parts.items() if "CORTEX" in n}


def test_dtseries_matches_wb_command_frame_by_frame_and_keeps_axes(layout, smoothed):
    import nibabel as nib

    out, rep = smoothed
    wb = os.path.join(layout["dir"], "wb.dtseries.nii")
    wb_smooth(layout, wb)
    src, ours, theirs = nib.load(layout["dtseries"]), nib.load(out), nib.load(wb)
    a, b = np.asarray(ours.dataobj, np.float64), np.asarray(theirs.dataobj, np.float64)
    u = np.asarray(src.dataobj, np.float64)
    assert a.shape == b.shape == u.shape == (FRAMES, 2 * 9217 + 1600)
    parts = {**columns(src, False), "volume part": columns(src, True)}
    for name, cols in parts.items():
        r = frame_r(a[:, cols], b[:, cols])
        print(f"\n{name}: {cols.size} grayordinates, r against wb_command per frame min {r.min():.6f}, "
              f"median {np.median(r):.6f}; std {a[:, cols].std():.4f} (wb {b[:, cols].std():.4f}, "
              f"input {u[:, cols].std():.4f})")
        assert r.min() >= 0.999, name
        assert a[:, cols].std() < 0.97 * u[:, cols].std(), name  # smoothed at all
    # the axes, the metadata and every header byte are the input's; float32 stays float32
    assert ours.header.get_axis(0) == src.header.get_axis(0) and ours.header.get_axis(1) == src.header.get_axis(1)
    assert dict(ours.header.matrix.metadata) == dict(src.header.matrix.metadata)
    assert ours.get_data_dtype() == np.float32 and ours.nifti_header.get_intent()[0] == "ConnDenseSeries"
    size = os.path.getsize(layout["dtseries"])
    head = size - u.size * 4
    with open(layout["dtseries"], "rb") as f, open(out, "rb") as g:
        x, y = f.read(), g.read()
    assert len(x) == len(y) and x[:head] == y[:head]
    routes = {s["structure"]: s for s in rep["structures"]}
    assert routes["CORTEX_LEFT"]["route"] == "surface, explicit backend, operator cotan"
    assert routes["CORTEX_LEFT"]["vertices"] == 9217 and routes["CORTEX_LEFT"]["surface_vertices"] == 10242
    assert routes["THALAMUS_RIGHT"]["voxels"] == 800 and "within the structure" in routes["THALAMUS_RIGHT"]["route"]


def test_nothing_crosses_a_structure_border_unless_merged(layout):
    """A constant per structure (1 on the left thalamus and cortex, 0 on the right) stays that constant
    to 1e-6; --merged-volume mixes the touching thalami at their border, and agrees with wb_command
    -merged-volume at r ≥ 0.999 on the volume part."""
    import nibabel as nib
    from nibabel import cifti2

    d, models = layout["dir"], layout["models"]
    src = nib.load(layout["dtseries"])
    step = np.zeros(len(models), np.float32)
    for name, sl, _ in models.iter_structures():
        step[sl] = 1.0 if "LEFT" in str(name) else 0.0
    path, out, merged = (os.path.join(d, n) for n in ("step.dscalar.nii", "step_s.dscalar.nii", "step_m.dscalar.nii"))
    save(path, step[None, :], cifti2.ScalarAxis(["step"]), models, "ConnDenseScalar")
    common = ["--left-surface", layout["L"], "--right-surface", layout["R"], "--fwhm", "4", "-q"]
    assert run("smooth", path, out, *common)[0] == 0
    assert run("smooth", path, merged, *common, "--merged-volume")[0] == 0
    kept = np.asarray(nib.load(out).dataobj, np.float64)[0]
    assert np.abs(kept - step).max() < 1e-6
    mixed = np.asarray(nib.load(merged).dataobj, np.float64)[0]
    vol = columns(src, True)
    inner = (mixed[vol] > 0.01) & (mixed[vol] < 0.99)
    print(f"\n--merged-volume: {int(inner.sum())} of {vol.size} voxels mixed across the thalami's border")
    assert inner.sum() >= 100 and np.abs(mixed[columns(src, False)["CIFTI_STRUCTURE_CORTEX_LEFT"]] - 1).max() < 1e-6
    ours, wb = os.path.join(d, "merged.dtseries.nii"), os.path.join(d, "wb_merged.dtseries.nii")
    wb_smooth(layout, wb, "-merged-volume")
    assert run("smooth", layout["dtseries"], ours, *common, "--merged-volume")[0] == 0
    r = frame_r(np.asarray(nib.load(ours).dataobj, np.float64)[:, vol],
                np.asarray(nib.load(wb).dataobj, np.float64)[:, vol])
    print(f"--merged-volume against wb_command -merged-volume: volume part r min {r.min():.6f}")
    assert r.min() >= 0.999


@pytest.fixture(scope="module")
def dscalar(layout):
    from nibabel import cifti2

    path = os.path.join(layout["dir"], "one.dscalar.nii")
    save(path, layout["data"][:1], cifti2.ScalarAxis(["map"], [{"Units": "percent"}]), layout["models"],
         "ConnDenseScalar")
    return path


@pytest.mark.parametrize("flow", [["--flow", "tv", "--time", "2"], ["--beta", "1", "--time", "2"]])
def test_a_one_map_dscalar_by_tv_and_beltrami_names_each_route(layout, dscalar, flow):
    import nibabel as nib

    out, rep_path = (os.path.join(layout["dir"], f"{flow[1]}{n}") for n in (".dscalar.nii", ".json"))
    common = ["--left-surface", layout["L"], "--right-surface", layout["R"], *flow]
    code, err = run("smooth", dscalar, out, *common, "-q")
    assert code == 2 and "--volume-fwhm" in err and err.count("\n") == 1, err  # the volume's heat is not TV's time
    code, err = run("smooth", dscalar, out, *common, "--volume-fwhm", "4", "--report", rep_path, "-q")
    assert code == 0, err
    with open(rep_path) as f:
        rep = json.load(f)
    name = "tv" if flow[1] == "tv" else "beltrami"
    assert rep["flow"]["flow"] == name
    routes = [(s["structure"], s["route"]) for s in rep["structures"]]
    assert routes == [("CORTEX_LEFT", "surface, explicit backend, operator cotan"),
                      ("CORTEX_RIGHT", "surface, explicit backend, operator cotan"),
                      ("THALAMUS_LEFT", "volume, heat on the voxel graph (within the structure)"),
                      ("THALAMUS_RIGHT", "volume, heat on the voxel graph (within the structure)")]
    u = np.asarray(nib.load(dscalar).dataobj, np.float64)[0]
    s = np.asarray(nib.load(out).dataobj, np.float64)[0]
    for part, cols in columns(nib.load(dscalar), False).items():  # each within its input range, and smoothed
        assert u[cols].min() - 1e-4 <= s[cols].min() and s[cols].max() <= u[cols].max() + 1e-4, part
        assert s[cols].std() < 0.97 * u[cols].std(), part
    assert nib.load(out).header.get_axis(0) == nib.load(dscalar).header.get_axis(0)


def bad_file(layout, case):
    """A CIFTI file (path) that the smoothing refuses, and the words its one line must hold."""
    from nibabel import cifti2

    d, inL, inR = layout["dir"], layout["inL"], layout["inR"]
    left, right = thalami()
    data = layout["data"][:2]
    maps = cifti2.SeriesAxis(0.0, 0.72, 2, unit="SECOND")
    if case == "label":
        path = os.path.join(d, "bad.dlabel.nii")
        table = {0: ("???", (0, 0, 0, 0)), 1: ("cortex", (1, 0, 0, 1))}
        save(path, np.ones((1, len(layout["models"]))), cifti2.LabelAxis(["parcels"], [table]), layout["models"],
             "ConnDenseLabel")
        return path, ["label maps"]
    path = os.path.join(d, f"bad_{case}.dtseries.nii")
    if case == "oblique":
        c, s = np.cos(0.3), np.sin(0.3)
        oblique = AFFINE.copy()
        oblique[:3, :3] = 2.0 * np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
        save(path, data, maps, brain_models(inL, inR, left, right, oblique), "ConnDenseSeries")
        return path, ["oblique"]
    if case == "overlap":
        grown = left.copy()
        grown[10] = right[10]  # the left block takes the right block's first slab
        save(path, np.zeros((2, 2 * 9217 + 800 + 800 + 100)), maps, brain_models(inL, inR, grown, right),
             "ConnDenseSeries")
        return path, ["100 voxels belong to more than one structure", "THALAMUS_LEFT, THALAMUS_RIGHT", "overlap"]
    return layout["dtseries"], []


@pytest.mark.parametrize("case,code", [("label", 1), ("oblique", 1), ("overlap", 1), ("vertex count", 1),
                                       ("no right surface", 2), ("flag without CIFTI", 2), ("not CIFTI out", 2)])
def test_bad_input_is_one_line_and_no_output(layout, tmp_path, case, code):
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    path, words = bad_file(layout, case)
    out = tmp_path / ("out" + path[path.index("."):])
    args = ["smooth", path, out, "--left-surface", layout["L"], "--right-surface", layout["R"], "--fwhm", "4"]
    if case == "vertex count":
        V, F = icosphere(4)
        write_surface(Surface(V * 50, F), str(tmp_path / "ico.surf.gii"))
        args[6] = tmp_path / "ico.surf.gii"
        words = [f"{len(V)} vertices", "CORTEX_RIGHT", "10242 vertices"]
    elif case == "no right surface":
        args = args[:5] + args[7:]
        words = ["CORTEX_RIGHT", "9217 of 10242 vertices", "right surface"]
    elif case == "flag without CIFTI":
        args = ["smooth", layout["L"], tmp_path / "out.npy", "--field-file", os.path.join(layout["dir"], "x.npy"),
                "--left-surface", layout["L"], "--fwhm", "4"]
        np.save(os.path.join(layout["dir"], "x.npy"), np.zeros(10242))
        words = ["--left-surface does not apply", "not CIFTI"]
    elif case == "not CIFTI out":
        args[2] = tmp_path / "out.dscalar.nii"
        words = ["same kind"]
    c, err = run(*args)
    assert c == code, (c, err)
    assert err.count("\n") == 1 and err.startswith("meshlevel: error:") and "Traceback" not in err, err
    for w in words:
        assert w in err, (w, err)
    assert os.listdir(tmp_path) in ([], ["ico.surf.gii"]), os.listdir(tmp_path)


def test_the_api_gives_the_commands_bytes(layout, smoothed, tmp_path):
    import meshlevel
    from meshlevel.flows import Flow
    from meshlevel.io import read_surface
    from meshlevel.io.cifti import read_cifti, write_cifti

    cifti = read_cifti(layout["dtseries"])
    values, rep = meshlevel.smooth_cifti(cifti, {"left": read_surface(layout["L"]), "right": read_surface(layout["R"])},
                                         meshlevel.CiftiSmoothing(Flow("heat"), meshlevel.TimeSpec(fwhm=4.0)))
    assert values.dtype == np.float32 and [s["structure"] for s in rep["structures"]] == [
        "CORTEX_LEFT", "CORTEX_RIGHT", "THALAMUS_LEFT", "THALAMUS_RIGHT"]
    write_cifti(values, str(tmp_path / "api.dtseries.nii"), cifti)
    with open(smoothed[0], "rb") as f:
        assert (tmp_path / "api.dtseries.nii").read_bytes() == f.read()


def test_info_lists_structures_counts_frames_and_units(layout):
    from click.testing import CliRunner

    from meshlevel_cli.main import main

    r = CliRunner().invoke(main, ["info", layout["dtseries"]])
    assert r.exit_code == 0, r.output
    lines = r.stdout.splitlines()
    assert lines[1] == "CIFTI-2 dense series: 100 frames, step 0.72 second, start 0, 20034 grayordinates, float32"
    assert lines[2:6] == ["  CORTEX_LEFT: surface, 9217 of 10242 surface vertices",
                          "  CORTEX_RIGHT: surface, 9217 of 10242 surface vertices",
                          "  THALAMUS_LEFT: volume, 800 voxels", "  THALAMUS_RIGHT: volume, 800 voxels"]
    assert lines[6] == "volume: grid 20×12×12, voxel 2, 2, 2 mm"
    j = json.loads(CliRunner().invoke(main, ["info", layout["dtseries"], "--json"]).stdout)
    assert j["cifti"]["unit"] == "SECOND" and j["cifti"]["maps"] == 100


def test_batch_smooth_takes_cifti_items(layout, smoothed, tmp_path):
    """Two dtseries items by the batch: {stem} drops .dtseries.nii, each output the single command's bytes,
    and a rerun finds them up to date."""
    for k in ("a", "b"):
        shutil.copy(layout["dtseries"], tmp_path / f"{k}.dtseries.nii")
    args = ["batch", "smooth", str(tmp_path / "*.dtseries.nii"), "-d", tmp_path / "out", "-o", "{stem}.s.dtseries.nii",
            "--left-surface", layout["L"], "--right-surface", layout["R"], "--fwhm", "4", "-q"]
    assert run(*args)[0] == 0
    with open(smoothed[0], "rb") as f:
        want = f.read()
    for k in ("a", "b"):
        assert (tmp_path / "out" / f"{k}.s.dtseries.nii").read_bytes() == want
    with open(tmp_path / "out" / "batch-report.json") as f:
        assert json.load(f)["counts"]["ok"] == 2
    assert run(*args)[0] == 0
    with open(tmp_path / "out" / "batch-report.json") as f:
        assert json.load(f)["counts"]["ok"] == 0


@pytest.fixture
def small(tmp_path):
    """A 2,562-vertex sphere (radius 40 mm) as the left cortex less a 10 % cap and as the cerebellum, one
    map of a wave plus noise: a file both backends smooth in a second."""
    from nibabel import cifti2

    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    V, F = icosphere(4)
    V = V * 40.0
    write_surface(Surface(V, F), str(tmp_path / "S.surf.gii"))
    inL = V[:, 0] < np.quantile(V[:, 0], 0.9)
    models = (cifti2.BrainModelAxis.from_mask(inL, name="CortexLeft")
              + cifti2.BrainModelAxis.from_mask(np.ones(len(V), bool), name="Cerebellum"))
    rng = np.random.default_rng(1)
    values = np.concatenate([np.sin(V[inL, 1] / 9.0), np.cos(V[:, 2] / 9.0)]) + 0.3 * rng.standard_normal(len(models))
    save(tmp_path / "x.dscalar.nii", values[None, :], cifti2.ScalarAxis(["m"]), models, "ConnDenseScalar")
    return tmp_path, values


def test_the_cerebellum_surface_and_the_implicit_backend(small):
    """CEREBELLUM as a surface structure takes --cerebellum-surface (refused without it); the level-set
    backend smooths every surface structure too, close to the mesh's result (r ≥ 0.98 each)."""
    import nibabel as nib

    d, u = small
    args = ["smooth", d / "x.dscalar.nii", d / "e.dscalar.nii", "--left-surface", d / "S.surf.gii", "--fwhm", "4"]
    code, err = run(*args)
    assert code == 2 and "CEREBELLUM (2562 of 2562 vertices): give its cerebellum surface" in err, err
    assert not (d / "e.dscalar.nii").exists()
    code, err = run(*args, "--cerebellum-surface", d / "S.surf.gii", "--merged-volume")
    assert code == 2 and "--merged-volume applies to volume structures" in err and err.count("\n") == 1, err
    assert run(*args, "--cerebellum-surface", d / "S.surf.gii", "-q")[0] == 0
    rep = d / "i.json"
    args_i = [*args[:2], d / "i.dscalar.nii", *args[3:], "--cerebellum-surface", d / "S.surf.gii", "--backend",
              "implicit", "--voxel-size", "1", "--report", rep, "-q"]
    assert run(*args_i)[0] == 0
    with open(rep) as f:
        routes = [(s["structure"], s["route"]) for s in json.load(f)["structures"]]
    assert routes == [("CORTEX_LEFT", "surface, implicit backend, scheme closest-point"),
                      ("CEREBELLUM", "surface, implicit backend, scheme closest-point")]
    e = np.asarray(nib.load(d / "e.dscalar.nii").dataobj, np.float64)[0]
    i = np.asarray(nib.load(d / "i.dscalar.nii").dataobj, np.float64)[0]
    axis = nib.load(d / "x.dscalar.nii").header.get_axis(1)
    for name, sl, _ in axis.iter_structures():
        cols = np.arange(len(axis))[sl]
        r = np.corrcoef(e[cols], i[cols])[0, 1]
        print(f"\n{name}: implicit against explicit r = {r:.5f}")
        assert r >= 0.98 and e[cols].std() < 0.95 * u[cols].std()


def test_nan_in_a_cifti_file_is_one_line(small):
    import nibabel as nib
    from nibabel import cifti2

    d, u = small
    bad = u.copy()
    bad[[3, 2400]] = np.nan
    models = nib.load(d / "x.dscalar.nii").header.get_axis(1)
    save(d / "nan.dscalar.nii", bad[None, :], cifti2.ScalarAxis(["m"]), models, "ConnDenseScalar")
    code, err = run("smooth", d / "nan.dscalar.nii", d / "o.dscalar.nii", "--left-surface", d / "S.surf.gii",
                    "--cerebellum-surface", d / "S.surf.gii", "--fwhm", "4")
    assert code == 1 and err.count("\n") == 1 and "NaN or inf values at 2 of 4867 grayordinates" in err, err
    assert not (d / "o.dscalar.nii").exists()
