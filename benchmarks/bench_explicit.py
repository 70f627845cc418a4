"""Explicit (triangle-mesh) backend against Connectome Workbench's ``wb_command -metric-smoothing``.

Cases and their targets:

* ``fsaverage5 heat FWHM 9.4``: the fsaverage5 left pial surface (10242
  vertices, shipped inside nilearn) with its sulcal depth, heat smoothing to a
  Gaussian FWHM of 9.4 mm on both sides.  Agreement Pearson r >= 0.999 and our
  whole-process time at most 2x wb_command's.
* ``ico7 heat sigma 2``: an icosphere of 7 subdivisions, radius 100 mm
  (163842 vertices), a smooth pattern plus white noise, heat to sigma = 2 mm
  (t = sigma^2/2 = 2).  At least 5x faster than wb_command; r reported.
* ``ico7 Beltrami beta 0.1``: the same mesh and field, Beltrami flow beta = 0.1
  to t = 2.  Under 3 s whole process (no baseline: wb_command has no such
  flow; r against wb_command's heat result is shown for information, since
  beta = 0.1 is close to heat on this field).
* ``GIfTI start-up``: what reading and writing GIfTI through nibabel adds to a
  single-file run (batch runs pay the import once): a Python that imports
  numpy, nibabel and meshlevel.io and reads the case's surface and data and
  writes the data (as ``smooth`` does), against one that imports numpy alone.
  Information only (no target); the difference is printed in the notes.

Timings are whole processes, best (and median) of N interleaved repeats.
"""

from __future__ import annotations

import math
import os
import sys

import _common as C

FWHM_FS = 9.4
SIGMA_ICO = 2.0
T_ICO = SIGMA_ICO ** 2 / 2            # heat time: sigma^2 = 2 t
BETA = 0.1


def _nilearn_fsaverage5() -> str | None:
    try:
        import nilearn
    except ImportError:
        return None
    d = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
    return d if os.path.exists(os.path.join(d, "pial_left.gii.gz")) else None


def prepare_fsaverage5(work: str) -> tuple[str, str] | None:
    """Decompress the fsaverage5 left pial surface and sulcal depth into ``work`` (wb_command reads no .gz)."""
    d = _nilearn_fsaverage5()
    if d is None:
        return None
    surf, func = os.path.join(work, "pial.surf.gii"), os.path.join(work, "sulc.func.gii")
    C.gunzip(os.path.join(d, "pial_left.gii.gz"), surf)
    C.gunzip(os.path.join(d, "sulc_left.gii.gz"), func)
    return surf, func


def ico7_field(V):
    """A smooth pattern whose wavelengths (21-31 mm) a sigma = 2 mm Gaussian visibly damps, plus N(0, 0.5^2)."""
    import numpy as np

    rng = np.random.default_rng(20240607)
    x, y, z = np.asarray(V, float).T
    smooth = np.sin(0.3 * x) * np.cos(0.2 * y) + 0.5 * np.cos(0.25 * z)
    return smooth + 0.5 * rng.standard_normal(len(V))


def prepare_ico7(work: str) -> tuple[str, str]:
    """Write ico7.surf.gii (radius 100 mm, 163842 vertices) and f.func.gii (deterministic) into ``work``."""
    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(7, 100.0)
    assert len(V) == 163842, len(V)
    surf, func = os.path.join(work, "ico7.surf.gii"), os.path.join(work, "f.func.gii")
    C.write_surf_gii(V, F, surf)
    C.write_func_gii(ico7_field(V), func)
    return surf, func


def _read_func(path: str):
    import nibabel as nib
    import numpy as np

    return np.asarray(nib.load(path).darrays[0].data, dtype=np.float64)


def _change_r(inp: str, a: str, b: str) -> float:
    """Pearson r (unweighted) of what each side removed: (input - a) vs (input - b)."""
    import numpy as np

    u = _read_func(inp)
    return float(np.corrcoef(u - _read_func(a), u - _read_func(b))[0, 1])


def _heat_case(case: str, what: str, work: str, surf: str, func: str, ours_extra: list[str],
               wb_args: list[str], wb: str | None, ml: str, repeats: int, judge, target: str) -> dict:
    out, ref = os.path.join(work, "ours.func.gii"), os.path.join(work, "wb.func.gii")
    C.remove(out, ref)                       # no stale result can stand in for a fresh one
    ours_argv = [ml, "smooth", surf, out, "--field-file", func, *ours_extra]
    cmds = {"ours": ours_argv}
    if wb:
        cmds["baseline"] = [wb, "-metric-smoothing", surf, func, *wb_args[:1], ref, *wb_args[1:]]
    t = C.time_interleaved(cmds, repeats, cwd=work)
    ours, base = t["ours"], t.get("baseline")
    if base is None:
        return C.result(case, what=what, ours=ours, target=target, passed=None,
                        notes="baseline skipped: wb_command not installed")
    cmp = C.compare(ml, ref, out, surf, cwd=work)
    r = cmp["pearson_r"]
    return C.result(case, what=what, ours=ours, baseline=base, target=target,
                    passed=judge(ours.best, base.best, r), pass_median=judge(ours.median, base.median, r),
                    pearson_r=r, compare=cmp, pearson_r_of_change=_change_r(func, ref, out))


def case_fsaverage5(wb, ml, repeats, operator: str | None = None) -> dict:
    """The default command (``--backend auto`` picks the operator: intrinsic Delaunay on this pial,
    9.9 % of whose edges are non-Delaunay), or with ``--operator`` given."""
    case = "fsaverage5 heat FWHM 9.4" + (f" --operator {operator}" if operator else "")
    what = "lh pial (10242 v) sulc, heat to FWHM 9.4 mm vs wb -metric-smoothing -fwhm"
    target = "ours <= 2x wb; r >= 0.999"
    work = C.work_dir("fsaverage5")
    files = prepare_fsaverage5(work)
    if files is None:
        return C.skipped(case, what, target, "nilearn (with its bundled fsaverage5) is not installed")
    surf, func = files
    extra = ["--operator", operator] if operator else []
    rec = _heat_case(case, what, work, surf, func, ["--fwhm", str(FWHM_FS), *extra], [str(FWHM_FS), "-fwhm"], wb,
                     ml, repeats, lambda o, b, r: (o <= 2 * b) and (r >= 0.999), target)
    rec.update(n_vertices=10242, fwhm_mm=FWHM_FS)
    return rec


def case_ico7_heat(wb, ml, repeats, files) -> dict:
    case = "ico7 heat sigma 2"
    what = "icosphere(7) r=100 mm (163842 v), smooth+noise, heat sigma 2 mm vs wb -metric-smoothing (sigma)"
    target = "wb/ours >= 5 (r reported)"
    work = C.work_dir("ico7")
    surf, func = files
    rec = _heat_case(case, what, work, surf, func, ["--time", repr(T_ICO)], [repr(SIGMA_ICO)], wb, ml,
                     repeats, lambda o, b, r: b / o >= 5, target)
    rec.update(n_vertices=163842, sigma_mm=SIGMA_ICO, time=T_ICO,
               fwhm_mm=2 * math.sqrt(2 * math.log(2)) * SIGMA_ICO)
    return rec


def case_ico7_beltrami(wb, ml, repeats, files) -> dict:
    case = f"ico7 Beltrami beta {BETA}"
    what = f"same mesh and field, Beltrami beta {BETA} to t = {T_ICO:g} (no baseline)"
    target = "ours < 3 s"
    work = C.work_dir("ico7")
    surf, func = files
    out = os.path.join(work, "beltrami.func.gii")
    C.remove(out)
    argv = [ml, "smooth", surf, out, "--field-file", func, "--flow", "beltrami", "--beta", repr(BETA),
            "--time", repr(T_ICO)]
    ours = C.time_interleaved({"ours": argv}, repeats, cwd=work)["ours"]
    extra, r, notes = {}, None, ""
    ref = os.path.join(work, "wb.func.gii")
    if wb and os.path.exists(ref):           # written by the heat case just before
        cmp = C.compare(ml, ref, out, surf, cwd=work)
        r = cmp["pearson_r"]
        extra = {"compare_vs_wb_heat": cmp}
        notes = "r is against wb_command's heat (sigma 2) result: information only"
    return C.result(case, what=what, ours=ours, target=target, passed=ours.best < 3.0,
                    pass_median=ours.median < 3.0, pearson_r=r, notes=notes, n_vertices=163842,
                    beta=BETA, time=T_ICO, **extra)


_GIFTI_RUN = """
import sys
import numpy
import nibabel
from meshlevel.io.gifti import read_gifti_data, read_gifti_surface, write_gifti_data
s = read_gifti_surface(sys.argv[1])
write_gifti_data(read_gifti_data(sys.argv[2]), sys.argv[3])
"""


def case_gifti_startup(name: str, work: str, surf: str, func: str, repeats: int) -> dict:
    """Whole-process cost of one GIfTI decoder (nibabel) in a run: import, read the surface and the
    data, write the data, over a bare ``import numpy`` process."""
    case = f"GIfTI start-up, {name}"
    what = "python: import numpy + nibabel + meshlevel.io, read surface and data, write data; vs import numpy"
    out = os.path.join(work, "gifti_startup.func.gii")
    t = C.time_interleaved({"ours": [sys.executable, "-c", _GIFTI_RUN, surf, func, out],
                            "baseline": [sys.executable, "-c", "import numpy"]}, repeats, cwd=work)
    ours, base = t["ours"], t["baseline"]
    C.remove(out)
    return C.result(case, what=what, ours=ours, baseline=base, target="information", passed=None,
                    notes=(f"GIfTI costs {ours.best - base.best:.3f} s (best), "
                           f"{ours.median - base.median:.3f} s (median) per run"),
                    gifti_cost_best_s=ours.best - base.best, gifti_cost_median_s=ours.median - base.median)


def run(repeats: int = C.REPEATS) -> list[dict]:
    """Run every explicit-backend case; one result record each (see _common.result)."""
    ml = C.meshlevel_exe()
    wb = C.wb_command_exe()
    rows = [case_fsaverage5(wb, ml, repeats), case_fsaverage5(wb, ml, repeats, "cotan")]
    files = prepare_ico7(C.work_dir("ico7"))
    rows.append(case_ico7_heat(wb, ml, repeats, files))
    rows.append(case_ico7_beltrami(wb, ml, repeats, files))
    fs = C.work_dir("fsaverage5")
    if os.path.exists(os.path.join(fs, "sulc.func.gii")):
        rows.append(case_gifti_startup("fsaverage5", fs, "pial.surf.gii", "sulc.func.gii", repeats))
    rows.append(case_gifti_startup("ico7", C.work_dir("ico7"), *(os.path.basename(f) for f in files), repeats))
    return rows
