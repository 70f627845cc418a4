"""Many items, one command each: on local worker processes or a Dask cluster, resumable like make.

run(items, command, options, *, jobs, scheduler, state_dir, report_path, force, fail_fast, progress)
    -> the batch report (dict), also written to ``report_path``
check_plan(items, also_written) / check_inside(items, folder) -> None: the whole batch's paths, before anything runs
up_to_date(item, record) -> whether an item's outputs can be kept
options_hash(command_name, args) -> the hash that ties outputs to the options that made them
failure_class(exit_code, error, inputs) -> "data", "usage", "environment" or "internal"

An :class:`Item` names what one run of ``command`` reads and writes; ``command(item, options)`` is a
picklable callable (a module-level function) that does the work in the worker and returns a result
dict (see :func:`run`). The library never parses a command line: the caller (the ``meshlevel batch``
CLI) supplies ``command``, so that an item runs exactly the code a single-file command runs.

One plan
    Before anything runs (nothing is created, no item starts), :func:`check_plan` compares every
    path any item writes (its outputs, the files it may write beside them, its log, its record and
    the batch report) with every path any item reads and with every other written path, as
    resolved paths (symlinks, ``./`` and ``..`` spellings) and, for files that exist, inodes (hard
    links): a collision is a UsageError naming both items. Files an input refers to (a GIfTI's
    external data file) count as inputs (meshlevel.io.referenced_files).

Execution
    * local (``scheduler=None``): ``jobs`` worker processes started by the ``forkserver`` method
      (safe with threads; the command's module is imported once in the server, and every worker
      takes items until none is left). The forkserver and every worker die with the batch's
      process, however it ends (``kill -9`` included: :mod:`meshlevel.lifeline`), so no orphan
      goes on writing outputs;
    * Dask (``scheduler="local"``: a ``distributed.LocalCluster`` of ``jobs`` single-threaded
      worker processes on 127.0.0.1; any other string: the address of a running scheduler, which
      is reached before anything is written: an address that is not one is a UsageError, a
      scheduler that cannot be reached an :class:`meshlevel.errors.EnvironmentalError`). Worker loss is Dask's
      business: a task whose worker died is resubmitted by the scheduler (up to
      ``distributed.scheduler.allowed-failures`` times); ``retries`` covers exceptions raised by
      the task itself (an unreachable shared filesystem), never an item's own failure, which is a
      result, not an exception.
    A batch holds a lock on ``state_dir`` (``fcntl.flock`` of ``state_dir/lock``, released by the
    kernel however the process ends): a second batch on the same folder is refused (UsageError
    naming the process that holds it) before it reads a record.

Resuming
    An item's record ``state_dir/ID.json`` is written only after its outputs were committed. It
    carries the identity (size, mtime, ctime, inode: :func:`file_identity`) of every input, taken
    before the item was handed to a worker, and of every output, taken after the commit. An item is
    skipped (:func:`up_to_date`) when its record has the same options hash, every input and every
    output still has the recorded identity, and it succeeded, or failed on its data or usage
    (:data:`FINAL`): a deterministic command would fail the same way. An input replaced by an
    older file (``mv``, ``cp -p``, ``rsync -a`` keep its mtime) has another inode or ctime, and an
    output changed since has another identity: both run again. A failure of the environment
    (disk full, read-only, permission, a missing input, a lost worker) is never final: the rerun
    tries again. A record that cannot be read or does not have the expected layout counts as none
    (the item runs). ``force=True`` runs every item.

Signals
    SIGINT or SIGTERM in the caller (KeyboardInterrupt, or whatever exception the caller's
    SIGTERM handler raises) stops the batch: local workers ignore SIGINT (a terminal's Ctrl-C
    reaches the whole process group) and are sent SIGTERM, on which the running command discards its
    temporaries; queued items are cancelled; each worker ends as soon as its item has stopped (one
    that does not within :data:`STOP_GRACE` seconds is killed); the report is written; the exception
    propagates.

Known bugs
    * On an existing Dask cluster an item already running when the batch is interrupted runs to
      its end (Dask cannot stop a running task); its outputs are committed whole or not at all, and
      without a record (the rerun makes them again). Dask's own worker processes (``"local"``) end
      by Dask's own watch of their parent, not by :mod:`meshlevel.lifeline`.
    * The lock is as good as ``flock`` on the folder's filesystem (NFS: version 4, or lockd).
    * Identity is metadata, not content: a file rewritten in place with the same size within the
      filesystem's timestamp resolution, keeping its inode, mtime and ctime, is not seen.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass

from . import lifeline
from . import report as reports  # reports.write_report looked up at each call (it can be replaced)
from .errors import EnvironmentalError, MeshlevelError, UsageError
from .report import REPORT_SCHEMA
from .version import __version__

#: Statuses of an item in the batch report.
STATUSES = ("ok", "failed", "skipped", "cancelled", "interrupted")

#: Classes of a failed item: its data, the way it was called, its environment (disk full, read-only,
#: permission, a missing input file, a lost worker), or meshlevel itself (a traceback in its log).
FAILURES = ("data", "usage", "environment", "internal")

#: The failures a rerun with the same inputs and options does not try again.
FINAL = ("data", "usage")

#: OSError numbers that say how a path was named, not what the machine could do: not environmental.
NAMING_ERRNOS = frozenset({errno.EISDIR, errno.ENOTDIR, errno.ENAMETOOLONG, errno.ELOOP, errno.EINVAL})

#: Dask retries of a task that raised (not an item that failed: that is a result).
RETRIES = 2

#: Seconds a stopping batch's local workers get to end (a running command discards its temporaries,
#: an idle worker ends at once) before being killed.
STOP_GRACE = 10.0

#: Seconds between two looks of a stopping batch at its workers.
STOP_POLL = 0.05


@dataclass(frozen=True)
class Item:
    """One unit of work.

    Attributes
    ----------
    id : str
        Unique in the batch; names ``state_dir/ID.json`` (the record) and the item's log.
    args : tuple of str
        What ``command`` needs to run it (for the CLI: the command's argument vector).
    inputs, outputs : tuple of str
        Files read and written (for the plan and the make-like check; the command's report may add
        inputs).
    options_hash : str
        :func:`options_hash` of the options that make the outputs.
    log : str or None
        Where the command writes its messages.
    writes_like : tuple of (str, str)
        Files the item may write whose names are known only when it runs: every path that begins
        with the first string and ends with the second (``("out/lh.", ".nii.gz")``: a level set's
        field volumes beside ``out/lh.nii.gz``; ``("frames/frame_", "")``: snapshot frames).
    """

    id: str
    args: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    options_hash: str
    log: str | None = None
    writes_like: tuple[tuple[str, str], ...] = ()


def options_hash(command_name: str, args: Sequence[str]) -> str:
    """SHA-256 (hex, first 16 digits) of a command's name, its options and the meshlevel version.

    ``args`` are the options only (not the paths an item reads and writes), so that one option set
    gives one hash across items; a new meshlevel version gives a new hash (its outputs may differ).
    """
    text = json.dumps({"command": command_name, "args": list(args), "meshlevel": __version__})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------------
# the plan


def resolved(path: str) -> str:
    """``path`` with symlinks, ``./`` and ``..`` resolved (for a path that does not exist: as far as it does)."""
    return os.path.realpath(os.fspath(path))


def inode(path: str) -> tuple[int, int] | None:
    """(device, inode) of an existing file, else None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


class Paths:
    """Paths of a batch by their resolved spelling, their inode and their folder: who reads or writes each."""

    def __init__(self) -> None:
        self.by_path: dict[str, tuple[str, str]] = {}  # resolved path -> (owner: item id or "", path as given)
        self.by_inode: dict[tuple[int, int], tuple[str, str]] = {}
        self.names: dict[str, list[str]] = {}  # resolved folder -> the file names in it (sorted by names_in)

    def find(self, path: str) -> tuple[str, str] | None:
        hit = self.by_path.get(resolved(path))
        key = inode(path)
        return hit if hit is not None or key is None else self.by_inode.get(key)

    def add(self, path: str, owner: str) -> None:
        real = resolved(path)
        if real not in self.by_path:
            self.by_path[real] = (owner, path)
            folder, name = os.path.split(real)
            self.names.setdefault(folder, []).append(name)
        key = inode(path)
        if key is not None:
            self.by_inode.setdefault(key, (owner, path))

    def matching(self, pattern: tuple[str, str]) -> Iterator[tuple[str, str]]:
        """(owner, path as given) of the paths a :attr:`Item.writes_like` pair names."""
        import bisect

        folder, start = os.path.split(pattern[0])
        folder = resolved(folder or ".")
        names = self.names.get(folder, [])
        k = bisect.bisect_left(names, start)
        while k < len(names) and names[k].startswith(start):
            name = names[k]
            if name.endswith(pattern[1]) and len(name) > len(start) + len(pattern[1]):
                yield self.by_path[os.path.join(folder, name)]
            k += 1

    def sort(self) -> None:
        for names in self.names.values():
            names.sort()


def namer(items: Sequence[Item]) -> Callable[..., str]:
    """How a message names the item of an id: ``item ID (of INPUT)``, and ``(as PATH)`` when it
    reaches the file in question by a spelling other than the message's and its INPUT's; "" is the
    batch itself."""
    first = {it.id: it.inputs[0] for it in items if it.inputs}

    def who(owner: str, given: str | None = None, path: str | None = None) -> str:
        if owner == "":
            return "the batch"
        name = f"item {owner} (of {first[owner]})" if owner in first else f"item {owner}"
        return name if given in (None, path, first.get(owner)) else f"{name} (as {given})"

    return who


def check_plan(items: Sequence[Item], also_written: Sequence[str] = ()) -> None:
    """Refuse (UsageError naming both) a batch in which a path written by one item is a path any
    item reads, or is written by another item (or twice by one), or is one of the files an item may
    write beside its outputs (:attr:`Item.writes_like`), or two items may write such files of one
    name; ``also_written`` are the batch's own files (its records, its report). Paths are compared
    resolved (:func:`resolved`) and, for files that exist, by inode. Nothing is created or changed."""
    reads, writes = Paths(), Paths()
    who = namer(items)
    for it in items:
        for p in it.inputs:
            reads.add(p, it.id)
    for p, owner in [(p, "") for p in also_written] + \
            [(p, it.id) for it in items for p in (*it.outputs, *([it.log] if it.log else []))]:
        hit = reads.find(p)
        if hit is not None:
            raise UsageError(f"{p}, written by {who(owner)}, is an input of {who(hit[0], hit[1], p)}: "
                             "inputs are never modified; nothing was run")
        hit = writes.find(p)
        if hit is not None:
            raise UsageError(f"{p} would be written by {who(owner)} and by {who(hit[0], hit[1], p)}: each "
                             "output needs its own path (use {parent} or {subject} in --output); nothing was run")
        writes.add(p, owner)
    reads.sort()
    writes.sort()
    patterns: dict[str, list[tuple[str, str, str]]] = {}  # resolved folder -> (start, end, item id)
    for it in items:
        for pat in it.writes_like:
            shown = f"{pat[0]}*{pat[1]}"
            for owner, given in reads.matching(pat):
                raise UsageError(f"{who(it.id)} may write {shown} beside its output, and {given} is an input of "
                                 f"{who(owner)}: inputs are never modified; nothing was run")
            for owner, given in writes.matching(pat):
                if owner != it.id:
                    raise UsageError(f"{who(it.id)} may write {shown} beside its output, and {given} is written by "
                                     f"{who(owner)}: each output needs its own path; nothing was run")
            folder, start = os.path.split(pat[0])
            patterns.setdefault(resolved(folder or "."), []).append((start, pat[1], it.id))
    for pats in patterns.values():
        pats.sort()
        for i, (start, end, owner) in enumerate(pats):
            j = i + 1
            while j < len(pats) and pats[j][0].startswith(start):
                if pats[j][2] != owner and (end.endswith(pats[j][1]) or pats[j][1].endswith(end)):
                    raise UsageError(f"{who(owner)} and {who(pats[j][2])} may both write files named {pats[j][0]}*"
                                     f"{pats[j][1]}: each output needs its own path; nothing was run")
                j += 1


def check_inside(items: Sequence[Item], folder: str) -> None:
    """Refuse (UsageError) an item that would write outside ``folder``: an output, its log or a file it
    may write beside them whose resolved path (``..``, an absolute path, a symlink out of it) is not
    inside resolved ``folder``."""
    top = resolved(folder)
    who = namer(items)
    for it in items:
        paths = [*it.outputs, *([it.log] if it.log else []), *(os.path.join(os.path.dirname(h), "x")
                                                             for h, _ in it.writes_like)]
        for p in paths:
            real = resolved(p)
            if os.path.commonpath([top, real]) != top:
                raise UsageError(f"{p}, written by {who(it.id)}, resolves to {real}, outside {folder}: every output "
                                 "goes inside the output folder; nothing was run")


# ----------------------------------------------------------------------------------------------
# records


def record_path(state_dir: str, item: Item) -> str:
    """The record of ``item``: ``state_dir/ID.json``."""
    return os.path.join(state_dir, item.id + ".json")


def file_identity(path: str) -> list[int] | None:
    """[size, mtime_ns, ctime_ns, inode] of an existing file (what a replacement, even by an older
    file that kept its mtime, changes: the inode or the ctime), else None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino]


def identities(paths) -> dict[str, list[int] | None]:
    """:func:`file_identity` of each path, by resolved path."""
    return {resolved(p): file_identity(p) for p in paths}


def is_identity_table(x) -> bool:
    return isinstance(x, dict) and all(
        isinstance(k, str) and (v is None or (isinstance(v, list) and len(v) == 4 and
                                              all(type(n) is int for n in v))) for k, v in x.items())


def valid_record(rec) -> bool:
    """Whether ``rec`` (parsed JSON) has a record's layout: anything else counts as no record."""
    if not isinstance(rec, dict):
        return False
    ident = rec.get("identity")
    return (isinstance(rec.get("options_hash"), str) and rec.get("status") in ("ok", "failed")
            and (rec.get("failure") is None or rec.get("failure") in FAILURES)
            and (rec.get("exit_code") is None or type(rec.get("exit_code")) is int)
            and type(rec.get("recorded_ns")) is int
            and isinstance(rec.get("inputs"), list) and all(isinstance(p, str) for p in rec["inputs"])
            and isinstance(rec.get("outputs"), list) and all(isinstance(p, str) for p in rec["outputs"])
            and isinstance(ident, dict) and is_identity_table(ident.get("inputs"))
            and is_identity_table(ident.get("outputs")))


def read_record(state_dir: str, item: Item) -> dict | None:
    """The item's record, or None when there is none or it cannot be read or is not a record (then
    the item runs)."""
    try:
        with open(record_path(state_dir, item), "rb") as f:
            rec = json.loads(f.read().decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return rec if valid_record(rec) else None


def up_to_date(item: Item, record: dict | None) -> bool:
    """Whether ``item`` can be skipped: its record (:func:`valid_record`) has the same options hash,
    holds the identity of every input of ``item``, every input and output of the record still has
    the identity recorded, and the item succeeded, or failed on its data or usage (:data:`FINAL`)."""
    if not valid_record(record) or record["options_hash"] != item.options_hash:
        return False
    ident = record["identity"]
    if not {resolved(p) for p in item.inputs} <= set(ident["inputs"]):
        return False
    if any(file_identity(p) != v for p, v in ident["inputs"].items()):
        return False
    if record["status"] == "failed":
        return record.get("failure") in FINAL
    outputs = {resolved(p) for p in item.outputs}
    return outputs == set(ident["outputs"]) and all(v is not None and file_identity(p) == v
                                                    for p, v in ident["outputs"].items())


def error_chain(error: BaseException | None) -> Iterator[BaseException]:
    """``error`` and the exceptions it was raised from or while handling, outermost first."""
    seen = set()
    while error is not None and id(error) not in seen:
        seen.add(id(error))
        yield error
        error = error.__cause__ or error.__context__


def failure_class(exit_code: int | None, error: BaseException | None, inputs: Sequence[str] = ()) -> str:
    """The class (:data:`FAILURES`) of a failed item: ``exit_code`` its command's, ``error`` the
    exception its command reported (None if unknown), ``inputs`` the files it reads.

    An input that does not exist, an OSError (other than a path's naming: :data:`NAMING_ERRNOS`)
    or a MemoryError anywhere in the error's chain: "environment"; else the category of the first
    meshlevel error in it (an EnvironmentalError's is "environment"), or of the CLI's error record;
    else, with no error known, exit 2 or 1 is taken for usage or data; anything else is "internal"."""
    if any(not os.path.lexists(p) for p in inputs):
        return "environment"
    chain = list(error_chain(error))
    if any(isinstance(e, MemoryError) or (isinstance(e, OSError) and e.errno not in NAMING_ERRNOS) for e in chain):
        return "environment"
    for e in chain:
        record = getattr(e, "error", None)  # the CLI's CommandFailed carries errors.error_record
        if isinstance(e, MeshlevelError) or (isinstance(record, dict) and record.get("class") in FAILURES):
            return e.category if isinstance(e, MeshlevelError) else record["class"]
        code = getattr(e, "exit_code", None)
        if type(code) is int:
            return "usage" if code == 2 else "data" if code == 1 else "internal"
    if error is None or isinstance(error, SystemExit):
        return {2: "usage", 1: "data"}.get(exit_code, "internal")
    return "internal"


@contextlib.contextmanager
def locked(state_dir: str) -> Iterator[str]:
    """Hold the batch lock of ``state_dir`` (created) within the block; the lock file's path.

    Raises UsageError when another process holds it (naming that process, as written in the lock file)."""
    import fcntl

    make_folder(state_dir)
    path = os.path.join(state_dir, "lock")
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
    except OSError as err:
        raise EnvironmentalError(err.strerror, path, errno=err.errno, action="open the batch lock") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            words = os.pread(fd, 64, 0).decode(errors="replace").split()
            holder = words[0] if words and words[0].isdigit() else "unknown"
            raise UsageError(f"another batch (pid {holder}) is running in {os.path.dirname(state_dir) or '.'} (it "
                             f"holds {path}): one batch at a time per folder") from None
        except OSError as err:
            raise EnvironmentalError(err.strerror, path, errno=err.errno, action="lock") from None
        with contextlib.suppress(OSError):  # the holder's id is for the message of the next batch only
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield path
    finally:
        os.close(fd)


#: Set in a worker once it was asked to stop (SIGTERM between items), or once an item of it was
#: interrupted: the items handed to it after that are not started (:func:`stopping`).
STOP = threading.Event()

#: A local worker's view of its batch's stop event (a ``multiprocessing`` Event the batch sets when it
#: stops, before it signals its workers: a SIGTERM that a committing command discards is not lost).
SHARED_STOP = None


def stopping() -> bool:
    """Whether this worker must start no other item (:data:`STOP`, or its batch stopping)."""
    return STOP.is_set() or (SHARED_STOP is not None and SHARED_STOP.is_set())


def worker_stop(signum, frame) -> None:
    """A local worker's SIGTERM between items: start no other item (the pool's sentinel ends the
    process once the items handed to it are answered)."""
    STOP.set()


def worker_init(stop=None) -> None:
    """Local workers ignore SIGINT: Ctrl-C reaches the whole process group, and the batch sends
    its workers SIGTERM itself, so that each running command stops once and cleans up (the command
    has its own SIGTERM handler while it runs; between items SIGTERM sets :data:`STOP`); ``stop``
    is the batch's stop event (:data:`SHARED_STOP`). A worker dies with the forkserver that forked
    it (:mod:`meshlevel.lifeline`), which dies with the batch."""
    global SHARED_STOP
    SHARED_STOP = stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, worker_stop)
    lifeline.die_with_parent(lifeline.SERVER or os.getppid())


def guarded(command: Callable[[Item, dict], dict], item: Item, options: dict) -> dict:
    """``command(item, options)`` in a local worker, unless the worker was asked to stop (then a
    cancelled result); an interrupted item stops the worker."""
    if stopping():
        return {"status": "cancelled", "exit_code": None, "message": "not run: the batch was stopped",
                "seconds": None}
    result = command(item, options)
    if result.get("status") == "interrupted":
        STOP.set()
    return result


class Progress:
    """Counts of a running batch, handed to the ``progress`` callback after every change."""

    def __init__(self, total: int, callback: Callable[[dict], None] | None, workers: int) -> None:
        self.counts = {"total": total, "done": 0, "failed": 0, "skipped": 0, "running": 0}
        self.workers = workers  # items in flight beyond this many are queued, not running
        self.callback = callback
        self.t0 = time.perf_counter()
        self.finished_runs = 0
        self.to_run = 0

    def update(self, **changes: int) -> None:
        for k, v in changes.items():
            self.counts[k] += v
        if self.callback is not None:
            c = dict(self.counts, running=min(self.counts["running"], self.workers))
            elapsed = time.perf_counter() - self.t0
            left = self.to_run - self.finished_runs
            c["elapsed"] = elapsed
            c["eta"] = elapsed / self.finished_runs * left if self.finished_runs else None
            self.callback(c)


class Book:
    """What a running batch keeps: the records' folder, the report's entries, the progress, and the
    identity of each item's inputs taken when it was handed to a worker."""

    def __init__(self, state_dir: str, prog: Progress) -> None:
        self.state_dir = state_dir
        self.entries: dict[str, dict] = {}
        self.prog = prog
        self.started: dict[str, dict] = {}
        self.record_errors: list[str] = []

    def start(self, item: Item) -> None:
        """Note the identity of the item's inputs as it is handed to a worker."""
        self.started[item.id] = identities(item.inputs)

    def finish(self, item: Item, result: dict) -> bool:
        """Book one result (its record once the outputs are committed); whether it failed."""
        entry = item_entry(item, result)
        self.record(item, entry, result)
        self.entries[item.id] = entry
        self.prog.finished_runs += 1
        failed = entry["status"] == "failed"
        self.prog.update(running=-1, done=int(not failed), failed=int(failed))
        return failed

    def record(self, item: Item, entry: dict, result: dict) -> None:
        """Write the item's record (atomically): inputs' identity from :meth:`start` (and of what the
        command's report adds), outputs' identity now, after the commit. A record that cannot be
        written is reported (the item runs again next time)."""
        path = record_path(self.state_dir, item)
        try:
            if entry["status"] in ("ok", "failed"):
                inputs = dict(identities(result.get("inputs") or []), **self.started.get(item.id, {}))
                ident = {"inputs": inputs, "outputs": identities(item.outputs) if entry["status"] == "ok" else {}}
                reports.write_report(dict(entry, schema=REPORT_SCHEMA, command="batch-item", recorded_ns=time.time_ns(),
                                  identity=ident), path)
            else:  # an interrupted or cancelled item runs again
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(path)
        except (OSError, MeshlevelError) as err:
            why = reason_of(err)
            entry["record_error"] = f"its record {path} could not be written ({why}): a rerun runs it again"
            self.record_errors.append(item.id)


def run(items: Sequence[Item], command: Callable[[Item, dict], dict], options: dict, *, jobs: int | None = None,
        scheduler: str | None = None, state_dir: str, report_path: str | None = None, force: bool = False,
        fail_fast: bool = False, progress: Callable[[dict], None] | None = None) -> dict:
    """Run ``command`` on every item that is not up to date, in parallel; return the batch report.

    Parameters
    ----------
    items : sequence of Item
        Ids must be unique.
    command : callable (Item, dict) -> dict
        Picklable (a module-level function). Runs one item in a worker and returns ``status``
        ("ok", "failed", "cancelled" or "interrupted"), ``exit_code`` (int or None), ``failure``
        (:data:`FAILURES`, for a failed item), ``message`` (one line), ``seconds``, ``inputs``
        (files read), ``report`` (the command's report or None, read for its transfer errors) and
        ``report_path`` (where that report is). An item's failure is a result; an exception means
        the worker could not run it.
    options : dict
        Passed to every call of ``command`` (picklable).
    jobs : int, optional
        Local worker processes, or the LocalCluster's workers; default: the usable cores. A running
        Dask cluster has its own (the report's "jobs" is then null).
    scheduler : str, optional
        None: local processes; "local": a Dask LocalCluster; else a Dask scheduler address.
    state_dir : str
        Folder of the per-item records and of the batch's lock (created).
    report_path : str, optional
        Where the batch report is written (atomically), also when interrupted.
    force : bool
        Run items that are up to date.
    fail_fast : bool
        Cancel the items not yet started at the first failure.
    progress : callable (dict) -> None, optional
        Called with the counts (total, done, failed, skipped, running, elapsed, eta).

    Before anything is created the plan is checked (:func:`check_plan`: the items' paths, their
    records and the report) and the Dask scheduler reached; then the lock on ``state_dir`` is taken
    and the folders of the outputs and logs are created.

    Returns
    -------
    dict
        ``{"schema", "command": "batch", "items": [...], "counts": {...}, "exit_code": 0 or 1, ...}``:
        one entry per item in the order given, with its status, exit code, failure class, message,
        seconds, options hash, transfer errors and the path of the command's report.

    Raises
    ------
    UsageError
        Duplicate ids, ``jobs`` < 1, a collision of paths, a record's path that is a folder, a Dask
        scheduler without the ``distributed`` package or an address that is not one, another batch
        holding ``state_dir``.
    EnvironmentalError
        A Dask scheduler that cannot be reached, a report that cannot be written.

    Examples
    --------
    >>> import tempfile
    >>> def echo(item, options):  # a real command must be importable by the workers
    ...     return {"status": "ok", "exit_code": 0, "message": "", "seconds": 0.0, "report": None}
    >>> d = tempfile.mkdtemp()
    >>> rep = run([], echo, {}, state_dir=d)
    >>> rep["counts"]["total"], rep["exit_code"]
    (0, 0)
    """
    ids = [it.id for it in items]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise UsageError(f"two items are named {dup}: each item needs its own output")
    jobs = jobs if jobs is not None else len(os.sched_getaffinity(0))
    if jobs < 1:
        raise UsageError(f"jobs must be ≥ 1, got {jobs}")
    own = [record_path(state_dir, it) for it in items] + ([report_path] if report_path else [])
    check_plan(items, [*own, os.path.join(state_dir, "lock")])
    for p in own:
        if os.path.isdir(p):
            raise UsageError(f"{p}, where the batch keeps {'its report' if p == report_path else 'a record'}, is a "
                             "folder: move it away; nothing was run")
    setup = Setup(jobs, scheduler, state_dir, report_path, force, fail_fast, progress)
    for p in [state_dir, *folders_of(items, report_path)]:
        check_folder(p)
    dask = open_dask(scheduler, jobs) if scheduler is not None else None
    try:
        with locked(state_dir):
            return run_locked(items, command, options, setup, dask)
    finally:
        if dask is not None:
            close_dask(dask)


def folders_of(items: Sequence[Item], report_path: str | None) -> list[str]:
    """The folders a batch writes into: those of the outputs, the logs, the files written beside the
    outputs (:attr:`Item.writes_like`) and the report; created once the lock is held."""
    written = [p for it in items for p in (*it.outputs, *([it.log] if it.log else []))]
    written += [h for it in items for h, _ in it.writes_like] + ([report_path] if report_path else [])
    return sorted({os.path.dirname(os.path.abspath(p)) for p in written})


def check_folder(path: str) -> None:
    """Refuse (UsageError) a folder to be made where a file is (``path`` or one of its parents)."""
    p = os.path.abspath(path)
    while not os.path.lexists(p) and os.path.dirname(p) != p:
        p = os.path.dirname(p)
    if not os.path.isdir(p):
        raise UsageError(f"cannot make the folder {path}: {p} is a file; nothing was run")


def make_folder(path: str) -> None:
    """``os.makedirs``; a folder that cannot be made is an EnvironmentalError (disk full, read-only,
    permission) or a UsageError (a file in the way)."""
    try:
        os.makedirs(path, exist_ok=True)
    except OSError as err:
        if err.errno in (errno.EEXIST, errno.ENOTDIR):
            raise UsageError(f"cannot make the folder {path}: {err.strerror}") from None
        raise EnvironmentalError(err.strerror, path, errno=err.errno, action="make the folder") from None


@dataclass(frozen=True)
class Setup:
    """How a batch runs: :func:`run`'s keyword arguments, checked."""

    jobs: int
    scheduler: str | None
    state_dir: str
    report_path: str | None
    force: bool
    fail_fast: bool
    progress: Callable[[dict], None] | None


def run_locked(items, command, options, setup: Setup, dask) -> dict:
    """:func:`run` once the plan was checked, the scheduler reached and the lock taken."""
    jobs, scheduler, state_dir, fail_fast = setup.jobs, setup.scheduler, setup.state_dir, setup.fail_fast
    for p in folders_of(items, setup.report_path):
        make_folder(p)
    t0 = time.perf_counter()
    todo = []
    local = scheduler in (None, "local")
    prog = Progress(len(items), setup.progress, jobs if local else len(items))
    book = Book(state_dir, prog)
    for it in items:
        rec = None if setup.force else read_record(state_dir, it)
        if up_to_date(it, rec):
            why = "up to date: same options, inputs and outputs as recorded" if rec["status"] == "ok" else \
                f"failed before on its {rec.get('failure')}, with the same inputs and options (force to try again)"
            entry = dict(rec, status="skipped", skipped_because=why, previous_status=rec["status"])
            for k in ("recorded_ns", "identity", "schema", "command"):
                entry.pop(k, None)
            book.entries[it.id] = entry
        else:
            todo.append(it)
    prog.to_run = len(todo)
    prog.update(skipped=len(items) - len(todo))
    stopped: BaseException | None = None
    try:
        if todo:
            if scheduler is None:
                run_local(todo, command, options, jobs, book, fail_fast)
            else:
                run_dask(todo, command, options, dask, book, fail_fast)
    except BaseException as err:  # KeyboardInterrupt, the caller's SIGTERM exception, a broken pool
        stopped = err
        raise
    finally:
        report = batch_report(items, book, time.perf_counter() - t0, jobs if local else None, scheduler, stopped)
        if setup.report_path is not None:
            write_batch_report(report, setup.report_path, stopped)
    return report


def reason_of(err: BaseException) -> str:
    """The system's words of a refused write ("No space left on device"), without the path that a
    message naming the file adds again."""
    if isinstance(err, EnvironmentalError):
        return err.reason
    if isinstance(err, OSError) and err.strerror:
        return err.strerror
    return str(err)


def write_batch_report(report: dict, path: str, stopped: BaseException | None) -> None:
    """Write the batch report; one that cannot be written is an EnvironmentalError, unless the batch
    is already stopping on another exception (which then goes on)."""
    try:
        reports.write_report(report, path)
    except (OSError, MeshlevelError) as err:
        if stopped is None:
            why = reason_of(err)
            raise EnvironmentalError(why, path, action="write the batch report") from None


def item_entry(item: Item, result: dict) -> dict:
    """The report entry (and the record, when it succeeded or failed) of an item's result."""
    rep = result.get("report") or {}
    entry = {"id": item.id, "status": result["status"], "exit_code": result.get("exit_code"),
             "message": result.get("message", ""), "seconds": result.get("seconds"),
             "options_hash": item.options_hash, "args": list(item.args),
             "inputs": sorted({*item.inputs, *result.get("inputs", [])}), "outputs": list(item.outputs),
             "log": item.log, "transfer": transfer_errors(rep)}
    if result["status"] == "failed":
        entry["failure"] = result.get("failure") if result.get("failure") in FAILURES else "internal"
    if result.get("worker"):
        entry["worker"] = result["worker"]
    entry["report"] = result.get("report_path")  # the command's own report, kept in its file
    return entry


def transfer_errors(rep: dict) -> dict | None:
    """The transfer error of a command's report (mesh ⇄ level set), wherever the command put it."""
    if not rep:
        return None
    for where in (rep, rep.get("implicit") or {}):
        if isinstance(where, dict) and where.get("transfer"):
            return where["transfer"]
    return None


def cancelled(item: Item, why: str) -> dict:
    return item_entry(item, {"status": "cancelled", "exit_code": None, "message": why, "seconds": None})


def run_local(todo, command, options, jobs, book, fail_fast) -> None:
    """The items on ``jobs`` forkserver worker processes (see the module header).

    A worker that dies (SIGKILL, the out-of-memory killer) breaks the pool: the items in flight are
    run again on a new pool, each alone (nothing else in flight), so that a second death is that
    item's own; it is then recorded as failed (with exit code null, an environment failure: a rerun
    tries it again), so that one poisonous input cannot stop the batch nor fail its neighbours.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    mp = multiprocessing.get_context("forkserver")
    mp.set_forkserver_preload(["meshlevel.lifeline", command.__module__])

    def new_pool():
        with semaphores():
            return ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=mp, initializer=worker_init,
                                       initargs=(stop,))

    # the forkserver (started with the first pool, unless an earlier batch of this process started it)
    # dies with this process: by the kernel's signal when started from the main thread, by polling else
    main = threading.current_thread() is threading.main_thread()
    tie = {lifeline.PARENT_VARIABLE: f"{os.getpid()}" if main else f"{os.getpid()} poll"}
    # the resource tracker (started with the first semaphore) removes the pool's semaphores when this
    # process was killed (kill -9): without a warning of several lines on the batch's stderr
    tie["PYTHONWARNINGS"] = ",".join(w for w in (os.environ.get("PYTHONWARNINGS"), TRACKER_QUIET) if w)
    # (a batch run inside a worker of another batch inherits that one's variable: replaced here)
    with worker_threads(jobs), environment(tie, override=True):
        with semaphores():
            stop = mp.Event()  # the first semaphore: it starts the resource tracker, in this environment
        run_pool(new_pool, todo, command, options, jobs, book, fail_fast, stop)


@contextlib.contextmanager
def semaphores():
    """Within the block, an OSError is the refusal of the pool's semaphores, which are files (of
    /dev/shm on Linux): a full /dev/shm or a file-size limit is an EnvironmentalError saying so (the
    OSError names no file, and a refused write that names none would be taken for stdout's)."""
    try:
        yield
    except OSError as err:
        raise EnvironmentalError(reason_of(err), None, errno=err.errno,
                                 action="make the semaphores of the batch's worker pool") from None


#: The warning filter that keeps the resource tracker quiet about the semaphores of a killed batch.
TRACKER_QUIET = "ignore::UserWarning:multiprocessing.resource_tracker"

#: The thread counts of the kernels (OpenMP) and of BLAS, read when a worker process starts them.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def environment(values: dict[str, str], override: bool = False):
    """Within the block, these environment variables are set (for the processes started in it);
    those already set keep their value unless ``override``; afterwards each is as it was."""
    before = {k: os.environ.get(k) for k in values}
    for k, v in values.items():
        if override or before[k] is None:
            os.environ[k] = v
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def worker_threads(jobs: int):
    """Within the block, processes started by this one (the forkserver and its workers) use
    cpu_count // jobs threads each (at least 1), unless the user set the variable.

    Why: every worker's compiled kernels would otherwise start one OpenMP thread per core, so
    ``jobs`` workers oversubscribe the cores and OpenMP's spinning threads wait on each other
    (benchmarks/README.md, batch). Dask's workers get 1 from Dask itself. The variables
    are read once, when a process initializes its OpenMP or BLAS: a forkserver already running in
    this process (an earlier batch) keeps the counts it started with.
    """
    n = str(max(1, (os.cpu_count() or 1) // max(1, jobs)))
    return environment(dict.fromkeys(THREAD_VARIABLES, n))


def run_pool(new_pool, todo, command, options, jobs, book, fail_fast, stop) -> None:
    """run_local's loop over a pool made by ``new_pool()`` (made again after a worker death); ``stop``:
    the workers' stop event."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    others = set(multiprocessing.active_children())  # this process's children that are not the pool's
    pool = new_pool()
    pending: dict = {}
    deaths: dict[str, int] = {}
    queue = list(reversed(todo))
    prog = book.prog
    halted: list[bool] = []  # non-empty once --fail-fast stopped the batch

    def settle(fut, it) -> None:
        """Book the answer of a future that is done, or put its item back in the queue (a worker
        death it took part in, or a cancellation by the broken pool's shutdown before it ran)."""
        if halted and (fut.cancelled() or isinstance(fut.exception(), BrokenProcessPool)):
            prog.update(running=-1)  # booked as cancelled by the --fail-fast stop
            return
        if fut.cancelled():
            queue.append(it)
            prog.update(running=-1)
            return
        try:
            result = fut.result()
        except BrokenProcessPool:
            deaths[it.id] = deaths.get(it.id, 0) + 1
            if deaths[it.id] < 2:
                queue.append(it)
                prog.update(running=-1)
                return
            result = {"status": "failed", "exit_code": None, "seconds": None, "failure": "environment",
                      "message": "its worker process died twice while running it (killed, or out of memory)"}
        if book.finish(it, result) and fail_fast:
            halted.append(True)
            for f in pending:
                f.cancel()
            for other in [*pending.values(), *queue]:
                book.entries.setdefault(other.id, cancelled(other, "not run: --fail-fast after a failure"))
            queue.clear()

    try:
        # at most two items per worker in flight: a cancel (fail-fast, a signal) leaves the rest unstarted
        while queue or pending:
            broken = False
            while queue and len(pending) < 2 * jobs and not broken:
                # an item that was in flight at a worker's death runs alone: a second death is its own
                if pending and (queue[-1].id in deaths or any(p.id in deaths for p in pending.values())):
                    break
                it = queue.pop()
                try:
                    fut = pool.submit(guarded, command, it, options)
                except BrokenProcessPool:  # the pool broke since the last wait: the item never ran
                    queue.append(it)
                    broken = True
                    break
                book.start(it)
                pending[fut] = it
                prog.update(running=1)
            if not broken:
                # a timeout, so that the main thread runs Python code often: a signal the kernel
                # delivered to one of the pool's threads is handled there and then
                done, _ = wait(pending, timeout=0.25, return_when=FIRST_COMPLETED)
                for fut in done:
                    it = pending.pop(fut)
                    if fut.cancelled():  # by --fail-fast: already booked
                        prog.update(running=-1)
                        continue
                    if isinstance(fut.exception(), BrokenProcessPool):
                        broken = True
                        pending[fut] = it  # settled with the others below
                        continue
                    settle(fut, it)
            if broken:
                # every future of the broken pool is done once it is shut down: each is settled
                # before a new pool takes the queue, so that no answer of the old one is left behind
                pool.shutdown(wait=True, cancel_futures=True)
                for fut, it in list(pending.items()):
                    del pending[fut]
                    settle(fut, it)
                if queue:
                    pool = new_pool()
        pool.shutdown(wait=True)
    except BaseException:
        stop_pool(pool, stop, others)
        for fut, it in pending.items():
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                book.finish(it, fut.result())
        raise


def stop_pool(pool, stop, others: set) -> None:
    """Stop the pool: ``stop`` (the workers' stop event) is set and the items not handed to a worker
    yet are cancelled, so that no item starts any more; every worker is sent SIGTERM (a running
    command discards its temporaries and exits 143) and ends at the pool's sentinel once the items
    handed to it are answered. A worker still there after :data:`STOP_GRACE` (a command that does
    not react) is killed. ``others``: children of this process that are not the pool's (left alone)."""
    import multiprocessing

    stop.set()
    children = [c for c in multiprocessing.active_children() if c not in others]
    pool.shutdown(wait=False, cancel_futures=True)
    for child in children:
        with contextlib.suppress(OSError):
            child.terminate()
    deadline = time.monotonic() + STOP_GRACE
    while time.monotonic() < deadline and any(c.is_alive() for c in children):
        time.sleep(STOP_POLL)
    for child in children:
        if child.is_alive():
            child.kill()
        child.join()
    pool.shutdown(wait=True)


def open_dask(scheduler: str, jobs: int):
    """(client, cluster or None) of a Dask ``scheduler`` ("local", or an address), reached now."""
    import logging

    try:
        from distributed import Client, LocalCluster
        from distributed.comm.addressing import parse_address
        from distributed.comm.registry import get_backend
    except ImportError:
        raise UsageError("a Dask scheduler needs the distributed package: pip install 'meshlevel[distributed]'") \
            from None
    if scheduler == "local":
        try:
            cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                                   dashboard_address=None)
            return Client(cluster), cluster
        except (OSError, TimeoutError) as err:
            raise EnvironmentalError(str(err), action="start a local Dask cluster") from None
    try:
        get_backend(parse_address(scheduler, strict=True)[0])
    except (ValueError, TypeError) as err:
        raise UsageError(f"scheduler {scheduler!r} is not the address of a Dask scheduler (tcp://HOST:PORT, or "
                         f"'local'): {str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)  # its retries would print lines of their own beside the one error
    try:
        return Client(scheduler), None
    except (ValueError, TypeError) as err:
        raise UsageError(f"scheduler {scheduler!r} is not the address of a Dask scheduler: {err}") from None
    except (OSError, TimeoutError) as err:
        raise EnvironmentalError(str(err).splitlines()[0] if str(err) else type(err).__name__, scheduler,
                                 action="reach the Dask scheduler at") from None
    finally:
        quiet.setLevel(level)


def close_dask(dask) -> None:
    client, cluster = dask
    client.close()
    if cluster is not None:
        cluster.close()


def run_dask(todo, command, options, dask, book, fail_fast) -> None:
    """The items as Dask tasks, on the client of :func:`open_dask`."""
    from distributed import as_completed

    client = dask[0]
    token = uuid.uuid4().hex[:8]
    futures = {}
    try:
        for it in todo:
            book.start(it)
            fut = client.submit(command, it, options, key=f"meshlevel-batch-{token}-{it.id}", pure=False,
                                retries=RETRIES)
            futures[fut.key] = (fut, it)
        book.prog.update(running=len(todo))
        for fut in as_completed([f for f, _ in futures.values()]):
            it = futures[fut.key][1]
            if book.finish(it, fut.result()) and fail_fast:
                rest = [f for f, i in futures.values() if i.id not in book.entries]
                client.cancel(rest)
                for f in rest:
                    book.entries[futures[f.key][1].id] = cancelled(futures[f.key][1], "not run: --fail-fast after a "
                                                                  "failure")
                break
    except BaseException:
        client.cancel([f for f, i in futures.values() if i.id not in book.entries])
        raise


def batch_report(items, book, wall, jobs, scheduler, stopped) -> dict:
    """The batch report: every item in order, counts, exit code (0, 1 if any failed or a record could
    not be written; 130/143 stopped)."""
    listed = []
    for it in items:
        e = book.entries.get(it.id)
        if e is None:
            e = cancelled(it, "not run: the batch was stopped" if stopped is not None else "not run")
        listed.append(e)
    counts = {s: sum(e["status"] == s for e in listed) for s in STATUSES}
    counts["total"] = len(listed)
    if stopped is not None:  # Ctrl-C, the caller's SIGTERM exception (a BaseException), or an error
        code = 130 if isinstance(stopped, KeyboardInterrupt) else 1 if isinstance(stopped, Exception) else 143
    else:
        still_failed = sum(e.get("previous_status") == "failed" for e in listed)
        code = 1 if counts["failed"] or counts["cancelled"] or still_failed or book.record_errors else 0
    return {"schema": REPORT_SCHEMA, "command": "batch", "meshlevel": __version__, "exit_code": code,
            "stopped": None if stopped is None else type(stopped).__name__, "jobs": jobs, "scheduler": scheduler,
            "wall_seconds": wall, "counts": counts, "items": listed}


def as_dict(item: Item) -> dict:
    """An item as plain data (for logs and tests)."""
    return asdict(item)
