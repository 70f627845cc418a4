"""Shared helpers of the benchmarks: where things are, how to time a command, GIfTI writing.

Every timing is of a *whole process* (start-up, imports, reading, computing,
writing), measured from just before the child is spawned to just after it is
reaped, with ``time.perf_counter``.  Commands compared with each other are run
*interleaved* in the same loop (A B, B A, A B, ...) so that load from other
users of the machine falls on both sides alike; each side reports its best and
its median over the repeats.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass, field

HERE = os.path.dirname(os.path.abspath(__file__))
WORK = os.path.join(HERE, "_work")          # git-ignored
REPEATS = 5

WB_INSTALL_HINT = (
    "wb_command (Connectome Workbench) was not found on PATH: the baseline comparisons are skipped.\n"
    "  Install it with:  sudo apt-get install connectome-workbench   (Debian/Ubuntu)\n"
    "  or download it from https://www.humanconnectome.org/software/get-connectome-workbench"
)


def meshlevel_exe() -> str:
    """The ``meshlevel`` console script of the Python running this file (next to ``sys.executable``)."""
    bindir = os.path.dirname(sys.executable)
    for name in ("meshlevel", "meshlevel.exe"):
        p = os.path.join(bindir, name)
        if os.path.isfile(p) and os.access(p, os.X_OK):
            return p
    raise SystemExit(
        f"no 'meshlevel' script next to {sys.executable}; install the project into that environment "
        f"(e.g. `{sys.executable} -m pip install -e .`) or run `make bench`"
    )


def wb_command_exe() -> str | None:
    """Path of Connectome Workbench's ``wb_command``, or None when absent."""
    return shutil.which("wb_command")


def work_dir(*parts: str) -> str:
    d = os.path.join(WORK, *parts)
    os.makedirs(d, exist_ok=True)
    return d


class CommandFailed(RuntimeError):
    pass


def run_once(argv: list[str], cwd: str | None = None) -> float:
    """Run ``argv`` to completion; return its wall time in seconds. Raise CommandFailed on a non-zero exit."""
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, stdin=subprocess.DEVNULL)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise CommandFailed(
            f"exit {proc.returncode}: {' '.join(argv)}\n{proc.stderr.decode(errors='replace')[-2000:]}"
        )
    return dt


@dataclass
class Timing:
    """Wall times of the repeats of one command."""

    argv: list[str]
    runs: list[float] = field(default_factory=list)

    @property
    def best(self) -> float:
        return min(self.runs)

    @property
    def median(self) -> float:
        return statistics.median(self.runs)

    def as_dict(self) -> dict:
        return {"best_s": self.best, "median_s": self.median, "runs_s": self.runs, "argv": self.argv}


def time_interleaved(commands: dict[str, list[str]], repeats: int = REPEATS, cwd: str | None = None,
                     warmup: bool = True) -> dict[str, Timing]:
    """Time several commands in one interleaved loop.

    Round k runs the commands in order when k is even and in reverse when it
    is odd (A B, B A, ...), so neither side always runs first on a warm (or
    cold) machine.  One untimed warm-up round first fills the file cache and
    checks that every command succeeds.
    """
    names = list(commands)
    out = {n: Timing(list(commands[n])) for n in names}
    if warmup:
        for n in names:
            run_once(commands[n], cwd)
    for k in range(repeats):
        for n in (names if k % 2 == 0 else names[::-1]):
            out[n].runs.append(run_once(commands[n], cwd))
    return out


def run_json(argv: list[str], cwd: str | None = None) -> dict:
    """Run a command that prints JSON on stdout and parse it."""
    proc = subprocess.run(argv, cwd=cwd, capture_output=True, stdin=subprocess.DEVNULL)
    if proc.returncode != 0:
        raise CommandFailed(f"exit {proc.returncode}: {' '.join(argv)}\n{proc.stderr.decode(errors='replace')[-2000:]}")
    return json.loads(proc.stdout)


def compare(meshlevel: str, reference: str, other: str, mesh: str, cwd: str | None = None) -> dict:
    """``meshlevel compare REFERENCE OTHER --mesh MESH --json`` (area-weighted RMSE, Pearson r, ...)."""
    return run_json([meshlevel, "compare", reference, other, "--mesh", mesh, "--json"], cwd)


def load_average() -> list[float] | None:
    try:
        return list(os.getloadavg())
    except (AttributeError, OSError):
        return None


# ---------------------------------------------------------------------------- GIfTI, written with nibabel directly
# (not through meshlevel.io, so a bug there cannot make both sides of a comparison read the same wrong input)

def write_surf_gii(vertices, faces, path: str) -> None:
    """A GIfTI geometry file: float32 NIFTI_INTENT_POINTSET + int32 NIFTI_INTENT_TRIANGLE."""
    import nibabel as nib
    import numpy as np

    img = nib.gifti.GiftiImage(darrays=[
        nib.gifti.GiftiDataArray(np.asarray(vertices, np.float32), intent="NIFTI_INTENT_POINTSET",
                                 datatype="NIFTI_TYPE_FLOAT32"),
        nib.gifti.GiftiDataArray(np.asarray(faces, np.int32), intent="NIFTI_INTENT_TRIANGLE",
                                 datatype="NIFTI_TYPE_INT32"),
    ])
    nib.save(img, path)


def write_func_gii(values, path: str, intent: str = "NIFTI_INTENT_NONE") -> None:
    """A one-column GIfTI data file (float32)."""
    import nibabel as nib
    import numpy as np

    img = nib.gifti.GiftiImage(darrays=[
        nib.gifti.GiftiDataArray(np.ascontiguousarray(values, np.float32), intent=intent,
                                 datatype="NIFTI_TYPE_FLOAT32"),
    ])
    nib.save(img, path)


def remove(*paths: str) -> None:
    for p in paths:
        if os.path.exists(p):
            os.remove(p)


def gunzip(src: str, dst: str) -> None:
    """Decompress ``src`` (.gz) to ``dst`` unless ``dst`` is already up to date."""
    import gzip

    if os.path.exists(dst) and os.path.getmtime(dst) >= os.path.getmtime(src):
        return
    tmp = dst + ".tmp"
    with gzip.open(src, "rb") as fi, open(tmp, "wb") as fo:
        shutil.copyfileobj(fi, fo)
    os.replace(tmp, dst)


# ---------------------------------------------------------------------------- result records

def result(case: str, *, what: str, ours: Timing | None, baseline: Timing | None = None,
           target: str, passed: bool | None, pearson_r: float | None = None, notes: str = "",
           **extra) -> dict:
    """One row of the results table (also the JSON record).

    ``ratio`` is baseline time / our time (best of the repeats): > 1 means we
    are faster.  ``passed`` is None when the case could not be judged (e.g.
    no baseline installed).
    """
    rec = {
        "case": case,
        "what": what,
        "ours": ours.as_dict() if ours else None,
        "baseline": baseline.as_dict() if baseline else None,
        "ratio": (baseline.best / ours.best) if (ours and baseline) else None,
        "ratio_median": (baseline.median / ours.median) if (ours and baseline) else None,
        "target": target,
        "pass": passed,
        "pearson_r": pearson_r,
        "notes": notes,
    }
    rec.update(extra)
    return rec


def skipped(case: str, what: str, target: str, reason: str) -> dict:
    return result(case, what=what, ours=None, target=target, passed=None, notes=f"skipped: {reason}")
