"""meshlevel batch: what a rerun redoes, from records that carry the identity of what they vouch for.

* An input replaced by an older file (``cp -p``, ``mv``, ``rsync -a`` keep its mtime) is redone; an
  output changed since it was made is redone.
* A record that is not a record (bad JSON types, not JSON, a folder) never gives a traceback.
* A failure of the environment (a missing side-car, a full disk) is retried by the rerun, which
  then completes the item; a failure of the data is not retried.
* A batch holds a lock on DIR: a second batch there is refused with one line.
"""

import fcntl
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

ML = os.path.join(os.path.dirname(sys.executable), "meshlevel")
OPTIONS = ["--field", "u", "--fwhm", "0.3"]


def make_mesh(path, k: int = 2, seed: int = 0, field: str = "u") -> None:
    """An icosphere (k subdivisions) with a noisy field."""
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    V, F = icosphere(k)
    u = V[:, 2] + 0.1 * np.random.default_rng(seed).standard_normal(len(V))
    write_surface(Surface(V, F, {field: u}), str(path))


def run_batch(inputs, out, *extra, env=None):
    """``meshlevel batch smooth`` of ``inputs`` (a glob) into ``out``: (process, {id: status}, report)."""
    p = subprocess.run([ML, "batch", "smooth", str(inputs), "-d", str(out), *extra], capture_output=True, text=True,
                       env=env)
    assert "Traceback" not in p.stderr, p.stderr
    try:
        with open(os.path.join(out, "batch-report.json")) as f:
            report = json.load(f)
    except FileNotFoundError:
        return p, None, None
    return p, {e["id"]: e["status"] for e in report["items"]}, report


def single(src, out, *args) -> bytes:
    """The single-file command's bytes."""
    subprocess.run([ML, "smooth", str(src), str(out), *args, "-q"], check=True)
    with open(out, "rb") as f:
        return f.read()


@pytest.fixture
def two(tmp_path):
    """Folder ``in`` with m0.ply and m1.ply, and a first batch of both into ``out``."""
    inputs = tmp_path / "in"
    inputs.mkdir()
    make_mesh(inputs / "m0.ply", seed=0)
    make_mesh(inputs / "m1.ply", seed=1)
    out = tmp_path / "out"
    p, status, _ = run_batch(inputs / "*.ply", out, *OPTIONS)
    assert p.returncode == 0 and set(status.values()) == {"ok"}, p.stderr
    return inputs, out


def test_an_input_replaced_by_an_older_file_is_redone(tmp_path, two):
    inputs, out = two
    other = tmp_path / "older.ply"
    make_mesh(other, seed=7)
    os.utime(other, ns=(10**18, 10**18))  # 2001: older than every output
    shutil.copy2(other, inputs / "new.tmp")  # cp -p, then mv: an older mtime, a new inode
    os.replace(inputs / "new.tmp", inputs / "m1.ply")
    p, status, _ = run_batch(inputs / "*.ply", out, *OPTIONS)
    assert p.returncode == 0, p.stderr
    assert status == {"m0.smoothed.ply": "skipped", "m1.smoothed.ply": "ok"}
    assert (out / "m1.smoothed.ply").read_bytes() == single(other, tmp_path / "s.ply", *OPTIONS)


def test_an_output_changed_since_it_was_made_is_redone(tmp_path, two):
    inputs, out = two
    good = (out / "m0.smoothed.ply").read_bytes()
    (out / "m0.smoothed.ply").write_bytes(b"ply\nnot what the batch wrote\n")  # newer than its input
    p, status, _ = run_batch(inputs / "*.ply", out, *OPTIONS)
    assert p.returncode == 0, p.stderr
    assert status == {"m0.smoothed.ply": "ok", "m1.smoothed.ply": "skipped"}
    assert (out / "m0.smoothed.ply").read_bytes() == good


def corrupt(record, how):
    rec = json.loads(record.read_text())
    if how == "inputs 5":
        rec["inputs"] = 5
    elif how == "inputs [null]":
        rec["inputs"] = [None]
    elif how == "recorded_ns":
        rec["recorded_ns"] = "yesterday"
    if how == "not JSON":
        record.write_bytes(b"\x00{not json")
    else:
        record.write_text(json.dumps(rec))


CORRUPTIONS = ["inputs 5", "inputs [null]", "recorded_ns", "not JSON"]


def test_a_corrupted_record_counts_as_none(tmp_path):
    """Good items and failed ones (their data: a mesh without the field), each pair with its records
    corrupted one way (CORRUPTIONS): all run again (no traceback); the good outputs are the
    single-file command's; the records written then are good."""
    inputs = tmp_path / "in"
    inputs.mkdir()
    for k in range(len(CORRUPTIONS)):
        make_mesh(inputs / f"good{k}.ply", seed=k)
        make_mesh(inputs / f"nofield{k}.ply", field="v")
    out = tmp_path / "out"
    p, status, _ = run_batch(inputs / "*.ply", out, *OPTIONS)
    assert p.returncode == 1 and sorted(status.values()) == ["failed"] * 4 + ["ok"] * 4, p.stderr
    for k, how in enumerate(CORRUPTIONS):
        for stem in (f"good{k}", f"nofield{k}"):
            corrupt(out / ".meshlevel-batch" / f"{stem}.smoothed.ply.json", how)
    p, status, report = run_batch(inputs / "*.ply", out, *OPTIONS)
    assert p.returncode == 1, p.stderr
    assert status == {f"{stem}{k}.smoothed.ply": "ok" if stem == "good" else "failed"
                      for stem in ("good", "nofield") for k in range(4)}
    assert {e["failure"] for e in report["items"] if e["status"] == "failed"} == {"usage"}
    for k in range(4):
        single(inputs / f"good{k}.ply", tmp_path / "s.ply", *OPTIONS)
        assert (out / f"good{k}.smoothed.ply").read_bytes() == (tmp_path / "s.ply").read_bytes()
    # the records written now are good again: nothing runs, the failures of the data are not retried
    p, status, _ = run_batch(inputs / "*.ply", out, *OPTIONS)
    assert p.returncode == 1 and set(status.values()) == {"skipped"}, p.stderr
    assert p.stderr.count("not run again: same inputs and options") == 4


def test_a_record_path_that_is_a_folder_is_one_line_before_anything_runs(tmp_path, two):
    inputs, out = two
    record = out / ".meshlevel-batch" / "m0.smoothed.ply.json"
    record.unlink()
    record.mkdir()
    (out / "m0.smoothed.ply").unlink()
    p = subprocess.run([ML, "batch", "smooth", str(inputs / "*.ply"), "-d", str(out), *OPTIONS], capture_output=True,
                       text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert "is a folder" in p.stderr and "nothing was run" in p.stderr
    assert not (out / "m0.smoothed.ply").exists() and record.is_dir()


def test_a_missing_side_car_is_retried_by_the_rerun(tmp_path):
    """The side-car of m1 does not exist yet: m1 fails as an environment failure; once the file is
    there the rerun completes m1 (and leaves m0 as it was)."""
    from meshlevel.io import read_surface, write_field

    inputs = tmp_path / "in"
    inputs.mkdir()
    for i in (0, 1):
        make_mesh(inputs / f"m{i}.ply", seed=i)
    write_field(read_surface(str(inputs / "m0.ply")).fields["u"], str(inputs / "m0.thickness.npy"))
    out = tmp_path / "out"
    args = ["--field-file", str(inputs / "{stem}.thickness.npy"), "--fwhm", "0.3", "-o", "{stem}.npy"]
    p, status, report = run_batch(inputs / "*.ply", out, *args)
    assert p.returncode == 1 and status == {"m0.npy": "ok", "m1.npy": "failed"}, p.stderr
    assert report["items"][1]["failure"] == "environment"
    assert "m1.npy: no such file" in p.stderr and "a rerun tries it again" in p.stderr
    write_field(read_surface(str(inputs / "m1.ply")).fields["u"], str(inputs / "m1.thickness.npy"))
    p, status, _ = run_batch(inputs / "*.ply", out, *args)
    assert p.returncode == 0 and status == {"m0.npy": "skipped", "m1.npy": "ok"}, p.stderr
    one = single(inputs / "m1.ply", tmp_path / "s.npy", "--field-file", inputs / "m1.thickness.npy", "--fwhm", "0.3")
    assert (out / "m1.npy").read_bytes() == one


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MB tmpfs mounted on tmp_path/disk (root only: skipped elsewhere), unmounted at the end."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs (needs root)")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=True)


def test_a_full_disk_is_retried_by_the_rerun(tmp_path, small_disk):
    """Outputs of about 1 MB on a 2 MB disk that a file of the user's fills: the items fail as
    environment failures (exit 1, one line each, nothing left but small files); once the space is
    freed the rerun completes them with the bytes of a clean run."""
    inputs = tmp_path / "in"
    inputs.mkdir()
    for i in (0, 1):
        make_mesh(inputs / f"m{i}.ply", k=5, seed=i)
    out = small_disk / "out"
    filler = small_disk / "filler"
    filler.write_bytes(b"\0" * (2 * 2**20 - 200 * 2**10))  # 200 kB left: logs and records fit, outputs do not
    p, status, report = run_batch(inputs / "*.ply", out, *OPTIONS, "-j", "1")
    assert p.returncode == 1, p.stderr
    assert status == {"m0.smoothed.ply": "failed", "m1.smoothed.ply": "failed"}
    assert {e["failure"] for e in report["items"]} == {"environment"}
    assert all("No space left on device" in e["message"] for e in report["items"])
    assert not [n for n in os.listdir(out) if n.endswith(".ply") or n.startswith(".meshlevel-tmp-")]
    filler.unlink()
    p, status, _ = run_batch(inputs / "*.ply", out, *OPTIONS, "-j", "1")
    assert p.returncode == 0 and set(status.values()) == {"ok"}, p.stderr
    clean = tmp_path / "clean"
    p, status, _ = run_batch(inputs / "*.ply", clean, *OPTIONS, "-j", "1")
    for n in ("m0.smoothed.ply", "m1.smoothed.ply"):
        assert (out / n).read_bytes() == (clean / n).read_bytes()


def test_a_second_batch_in_the_same_DIR_is_refused(tmp_path, two):
    """While a process holds the batch lock of DIR, a batch there exits 2 with one line naming it and
    runs nothing; once the lock is free the batch runs."""
    inputs, out = two
    os.utime(inputs / "m0.ply")  # m0 is out of date
    before = (out / "m0.smoothed.ply").stat().st_mtime_ns
    with open(out / ".meshlevel-batch" / "lock", "a+") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        f.seek(0)
        f.truncate()
        f.write("4242\n")
        f.flush()
        p = subprocess.run([ML, "batch", "smooth", str(inputs / "*.ply"), "-d", str(out), *OPTIONS],
                           capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    assert "another batch (pid 4242) is running in" in p.stderr
    assert (out / "m0.smoothed.ply").stat().st_mtime_ns == before
    p, status, _ = run_batch(inputs / "*.ply", out, *OPTIONS)
    assert p.returncode == 0 and status == {"m0.smoothed.ply": "ok", "m1.smoothed.ply": "skipped"}


def test_a_read_only_output_folder_is_retried_by_the_rerun(tmp_path):
    """The items' outputs go to DIR/ro, a read-only file system: they fail as environment failures
    (the batch itself, in DIR, goes on); once it is writable the rerun completes them."""
    inputs = tmp_path / "in"
    inputs.mkdir()
    for i in (0, 1):
        make_mesh(inputs / f"m{i}.ply", seed=i)
    out = tmp_path / "out"
    ro = out / "ro"
    ro.mkdir(parents=True)
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m,ro", "tmpfs", str(ro)], capture_output=True).returncode:
        pytest.skip("cannot mount a tmpfs (needs root)")
    try:
        args = [*OPTIONS, "-o", "ro/{stem}.ply"]
        p, status, report = run_batch(inputs / "*.ply", out, *args)
        assert p.returncode == 1 and set(status.values()) == {"failed"}, p.stderr
        assert {e["failure"] for e in report["items"]} == {"environment"}
        assert p.stderr.count("Read-only file system") == 2 and p.stderr.count("a rerun tries it again") == 2
        subprocess.run(["mount", "-o", "remount,rw", str(ro)], check=True)
        p, status, _ = run_batch(inputs / "*.ply", out, *args)
        assert p.returncode == 0 and set(status.values()) == {"ok"}, p.stderr
        for i in (0, 1):
            assert (ro / f"m{i}.ply").read_bytes() == single(inputs / f"m{i}.ply", tmp_path / "s.ply", *OPTIONS)
    finally:
        subprocess.run(["umount", "-l", str(ro)], check=True)
