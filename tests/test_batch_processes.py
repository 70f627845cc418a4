"""meshlevel batch: its processes end with it, it stops at once when asked, and a scheduler it
cannot use is one line before anything is written.

* ``kill -9`` of the batch: its forkserver, resource tracker and workers end too (the kernel's
  parent-death signal), so no orphan goes on writing; a rerun started at once completes the batch
  with the bytes of a clean run in another folder.
* Stopped (Ctrl-C), the batch starts no other item, even in a worker whose SIGTERM was let go by
  a committing command, and ends once the running items are (its stop grace is set to an hour:
  it must end long before).
* ``--scheduler tcp://127.0.0.1:1`` (nobody there) exits 1, ``garbage://x`` exits 2; one line,
  no DIR, no report, no records.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

ML = os.path.join(os.path.dirname(sys.executable), "meshlevel")
SLOW = ["--field", "u", "--fwhm", "1.0"]  # about a hundred steps on a 10 242-vertex sphere


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    """Four icospheres of 10 242 vertices with a noisy field ``u``."""
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    folder = tmp_path_factory.mktemp("meshes")
    V, F = icosphere(5)
    for i in range(4):
        u = V[:, 2] + 0.1 * np.random.default_rng(i).standard_normal(len(V))
        write_surface(Surface(V, F, {"u": u}), str(folder / f"m{i}.ply"))
    return folder


def parent_of(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return int(f.read().rsplit(")", 1)[1].split()[1])
    except (OSError, ValueError, IndexError):
        return None


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc)."""
    procs = [int(d) for d in os.listdir("/proc") if d.isdigit()]
    parents = {p: parent_of(p) for p in procs}
    out, todo = [], [pid]
    while todo:
        parent = todo.pop()
        kids = [p for p, q in parents.items() if q == parent]
        out += kids
        todo += kids
    return out


def alive(pid: int, started: str) -> bool:
    """Whether process ``pid`` (started at clock tick ``started``: not a later process of that id)
    still runs (a zombie does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[0] not in ("Z", "X") and fields[19] == started


def start_tick(pid: int) -> str:
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()[19]


def outputs(folder) -> dict:
    return {n: (folder / n).read_bytes() for n in sorted(os.listdir(folder)) if n.endswith(".ply")}


def test_kill_9_of_the_batch_leaves_no_process_and_the_rerun_completes(meshes, tmp_path):
    out = tmp_path / "o"
    args = [ML, "batch", "smooth", str(meshes / "*.ply"), "-d", str(out), *SLOW, "-j", "2", "-q"]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    family: dict[int, str] = {}
    try:
        t0 = time.monotonic()
        # the forkserver, the resource tracker and two workers, with the workers inside their first items
        while time.monotonic() - t0 < 60 and (len(family) < 4 or not os.path.isdir(out / "logs") or
                                              len(os.listdir(out / "logs")) < 2):
            family_of(proc.pid, family)
            time.sleep(0.02)
        assert len(family) >= 4, family
        proc.kill()
        proc.wait()
        t0 = time.monotonic()
        while time.monotonic() - t0 < 2 and any(alive(p, t) for p, t in family.items()):
            time.sleep(0.02)
        left = [p for p, t in family.items() if alive(p, t)]
        print(f"{len(family)} processes of the batch; alive {time.monotonic() - t0:.2f} s after the kill: {left}")
        assert left == []
    finally:
        for p, t in family.items():
            if alive(p, t):
                os.kill(p, signal.SIGKILL)
    # the rerun, at once, in the same DIR; then a clean run in another: the same bytes
    p = subprocess.run([*args[:5], str(out), *args[6:]], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    with open(out / "batch-report.json") as f:
        counts = json.load(f)["counts"]
    assert counts["ok"] + counts["skipped"] == 4 and counts["ok"] >= 2  # at most two were done before the kill
    clean = tmp_path / "clean"
    p = subprocess.run([*args[:5], str(clean), *args[6:]], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert len(outputs(clean)) == 4 and outputs(out) == outputs(clean)
    assert not [n for n in os.listdir(out) if n.startswith(".meshlevel-tmp-")]


def family_of(pid: int, family: dict) -> None:
    """Add the processes below ``pid`` to ``family`` (pid -> start tick)."""
    for p in descendants(pid):
        if p not in family:
            try:
                family[p] = start_tick(p)
            except OSError:
                pass


STOPPING = """
import sys
import meshlevel.batch as b
from batch_commands import deaf

b.STOP_GRACE = 3600.0
d = sys.argv[1]
items = [b.Item(id=f"i{k}", args=(), inputs=(), outputs=(f"{d}/o{k}",), options_hash="0" * 16) for k in range(8)]
raised = []


def progress(counts):
    if counts["done"] >= 1 and not raised:  # Ctrl-C once the first item is done: the next ones run
        raised.append(1)
        raise KeyboardInterrupt


try:
    b.run(items, deaf, {"seconds": 1.0}, jobs=2, state_dir=f"{d}/state", report_path=f"{d}/report.json",
          progress=progress)
except KeyboardInterrupt:
    sys.exit(130)
"""


def test_a_stopping_batch_starts_no_item_even_when_a_worker_misses_its_sigterm(tmp_path):
    """Items that let SIGTERM go (as a command committing its outputs does): interrupted after the
    first item is done, the batch starts no other item and ends once the running ones are (the wait
    below is an hour shorter than the stop grace), with every process of it."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(__file__), os.environ.get("PYTHONPATH", "")]))
    proc = subprocess.Popen([sys.executable, "-c", STOPPING, str(tmp_path)], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    family: dict[int, str] = {}
    try:
        t0 = time.monotonic()
        while proc.poll() is None and time.monotonic() - t0 < 60:
            family_of(proc.pid, family)
            time.sleep(0.02)
        assert proc.poll() == 130, "the stopped batch went on (or waited for its workers' stop grace)"
        t0 = time.monotonic()
        while time.monotonic() - t0 < 60 and any(alive(p, t) for p, t in family.items()):
            time.sleep(0.02)
        assert not [p for p, t in family.items() if alive(p, t)], "processes of the batch outlived it"
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for p, t in family.items():
            if alive(p, t):
                os.kill(p, signal.SIGKILL)
    with open(tmp_path / "report.json") as f:
        report = json.load(f)
    c = report["counts"]
    print(f"stopped batch: {c}")
    # the two first items, and the one each worker had started when the batch stopped; no other
    assert report["stopped"] == "KeyboardInterrupt" and 1 <= c["ok"] <= 4 and c["ok"] + c["cancelled"] == 8


@pytest.mark.parametrize("address,code", [("tcp://127.0.0.1:1", 1), ("garbage://x", 2)])
def test_a_scheduler_that_cannot_be_used_is_one_line_and_writes_nothing(meshes, tmp_path, address, code):
    out = tmp_path / "o"
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")  # nobody listens on port 1
    p = subprocess.run([ML, "batch", "smooth", str(meshes / "m0.ply"), "-d", str(out), "--field", "u", "--fwhm",
                        "0.1", "--scheduler", address], capture_output=True, text=True, env=env)
    assert p.returncode == code, p.stderr
    assert p.stderr.count("\n") == 1 and p.stderr.startswith("meshlevel: error: ") and address in p.stderr, p.stderr
    assert not out.exists()


def test_worker_deaths_among_fast_items_rerun_them_and_lose_no_answer(tmp_path):
    """Items that take no time, so that the pool breaks while answers and submissions are in
    flight: the items whose worker died once run again and succeed, the one that kills every worker
    it runs on is failed after its second death (exit code null), and every other item is ok once."""
    from batch_commands import dies

    import meshlevel.batch as b

    marks = tmp_path / "marks"
    marks.mkdir()
    n = 60
    items = [b.Item(id=f"i{k:02d}", args=(), inputs=(), outputs=(str(tmp_path / f"o{k}"),), options_hash="0" * 16)
             for k in range(n)]
    options = {"marks": str(marks), "once": ["i05", "i17", "i40"], "always": ["i30"]}
    rep = b.run(items, dies, options, jobs=2, state_dir=str(tmp_path / "state"))
    by_id = {e["id"]: e for e in rep["items"]}
    assert len(by_id) == n and len(rep["items"]) == n
    assert by_id["i30"]["status"] == "failed" and by_id["i30"]["exit_code"] is None
    assert "died twice" in by_id["i30"]["message"]
    assert rep["counts"]["ok"] == n - 1 and rep["counts"]["failed"] == 1
