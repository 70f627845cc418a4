"""meshlevel batch: outputs, reruns, clusters, signals and the example pipeline, as tests that assert numbers.

The batch: 36 icospheres (2 562 to 163 842 vertices) with a noisy field ``u`` and four broken files
(truncated PLY, not a PLY, no field ``u``, a NaN). Every item must be the single-file command's
bytes; the references are made by ``meshlevel smooth`` processes for every fifth good input (each
resolution twice, across the list), and every good output of every run is compared with the
first run's.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers import default_sigint

BIN = os.path.dirname(sys.executable)
ML = os.path.join(BIN, "meshlevel")
OPTIONS = ["--field", "u", "--fwhm", "0.2"]
BROKEN = {"bad_truncated": 1, "bad_zeros": 1, "bad_nofield": 2, "bad_nan": 1}
N_GOOD = 36
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def make_inputs(folder: str) -> None:
    import trimesh

    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    os.makedirs(folder, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(N_GOOD):
        m = trimesh.creation.icosphere(subdivisions=4 + i % 4)
        V = np.asarray(m.vertices)
        write_surface(Surface(V, np.asarray(m.faces), {"u": V[:, 2] + 0.1 * rng.standard_normal(len(V))}),
                      os.path.join(folder, f"m{i:02d}.ply"))
    with open(os.path.join(folder, "bad_truncated.ply"), "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex 3\n")
    with open(os.path.join(folder, "bad_zeros.ply"), "wb") as f:
        f.write(b"\0" * 64)
    m = trimesh.creation.icosphere(subdivisions=1)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    write_surface(Surface(V, F, {"v": np.zeros(len(V))}), os.path.join(folder, "bad_nofield.ply"))
    u = np.zeros(len(V))
    u[3] = np.nan
    write_surface(Surface(V, F, {"u": u}), os.path.join(folder, "bad_nan.ply"))


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """The inputs, and the single-file command's output of every fifth good input (bytes)."""
    root = tmp_path_factory.mktemp("batch")
    inputs = str(root / "in")
    make_inputs(inputs)
    refs = {}
    for i in range(0, N_GOOD, 5):
        out = str(root / f"ref{i:02d}.ply")
        subprocess.run([ML, "smooth", os.path.join(inputs, f"m{i:02d}.ply"), out, *OPTIONS, "-q"], check=True)
        with open(out, "rb") as f:
            refs[f"m{i:02d}.smoothed.ply"] = f.read()
    return {"root": root, "inputs": inputs, "refs": refs}


def batch(data, out, *extra, **kw):
    """Run ``meshlevel batch smooth`` on the 40 inputs; (completed process, seconds, report)."""
    t0 = time.perf_counter()
    p = subprocess.run([ML, "batch", "smooth", os.path.join(data["inputs"], "*.ply"), "-d", str(out), *OPTIONS,
                        *extra], capture_output=True, text=True, **kw)
    seconds = time.perf_counter() - t0
    with open(os.path.join(out, "batch-report.json")) as f:
        return p, seconds, json.load(f)


def outputs(out) -> dict:
    """The files the batch wrote into ``out`` (not its records, logs and report): name -> bytes."""
    got = {}
    for name in os.listdir(out):
        path = os.path.join(out, name)
        if os.path.isfile(path) and name != "batch-report.json":
            with open(path, "rb") as f:
                got[name] = f.read()
    return got


def temporaries(out) -> list:
    return [os.path.join(d, n) for d, dirs, files in os.walk(out) for n in dirs + files
            if n.startswith(".meshlevel-tmp-")]


def check_complete(data, out, report, first=None) -> dict:
    """Every good item ok once, every broken one failed with its exit code, the outputs the
    references' (and the first run's) bytes, no temporary left."""
    ids = [e["id"] for e in report["items"]]
    assert len(ids) == len(set(ids)) == N_GOOD + len(BROKEN)
    by_id = {e["id"]: e for e in report["items"]}
    for stem, code in BROKEN.items():
        e = by_id[f"{stem}.smoothed.ply"]
        assert (e.get("previous_status") or e["status"]) == "failed" and e["exit_code"] == code
        assert e["message"] and "\n" not in e["message"]
    got = outputs(out)
    assert sorted(got) == sorted(f"m{i:02d}.smoothed.ply" for i in range(N_GOOD))
    for name, ref in data["refs"].items():
        assert got[name] == ref, name
    if first is not None:
        assert got == first
    assert temporaries(out) == []
    return got


@pytest.fixture(scope="module")
def first_run(data):
    out = data["root"] / "local"
    p, seconds, report = batch(data, out, "--jobs", "2")
    return out, p, seconds, report


def test_jobs2_equals_single_file_and_reports_broken(data, first_run):
    out, p, seconds, report = first_run
    print(f"first run: {seconds:.2f} s for {N_GOOD + len(BROKEN)} items")
    assert p.returncode == 1, p.stderr
    assert report["counts"] == {"ok": N_GOOD, "failed": 4, "skipped": 0, "cancelled": 0, "interrupted": 0,
                                "total": 40}
    assert report["exit_code"] == 1 and report["jobs"] == 2
    check_complete(data, out, report)
    assert len({e["worker"] for e in report["items"]}) == 2  # both workers took items
    for stem in BROKEN:  # the one-line message in the batch's stderr, the log in logs/
        assert f"{stem}.smoothed.ply: " in p.stderr
        assert os.path.getsize(os.path.join(out, "logs", f"{stem}.smoothed.ply.log")) > 0
    assert "Traceback" not in p.stderr


def test_rerun_skips_all_then_force_on_local_cluster_redoes(data, first_run):
    out, _, first_seconds, _ = first_run
    first = outputs(out)
    mtimes = {n: os.stat(os.path.join(out, n)).st_mtime_ns for n in first}
    reruns = [batch(data, out, "--jobs", "2") for _ in range(3)]  # the fastest of three: the machine is shared
    p, seconds, report = min(reruns, key=lambda r: r[1])
    print(f"rerun: {seconds:.3f} s, {seconds / first_seconds:.3f} of the first run's {first_seconds:.2f} s")
    assert report["counts"]["skipped"] == 40 and report["counts"]["ok"] == 0
    assert f"0 done, {N_GOOD} up to date, 4 failed (4 before, not run again)" in p.stderr
    assert p.returncode == 1  # the broken inputs are still broken
    assert {n: os.stat(os.path.join(out, n)).st_mtime_ns for n in first} == mtimes
    # --force redoes everything, here on a Dask LocalCluster of two workers: the same bytes
    p, seconds, report = batch(data, out, "--force", "--scheduler", "local", "--jobs", "2")
    print(f"--force on --scheduler local: {seconds:.2f} s")
    assert p.returncode == 1, p.stderr
    assert report["counts"]["ok"] == N_GOOD and report["counts"]["failed"] == 4 and report["scheduler"] == "local"
    check_complete(data, out, report, first)
    assert all(os.stat(os.path.join(out, n)).st_mtime_ns > mtimes[n] for n in first)


def test_changed_input_or_options_reruns_only_that(data, first_run, tmp_path):
    out = tmp_path / "o"
    inputs = tmp_path / "in"
    os.makedirs(inputs)
    for i in (0, 1, 2):
        shutil.copy2(os.path.join(data["inputs"], f"m{i:02d}.ply"), inputs / f"m{i:02d}.ply")

    def run(*extra):
        p = subprocess.run([ML, "batch", "smooth", str(inputs / "*.ply"), "-d", str(out), "-j", "1", *extra],
                           capture_output=True, text=True)
        with open(out / "batch-report.json") as f:
            return p, {e["id"]: e["status"] for e in json.load(f)["items"]}

    assert run(*OPTIONS)[1] == dict.fromkeys(["m00.smoothed.ply", "m01.smoothed.ply", "m02.smoothed.ply"], "ok")
    os.utime(inputs / "m01.ply")  # newer than its output
    assert run(*OPTIONS)[1] == {"m00.smoothed.ply": "skipped", "m01.smoothed.ply": "ok", "m02.smoothed.ply": "skipped"}
    p, status = run("--field", "u", "--fwhm", "0.3")  # other options: another hash, every item again
    assert p.returncode == 0 and set(status.values()) == {"ok"}


def test_usage_errors_before_anything_ran(data, tmp_path):
    cases = [["smooth", "-d", str(tmp_path / "a")],                       # no inputs
             ["smooth", str(tmp_path / "none*.ply"), "-d", str(tmp_path / "b")],  # a glob matching nothing
             ["smooth", data["inputs"] + "/m0*.ply", "-d", str(tmp_path / "c"), "-o", "same.ply"],  # one output
             ["smooth", data["inputs"] + "/m0*.ply", "-d", str(tmp_path / "d"), "-o", "{subject}.ply"],
             ["smooth", data["inputs"] + "/m0*.ply", "-d", str(tmp_path / "e"), "--jobs", "0"]]
    for args in cases:
        p = subprocess.run([ML, "batch", *args], capture_output=True, text=True)
        assert p.returncode == 2, (args, p.stderr)
        assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
        assert not os.path.exists(os.path.join(args[args.index("-d") + 1], "batch-report.json"))


def test_subject_placeholder_and_csv_list(data, tmp_path):
    """``subjects/{subject}/surf/lh.white`` with a per-subject side-car, and the same as a CSV list."""
    from meshlevel.io import read_field, read_surface, write_field

    subjects = tmp_path / "subjects"
    for s, i in (("s01", 0), ("s02", 4)):
        os.makedirs(subjects / s / "surf")
        src = read_surface(os.path.join(data["inputs"], f"m{i:02d}.ply"))
        os.link(os.path.join(data["inputs"], f"m{i:02d}.ply"), subjects / s / "surf" / "lh.white.ply")
        write_field(src.fields["u"], str(subjects / s / "surf" / "lh.thickness.npy"))
    out = tmp_path / "out"
    p = subprocess.run([ML, "batch", "smooth", str(subjects / "{subject}" / "surf" / "lh.white.ply"), "-d", str(out),
                        "-o", "{subject}.lh.thickness.npy", "--field-file",
                        str(subjects / "{subject}" / "surf" / "lh.thickness.npy"), "--fwhm", "0.2"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    single = tmp_path / "single.npy"
    subprocess.run([ML, "smooth", str(subjects / "s02" / "surf" / "lh.white.ply"), str(single), "--field-file",
                    str(subjects / "s02" / "surf" / "lh.thickness.npy"), "--fwhm", "0.2", "-q"], check=True)
    with open(single, "rb") as a, open(out / "s02.lh.thickness.npy", "rb") as b:
        assert a.read() == b.read()
    assert np.abs(read_field(str(out / "s01.lh.thickness.npy"))).max() > 0
    # the same two items from a CSV (per-item field file and output name): up to date, nothing runs
    listing = tmp_path / "items.csv"
    listing.write_text("input,field-file,output\n" + "".join(
        f"{subjects / s / 'surf' / 'lh.white.ply'},{subjects / s / 'surf' / 'lh.thickness.npy'},{s}.lh.thickness.npy\n"
        for s in ("s01", "s02")))
    p = subprocess.run([ML, "batch", "smooth", "--from-list", str(listing), "-d", str(out), "--fwhm", "0.2"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    with open(out / "batch-report.json") as f:
        assert [e["status"] for e in json.load(f)["items"]] == ["skipped", "skipped"]


@pytest.fixture
def cluster(tmp_path):
    """A Dask scheduler and two single-threaded workers on 127.0.0.1, started as separate processes
    (their own session: the tests' signals do not reach them), stopped when the test ends."""
    from distributed import Client

    dask = os.path.join(BIN, "dask")
    info = tmp_path / "scheduler.json"
    procs = []

    def start(*args):
        log = open(tmp_path / f"dask-{len(procs)}.log", "w")
        procs.append(subprocess.Popen([dask, *args], stdout=log, stderr=log, start_new_session=True))
        return procs[-1]

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(info))
        t0 = time.time()
        while not info.exists() and time.time() - t0 < 60:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        workers = [start("worker", address, "--nthreads", "1", "--no-nanny", "--host", "127.0.0.1",
                         "--no-dashboard", "--name", f"w{i}") for i in range(2)]
        with Client(address, timeout=60) as c:
            c.wait_for_workers(2, timeout=60)
        yield address, workers
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_external_cluster_same_outputs_and_a_worker_killed_mid_batch(data, first_run, cluster):
    address, workers = cluster
    first = outputs(first_run[0])
    out = data["root"] / "cluster"
    p, seconds, report = batch(data, out, "--scheduler", address)
    print(f"external cluster: {seconds:.2f} s")
    assert p.returncode == 1, p.stderr
    check_complete(data, out, report, first)
    # again with --force; one worker is killed (SIGKILL: no clean-up) once items have finished
    state = out / ".meshlevel-batch"
    before = {n: os.stat(os.path.join(out, n)).st_mtime_ns for n in first}
    proc = subprocess.Popen([ML, "batch", "smooth", os.path.join(data["inputs"], "*.ply"), "-d", str(out), *OPTIONS,
                             "--scheduler", address, "--force"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    t0 = time.time()
    while time.time() - t0 < 60:
        redone = [n for n in first if os.stat(os.path.join(out, n)).st_mtime_ns > before[n]]
        if len(redone) >= 3:
            break
        time.sleep(0.02)
    workers[0].kill()
    _, stderr = proc.communicate(timeout=300)
    print(f"killed worker {workers[0].pid} after {len(redone)} of {N_GOOD} outputs were redone")
    assert len(redone) < N_GOOD  # the kill was mid-batch
    with open(out / "batch-report.json") as f:
        report = json.load(f)
    assert proc.returncode == 1, stderr
    assert report["counts"]["ok"] == N_GOOD and report["counts"]["failed"] == 4
    check_complete(data, out, report, first)
    assert all(os.stat(os.path.join(out, n)).st_mtime_ns > before[n] for n in first)  # each one redone
    records = [n for n in os.listdir(state) if n.endswith(".json")]  # beside them: the batch lock
    assert len(records) == 2 * N_GOOD + len(BROKEN)  # a record (+ report) per item, none twice


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (from /proc)."""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(d))
            except OSError:
                pass
    return out


def test_local_worker_killed_mid_batch(data, first_run, tmp_path):
    """SIGKILL one local worker process while items run: its items run again on a new pool; the
    batch completes with every output once and equal to the first run's."""
    first = outputs(first_run[0])
    out = tmp_path / "o"
    proc = subprocess.Popen([ML, "batch", "smooth", os.path.join(data["inputs"], "*.ply"), "-d", str(out), *OPTIONS,
                             "-j", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while time.time() - t0 < 60 and len(outputs(out) if out.exists() else {}) < 3:
        time.sleep(0.01)
    # the workers: children of the batch's forkserver, i.e. grandchildren of the batch
    workers = [g for k in children(proc.pid) for g in children(k)]
    assert len(workers) == 2, workers
    done_before = len(outputs(out))
    os.kill(workers[0], signal.SIGKILL)
    _, stderr = proc.communicate(timeout=300)
    print(f"killed local worker {workers[0]} after {done_before} of {N_GOOD} outputs")
    assert done_before < N_GOOD
    with open(out / "batch-report.json") as f:
        report = json.load(f)
    assert proc.returncode == 1, stderr
    assert report["counts"]["ok"] == N_GOOD and report["counts"]["failed"] == 4
    check_complete(data, out, report, first)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_mid_batch_leaves_no_partial_output_and_rerun_completes(data, first_run, tmp_path, sig, code):
    first = outputs(first_run[0])
    out = tmp_path / "o"
    proc = subprocess.Popen([ML, "batch", "smooth", os.path.join(data["inputs"], "*.ply"), "-d", str(out), *OPTIONS,
                             "-j", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=default_sigint)  # SIGINT as a terminal sends it
    t0 = time.time()
    while time.time() - t0 < 60 and len(outputs(out) if out.exists() else {}) < 2:
        time.sleep(0.01)
    proc.send_signal(sig)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == code, stderr
    with open(out / "batch-report.json") as f:
        report = json.load(f)
    got = outputs(out)
    print(f"{sig.name}: {len(got)} of {N_GOOD} outputs before the stop; {report['counts']}")
    assert report["stopped"] in ("KeyboardInterrupt", "Terminated") and report["counts"]["ok"] < N_GOOD
    assert all(got[n] == first[n] for n in got)  # whatever exists is complete
    assert temporaries(out) == []
    recorded = {e["id"] for e in report["items"] if e["status"] == "ok"}
    p, _, report = batch(data, out, "-j", "2")
    assert p.returncode == 1, p.stderr
    assert report["counts"]["skipped"] >= len(recorded & set(first))
    check_complete(data, out, report, first)


def test_per_item_overhead_in_process(tmp_path):
    """The batch machinery around an item that does almost nothing (``info`` of a 4-vertex mesh would
    still read a file: here the item is `meshlevel --version`), on one local worker."""
    from meshlevel import __version__
    from meshlevel.batch import Item, run
    from meshlevel_cli.batch import run_item

    n = 200
    items = [Item(id=f"i{k:03d}", args=("--version",), inputs=(), outputs=(str(tmp_path / f"none{k}"),),
                  options_hash="0" * 16, log=str(tmp_path / "logs" / f"i{k:03d}.log")) for k in range(n)]
    seen = []
    t0 = time.perf_counter()
    rep = run(items, run_item, {}, jobs=1, state_dir=str(tmp_path / "state"), progress=seen.append)
    per_item = (time.perf_counter() - t0) / n  # an upper bound: the worker's start-up is included
    # the progress callback: one call per change, never more running than workers, an ETA once items finished
    assert seen[-1]["done"] == n and seen[-1]["running"] == 0 and max(c["running"] for c in seen) == 1
    assert seen[-1]["eta"] == 0 and all(c["done"] + c["running"] <= n for c in seen)
    print(f"per-item overhead: {1000 * per_item:.2f} ms (of which the command: "
          f"{1000 * np.median([e['seconds'] for e in rep['items']]):.2f} ms median)")
    assert rep["counts"]["ok"] == n
    with open(tmp_path / "logs" / "i000.log") as f:
        assert f.read() == f"meshlevel, version {__version__}\n"  # the item's stdout went to its log


@pytest.mark.parametrize("command", ["smooth", "convert", "noise"])
def test_commands_are_deterministic(tmp_path, command):
    """Same inputs and options, same bytes (a Makefile's premise)."""
    src = os.path.join(REPO, "sample_data", "sphere_pattern.ply")
    args = {"smooth": ["--field", "pattern", "--beta", "3", "--time", "0.01"],
            "convert": ["--field", "pattern"],
            "noise": ["--field", "clean", "--sigma", "0.2", "--seed", "7"]}[command]
    ext = ".npz" if command == "convert" else ".ply"
    blobs = []
    for k in range(2):
        out = str(tmp_path / f"out{k}{ext}")
        subprocess.run([ML, command, src, out, *args, "-q"], check=True, capture_output=True)
        with open(out, "rb") as f:
            blobs.append(f.read())
    assert len(blobs[0]) > 1000 and blobs[0] == blobs[1]


def test_example_pipeline_make_j2_then_make_q(tmp_path):
    """examples/pipeline from clean with make -j2 (one surface, one β: the full run takes minutes),
    then make -q says up to date (exit 0); touching an input makes it out of date again (exit 1)."""
    folder = os.path.join(REPO, "examples", "pipeline")
    var = [f"OUT={tmp_path / 'out'}", "SURFACES=sphere_pattern", "BETAS=3", f"ML={ML}"]
    p = subprocess.run(["make", "-C", folder, "-j2", *var], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    rows = (tmp_path / "out" / "table.tsv").read_text().splitlines()
    assert rows[0].split("\t") == ["surface", "beta", "backend", "relative_rmse", "pearson_r"]
    assert [r.split("\t")[:3] for r in rows[1:]] == [["sphere_pattern", "3", "explicit"],
                                                     ["sphere_pattern", "3", "implicit"]]
    for r in rows[1:]:  # smoothing brought the noisy field (σ 0.2) close to the clean one
        rel, corr = map(float, r.split("\t")[3:])
        assert 0 < rel < 0.5 and 0.8 < corr <= 1
    assert subprocess.run(["make", "-C", folder, "-q", *var]).returncode == 0
    os.utime(tmp_path / "out" / "noisy" / "sphere_pattern.ply")
    assert subprocess.run(["make", "-C", folder, "-q", *var]).returncode == 1


@pytest.mark.parametrize("jobs", [1, 2])
def test_fail_fast_stops_at_the_first_failure(data, tmp_path, jobs):
    """The broken inputs sort first (bad_*): --fail-fast cancels what was not started (at most two
    items per worker are in flight)."""
    p, _, report = batch(data, tmp_path / "o", "--fail-fast", "-j", str(jobs))
    c = report["counts"]
    print(f"--fail-fast -j {jobs}: {c}")
    assert p.returncode == 1 and "Traceback" not in p.stderr
    assert c["failed"] >= 1 and c["ok"] + c["failed"] <= 2 * jobs and c["cancelled"] >= 40 - 2 * jobs
    assert report["items"][0]["status"] == "failed"
    assert all(e["message"] == "not run: --fail-fast after a failure" for e in report["items"]
               if e["status"] == "cancelled")


def test_reuse_memo_returns_copies_and_is_off_by_default():
    from meshlevel.reuse import by_content, sharing

    calls = []

    @by_content(2)
    def double(a, k=1):
        calls.append(1)
        return {"x": 2 * a * k}

    a = np.arange(5.0)
    double(a), double(a)
    assert len(calls) == 2  # off: every call computes
    with sharing():
        r1 = double(a)
        r1["x"][0] = 99  # a caller modifying its result cannot change the memo
        r2 = double(a.copy())
        assert len(calls) == 3 and r2["x"].tolist() == [0, 2, 4, 6, 8]
        double(a, k=2), double(a.astype(np.float32)), double(a)  # other arguments, dtype: other keys
        assert len(calls) == 6  # maxsize 2: the first key was dropped
    double(a)
    assert len(calls) == 7  # off again after the block


def test_items_on_one_mesh_reuse_its_operator_with_the_same_bytes(tmp_path):
    """Several data files on one surface (intrinsic Delaunay operator, rebuilt once per worker):
    each output equals the single-file command's."""
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_field, write_surface

    V, F = icosphere(3, 1.0)
    write_surface(Surface(V, F, {}), str(tmp_path / "sphere.ply"))
    rows = ["input,field-file,output"]
    for k in range(4):
        write_field(V[:, k % 3] + 0.1 * np.random.default_rng(k).standard_normal(len(V)), str(tmp_path / f"d{k}.npy"))
        rows.append(f"{tmp_path / 'sphere.ply'},{tmp_path / f'd{k}.npy'},d{k}.smoothed.npy")
    (tmp_path / "items.csv").write_text("\n".join(rows) + "\n")
    opts = ["--operator", "intrinsic-delaunay", "--fwhm", "0.3"]
    p = subprocess.run([ML, "batch", "smooth", "--from-list", str(tmp_path / "items.csv"), "-d", str(tmp_path / "o"),
                        "-j", "1", *opts], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    for k in (0, 3):
        single = tmp_path / f"single{k}.npy"
        subprocess.run([ML, "smooth", str(tmp_path / "sphere.ply"), str(single), "--field-file",
                        str(tmp_path / f"d{k}.npy"), *opts, "-q"], check=True)
        assert single.read_bytes() == (tmp_path / "o" / f"d{k}.smoothed.npy").read_bytes()


def test_progress_line(capsys):
    from meshlevel_cli.batch import draw

    draw({"total": 40, "done": 12, "skipped": 3, "failed": 1, "running": 2, "eta": 75.2})
    assert capsys.readouterr().err.strip() == "batch: 15/40 done, 1 failed, 2 running, ETA 1:15"


def test_batch_convert_equals_single_file(data, tmp_path):
    src = [os.path.join(data["inputs"], f"m{i:02d}.ply") for i in (0, 1)]
    p = subprocess.run([ML, "batch", "convert", *src, "-d", str(tmp_path / "o"), "--field", "u", "--resolution",
                        "32", "-j", "2"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    with open(tmp_path / "o" / "batch-report.json") as f:
        report = json.load(f)
    for e in report["items"]:  # the transfer error of each conversion, from the command's own report
        assert 0 < e["transfer"]["data"]["u"]["relative_rms"] < 0.5
    single = tmp_path / "single.npz"
    subprocess.run([ML, "convert", src[1], str(single), "--field", "u", "--resolution", "32", "-q"], check=True)
    assert single.read_bytes() == (tmp_path / "o" / "m01.npz").read_bytes()


def gone_pid() -> int:
    """The id of a process of this machine that has ended (and was reaped)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_leftovers_of_a_killed_writer_are_removed(tmp_path):
    """A worker killed mid-write leaves a temporary folder holding its writer's own temporary: the
    clean-up after the batch (and before an item's rerun) removes it because its process is gone,
    and leaves a running process's temporary and anything else named like a temporary alone."""
    from meshlevel.batch import Item
    from meshlevel.io.atomic import HOST_TAG
    from meshlevel_cli.batch import remove_leftovers

    out = tmp_path / "m04.smoothed.ply"
    items = [Item(id="m04", args=(), inputs=(), outputs=(str(out),), options_hash="", log=str(tmp_path / "m04.log"))]
    dead = gone_pid()
    killed = tmp_path / f".meshlevel-tmp-{dead}-{HOST_TAG}-skqf24qh"
    killed.mkdir()
    (killed / f".meshlevel-tmp-{dead}-{HOST_TAG}-e7th23fj.m04.smoothed.ply").write_bytes(b"ply\n")
    lone = tmp_path / f".meshlevel-tmp-{dead}-{HOST_TAG}-k2l3m4n5.other.ply"  # an atomic_output temporary
    lone.write_bytes(b"ply\n")
    running = tmp_path / f".meshlevel-tmp-{os.getpid()}-{HOST_TAG}-abcdefgh"
    running.mkdir()
    (running / "m04.smoothed.ply").write_bytes(b"ply\n")
    elsewhere = tmp_path / f".meshlevel-tmp-{dead}-000000-abcdefgh"  # another machine's (a shared folder)
    elsewhere.mkdir()
    users = tmp_path / ".tmp-backup"  # the user's own
    users.mkdir()
    (users / "m04.smoothed.ply").write_bytes(b"mine")
    removed = remove_leftovers(items)
    assert sorted(removed) == sorted([str(killed), str(lone)])
    assert not killed.exists() and not lone.exists()
    assert running.exists() and elsewhere.exists() and (users / "m04.smoothed.ply").read_bytes() == b"mine"
