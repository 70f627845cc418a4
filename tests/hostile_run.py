"""The hostile-input run: the ``meshlevel`` console script against inputs and machines built to do harm.

    .venv/bin/python tests/hostile_run.py [--out DIR] [--only CATEGORY,...] [--no-mount] [--jobs N]

Builds every case's files in a temporary folder (DIR with ``--out``: kept for inspection), runs the real
console script (``bin/meshlevel`` beside this interpreter) as a subprocess over each, and prints one row
a run:

    case | exit | first stderr line | files left | inputs unchanged

Each row is checked against its promise, and a row that does not keep it is marked ``NOT AS PROMISED``
with the reasons (its whole stderr is printed after the table):

* refused: exit 1 (data, environment), 2 (usage), 130 or 143 (signals); exactly one line on stderr,
  ``meshlevel: error: …``, no traceback and no warning; nothing new in the case's folder (no output,
  no ``.meshlevel-tmp-*`` temporary, no folder a refused batch made; a batch whose item ran may keep its
  bookkeeping: logs/, .meshlevel-batch/, batch-report.json); every file that was there keeps its bytes.
* completes (a rerun after a failure of the environment, a batch over damaged records): exit 0, no
  traceback or error line, the outputs there, no temporary left, the inputs' bytes unchanged.
* killed (``kill -9`` of a batch's parent): within 2 s no process of the batch is alive (its
  descendants, read from /proc before the kill); the rerun at once then completes with the bytes of a
  clean run in another folder.

The categories (:data:`CATEGORIES`): batch collisions and escapes, a second batch on a locked folder,
kill -9 and the rerun, a full disk and a read-only file system for every writing command (each followed
by the rerun that completes the item once the space is back or the file system writable), damaged
batch records, hostile GIfTI / NIfTI / .npz / CIFTI inputs, numeric extremes, degenerate geometry and
Dask schedulers that cannot be used.

A full disk is a real 64 KiB tmpfs filled to its last byte (for the rerun the filler is removed and
the tmpfs grown to 1 MiB: a level set needs more than 64 KiB), a read-only file system a tmpfs
remounted read-only, then read-write for the rerun (``mount`` needs root). Where mounting is
impossible (or with ``--no-mount``) the kernel refuses the writes another way, said in the case's
name: a file-size limit of 0 bytes (RLIMIT_FSIZE: EFBIG, "File too large") for the full disk, and a
folder of mode 0555 for the read-only one (EACCES; a root process is started without
CAP_DAC_OVERRIDE so that the mode binds it).

Exit status 0 when every row keeps its promise, 1 otherwise (the summary line says how many do not).
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import dataclasses
import errno
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ML = os.path.join(os.path.dirname(sys.executable), "meshlevel")

#: The exits of a refusal: data or environment, usage, SIGINT, SIGTERM.
REFUSED = (1, 2, 130, 143)
#: Seconds a command may take before it is killed and its row marked (work that should have been refused).
TIMEOUT = 20.0
#: Seconds within which every process of a batch killed with SIGKILL must be gone.
DEATH = 2.0
#: The size of the full disk (a tmpfs), and the size it is grown to when space is freed (and of the
#: read-only one): room for the largest output of a rerun.
TMPFS_SIZE = "64k"
ROOM = "1m"

CATEGORIES = ("batch collision", "batch escape", "batch lock", "kill -9", "disk full", "read-only",
              "batch records", "hostile GIfTI", "hostile NIfTI", "hostile npz", "CIFTI", "numeric extremes",
              "degenerate geometry", "scheduler")

HEADER = "case | exit | first stderr line | files left | inputs unchanged"

#: Files of a batch's own bookkeeping in its DIR (not outputs): what a batch whose items ran may leave.
BOOKKEEPING = re.compile(r"(logs(/[^/]+)?|\.meshlevel-batch(/[^/]+)?|batch-report\.json)")


def bookkeeping_of(folder: str) -> Callable[[str], bool]:
    """Whether a path is the batch folder ``folder`` or its :data:`BOOKKEEPING` (paths relative to the case)."""
    return lambda p: p == folder or (p.startswith(folder + "/") and bool(BOOKKEEPING.fullmatch(p[len(folder) + 1:])))


#: Starts the console script with a refusal of the kernel set first (argv: how, then the command):
#: "fsize" a file-size limit of 0 bytes, "no-dac-override" (root only) no CAP_DAC_OVERRIDE, so that
#: a folder's mode 0555 refuses root's writes too.
LAUNCHER = r"""
import ctypes, os, resource, sys
how, argv = sys.argv[1], sys.argv[2:]
if how == "fsize":
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
elif how == "no-dac-override" and os.geteuid() == 0:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(24, 1, 0, 0, 0) != 0:  # PR_CAPBSET_DROP, CAP_DAC_OVERRIDE
        sys.exit("launcher: cannot drop CAP_DAC_OVERRIDE: " + os.strerror(ctypes.get_errno()))
os.execv(argv[0], argv)
"""


# ---------------------------------------------------------------------------------------- running


@dataclasses.dataclass
class Result:
    """One run of the console script: ``code`` its exit status (negative: killed by that signal; None:
    still running after its timeout, then killed), ``stderr`` what it said there."""

    code: int | None
    stderr: str
    seconds: float


def meshlevel(args: Sequence[str], cwd: str, *, env: dict | None = None, refusal: str | None = None,
              timeout: float = TIMEOUT) -> Result:
    """Run ``meshlevel ARGS`` in ``cwd`` (stdout discarded), in a session of its own so that a timeout
    kills it with everything it started; ``refusal`` a :data:`LAUNCHER` refusal set first."""
    argv = [ML, *map(str, args)]
    if refusal:
        argv = [sys.executable, "-c", LAUNCHER, refusal, *argv]
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, errors="replace", env=env, start_new_session=True)
    try:
        _, err = proc.communicate(timeout=timeout)
        code = proc.returncode
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        _, err = proc.communicate()
        code = None
    return Result(code, err, time.monotonic() - t0)


def snapshot(folder: str) -> dict[str, str]:
    """Every path below ``folder`` (relative) -> what it is: a file's sha256, "link to X", "folder"."""
    out = {}
    for d, dirs, files in os.walk(folder):
        for n in dirs + files:
            p = os.path.join(d, n)
            rel = os.path.relpath(p, folder)
            if os.path.islink(p):
                out[rel] = "link to " + os.readlink(p)
            elif os.path.isdir(p):
                out[rel] = "folder"
            else:
                try:
                    with open(p, "rb") as f:
                        out[rel] = hashlib.sha256(f.read()).hexdigest()
                except OSError as err:
                    out[rel] = f"unreadable: {err.strerror}"
    return out


@dataclasses.dataclass
class Row:
    """One case's run and what it left; :meth:`broken` lists how it does not keep its promise."""

    category: str
    case: str
    promise: str  # "refused", "completes" or "killed"
    result: Result
    left: list[str]
    changed: list[str]  # files that were there before the run whose bytes changed (or that went)
    problems: list[str] = dataclasses.field(default_factory=list)  # the case's own checks
    said: tuple[str, ...] = ("meshlevel: error: ",)  # how each line of a refusal's stderr begins

    def lines(self) -> list[str]:
        return self.result.stderr.strip().splitlines()

    def broken(self) -> list[str]:
        out = list(self.problems)
        r, lines = self.result, self.lines()
        if r.code is None:
            out.append(f"still running after {TIMEOUT:.0f} s (killed)")
        if "Traceback" in r.stderr:
            out.append("a traceback")
        if self.promise == "refused":
            if r.code is not None and r.code not in REFUSED:
                out.append(f"exit {r.code}")
            if len(lines) != len(self.said):
                out.append(f"{len(lines)} stderr lines")
            elif not all(ln.startswith(head) for ln, head in zip(lines, self.said)):
                out.append(f"not {' + '.join(repr(h.strip()) for h in self.said)} lines")
            if "Warning" in r.stderr:
                out.append("a warning")
        elif self.promise == "completes":
            if r.code is not None and r.code != 0:
                out.append(f"exit {r.code}")
            if any(ln.startswith("meshlevel: error") for ln in lines):
                out.append("an error line")
        if self.left:
            out.append("files left" if self.promise != "killed" else "processes alive")
        if self.changed:
            out.append("inputs changed")
        return out

    def line(self) -> str:
        r, lines = self.result, self.lines()
        code = "timeout" if r.code is None else str(r.code)
        first = lines[0] if lines else ""
        if len(first) > 220:
            first = first[:219] + "…"
        if len(lines) > 1:
            first += f" (+{len(lines) - 1} lines)"
        left = ", ".join(self.left[:6]) + (f" (+{len(self.left) - 6})" if len(self.left) > 6 else "") or "none"
        row = f"{self.category}: {self.case} | {code} | {first} | {left} | {'yes' if not self.changed else 'NO'}"
        broken = self.broken()
        return row + (f"  << NOT AS PROMISED: {'; '.join(broken)}" if broken else "")


def run_case(category: str, case: str, folder: str, args: Sequence[str], *, promise: str = "refused",
             inputs: str = "", new_ok: Callable[[str], bool] | None = None, outputs: Sequence[str] = (),
             checks: Callable[[Result], list[str]] | None = None, said: tuple[str, ...] = ("meshlevel: error: ",),
             **run: object) -> Row:
    """Run ``meshlevel ARGS`` in ``folder`` and judge what it left there.

    ``inputs`` the subfolder whose files must keep their bytes ("" the whole folder: a refusal must
    change nothing); ``new_ok(path)`` whether a path the run made is allowed (default: none for a
    refusal, all but temporaries for a completing run); ``outputs`` the files a completing run must
    have made; ``checks(result)`` the case's own promises, the ones not kept in words; ``said`` how
    each line of a refusal's stderr begins (one ``meshlevel: error:`` line; a batch whose item failed
    says one line of the item, then its summary); ``run`` more keywords of :func:`meshlevel`."""
    before = snapshot(folder)
    result = meshlevel(args, folder, **run)
    after = snapshot(folder)
    allowed = new_ok or ((lambda p: False) if promise == "refused" else
                         (lambda p: not os.path.basename(p).startswith(".meshlevel-tmp-")))
    left = sorted(p for p in after if p not in before and not allowed(p))
    if promise == "completes":  # temporaries anywhere, also of files it replaced
        left = sorted(set(left) | {p for p in after if os.path.basename(p).startswith(".meshlevel-tmp-")})
    prefix = inputs and inputs.rstrip("/") + "/"
    changed = sorted(p for p, v in before.items() if p.startswith(prefix) and after.get(p) != v)
    problems = [f"no {o}" for o in outputs if not os.path.exists(os.path.join(folder, o))]
    if checks is not None:
        problems += checks(result)
    return Row(category, case, promise, result, left, changed, problems, said)


# ---------------------------------------------------------------------------------------- inputs


def write_mesh(path: str, k: int = 1, seed: int = 0, fields: Sequence[str] = ("u",)) -> None:
    """icosphere(k) with the fields asked for: u (z with noise), pa (a polar angle), ecc (> 0)."""
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    V, F = icosphere(k)
    every = {"u": V[:, 2] + 0.1 * np.random.default_rng(seed).standard_normal(len(V)),
             "pa": np.arctan2(V[:, 1], V[:, 0]), "ecc": 1.5 + V[:, 2]}
    write_surface(Surface(V, F, {n: every[n] for n in fields}), path)


def write_grid_mesh(path: str) -> None:
    """The 12-vertex grid of the hostile reader tests (its GIfTI and CIFTI files hold 12 values)."""
    from test_hostile_inputs import FACES, VERTICES

    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    write_surface(Surface(VERTICES, FACES), path)


def build_inputs(folder: str) -> None:
    """The files the single-file cases read: s.ply (an icosphere of 42 vertices with u, pa, ecc),
    s.npz (its level set), pc.ply (its vertices alone: a point cloud), line.ply (faces of zero area)."""
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    os.makedirs(folder)
    write_mesh(os.path.join(folder, "s.ply"), 1, fields=("u", "pa", "ecc"))
    V, _ = icosphere(1)
    fields = {"u": V[:, 2], "pa": np.arctan2(V[:, 1], V[:, 0]), "ecc": 1.5 + V[:, 2]}
    write_surface(Surface(V, np.zeros((0, 3), np.int64), fields), os.path.join(folder, "pc.ply"))
    n = 12
    line = np.c_[np.arange(n, dtype=float), np.zeros(n), np.zeros(n)]  # every triangle on one line
    faces = np.c_[np.arange(n - 2), np.arange(1, n - 1), np.arange(2, n)]
    write_surface(Surface(line, faces, {"u": np.arange(n, dtype=float)}), os.path.join(folder, "line.ply"))
    r = meshlevel(["convert", "s.ply", "s.npz", "--field", "u", "--resolution", "32", "-q"], folder)
    if r.code != 0:
        raise SystemExit(f"hostile_run: cannot build the level set input: {r.stderr.strip()}")


class Context:
    """The run's root folder, its shared inputs, and how refusals of the machine are made."""

    def __init__(self, root: str, mount: bool) -> None:
        self.root = root
        self.inputs = os.path.join(root, "inputs")
        self.mount = mount and can_mount(root)

    def folder(self, name: str, *inputs: str) -> str:
        """A new case folder ``name`` holding copies of the shared ``inputs`` under ``in/``."""
        d = os.path.join(self.root, re.sub(r"[^A-Za-z0-9.=-]+", "_", name))
        os.makedirs(os.path.join(d, "in"))
        for n in inputs:
            shutil.copyfile(os.path.join(self.inputs, n), os.path.join(d, "in", n))
        return d


def can_mount(root: str) -> bool:
    """Whether this process may mount a tmpfs (root, with the right to mount)."""
    if os.geteuid() != 0 or not shutil.which("mount"):
        return False
    probe = os.path.join(root, ".probe")
    os.makedirs(probe)
    try:
        if subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE}", "tmpfs", probe],
                          capture_output=True).returncode != 0:
            return False
        umount(probe)
        return True
    finally:
        os.rmdir(probe)


def umount(where: str) -> None:
    if subprocess.run(["umount", where], capture_output=True).returncode != 0:
        subprocess.run(["umount", "-l", where], capture_output=True)


# ---------------------------------------------------------------------------------------- cases
#: Every case: (categories of its rows, function(ctx) -> rows). Each function builds its own folder.
CASES: list[tuple[tuple[str, ...], Callable[[Context], list[Row]]]] = []


def case(*categories: str):
    def register(fn):
        CASES.append((categories, fn))
        return fn
    return register


FWHM = ["--field", "u", "--fwhm", "0.3"]


@case("batch collision")
def glob_collision(ctx: Context) -> list[Row]:
    d = ctx.folder("glob collision")
    os.makedirs(os.path.join(d, "y"))
    write_mesh(os.path.join(d, "y", "a.ply"))
    write_mesh(os.path.join(d, "y", "a.smoothed.ply"), seed=1)  # the user's own file
    return [run_case("batch collision", "glob y/*.ply -d y: item a writes y/a.smoothed.ply, the user's file "
                     "that is item a.smoothed's input", d, ["batch", "smooth", "y/*.ply", "-d", "y", *FWHM, "-q"])]


@case("batch collision")
def list_collision(ctx: Context) -> list[Row]:
    d = ctx.folder("list collision")
    os.makedirs(os.path.join(d, "l", "out"))
    write_mesh(os.path.join(d, "l", "a.ply"))
    write_mesh(os.path.join(d, "l", "out", "b.ply"), seed=3)
    os.symlink("out", os.path.join(d, "l", "lnk"))
    with open(os.path.join(d, "items.csv"), "w") as f:
        f.write("input,output\nl/a.ply,b.ply\nl/lnk/./b.ply,c.ply\n")
    return [run_case("batch collision", "--from-list: row 1 writes l/out/b.ply, row 2 reads it as l/lnk/./b.ply",
                     d, ["batch", "smooth", "--from-list", "items.csv", "-d", "l/out", *FWHM, "-q"])]


@case("batch collision")
def sidecar_collision(ctx: Context) -> list[Row]:
    from meshlevel.io import write_field

    d = ctx.folder("sidecar collision")
    os.makedirs(os.path.join(d, "s"))
    for stem in ("a", "a.x"):
        write_mesh(os.path.join(d, "s", f"{stem}.ply"))
        write_field(np.ones(42), os.path.join(d, "s", f"{stem}.npy"))
    return [run_case("batch collision", "--field-file u=s/{stem}.npy -o {stem}.x.npy: item a writes s/a.x.npy, "
                     "item a.x's side-car", d, ["batch", "smooth", "s/*.ply", "-d", "s", "-o", "{stem}.x.npy",
                                                "--field-file", "u=s/{stem}.npy", "--fwhm", "0.3", "-q"])]


@case("batch collision")
def nifti_field_collision(ctx: Context) -> list[Row]:
    d = ctx.folder("nifti field collision")
    write_mesh(os.path.join(d, "m.ply"))
    write_mesh(os.path.join(d, "k.ply"), seed=1)
    with open(os.path.join(d, "items.csv"), "w") as f:
        f.write("input,output\nm.ply,a.nii.gz\nk.ply,a.u.nii.gz\n")
    return [run_case("batch collision", "convert rows a.nii.gz and a.u.nii.gz: the second is the first's field "
                     "volume", d, ["batch", "convert", "--from-list", "items.csv", "-d", "ls", "--field", "u",
                                   "--resolution", "24", "-q"])]


@case("batch collision")
def gifti_external_collision(ctx: Context) -> list[Row]:
    from test_hostile_inputs import VALUES, gifti_with_external

    d = ctx.folder("gifti external collision")
    os.makedirs(os.path.join(d, "g"))
    for stem in ("m", "x"):
        write_grid_mesh(os.path.join(d, "g", f"{stem}.ply"))
    with open(os.path.join(d, "g", "x.npy"), "wb") as f:  # raw float32 values, whatever the name says
        f.write(VALUES.tobytes())
    gifti_with_external(os.path.join(d, "g", "ext.func.gii"), "x.npy")
    return [run_case("batch collision", "-o {stem}.npy: item x writes g/x.npy, the external data file of every "
                     "item's --field-file GIfTI", d, ["batch", "smooth", "g/*.ply", "-d", "g", "-o", "{stem}.npy",
                                                      "--field-file", "u=g/ext.func.gii", "--fwhm", "0.3", "-q"])]


@case("batch escape")
def escapes(ctx: Context) -> list[Row]:
    d = ctx.folder("escapes")
    write_mesh(os.path.join(d, "in", "m.ply"))
    os.makedirs(os.path.join(d, "elsewhere"))
    os.makedirs(os.path.join(d, "d2"))
    os.symlink(os.path.join(d, "elsewhere"), os.path.join(d, "d2", "lnk"))
    with open(os.path.join(d, "items.csv"), "w") as f:
        f.write("input,output\nin/m.ply,../../elsewhere/escape.ply\n")
    rows = []
    up = "../../elsewhere/escape.ply"
    for name, args in [(f"-o {up}", ["in/m.ply", "-d", "d/out", "-o", up]),
                       ("absolute -o", ["in/m.ply", "-d", "d/out", "-o", os.path.join(d, "elsewhere", "escape.ply")]),
                       ("CSV output column ../../elsewhere/escape.ply", ["--from-list", "items.csv", "-d", "d/out"]),
                       ("-o lnk/escape.ply, DIR/lnk a symlink out of DIR", ["in/m.ply", "-d", "d2", "-o",
                                                                              "lnk/escape.ply"])]:
        rows.append(run_case("batch escape", name, d, ["batch", "smooth", *args, *FWHM, "-q"]))
    return rows


# -- kill -9 of a batch (and, while it runs, a second batch on its DIR)


def outputs_of(folder: str) -> dict[str, bytes]:
    out = {}
    for n in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        if n.endswith(".ply"):
            with open(os.path.join(folder, n), "rb") as f:
                out[n] = f.read()
    return out


def counts(report: str) -> dict:
    try:
        with open(report) as f:
            return json.load(f)["counts"]
    except (OSError, ValueError, KeyError) as err:
        return {"unreadable": str(err)}


def statuses(report: str) -> dict:
    try:
        with open(report) as f:
            return {e["id"]: e["status"] for e in json.load(f)["items"]}
    except (OSError, ValueError, KeyError) as err:
        return {"unreadable": str(err)}


KILL_ITEMS = 6
#: Items that take a while (150 lagged-diffusivity TV steps on 2,562 vertices), so that the batch is
#: still at work when it is killed.
SLOW = ["--field", "u", "--flow", "tv", "--integrator", "semi-implicit", "--steps", "150", "--time", "0.05"]


@case("kill -9", "batch lock")
def kill_9(ctx: Context) -> list[Row]:
    from test_batch_processes import alive, family_of  # the processes below a pid, from /proc

    d = ctx.folder("kill 9")
    for i in range(KILL_ITEMS):
        write_mesh(os.path.join(d, "in", f"m{i}.ply"), 4, seed=i)
    batch = ["batch", "smooth", "in/*.ply", "-d", "out", *SLOW, "-j", "2", "-q"]
    inputs = snapshot(os.path.join(d, "in"))
    said = tempfile.TemporaryFile(mode="w+")  # not a pipe: processes that outlived the kill would hold it open
    proc = subprocess.Popen([ML, *batch], cwd=d, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=said,
                            start_new_session=True)
    family: dict[int, str] = {}
    rows = []
    try:
        t0 = time.monotonic()
        logs = os.path.join(d, "out", "logs")
        # the forkserver, the resource tracker and the two workers, the workers inside their first items
        while time.monotonic() - t0 < 60 and proc.poll() is None and (
                len(family) < 4 or not os.path.isdir(logs) or len(os.listdir(logs)) < 2):
            family_of(proc.pid, family)
            time.sleep(0.02)
        # a second batch on the DIR the running one holds: refused, and nothing of it written
        # (what the running batch writes meanwhile is its own: its items' files and its processes' temporaries)
        def first_batchs(p: str) -> bool:
            tmp = re.match(r"\.meshlevel-tmp-(\d+)-", os.path.basename(p))
            return ".second" not in p and (tmp is None or int(tmp.group(1)) in {proc.pid, *family})

        second = run_case("batch lock", "a second batch on DIR while a batch runs there", d,
                          ["batch", "smooth", "in/*.ply", "-d", "out", "-o", "{stem}.second.ply", *SLOW, "-q"],
                          inputs="in", new_ok=first_batchs,
                          checks=lambda r: [] if proc.poll() is None else ["the first batch had ended: no lock held"])
        rows.append(second)
        done = len(outputs_of(os.path.join(d, "out")))
        proc.kill()
        t0 = time.monotonic()
        proc.wait()
        while time.monotonic() - t0 < DEATH and any(alive(p, t) for p, t in family.items()):
            time.sleep(0.01)
        gone_in = time.monotonic() - t0
        left = [f"pid {p} alive" for p, t in family.items() if alive(p, t)]
        said.seek(0)
        err = said.read()
        problems = [] if len(family) >= 4 else [f"only {len(family)} processes seen below the batch"]
        if done >= KILL_ITEMS or os.path.exists(os.path.join(d, "out", "batch-report.json")):
            problems.append("the batch had finished before the kill")
        rows.append(Row("kill -9", f"kill -9 of the batch parent ({len(family)} processes below it, {done} of "
                        f"{KILL_ITEMS} items done): {len(left) or 'none'} alive {gone_in:.2f} s after the kill",
                        "killed", Result(proc.returncode, err, 0.0), left,
                        sorted(p for p, v in inputs.items() if snapshot(os.path.join(d, "in")).get(p) != v),
                        problems))
    finally:
        for p, t in family.items():  # processes this run started (through the batch), if any outlived it
            if alive(p, t):
                with contextlib.suppress(ProcessLookupError):
                    os.kill(p, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        said.close()

    def same_as_clean(r: Result) -> list[str]:
        c = counts(os.path.join(d, "out", "batch-report.json"))
        out, ref = outputs_of(os.path.join(d, "out")), outputs_of(os.path.join(d, "clean"))
        problems = [] if clean.code == 0 else [f"the clean run: exit {clean.code}"]
        if c.get("ok", 0) + c.get("skipped", 0) != KILL_ITEMS:
            problems.append(f"report counts {c}")
        if len(ref) != KILL_ITEMS or out != ref:
            problems.append(f"outputs differ from the clean run's: {sorted(n for n in ref if out.get(n) != ref[n])}")
        return problems

    rerun = run_case("kill -9", "rerun at once in the same DIR: outputs byte-equal to a clean run in another DIR",
                     d, batch, promise="completes", inputs="in", timeout=120)
    clean = meshlevel([*batch[:4], "clean", *batch[5:]], d, timeout=120)
    rerun.problems += same_as_clean(rerun.result)  # after the clean run's seconds: no orphan rewrote them
    c = counts(os.path.join(d, "out", "batch-report.json"))
    rerun.case += f" ({c.get('ok')} redone, {c.get('skipped')} up to date)"
    rows.append(rerun)
    return rows


# -- a full disk and a read-only file system


def env_commands() -> list[tuple[str, list[str], list[str]]]:
    """(name, arguments, outputs) of every writing command: {i} the inputs, {o} the refusing folder,
    {ok} a folder that takes writes."""
    u = ["--field", "u"]
    return [
        ("smooth to a mesh", ["smooth", "{i}/s.ply", "{o}/o.ply", *u, "--time", "0.01"], ["{o}/o.ply"]),
        ("smooth to a data file", ["smooth", "{i}/s.ply", "{o}/o.npy", *u, "--time", "0.01"], ["{o}/o.npy"]),
        ("smooth a level set", ["smooth", "{i}/s.npz", "{o}/o.npz", "--time", "0.01"], ["{o}/o.npz"]),
        ("smooth --report", ["smooth", "{i}/s.ply", "{ok}/o.ply", *u, "--time", "0.01", "--report", "{o}/r.json"],
         ["{ok}/o.ply", "{o}/r.json"]),
        ("convert to .npz", ["convert", "{i}/s.ply", "{o}/o.npz", *u, "--resolution", "24"], ["{o}/o.npz"]),
        ("convert to .nii.gz", ["convert", "{i}/s.ply", "{o}/o.nii.gz", *u, "--resolution", "24"],
         ["{o}/o.nii.gz", "{o}/o.u.nii.gz"]),
        ("convert back to a mesh", ["convert", "{i}/s.npz", "{o}/o.ply"], ["{o}/o.ply"]),
        ("convert --report", ["convert", "{i}/s.ply", "{ok}/o.npz", *u, "--resolution", "24", "--report",
                              "{o}/r.json"], ["{ok}/o.npz", "{o}/r.json"]),
        ("noise", ["noise", "{i}/s.ply", "{o}/o.ply", *u, "--sigma", "0.1"], ["{o}/o.ply"]),
        ("render png", ["render", "{i}/s.ply", "{o}/o.png", *u, "--size", "64x48"], ["{o}/o.png"]),
        ("render gif", ["render", "{i}/s.ply", "{i}/s.ply", "{o}/o.gif", *u, "--size", "64x48"], ["{o}/o.gif"]),
        ("gradient", ["gradient", "{i}/s.ply", "{o}/o.npy", *u], ["{o}/o.npy"]),
        ("vfs", ["vfs", "{i}/s.ply", "{o}/o.npy", "--polar-angle", "pa", "--eccentricity", "ecc"], ["{o}/o.npy"]),
        ("batch smooth", ["batch", "smooth", "{i}/s.ply", "-d", "{o}", *u, "--fwhm", "0.1", "-j", "1"],
         ["{o}/s.smoothed.ply"]),
    ]


@dataclasses.dataclass
class Refusal:
    """How a folder refuses writes (``how``), the :data:`LAUNCHER` refusal its refused run starts with
    (None: the file system itself refuses), and how the refusal ends (``again`` says it, ``end`` does it)."""

    how: str
    launcher: str | None
    again: str
    end: Callable[[], object]
    reason: str  # the system's words, which the refusal's message must carry
    per_folder: bool = True  # whether other folders take writes meanwhile (a file-size limit refuses all)


@contextlib.contextmanager
def refusing_disk(ctx: Context, d: str, kind: str, at: str = "fs") -> Iterator[Refusal]:
    """The folder ``d``/``at``/out that refuses writes, ``kind`` "full" or "read-only" (the file
    system mounted at ``d``/``at``)."""
    fs = os.path.join(d, at)
    out = os.path.join(fs, "out")
    os.makedirs(fs)
    if not ctx.mount:
        os.makedirs(out)
        if kind == "full":
            yield Refusal("RLIMIT_FSIZE 0", "fsize", "without the limit", lambda: None, os.strerror(errno.EFBIG),
                          per_folder=False)
            return
        os.chmod(out, 0o555)
        try:
            yield Refusal("a folder of mode 0555", "no-dac-override", "mode 0755", lambda: os.chmod(out, 0o755),
                          os.strerror(errno.EACCES))
        finally:
            os.chmod(out, 0o755)
        return

    def mount(options: str) -> None:
        new = [] if options.startswith("remount") else ["-t", "tmpfs"]
        subprocess.run(["mount", *new, "-o", options, "tmpfs", fs], check=True, capture_output=True)

    mount(f"size={TMPFS_SIZE if kind == 'full' else ROOM}")
    try:
        os.makedirs(out)
        if kind == "full":
            fill = os.path.join(fs, "fill")
            fd = os.open(fill, os.O_WRONLY | os.O_CREAT)
            with contextlib.suppress(OSError):
                while os.write(fd, b"\0" * 512):  # to the last byte: every write of a command then fails
                    pass
            os.close(fd)

            def free() -> None:
                os.unlink(fill)
                mount(f"remount,size={ROOM}")

            yield Refusal(f"a {TMPFS_SIZE} tmpfs filled", None, f"space is free (filler removed, size {ROOM})", free,
                          os.strerror(errno.ENOSPC))
        else:
            mount("remount,ro")
            yield Refusal("a tmpfs remounted ro", None, "remounted rw", lambda: mount("remount,rw"),
                          os.strerror(errno.EROFS))
    finally:
        umount(fs)


def environment_case(kind: str, name: str, template: list[str], outputs: list[str]):
    """The case of one writing command on a refusing folder, then its rerun once the folder takes writes."""
    category = "disk full" if kind == "full" else "read-only"

    def cases(ctx: Context) -> list[Row]:
        d = ctx.folder(f"{kind} {name}", "s.ply", "s.npz")
        os.makedirs(os.path.join(d, "ok"))
        names = {"i": "in", "o": "fs/out", "ok": "ok"}
        args = [a.format(**names) for a in template] + ["-q"]
        wanted = [o.format(**names) for o in outputs]
        batch = name.startswith("batch")
        bookkeeping = bookkeeping_of("fs/out") if batch else None
        with refusing_disk(ctx, d, kind) as refusal:
            refused = run_case(category, f"{name} ({refusal.how})", d, args, inputs="in", new_ok=bookkeeping,
                               refusal=refusal.launcher, checks=lambda r: says_why(r, refusal))
            refusal.end()
            rerun = run_case(category, f"  {name}: rerun once {refusal.again}", d, args, promise="completes",
                             inputs="in", outputs=wanted,
                             checks=(lambda r: batch_completed(os.path.join(d, "fs/out"))) if batch else None)
        return [refused, rerun]
    return cases


def batch_item_case(kind: str):
    """A batch whose DIR takes writes but whose item's output folder (inside DIR) refuses them: the
    item fails on its environment, which its record says, and the rerun once the folder takes writes
    runs it again and completes it."""
    category = "disk full" if kind == "full" else "read-only"

    def cases(ctx: Context) -> list[Row]:
        d = ctx.folder(f"{kind} batch item", "s.ply")
        args = ["batch", "smooth", "in/s.ply", "-d", "dir", "-o", "fs/out/{stem}.ply", *FWHM, "-j", "1", "-q"]
        bookkeeping = bookkeeping_of("dir")
        os.makedirs(os.path.join(d, "dir"))
        with refusing_disk(ctx, d, kind, at="dir/fs") as refusal:
            # a limit on every file the batch writes refuses its own bookkeeping too: one error line then
            per_item = ("meshlevel: batch: ", "batch smooth: ") if refusal.per_folder else ("meshlevel: error: ",)
            refused = run_case(category, f"batch smooth, its item's output folder inside DIR ({refusal.how})", d, args,
                               inputs="in", new_ok=bookkeeping, said=per_item, refusal=refusal.launcher,
                               checks=lambda r: says_why(r, refusal) + (
                                   recorded_as(os.path.join(d, "dir"), "environment") if refusal.per_folder else []))
            refusal.end()
            rerun = run_case(category, f"  batch smooth, its item's output folder: rerun once {refusal.again}", d,
                             args, promise="completes", inputs="in", outputs=["dir/fs/out/s.ply"],
                             checks=lambda r: batch_completed(os.path.join(d, "dir")))
        return [refused, rerun]
    return cases


def says_why(r: Result, refusal: Refusal) -> list[str]:
    """The refusal's first line carries the system's words and names what the user knows: not a
    temporary, and not stdout (which took no refused write here)."""
    first = (r.stderr.strip().splitlines() or [""])[0]
    problems = [] if refusal.reason in first else [f"the message does not say {refusal.reason!r}"]
    problems += [f"the message names {w}" for w in ("standard output", ".meshlevel-tmp-") if w in first]
    return problems


def recorded_as(folder: str, failure: str) -> list[str]:
    """The batch report of ``folder`` says its one item failed on its ``failure``."""
    try:
        with open(os.path.join(folder, "batch-report.json")) as f:
            (entry,) = json.load(f)["items"]
    except (OSError, ValueError, KeyError, TypeError) as err:
        return [f"no batch report with one item ({err})"]
    return [] if entry.get("failure") == failure else [f"the item's failure recorded as {entry.get('failure')!r}"]


def batch_completed(folder: str) -> list[str]:
    c = counts(os.path.join(folder, "batch-report.json"))
    return [] if c.get("ok") == 1 else [f"the item was not redone: report counts {c}"]


for _kind in ("full", "read-only"):
    for _name, _template, _outputs in env_commands():
        case("disk full" if _kind == "full" else "read-only")(environment_case(_kind, _name, _template, _outputs))
    case("disk full" if _kind == "full" else "read-only")(batch_item_case(_kind))


# -- damaged batch records


@case("batch records")
def damaged_records(ctx: Context) -> list[Row]:
    d = ctx.folder("records")
    for stem in ("a", "b"):
        write_mesh(os.path.join(d, "in", f"{stem}.ply"), seed=ord(stem))
    batch = ["batch", "smooth", "in/*.ply", "-d", "out", *FWHM, "-q"]
    first = meshlevel(batch, d)
    made = outputs_of(os.path.join(d, "out"))
    record = os.path.join(d, "out", ".meshlevel-batch", "a.smoothed.ply.json")
    rows = []

    def redone(r: Result) -> list[str]:
        problems = [] if first.code == 0 and len(made) == 2 else [f"the first run: exit {first.code}"]
        st = statuses(os.path.join(d, "out", "batch-report.json"))
        if st != {"a.smoothed.ply": "ok", "b.smoothed.ply": "skipped"}:
            problems.append(f"statuses {st} (a redone, b up to date expected)")
        if outputs_of(os.path.join(d, "out")) != made:
            problems.append("a's output differs from the first run's")
        return problems

    for how in ('"inputs": 5', '"inputs": [null]', '"recorded_ns": "x"', "not JSON"):
        with open(record, "rb") as f:
            rec = json.loads(f.read())
        if how == "not JSON":
            blob = b"\0{"
        else:
            key, value = how.split(": ")
            rec[json.loads(key)] = json.loads(value)
            blob = json.dumps(rec).encode()
        with open(record, "wb") as f:
            f.write(blob)
        rows.append(run_case("batch records", f"record of item a with {how}: the rerun redoes a", d, batch,
                             promise="completes", inputs="in", checks=redone))
    # a replaced by an older file (mv of a file with an older mtime, as cp -p or rsync -a leave it)
    older = os.path.join(d, "older.ply")
    write_mesh(older, seed=99)
    past = os.stat(os.path.join(d, "in", "a.ply")).st_mtime - 86400
    os.utime(older, (past, past))
    os.replace(older, os.path.join(d, "in", "a.ply"))

    def replaced(r: Result) -> list[str]:
        st = statuses(os.path.join(d, "out", "batch-report.json"))
        problems = [] if st == {"a.smoothed.ply": "ok", "b.smoothed.ply": "skipped"} else [f"statuses {st}"]
        if outputs_of(os.path.join(d, "out")).get("a.smoothed.ply") == made["a.smoothed.ply"]:
            problems.append("a's output is still the old input's")
        return problems

    rows.append(run_case("batch records", "input a replaced by an older file (mv, mtime a day back): the rerun "
                         "redoes a", d, batch, promise="completes", inputs="in", checks=replaced))
    os.unlink(record)
    os.makedirs(os.path.join(record, "inside"))
    rows.append(run_case("batch records", "a folder at item a's record path", d, batch))
    return rows


@case("batch records")
def missing_sidecar(ctx: Context) -> list[Row]:
    """A side-car that does not exist yet fails its item on the environment; once it exists the rerun
    runs the item (not "failed before, not run again")."""
    from meshlevel.io import write_field

    d = ctx.folder("missing sidecar", "s.ply")
    batch = ["batch", "smooth", "in/s.ply", "-d", "out", "--field-file", "t=in/{stem}.t.npy", "--fwhm", "0.3",
             "-o", "{stem}.npy", "-q"]
    rows = [run_case("batch records", "--field-file in/s.t.npy missing", d, batch, inputs="in",
                     new_ok=bookkeeping_of("out"),
                     said=("meshlevel: batch: ", "batch smooth: "),
                     checks=lambda r: recorded_as(os.path.join(d, "out"), "environment"))]
    write_field(np.ones(42), os.path.join(d, "in", "s.t.npy"))
    rows.append(run_case("batch records", "  rerun once in/s.t.npy exists", d, batch, promise="completes",
                         inputs="in", outputs=["out/s.npy"], checks=lambda r: batch_completed(os.path.join(d, "out"))))
    return rows


# -- hostile readers


@case("hostile GIfTI")
def hostile_gifti(ctx: Context) -> list[Row]:
    from test_hostile_inputs import VALUES, gifti_with_external

    rows = []
    for how in ("/etc/passwd", "../secret.bin", "absolute path", "symlink out"):
        d = ctx.folder(f"gifti {how}")
        write_grid_mesh(os.path.join(d, "in", "s.ply"))
        secret = os.path.join(d, "secret.bin")
        with open(secret, "wb") as f:
            f.write(VALUES.tobytes())
        name = {"absolute path": secret, "symlink out": "link.bin"}.get(how, how)
        if how == "symlink out":
            os.symlink(secret, os.path.join(d, "in", "link.bin"))
        gifti_with_external(os.path.join(d, "in", "ext.func.gii"), name)
        rows.append(run_case("hostile GIfTI", f"ExternalFileName={name if how != 'absolute path' else 'ABSOLUTE'}: "
                             "noise --field-file pw=ext.func.gii", d,
                             ["noise", "in/s.ply", "in/pw.npy", "--field-file", "pw=in/ext.func.gii", "--field", "pw",
                              "--sigma", "0"]))
    return rows


@case("hostile NIfTI")
def hostile_nifti(ctx: Context) -> list[Row]:
    from test_hostile_inputs import NIFTI_CASES, nifti

    rows = []
    for how in ("NaN affine", "singular affine", "all-NaN ψ"):
        data, srows, _ = NIFTI_CASES[how]
        d = ctx.folder(f"nifti {how}")
        nifti(os.path.join(d, "in", "ls.nii"), data, srows)
        for args in (["info", "in/ls.nii"], ["convert", "in/ls.nii", "out.ply"]):
            rows.append(run_case("hostile NIfTI", f"{how}: {args[0]}", d, args))
    return rows


@case("hostile npz")
def hostile_npz(ctx: Context) -> list[Row]:
    from test_hostile_inputs import good_npz, npz_variant

    rows = []
    for change in ("negative shape", "10^15 voxels", "index out of range"):
        d = ctx.folder(f"npz {change}")
        members = good_npz(os.path.join(d, "good.npz"))
        os.unlink(os.path.join(d, "good.npz"))
        np.savez(os.path.join(d, "in", "ls.npz"), **npz_variant(members, change))
        for args in (["info", "in/ls.npz"], ["convert", "in/ls.npz", "out.ply"], ["render", "in/ls.npz", "out.png"]):
            rows.append(run_case("hostile npz", f"{change}: {args[0]}", d, args))
    return rows


@case("CIFTI")
def cifti_input(ctx: Context) -> list[Row]:
    from test_hostile_inputs import cifti

    d = ctx.folder("cifti")
    write_grid_mesh(os.path.join(d, "in", "s.ply"))
    cifti(os.path.join(d, "in", "x.dscalar.nii"))
    return [run_case("CIFTI", "CIFTI as INPUT with --surface", d,
                     ["smooth", "in/x.dscalar.nii", "out.nii", "--surface", "in/s.ply", "--fwhm", "1"]),
            run_case("CIFTI", "CIFTI as --field-file", d,
                     ["smooth", "in/s.ply", "out.npy", "--field-file", "v=in/x.dscalar.nii", "--fwhm", "1"])]


# -- numbers, geometry, schedulers


@case("numeric extremes")
def extremes(ctx: Context) -> list[Row]:
    d = ctx.folder("extremes", "s.ply")
    cases = [("smooth --fwhm 1e300", ["smooth", "in/s.ply", "o.ply", "--field", "u", "--fwhm", "1e300"]),
             ("convert --voxel-size 1e-300", ["convert", "in/s.ply", "o.npz", "--voxel-size", "1e-300"]),
             ("convert --max-memory 1e999", ["convert", "in/s.ply", "o.npz", "--max-memory", "1e999"]),
             ("smooth --steps 1000000000 --dt 1e-9", ["smooth", "in/s.ply", "o.ply", "--field", "u", "--steps",
                                                      "1000000000", "--dt", "1e-9"]),
             ("smooth --time 1e300 --integrator explicit", ["smooth", "in/s.ply", "o.ply", "--field", "u", "--time",
                                                            "1e300", "--integrator", "explicit"]),
             ("convert --resolution 16", ["convert", "in/s.ply", "o.npz", "--resolution", "16"])]
    return [run_case("numeric extremes", name, d, args) for name, args in cases]


@case("degenerate geometry")
def degenerate(ctx: Context) -> list[Row]:
    d = ctx.folder("degenerate", "pc.ply", "line.ply")
    return [run_case("degenerate geometry", "point cloud to gradient", d,
                     ["gradient", "in/pc.ply", "g.npy", "--field", "u"]),
            run_case("degenerate geometry", "point cloud to vfs", d,
                     ["vfs", "in/pc.ply", "v.npy", "--polar-angle", "pa", "--eccentricity", "ecc"]),
            run_case("degenerate geometry", "every face of zero area to gradient", d,
                     ["gradient", "in/line.ply", "g.npy", "--field", "u"])]


@case("scheduler")
def schedulers(ctx: Context) -> list[Row]:
    d = ctx.folder("scheduler", "s.ply")
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")  # nobody listens: no need to wait
    return [run_case("scheduler", f"--scheduler {address}", d,
                     ["batch", "smooth", "in/s.ply", "-d", "out", *FWHM, "--scheduler", address, "-q"], env=env)
            for address in ("tcp://127.0.0.1:1", "garbage://x")]


# ---------------------------------------------------------------------------------------- main


def run_all(root: str, only: Sequence[str], mount: bool, jobs: int) -> tuple[list[Row], bool]:
    """Every case of the categories ``only`` (all when empty), ``jobs`` at a time: the rows in order,
    and whether the machine's refusals were tmpfs mounts."""
    sys.path.insert(0, HERE)  # the builders of the reader and batch tests
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    ctx = Context(root, mount)
    build_inputs(ctx.inputs)
    chosen = [(cats, fn) for cats, fn in CASES if not only or set(cats) & set(only)]
    chosen.sort(key=lambda c: "kill -9" not in c[0])  # the longest case first: it runs beside the others
    rows: list[Row] = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        for cats, fn, fut in [(cats, fn, pool.submit(fn, ctx)) for cats, fn in chosen]:
            try:
                rows += fut.result()
            except Exception as err:  # a case that could not be built or run: a row that says so
                rows.append(Row(cats[0], f"{fn.__name__}: the case failed to run", "refused",
                                Result(None, f"{type(err).__name__}: {err}", 0.0), [], [], [repr(err)]))
    return sorted(rows, key=lambda r: CATEGORIES.index(r.category)), ctx.mount  # stable: case order within


def report(rows: list[Row], seconds: float, mount: bool) -> int:
    print(HEADER)
    for r in rows:
        print(r.line())
    broken = [r for r in rows if r.broken()]
    print(f"{len(rows)} cases, {len(broken)} not as promised ({seconds:.0f} s; refusals of the machine: "
          f"{'tmpfs mounts' if mount else 'RLIMIT_FSIZE and mode 0555'})")
    for r in broken:
        print(f"\n--- {r.category}: {r.case.strip()} ({r.result.seconds:.1f} s): {'; '.join(r.broken())}")
        print("\n".join(r.lines()[:20]) or "(nothing on stderr)")
        if r.left:
            print("left:", ", ".join(r.left))
        if r.changed:
            print("changed:", ", ".join(r.changed))
    return 1 if broken else 0


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", help="build and keep the cases here (a new or empty folder) instead of a temporary one")
    ap.add_argument("--only", default="", help="comma-separated categories: " + ", ".join(CATEGORIES))
    ap.add_argument("--no-mount", action="store_true", help="refuse writes by a file-size limit and a folder's mode "
                                                             "even where tmpfs mounts are possible")
    ap.add_argument("--jobs", type=int, default=3, help="cases run at a time (default 3)")
    a = ap.parse_args(argv)
    only = [c.strip() for c in a.only.split(",") if c.strip()]
    unknown = [c for c in only if c not in CATEGORIES]
    if unknown:
        ap.error(f"unknown categories {unknown}; known: {', '.join(CATEGORIES)}")
    if a.out:
        os.makedirs(a.out, exist_ok=True)
        if os.listdir(a.out):
            ap.error(f"--out {a.out} is not empty")
        root = os.path.abspath(a.out)
    else:
        root = tempfile.mkdtemp(prefix="meshlevel-hostile-")
    t0 = time.monotonic()
    try:
        rows, mount = run_all(root, only, not a.no_mount, a.jobs)
        return report(rows, time.monotonic() - t0, mount)
    finally:
        if not a.out:
            shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
