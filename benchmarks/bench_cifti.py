"""CIFTI grayordinates against ``wb_command -cifti-smoothing``: the 91k layout of HCP and fMRIPrep.

Two 40,962-vertex icospheres (radius 70 mm, one a hemisphere) each less a medial-wall cap (27.5 % of its
vertices, leaving ≈ 29,700 grayordinates a side, as fs_LR 32k's cortex), plus ≈ 30,000 voxels of six
touching subcortical blocks on a 2 mm grid; 100 and 1,200 float32 frames (a travelling wave plus N(0, 1)
noise), FWHM 4 mm on the surfaces and in the volume:

    meshlevel smooth in.dtseries.nii out.dtseries.nii --left-surface L --right-surface R --fwhm 4
    wb_command -cifti-smoothing in.dtseries.nii 4 4 COLUMN wb.dtseries.nii -fwhm -left-surface L -right-surface R

Target: ≤ 1.0× wb_command's wall time and ≤ 1.5× its peak memory. Each pair of whole processes is timed
interleaved (best and median of the repeats); each run's peak RSS is ``/usr/bin/time``'s ``%M``: a child
spawned by this (large) Python process would report at least this process's RSS at the spawn as its
``ru_maxrss`` (Linux keeps the high-water mark of the address space the child replaces at exec). r is the
smallest per-frame Pearson correlation with wb_command's result over all grayordinates.
"""

from __future__ import annotations

import os
import statistics
import tempfile

import _common as C
from bench_memory import run_measured

FWHM = 4.0
SUBDIVISIONS = 6          # 40,962 vertices
RADIUS = 70.0
WALL = 0.275              # the fraction of each sphere's vertices in its medial-wall cap
FRAME_COUNTS = (100, 1200)


def _layout():
    """(left and right sphere vertices and faces, their cortex masks, the six blocks' masks, the affine)."""
    import numpy as np

    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(SUBDIVISIONS, RADIUS)
    VL, VR = V + [-75.0, 0, 0], V + [75.0, 0, 0]
    inL = V[:, 0] < np.quantile(V[:, 0], 1 - WALL)       # the cap nearest the midline is the wall
    inR = V[:, 0] > np.quantile(V[:, 0], WALL)
    shape = (91, 109, 91)
    blocks = []
    for k in range(6):  # six touching 16 × 18 × 18 blocks (5,184 voxels each): 31,104 voxels
        m = np.zeros(shape, bool)
        i0, j0 = 22 + 16 * (k % 3), 36 + 18 * (k // 3)
        m[i0:i0 + 16, j0:j0 + 18, 30:48] = True
        blocks.append(m)
    affine = np.array([[2.0, 0, 0, -90], [0, 2.0, 0, -126], [0, 0, 2.0, -72], [0, 0, 0, 1]])
    return (VL, VR, F), (inL, inR), blocks, affine


def prepare(work: str, frames: int) -> tuple[str, str, str]:
    """in{frames}.dtseries.nii and the two surfaces L.surf.gii, R.surf.gii in ``work``."""
    import numpy as np
    from nibabel import cifti2

    L, R = os.path.join(work, "L.surf.gii"), os.path.join(work, "R.surf.gii")
    path = os.path.join(work, f"in{frames}.dtseries.nii")
    if all(os.path.exists(p) for p in (L, R, path)):
        return path, L, R
    (VL, VR, F), (inL, inR), blocks, affine = _layout()
    C.write_surf_gii(VL, F, L)
    C.write_surf_gii(VR, F, R)
    names = ["ThalamusLeft", "ThalamusRight", "CaudateLeft", "CaudateRight", "PutamenLeft", "PutamenRight"]
    models = (cifti2.BrainModelAxis.from_mask(inL, name="CortexLeft")
              + cifti2.BrainModelAxis.from_mask(inR, name="CortexRight"))
    for name, m in zip(names, blocks):
        models = models + cifti2.BrainModelAxis.from_mask(m, name=name, affine=affine)
    ijk = np.concatenate([np.argwhere(m) for m in blocks])
    xyz = np.concatenate([VL[inL], VR[inR], ijk * 2.0 + affine[:3, 3]])
    rng = np.random.default_rng(0)
    data = np.empty((frames, xyz.shape[0]), np.float32)
    for a in range(0, frames, 100):  # in blocks of frames: the float64 wave of all 1,200 would be 880 MB
        phase = np.linspace(0, 6, frames)[a:a + 100, None]
        wave = np.sin(xyz[None, :, 1] / 9.0 + xyz[None, :, 0] / 7.0 + phase)
        data[a:a + 100] = 100.0 + 5.0 * wave + rng.standard_normal(wave.shape)
    img = cifti2.Cifti2Image(data, header=(cifti2.SeriesAxis(0.0, 0.72, frames, unit="SECOND"), models))
    img.nifti_header.set_intent("ConnDenseSeries")
    img.to_filename(path)
    return path, L, R


TIME = "/usr/bin/time"


def measured(argv: list[str], cwd: str) -> dict:
    """bench_memory.run_measured's wall time of ``argv``, with the peak RSS (bytes) /usr/bin/time saw."""
    with tempfile.NamedTemporaryFile("r", suffix=".rss", dir=cwd) as f:
        rep = run_measured([TIME, "-f", "%M", "-o", f.name, *argv], cwd=cwd)
        rep["peak_rss_bytes"] = int(f.read().split()[-1]) * 1024
    return rep


def _min_frame_r(a: str, b: str) -> float:
    import nibabel as nib
    import numpy as np

    A = np.asarray(nib.load(a).dataobj, np.float64)
    B = np.asarray(nib.load(b).dataobj, np.float64)
    A -= A.mean(axis=1, keepdims=True)
    B -= B.mean(axis=1, keepdims=True)
    return float(((A * B).sum(1) / np.sqrt((A * A).sum(1) * (B * B).sum(1))).min())


def _case(work: str, frames: int, wb: str | None, ml: str, repeats: int) -> dict:
    name = f"91k-like CIFTI {frames} frames FWHM 4"
    what = f"two 40962-vertex spheres less walls + 31104 voxels, {frames} float32 frames, FWHM 4 surface and volume"
    target = "time <= 1.0x wb, peak memory <= 1.5x wb"
    if wb is None or not os.path.exists(TIME):
        return C.skipped(name, what, target, "wb_command not installed" if wb is None else f"no {TIME}")
    src, L, R = prepare(work, frames)
    out, ref = os.path.join(work, "ours.dtseries.nii"), os.path.join(work, "wb.dtseries.nii")
    ours = [ml, "smooth", src, out, "--left-surface", L, "--right-surface", R, "--fwhm", str(FWHM), "-q"]
    base = [wb, "-cifti-smoothing", src, str(FWHM), str(FWHM), "COLUMN", ref, "-fwhm", "-left-surface", L,
            "-right-surface", R]
    runs: dict[str, list[dict]] = {"ours": [], "baseline": []}
    for argv in (ours, base):  # warm-up: the file cache, and both commands succeed
        measured(argv, cwd=work)
    for k in range(repeats):
        for key, argv in ((("ours", ours), ("baseline", base)) if k % 2 == 0 else (("baseline", base), ("ours", ours))):
            runs[key].append(measured(argv, cwd=work))
    t_ours = C.Timing(ours, [r["wall_s"] for r in runs["ours"]])
    t_base = C.Timing(base, [r["wall_s"] for r in runs["baseline"]])
    mem_ours = statistics.median(r["peak_rss_bytes"] for r in runs["ours"])
    mem_base = statistics.median(r["peak_rss_bytes"] for r in runs["baseline"])
    mem_ratio = mem_ours / mem_base
    return C.result(name, what=what, ours=t_ours, baseline=t_base, target=target,
                    passed=(t_ours.best <= t_base.best and mem_ratio <= 1.5),
                    pass_median=(t_ours.median <= t_base.median and mem_ratio <= 1.5), pearson_r=_min_frame_r(ref, out),
                    peak_rss_ours_mb=mem_ours / 2**20, peak_rss_baseline_mb=mem_base / 2**20, memory_ratio=mem_ratio,
                    notes=f"peak RSS {mem_ours / 2**20:.0f} MB vs {mem_base / 2**20:.0f} MB; r is the smallest "
                          "per-frame correlation over all grayordinates")


def run(repeats: int = C.REPEATS) -> list[dict]:
    """The 91k-like layout at 100 and 1,200 frames."""
    ml, wb = C.meshlevel_exe(), C.wb_command_exe()
    work = C.work_dir("cifti91k")
    return [_case(work, frames, wb, ml, repeats) for frames in FRAME_COUNTS]
