"""``meshlevel batch`` against shell loops, one worker against two, and the per-item overhead.

Cases (each timed once, whole processes: ``run(repeats)`` ignores ``repeats``, a batch of 100 is its
own repetition):

* ``batch 100 fsaverage5 vs wb loop``: 100 items, fsaverage5 left and right pial (nilearn's, 10242
  vertices each), each with its own noisy sulcal depth (sulc + N(0, 1), seed = item), heat to FWHM
  10 mm. ``meshlevel batch smooth --jobs 2`` against a shell loop over ``wb_command
  -metric-smoothing ... 10 -fwhm`` on the same files: target batch <= 1/3 of the loop's wall time.
* ``batch 100 fsaverage5 vs meshlevel loop``: the same batch against a shell loop over ``meshlevel
  smooth``: target batch <= 1/5.
* ``batch 40 medium: 2 workers vs 1``: 40 icospheres of 10242 vertices with a noisy field, heat FWHM
  0.3, ``--jobs 2`` against ``--jobs 1``: target >= 1.7x.
* ``batch rerun, 40 up to date``: the same batch again without ``--force`` (every record vouches for
  its outputs): target <= 1/10 of the run's wall time.
* ``batch per-item overhead``: 200 items that do almost nothing (``meshlevel --version`` in the
  worker) through :func:`meshlevel.batch.run` on one worker: (wall time) / 200, start-up included;
  target < 20 ms.

Run: ``.venv/bin/python benchmarks/run_all.py --only bench_batch`` (or this file).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import _common as C  # noqa: E402
from bench_explicit import _nilearn_fsaverage5  # noqa: E402

N_ITEMS = 100
N_MEDIUM = 40
FWHM = 10.0


def timed(argv: list[str], cwd: str | None = None, ok=(0,)) -> C.Timing:
    """One run of ``argv`` (a shell loop is ``["bash", "-c", ...]``), its wall time."""
    t0 = time.perf_counter()
    p = subprocess.run(argv, cwd=cwd, capture_output=True, stdin=subprocess.DEVNULL)
    dt = time.perf_counter() - t0
    if p.returncode not in ok:
        tail = p.stderr.decode(errors="replace")[-2000:]
        raise C.CommandFailed(f"exit {p.returncode}: {' '.join(argv)[:300]}\n{tail}")
    return C.Timing(argv=[a[:300] for a in argv], runs=[dt])


def prepare_fsaverage5(work: str) -> list[tuple[str, str, str]] | None:
    """(surface, noisy sulc, output stem) of the 100 items, written into ``work``."""
    import nibabel as nib
    import numpy as np

    d = _nilearn_fsaverage5()
    if d is None:
        return None
    items = []
    for hemi in ("left", "right"):
        surf = os.path.join(work, f"pial_{hemi}.surf.gii")
        C.gunzip(os.path.join(d, f"pial_{hemi}.gii.gz"), surf)
        sulc = np.asarray(nib.load(os.path.join(d, f"sulc_{hemi}.gii.gz")).darrays[0].data, np.float64)
        for _ in range(N_ITEMS // 2):
            seed = len(items)
            func = os.path.join(work, f"sulc_{hemi}_{seed:03d}.func.gii")
            if not os.path.exists(func):
                C.write_func_gii(sulc + np.random.default_rng(seed).standard_normal(sulc.size), func)
            items.append((surf, func, f"{hemi}_{seed:03d}"))
    return items


def cases_fsaverage5(ml: str, wb: str | None) -> list[dict]:
    what = f"{N_ITEMS} fsaverage5 hemispheres (10242 v), per-item noisy sulc, heat FWHM {FWHM:g}"
    work = C.work_dir("batch_fsaverage5")
    items = prepare_fsaverage5(work)
    if items is None:
        reason = "nilearn (with its bundled fsaverage5) is not installed"
        return [C.skipped("batch 100 fsaverage5 vs wb loop", what, "batch <= 1/3 of wb loop", reason),
                C.skipped("batch 100 fsaverage5 vs meshlevel loop", what, "batch <= 1/5 of meshlevel loop", reason)]
    listing = os.path.join(work, "items.csv")
    with open(listing, "w") as f:
        f.write("input,field-file,output\n")
        f.writelines(f"{s},{fn},{stem}.func.gii\n" for s, fn, stem in items)
    out_batch, out_ml, out_wb = (os.path.join(work, n) for n in ("out_batch", "out_loop", "out_wb"))
    for d in (out_batch, out_ml, out_wb):
        shutil.rmtree(d, ignore_errors=True)
        os.makedirs(d)
    batch = timed([ml, "batch", "smooth", "--from-list", listing, "-d", out_batch, "--fwhm", str(FWHM), "-j", "2",
                   "-q"])
    loop = "; ".join(f"{ml} smooth {s} {out_ml}/{stem}.func.gii --field-file {fn} --fwhm {FWHM} -q || exit 1"
                     for s, fn, stem in items)
    ml_loop = timed(["bash", "-c", loop])
    rows = []
    if wb:
        loop = "; ".join(f"{wb} -metric-smoothing {s} {fn} {FWHM} {out_wb}/{stem}.func.gii -fwhm || exit 1"
                         for s, fn, stem in items)
        wb_loop = timed(["bash", "-c", loop])
        cmp = C.compare(ml, os.path.join(out_wb, f"{items[0][2]}.func.gii"),
                        os.path.join(out_batch, f"{items[0][2]}.func.gii"), items[0][0])
        rows.append(C.result("batch 100 fsaverage5 vs wb loop", what=what + " vs a shell loop of wb_command",
                             ours=batch, baseline=wb_loop, target="batch <= 1/3 of wb loop",
                             passed=batch.best <= wb_loop.best / 3, pearson_r=cmp["pearson_r"],
                             notes="r: item 0, batch vs wb_command"))
    else:
        rows.append(C.skipped("batch 100 fsaverage5 vs wb loop", what, "batch <= 1/3 of wb loop", "no wb_command"))
    same = all(open(os.path.join(out_batch, f"{st}.func.gii"), "rb").read()
               == open(os.path.join(out_ml, f"{st}.func.gii"), "rb").read() for _, _, st in items)
    rows.append(C.result("batch 100 fsaverage5 vs meshlevel loop", what=what + " vs a shell loop of meshlevel smooth",
                         ours=batch, baseline=ml_loop, target="batch <= 1/5 of meshlevel loop",
                         passed=batch.best <= ml_loop.best / 5, outputs_identical=same,
                         notes=f"outputs byte-identical to the loop's: {same}"))
    return rows


def case_workers(ml: str) -> dict:
    import numpy as np

    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    work = C.work_dir("batch_medium")
    V, F = icosphere(5, 1.0)
    for k in range(N_MEDIUM):
        path = os.path.join(work, f"m{k:02d}.ply")
        if not os.path.exists(path):
            u = V[:, 2] + 0.2 * np.random.default_rng(k).standard_normal(len(V))
            write_surface(Surface(V, F, {"u": u}), path)
    argv = [ml, "batch", "smooth", os.path.join(work, "m*.ply"), "-d", os.path.join(work, "out"), "--field", "u",
            "--fwhm", "0.3", "--force", "-q"]
    one, two = timed([*argv, "-j", "1"]), timed([*argv, "-j", "2"])
    rerun = timed([a for a in argv if a != "--force"] + ["-j", "2"])  # every item up to date
    return [C.result("batch 40 medium: 2 workers vs 1", what=f"{N_MEDIUM} icospheres ({len(V)} v), heat, --jobs 2 vs 1",
                     ours=two, baseline=one, target="2 workers >= 1.7x 1 worker", passed=one.best >= 1.7 * two.best),
            C.result("batch rerun, 40 up to date", what=f"the same batch again without --force: {N_MEDIUM} items "
                     "skipped by their records", ours=rerun, baseline=two, target="rerun <= 1/10 of the run",
                     passed=rerun.best <= two.best / 10)]


def case_overhead() -> dict:
    import tempfile

    from meshlevel.batch import Item, run
    from meshlevel_cli.batch import run_item

    n = 200
    with tempfile.TemporaryDirectory(dir=C.work_dir()) as d:
        items = [Item(id=f"i{k:03d}", args=("--version",), inputs=(), outputs=(os.path.join(d, f"none{k}"),),
                      options_hash="0" * 16, log=os.path.join(d, "logs", f"i{k:03d}.log")) for k in range(n)]
        t0 = time.perf_counter()
        run(items, run_item, {}, jobs=1, state_dir=os.path.join(d, "state"))
        wall = time.perf_counter() - t0
    per_item = wall / n
    return C.result("batch per-item overhead", what=f"{n} near-empty items on one worker: wall / {n}",
                    ours=C.Timing(argv=["meshlevel.batch.run"], runs=[per_item]), target="< 20 ms per item",
                    passed=per_item < 0.020, notes=f"{1000 * per_item:.2f} ms per item, start-up included")


def run(repeats: int = C.REPEATS) -> list[dict]:
    ml = C.meshlevel_exe()
    return [*cases_fsaverage5(ml, C.wb_command_exe()), *case_workers(ml), case_overhead()]


if __name__ == "__main__":
    import json

    for row in run():
        print(json.dumps({k: row[k] for k in ("case", "ratio", "target", "pass", "notes")}))
