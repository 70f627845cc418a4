"""Time series on the surface against ``wb_command -metric-smoothing``: a BOLD run's shape.

* fsaverage5 left pial, 600 float32 frames (one TIME_SERIES DataArray each), heat FWHM 6 mm, GIfTI in
  and out: target ≤ 1.0× wb_command's wall time and ≤ 1.5× its peak memory.
* The same inside a cortex mask (``--roi`` against ``-roi``): no slower than without.

Each pair of whole processes is timed interleaved (best and median of the repeats), each run's own
peak RSS from ``os.wait4``; r is the smallest per-frame Pearson correlation with wb_command's result.
"""

from __future__ import annotations

import os
import statistics

import _common as C
from bench_explicit import prepare_fsaverage5
from bench_memory import run_measured

FRAMES = 600
FWHM = 6.0


def prepare_frames(work: str, surf: str) -> tuple[str, str]:
    """bold.func.gii (600 float32 frames of a slow wave plus noise) and roi.func.gii (a 0/1 mask cutting the
    medial side away) beside ``surf``."""
    import nibabel as nib
    import numpy as np

    bold, roi = os.path.join(work, "bold600.func.gii"), os.path.join(work, "roi.func.gii")
    if os.path.exists(bold) and os.path.exists(roi):
        return bold, roi
    V = np.asarray(nib.load(surf).darrays[0].data, dtype=np.float64)
    rng = np.random.default_rng(0)
    slow = np.sin(V[:, [1]] / 9.0 + np.linspace(0, 6, FRAMES)[None, :])
    data = (100.0 + 5.0 * slow + rng.normal(size=(len(V), FRAMES))).astype(np.float32)
    meta = nib.gifti.GiftiMetaData({"TimeStep": "800", "AnatomicalStructurePrimary": "CortexLeft"})
    arrays = [nib.gifti.GiftiDataArray(data[:, k], intent="NIFTI_INTENT_TIME_SERIES", datatype="NIFTI_TYPE_FLOAT32")
              for k in range(FRAMES)]
    nib.save(nib.gifti.GiftiImage(darrays=arrays, meta=meta), bold)
    C.write_func_gii((V[:, 0] < -12.0).astype(np.float32), roi)
    return bold, roi


def _min_frame_r(a: str, b: str, roi: str | None) -> float:
    """The smallest per-frame Pearson r of two runs, over the mask's vertices when there is one (outside it
    wb_command writes zeros and we keep the input)."""
    import nibabel as nib
    import numpy as np

    A = np.stack([d.data for d in nib.load(a).darrays], 1).astype(np.float64)
    B = np.stack([d.data for d in nib.load(b).darrays], 1).astype(np.float64)
    if roi is not None:
        inside = np.asarray(nib.load(roi).darrays[0].data) > 0
        A, B = A[inside], B[inside]
    return float(min(np.corrcoef(A[:, k], B[:, k])[0, 1] for k in range(A.shape[1])))


def _case(name: str, work: str, surf: str, bold: str, roi: str | None, wb: str | None, ml: str, repeats: int) -> dict:
    what = f"fsaverage5 pial, {FRAMES} float32 frames, heat FWHM {FWHM:g}" + (" inside a mask" if roi else "")
    target = "time <= 1.0x wb, peak memory <= 1.5x wb"
    out, ref = os.path.join(work, "frames_ours.func.gii"), os.path.join(work, "frames_wb.func.gii")
    ours = [ml, "smooth", surf, out, "--field-file", bold, "--fwhm", str(FWHM), "-q"] + (["--roi", roi] if roi else [])
    if wb is None:
        return C.skipped(name, what, target, "wb_command not installed")
    base = [wb, "-metric-smoothing", surf, bold, str(FWHM), ref, "-fwhm"] + (["-roi", roi] if roi else [])
    runs: dict[str, list[dict]] = {"ours": [], "baseline": []}
    for argv in (ours, base):  # warm-up: the file cache, and both commands succeed
        run_measured(argv, cwd=work)
    for k in range(repeats):
        for key, argv in ((("ours", ours), ("baseline", base)) if k % 2 == 0 else (("baseline", base), ("ours", ours))):
            runs[key].append(run_measured(argv, cwd=work))
    t_ours, t_base = C.Timing(ours, [r["wall_s"] for r in runs["ours"]]), C.Timing(base, [r["wall_s"] for r in
                                                                                        runs["baseline"]])
    mem_ours = statistics.median(r["peak_rss_bytes"] for r in runs["ours"])
    mem_base = statistics.median(r["peak_rss_bytes"] for r in runs["baseline"])
    r = _min_frame_r(ref, out, roi)
    mem_ratio = mem_ours / mem_base
    return C.result(name, what=what, ours=t_ours, baseline=t_base, target=target,
                    passed=(t_ours.best <= t_base.best and mem_ratio <= 1.5),
                    pass_median=(t_ours.median <= t_base.median and mem_ratio <= 1.5), pearson_r=r,
                    peak_rss_ours_mb=mem_ours / 2**20, peak_rss_baseline_mb=mem_base / 2**20,
                    memory_ratio=mem_ratio, notes=f"peak RSS {mem_ours / 2**20:.0f} MB vs {mem_base / 2**20:.0f} MB; "
                                                  f"r is the smallest per-frame correlation")


def run(repeats: int = C.REPEATS) -> list[dict]:
    """Both cases: the whole surface and inside a mask."""
    ml, wb = C.meshlevel_exe(), C.wb_command_exe()
    work = C.work_dir("fsaverage5")
    files = prepare_fsaverage5(work)
    if files is None:
        return [C.skipped("fsaverage5 600 frames", "BOLD-shaped run", "-", "nilearn's fsaverage5 is not installed")]
    surf = files[0]
    bold, roi = prepare_frames(work, surf)
    return [_case(f"fsaverage5 {FRAMES} frames heat FWHM 6", work, surf, bold, None, wb, ml, repeats),
            _case(f"fsaverage5 {FRAMES} frames heat FWHM 6 --roi", work, surf, bold, roi, wb, ml, repeats)]
