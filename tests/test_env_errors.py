"""Failures of the machine and of arithmetic reach the one-line reporter.

Every command is run against a full disk (ENOSPC) and a read-only file system (EROFS): exit 1,
one ``meshlevel: error:`` line on stderr naming the user's OUTPUT (never a temporary), no
traceback, nothing left in the output folder, the inputs unchanged. The file systems are real
tmpfs mounts when the tests run as root (``mount`` works); otherwise the kernel refuses the writes
another way: a file-size limit of 0 bytes (EFBIG, for ENOSPC) and a refused creation of the
temporaries (EROFS) injected at ``os.mkdir``/``os.open`` for paths in the output folder. stdout
on a full disk is /dev/full.
"""

import contextlib
import errno
import hashlib
import json
import os
import resource
import signal
import subprocess
import sys
import uuid

import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_surface
from meshlevel_cli.main import main

MESHLEVEL = [sys.executable, "-c", "from meshlevel_cli.main import entry; entry()"]


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def digest(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def mount_tmpfs(where, size="64k"):
    """Mount a tmpfs of ``size`` at ``where``; False when this process may not mount."""
    if os.geteuid() != 0:
        return False
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)], capture_output=True)
    return res.returncode == 0


class Broken:
    """An output folder whose file system refuses writes: ``kind`` "ENOSPC" (full) or "EROFS"
    (read-only). ``refusing()`` wraps a command run in this process (the fault-injection fallback
    applies its refusal only there); ``reason`` is the system's words the message must carry."""

    def __init__(self, root, kind):
        self.root, self.kind = root, kind
        root.mkdir()
        self.mounted = mount_tmpfs(root)
        try:
            self.prepare()
        except BaseException:
            self.close()
            raise

    def prepare(self):
        root, kind = self.root, self.kind
        self.out = root / "out"
        self.out.mkdir()
        if self.mounted and kind == "ENOSPC":
            fd = os.open(root / "fill", os.O_WRONLY | os.O_CREAT)
            with contextlib.suppress(OSError):
                while os.write(fd, b"\0" * 512):  # to the last byte: every write of a command then fails
                    pass
            os.close(fd)
        elif self.mounted:
            subprocess.run(["mount", "-o", "remount,ro", str(root)], check=True)
        self.per_folder = self.mounted or kind == "EROFS"  # whether other folders still take writes
        if kind == "ENOSPC":
            self.reason = os.strerror(errno.ENOSPC) if self.mounted else os.strerror(errno.EFBIG)
        else:
            self.reason = os.strerror(errno.EROFS)

    @contextlib.contextmanager
    def refusing(self, monkeypatch):
        if self.mounted:
            yield
        elif self.kind == "ENOSPC":
            old_limit = resource.getrlimit(resource.RLIMIT_FSIZE)
            old_handler = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
            resource.setrlimit(resource.RLIMIT_FSIZE, (0, old_limit[1]))
            try:
                yield
            finally:
                resource.setrlimit(resource.RLIMIT_FSIZE, old_limit)
                signal.signal(signal.SIGXFSZ, old_handler)
        else:
            inside = str(self.out)

            def refuse(real):
                def call(path, *a, **k):
                    if os.fspath(path).startswith(inside):
                        raise OSError(errno.EROFS, os.strerror(errno.EROFS), os.fspath(path))
                    return real(path, *a, **k)
                return call

            with monkeypatch.context() as m:
                m.setattr(os, "mkdir", refuse(os.mkdir))
                m.setattr(os, "open", refuse(os.open))
                yield

    def close(self):
        if self.mounted:
            subprocess.run(["umount", "-l", str(self.root)], check=False)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    V, F = icosphere(1)
    s = Surface(V, F, {"u": V[:, 2] + 0.1 * V[:, 0], "pa": np.arctan2(V[:, 1], V[:, 0]), "ecc": 1.5 + V[:, 2]})
    write_surface(s, str(d / "s.ply"))
    np.save(d / "u.npy", V[:, 2].copy())
    r = run("convert", d / "s.ply", d / "s.npz", "--field", "u", "--resolution", 32, "-q")
    assert r.exit_code == 0, r.output
    (d / "batch").mkdir()
    write_surface(s, str(d / "batch" / "a.ply"))
    return d


@pytest.fixture(scope="module", params=["ENOSPC", "EROFS"])
def broken(request, tmp_path_factory):
    b = Broken(tmp_path_factory.mktemp("fs") / uuid.uuid4().hex[:8], request.param)
    yield b
    b.close()


#: (case, arguments): {i} the inputs' folder, {o} the refusing output folder, {ok} a folder that works.
COMMANDS = [
    ("smooth mesh", ["smooth", "{i}/s.ply", "{o}/o.ply", "--field", "u", "--time", "0.01"]),
    ("smooth to data file", ["smooth", "{i}/s.ply", "{o}/o.npy", "--field", "u", "--time", "0.01"]),
    ("smooth level set", ["smooth", "{i}/s.npz", "{o}/o.npz", "--time", "0.01"]),
    ("smooth --report", ["smooth", "{i}/s.ply", "{ok}/o.ply", "--field", "u", "--time", "0.01",
                         "--report", "{o}/r.json"]),
    ("convert to .npz", ["convert", "{i}/s.ply", "{o}/o.npz", "--field", "u", "--resolution", "24"]),
    ("convert to .nii.gz", ["convert", "{i}/s.ply", "{o}/o.nii.gz", "--field", "u", "--resolution", "24"]),
    ("convert to a mesh", ["convert", "{i}/s.npz", "{o}/o.ply"]),
    ("convert --report", ["convert", "{i}/s.ply", "{ok}/o.npz", "--field", "u", "--resolution", "24",
                          "--report", "{o}/r.json"]),
    ("noise", ["noise", "{i}/s.ply", "{o}/o.ply", "--field", "u", "--sigma", "0.1"]),
    ("render png", ["render", "{i}/s.ply", "{o}/o.png", "--field", "u", "--size", "64x48"]),
    ("render gif", ["render", "{i}/s.ply", "{i}/s.ply", "{o}/o.gif", "--field", "u", "--size", "64x48"]),
    ("gradient", ["gradient", "{i}/s.ply", "{o}/o.npy", "--field", "u"]),
    ("vfs", ["vfs", "{i}/s.ply", "{o}/o.npy", "--polar-angle", "pa", "--eccentricity", "ecc"]),
]


@pytest.mark.parametrize("case,template", COMMANDS, ids=[c for c, _ in COMMANDS])
def test_refused_writes_are_one_line_naming_the_output_and_leave_nothing(case, template, inputs, broken, tmp_path,
                                                                          monkeypatch):
    ok = tmp_path / "ok"
    ok.mkdir()
    args = [a.format(i=inputs, o=broken.out, ok=ok) for a in template] + ["-q"]  # only the error on stderr
    before = {p: digest(p) for p in inputs.rglob("*") if p.is_file()}
    with broken.refusing(monkeypatch):
        r = run(*args)
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 1, r.output
    assert isinstance(r.exception, SystemExit) and "Traceback" not in r.output
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: cannot write "), r.stderr
    # the refusing folder's output; the file-size limit of the fallback refuses every folder
    outputs = [a for a in args if a.startswith(str(broken.out)) or (a.startswith(str(ok)) and not broken.per_folder)]
    assert lines[0] in [f"meshlevel: error: cannot write {w}: {broken.reason}" for w in outputs]
    assert os.listdir(broken.out) == [] and os.listdir(ok) == []  # all outputs or none, no temporaries
    assert {p: digest(p) for p in inputs.rglob("*") if p.is_file()} == before


@pytest.mark.parametrize("code", [errno.EACCES, errno.ENOENT, errno.EDQUOT, errno.EIO], ids=errno.errorcode.get)
def test_every_kind_of_refusal_is_one_line_naming_the_output(code, inputs, tmp_path, monkeypatch):
    out = tmp_path / "out"
    out.mkdir()
    real = os.mkdir

    def refused(path, *a, **k):  # the temporary folder beside OUTPUT cannot be made
        if os.fspath(path).startswith(str(out)):
            raise OSError(code, os.strerror(code), os.fspath(path))
        return real(path, *a, **k)

    monkeypatch.setattr(os, "mkdir", refused)
    r = run("convert", inputs / "s.ply", out / "o.npz", "--field", "u", "--resolution", 24, "-q")
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.output
    assert r.stderr.splitlines() == [f"meshlevel: error: cannot write {out / 'o.npz'}: {os.strerror(code)}"]
    assert r.exception.error["class"] == "environment" and os.listdir(out) == []


def test_a_refused_batch_is_one_line(inputs, broken, monkeypatch):
    with broken.refusing(monkeypatch):
        r = run("batch", "smooth", f"{inputs}/batch/*.ply", "-d", broken.out, "--fwhm", "0.1", "-j", "1", "-q")
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.output
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: cannot ") and broken.reason in lines[0]
    assert ".meshlevel-tmp-" not in lines[0] and "Traceback" not in r.output
    # what was refused is said once (a file of DIR, or the pool's semaphores under a file-size limit), never
    # taken for stdout's
    assert "standard output" not in lines[0] and lines[0].count("cannot ") == 1, lines[0]
    left = [n for n in os.listdir(broken.out) if n != ".meshlevel-batch"]  # the batch's own records may stay
    assert not [n for n in left if n.startswith("a.") or n.startswith(".meshlevel-tmp-")], left


ITEM_WITH_LOG_ON_A_FULL_DISK = """
import errno, io, json, os, sys
import meshlevel_cli.batch as batch
from meshlevel.batch import Item

mesh, out, field, when = sys.argv[1:]
log = os.path.join(os.path.dirname(out), "a.log")


class Full(io.StringIO):  # a log on a full disk: its lines refused as they are written, or as it closes
    def write(self, s):
        if when == "write":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return super().write(s)

    def close(self):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


batch.open = lambda path, *a, **k: Full() if path == log else open(path, *a, **k)
item = Item(id="a", args=("smooth", mesh, out, "--field", field, "--time", "0.01"), inputs=(mesh,), outputs=(out,),
            options_hash="0" * 16, log=log)
result = batch.run_item(item, {})
print(json.dumps({k: result.get(k) for k in ("status", "exit_code", "failure", "message")}))
"""


@pytest.mark.parametrize("field,when", [("u", "close"), ("zz", "close"), ("u", "write")],
                         ids=["succeeds, refused at close", "fails on its data", "refused as the command writes"])
def test_an_item_whose_log_cannot_be_written_says_so_in_its_result(field, when, inputs, tmp_path):
    """The command's messages are refused by its log (a full disk): the item's result says so beside the
    command's own message. A command that succeeded, or that a refused line ended, is a failure of the
    environment (a rerun writes the log); one that failed on its own keeps its class."""
    out = tmp_path / "o.ply"
    res = subprocess.run([sys.executable, "-c", ITEM_WITH_LOG_ON_A_FULL_DISK, str(inputs / "s.ply"), str(out), field,
                          when], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0 and res.stderr == "", res.stderr
    result = json.loads(res.stdout.strip().splitlines()[-1])
    lost = f"its log {tmp_path / 'a.log'} could not be written: No space left on device"
    if field == "u":
        assert result == {"status": "failed", "exit_code": None, "failure": "environment", "message": lost}
    else:
        assert result["status"] == "failed" and result["exit_code"] == 2 and result["failure"] == "usage", result
        assert result["message"].startswith("no field 'zz'") and result["message"].endswith(f"({lost})"), result
        assert not out.exists()
    assert not [n for n in os.listdir(tmp_path) if n.startswith(".meshlevel-tmp-")]


BATCH_UNDER_A_FILE_SIZE_LIMIT = """
import resource, sys
resource.setrlimit(resource.RLIMIT_FSIZE, (0, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
from meshlevel_cli.main import entry
sys.argv[0] = "meshlevel"
entry()
"""


def test_a_batch_whose_worker_pool_cannot_be_made_is_one_line(inputs, tmp_path):
    """Under a file-size limit of 0 bytes the pool's semaphores (files of /dev/shm) are refused, as on a
    full /dev/shm: an environment error that says what was refused, not stdout's."""
    args = ["batch", "smooth", str(inputs / "batch" / "a.ply"), "-d", str(tmp_path / "out"), "--fwhm", "0.1", "-j", "1"]
    res = subprocess.run([sys.executable, "-c", BATCH_UNDER_A_FILE_SIZE_LIMIT, *args, "-q"], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 1
    assert res.stderr.splitlines() == ["meshlevel: error: cannot make the semaphores of the batch's worker pool: "
                                       + os.strerror(errno.EFBIG)]


def test_a_batch_report_or_record_that_cannot_be_written_names_its_file_once(tmp_path, monkeypatch):
    import meshlevel.report
    from meshlevel.batch import Book, Item, Progress, write_batch_report
    from meshlevel.errors import EnvironmentalError

    def refused(report, path):  # what meshlevel.io's writers raise on a full disk: the file named
        raise EnvironmentalError(os.strerror(errno.ENOSPC), path, errno=errno.ENOSPC)

    monkeypatch.setattr(meshlevel.report, "write_report", refused)
    path = str(tmp_path / "batch-report.json")
    with pytest.raises(EnvironmentalError) as err:
        write_batch_report({}, path, None)
    assert str(err.value) == f"cannot write the batch report {path}: No space left on device"
    book = Book(str(tmp_path), Progress(1, None, 1))
    item = Item(id="a", args=(), inputs=(), outputs=(), options_hash="0" * 16)
    entry = {"status": "ok"}
    book.record(item, entry, {})
    assert entry["record_error"] == (f"its record {tmp_path / 'a.json'} could not be written (No space left on "
                                     "device): a rerun runs it again")


@pytest.mark.parametrize("args", [["info", "{i}/s.ply"], ["info", "{i}/s.npz", "--json"],
                                  ["compare", "{i}/s.ply", "{i}/s.ply", "--field", "u"], ["--help"]],
                         ids=["info", "info level set", "compare", "help"])
def test_stdout_on_a_full_disk_is_one_line(args, inputs):
    with open("/dev/full", "w") as full:
        res = subprocess.run(MESHLEVEL + [a.format(i=inputs) for a in args], stdout=full, stderr=subprocess.PIPE,
                             text=True, timeout=120)
    assert res.returncode == 1
    assert res.stderr.splitlines() == ["meshlevel: error: cannot write standard output: No space left on device"]


def test_a_closed_pipe_ends_quietly(inputs):
    proc = subprocess.Popen(MESHLEVEL + ["info", str(inputs / "s.ply")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the reader is gone before the command writes (`| head` that has read enough)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and err == ""


@pytest.mark.parametrize("exc", [OverflowError("(34, 'Numerical result out of range')"),
                                 ZeroDivisionError("float division by zero"),
                                 FloatingPointError("overflow encountered in multiply"),
                                 PermissionError(errno.EACCES, "Permission denied", "/data/x.ply"),
                                 ConnectionRefusedError(errno.ECONNREFUSED, "Connection refused")],
                         ids=lambda e: type(e).__name__)
def test_arithmetic_and_os_errors_of_the_library_are_one_line(exc, inputs, tmp_path, monkeypatch):
    import meshlevel.api

    def fail(*a, **k):
        raise exc

    monkeypatch.setattr(meshlevel.api, "smooth_surface", fail)
    r = run("smooth", inputs / "s.ply", tmp_path / "o.ply", "--field", "u", "--time", "0.1", "--backend", "explicit")
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.output
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: "), r.stderr
    if isinstance(exc, ArithmeticError):
        assert type(exc).__name__ in lines[0] and "too large or too small" in lines[0]
        assert r.exception.error["class"] == "data"
    else:
        assert lines[0] == ("meshlevel: error: cannot access /data/x.ply: Permission denied"
                            if isinstance(exc, PermissionError) else
                            "meshlevel: error: cannot connect: Connection refused")
        assert r.exception.error == {"class": "environment", "message": lines[0][len("meshlevel: error: "):],
                                     "exit_code": 1, "retry": True}
    assert os.listdir(tmp_path) == []


def test_an_unreachable_scheduler_is_one_line(inputs, tmp_path):
    pytest.importorskip("distributed")
    import dask

    out = tmp_path / "out"
    out.mkdir()
    with dask.config.set({"distributed.comm.timeouts.connect": "1s"}):
        r = run("batch", "smooth", f"{inputs}/batch/*.ply", "-d", out, "--fwhm", "0.1",
                "--scheduler", "tcp://127.0.0.1:1", "-q")
    lines = r.stderr.strip().splitlines()
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit), r.output
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: cannot reach the Dask scheduler at "
                                                   "tcp://127.0.0.1:1: "), lines
    assert r.exception.error["class"] == "environment"
    assert os.listdir(out) == []  # no report, no records


def test_warnings_are_held_then_said_once_or_dropped(inputs, tmp_path, monkeypatch):
    import warnings

    import meshlevel.noise
    import meshlevel_cli.noise
    from meshlevel.errors import DataError

    real = meshlevel.noise.add_noise

    def noisy(values, sigma, seed):
        for _ in range(3):
            warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
        if sigma > 1:
            raise DataError("the noise is too loud")
        return real(values, sigma, seed)

    monkeypatch.setattr(meshlevel_cli.noise, "add_noise", noisy)
    r = run("noise", inputs / "s.ply", tmp_path / "o.ply", "--field", "u", "--sigma", "0.1", "-q")
    assert r.exit_code == 0, r.output
    assert r.stderr.splitlines() == ["meshlevel: warning: overflow encountered in multiply"]
    r = run("noise", inputs / "s.ply", tmp_path / "p.ply", "--field", "u", "--sigma", "2", "-q")
    assert r.exit_code == 1
    assert r.stderr.splitlines() == ["meshlevel: error: the noise is too loud"]
