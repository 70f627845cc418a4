"""Many items, one command each: on local worker processes or a Dask cluster, resumable like make.

run(items, command, options, *, jobs, scheduler, state_dir, report_path, force, fail_fast, progress)
    -> the batch report (dict), also written to ``report_path``
up_to_date(item, record) -> whether an item's outputs can be kept
options_hash(command_name, args) -> the hash that ties outputs to the options that made them

An :class:`Item` names what one run of ``command`` reads and writes; ``command(item, options)`` is a
picklable callable (a module-level function) that does the work in the worker and returns a result
dict (see :func:`run`). The library never parses a command line: the caller (the ``meshlevel batch``
CLI) supplies ``command``, so that an item runs exactly the code a single-file command runs.

Execution
    * local (``scheduler=None``): ``jobs`` worker processes started by the ``forkserver`` method
      (safe with threads; the command's module is imported once in the server, and every worker
      takes items until none is left);
    * Dask (``scheduler="local"``: a ``distributed.LocalCluster`` of ``jobs`` single-threaded
      worker processes on 127.0.0.1; any other string: the address of a running scheduler). Worker
      loss is Dask's business: a task whose worker died is resubmitted by the scheduler (up to
      ``distributed.scheduler.allowed-failures`` times); ``retries`` covers exceptions raised by
      the task itself (an unreachable shared filesystem), never an item's own failure, which is a
      result, not an exception.

Resuming
    An item is skipped when its record ``state_dir/ID.json`` says it succeeded with the same
    options hash, every output exists, and every output is newer than every input (:func:`up_to_date`).
    ``force=True`` runs every item. A record is written only after the item's outputs were
    committed, so an interrupted batch rerun does only what is missing.

Signals
    SIGINT or SIGTERM in the caller (KeyboardInterrupt, or whatever exception the caller's
    SIGTERM handler raises) stops the batch: local workers ignore SIGINT (a terminal's Ctrl-C
    reaches the whole process group) and are sent SIGTERM, on which the running command discards its
    temporaries; queued items are cancelled; the report is written; the exception propagates.

Known bugs
    * On an existing Dask cluster an item already running when the batch is interrupted runs to
      its end (Dask cannot stop a running task); its outputs are committed whole or not at all.
    * A record written while the clock of the machine that wrote the outputs differs from the
      inputs' machine can make the mtime comparison wrong on a shared filesystem.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

from .report import REPORT_SCHEMA

#: Statuses of an item in the batch report.
STATUSES = ("ok", "failed", "skipped", "cancelled", "interrupted")

#: Dask retries of a task that raised (not an item that failed: that is a result).
RETRIES = 2

#: Seconds local workers get to stop (their command discards its temporaries) before being killed.
STOP_GRACE = 10.0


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
        Files read and written (for the make-like check; the command's report may add inputs).
    options_hash : str
        :func:`options_hash` of the options that make the outputs.
    log : str or None
        Where the command writes its messages.
    """

    id: str
    args: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    options_hash: str
    log: str | None = None


def options_hash(command_name: str, args: Sequence[str]) -> str:
    """SHA-256 (hex, first 16 digits) of a command's name, its options and the meshlevel version.

    ``args`` are the options only (not the paths an item reads and writes), so that one option set
    gives one hash across items; a new meshlevel version gives a new hash (its outputs may differ).
    """
    from . import __version__

    text = json.dumps({"command": command_name, "args": list(args), "meshlevel": __version__})
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def record_path(state_dir: str, item: Item) -> str:
    """The record of ``item``: ``state_dir/ID.json``."""
    return os.path.join(state_dir, item.id + ".json")


def read_record(state_dir: str, item: Item) -> dict | None:
    """The item's record, or None when there is none or it cannot be read (then the item runs)."""
    try:
        with open(record_path(state_dir, item)) as f:
            rec = json.load(f)
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) else None


def up_to_date(item: Item, record: dict | None) -> bool:
    """Whether ``item`` can be skipped: its record has the same options hash and says

    * it succeeded, every output exists and none is older than any input (``item.inputs`` and the
      record's), or
    * it failed on bad data or bad usage (exit 1, 2) and no input changed since: the commands are deterministic, so
      it would fail the same way (the batch still exits 1; ``force`` tries again).
    """
    if not record or record.get("options_hash") != item.options_hash:
        return False
    try:
        newest_input = max((os.stat(p).st_mtime_ns for p in {*item.inputs, *record.get("inputs", [])}), default=0)
        if record.get("status") == "failed" and record.get("exit_code") in (1, 2):
            return newest_input <= record.get("recorded_ns", 0)
        oldest_output = min(os.stat(p).st_mtime_ns for p in item.outputs)
    except (OSError, ValueError):
        return False
    return record.get("status") == "ok" and oldest_output >= newest_input


def worker_init() -> None:
    """Local workers ignore SIGINT: Ctrl-C reaches the whole process group, and the batch sends
    its workers SIGTERM itself, so that each running command stops once and cleans up."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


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
        ("ok", "failed", "cancelled" or "interrupted"), ``exit_code`` (int or None), ``message``
        (one line), ``seconds``, ``inputs`` (files read), ``report`` (the command's report or None,
        read for its transfer errors) and ``report_path`` (where that report is).
        An item's failure is a result; an exception means the worker could not run it.
    options : dict
        Passed to every call of ``command`` (picklable).
    jobs : int, optional
        Local worker processes, or the LocalCluster's workers; default: the usable cores. A running
        Dask cluster has its own (the report's "jobs" is then null).
    scheduler : str, optional
        None: local processes; "local": a Dask LocalCluster; else a Dask scheduler address.
    state_dir : str
        Folder of the per-item records (created).
    report_path : str, optional
        Where the batch report is written (atomically), also when interrupted.
    force : bool
        Run items that are up to date.
    fail_fast : bool
        Cancel the items not yet started at the first failure.
    progress : callable (dict) -> None, optional
        Called with the counts (total, done, failed, skipped, running, elapsed, eta).

    Returns
    -------
    dict
        ``{"schema", "command": "batch", "items": [...], "counts": {...}, "exit_code": 0 or 1, ...}``:
        one entry per item in the order given, with its status, exit code, message, seconds, options
        hash, transfer errors and the path of the command's report.

    Raises
    ------
    UsageError
        Duplicate ids, ``jobs`` < 1, or a Dask scheduler without the ``distributed`` package.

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
    from .errors import UsageError

    ids = [it.id for it in items]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise UsageError(f"two items are named {dup}: each item needs its own output")
    jobs = jobs if jobs is not None else len(os.sched_getaffinity(0))
    if jobs < 1:
        raise UsageError(f"jobs must be ≥ 1, got {jobs}")
    os.makedirs(state_dir, exist_ok=True)
    t0 = time.perf_counter()
    entries: dict[str, dict] = {}
    todo = []
    for it in items:
        rec = None if force else read_record(state_dir, it)
        if up_to_date(it, rec):
            why = "up to date: same options, outputs newer than inputs" if rec["status"] == "ok" else \
                "failed before with the same inputs and options (force to try again)"
            entries[it.id] = dict(rec, status="skipped", skipped_because=why, previous_status=rec["status"])
            entries[it.id].pop("recorded_ns", None)
        else:
            todo.append(it)
    local = scheduler in (None, "local")
    prog = Progress(len(items), progress, jobs if local else len(items))
    prog.to_run = len(todo)
    prog.update(skipped=len(items) - len(todo))
    stopped: BaseException | None = None
    try:
        if todo:
            if scheduler is None:
                run_local(todo, command, options, jobs, state_dir, entries, prog, fail_fast)
            else:
                run_dask(todo, command, options, jobs, scheduler, state_dir, entries, prog, fail_fast)
    except BaseException as err:  # KeyboardInterrupt, the caller's SIGTERM exception, a broken pool
        stopped = err
        raise
    finally:
        report = batch_report(items, entries, time.perf_counter() - t0, jobs if local else None, scheduler, stopped)
        if report_path is not None:
            from .report import write_report

            write_report(report, report_path)
    return report


def item_entry(item: Item, result: dict) -> dict:
    """The report entry (and the record, when it succeeded) of an item's result."""
    rep = result.get("report") or {}
    entry = {"id": item.id, "status": result["status"], "exit_code": result.get("exit_code"),
             "message": result.get("message", ""), "seconds": result.get("seconds"),
             "options_hash": item.options_hash, "args": list(item.args),
             "inputs": sorted({*item.inputs, *result.get("inputs", [])}), "outputs": list(item.outputs),
             "log": item.log, "transfer": transfer_errors(rep)}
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


def record(state_dir: str, item: Item, entry: dict) -> None:
    """Write the item's record (atomically) once its outputs are committed."""
    from .report import write_report

    if entry["status"] in ("ok", "failed"):
        write_report(dict(entry, schema=REPORT_SCHEMA, command="batch-item", recorded_ns=time.time_ns()),
                     record_path(state_dir, item))
    else:  # an interrupted or cancelled item runs again
        with contextlib.suppress(FileNotFoundError):
            os.unlink(record_path(state_dir, item))


def finish(item: Item, result: dict, state_dir: str, entries: dict, prog: Progress) -> bool:
    """Book one result; whether it failed."""
    entry = item_entry(item, result)
    record(state_dir, item, entry)
    entries[item.id] = entry
    prog.finished_runs += 1
    failed = entry["status"] == "failed"
    prog.update(running=-1, done=int(not failed), failed=int(failed))
    return failed


def cancelled(item: Item, why: str) -> dict:
    return item_entry(item, {"status": "cancelled", "exit_code": None, "message": why, "seconds": None})


def run_local(todo, command, options, jobs, state_dir, entries, prog, fail_fast) -> None:
    """The items on ``jobs`` forkserver worker processes (see the module header).

    A worker that dies (SIGKILL, the out-of-memory killer) breaks the pool: its items in flight are
    run again on a new pool, and an item in flight at two such deaths is recorded as failed (with
    exit code null) so that one poisonous input cannot stop the batch.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    mp = multiprocessing.get_context("forkserver")
    mp.set_forkserver_preload([command.__module__])

    def new_pool():
        return ProcessPoolExecutor(max_workers=min(jobs, len(todo)), mp_context=mp, initializer=worker_init)

    with worker_threads(jobs):
        run_pool(new_pool, todo, command, options, jobs, state_dir, entries, prog, fail_fast)


#: The thread counts of the kernels (OpenMP) and of BLAS, read when a worker process starts them.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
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
    set_here = [k for k in THREAD_VARIABLES if k not in os.environ]
    for k in set_here:
        os.environ[k] = n
    try:
        yield
    finally:
        for k in set_here:
            os.environ.pop(k, None)


def run_pool(new_pool, todo, command, options, jobs, state_dir, entries, prog, fail_fast) -> None:
    """run_local's loop over a pool made by ``new_pool()`` (made again after a worker death)."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures.process import BrokenProcessPool

    pool = new_pool()
    pending: dict = {}
    deaths: dict[str, int] = {}
    queue = list(reversed(todo))
    try:
        # at most two items per worker in flight: a cancel (fail-fast, a signal) leaves the rest unstarted
        while queue or pending:
            while queue and len(pending) < 2 * jobs:
                it = queue.pop()
                pending[pool.submit(command, it, options)] = it
                prog.update(running=1)
            # a timeout, so that the main thread runs Python code at least once a second: a signal the
            # kernel delivered to one of the pool's threads is handled there and then
            done, _ = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            broken = False
            for fut in done:
                it = pending.pop(fut)
                if fut.cancelled():  # by --fail-fast: already booked
                    prog.update(running=-1)
                    continue
                try:
                    result = fut.result()
                except BrokenProcessPool:
                    broken = True
                    deaths[it.id] = deaths.get(it.id, 0) + 1
                    if deaths[it.id] < 2:
                        queue.append(it)
                        prog.update(running=-1)
                        continue
                    result = {"status": "failed", "exit_code": None, "seconds": None,
                              "message": "its worker process died twice while running it (killed, or out of memory)"}
                if finish(it, result, state_dir, entries, prog) and fail_fast:
                    for f in pending:
                        f.cancel()
                    for other in [*pending.values(), *queue]:
                        entries.setdefault(other.id, cancelled(other, "not run: --fail-fast after a failure"))
                    queue.clear()
            if broken:
                pool.shutdown(wait=True, cancel_futures=True)
                pool = new_pool()
        pool.shutdown(wait=True)
    except BaseException:
        children = multiprocessing.active_children()
        for child in children:
            child.terminate()  # SIGTERM: the running command discards its temporaries and exits 143
        # a worker that does not exit (blocked on the pool's queues once its item stopped) is killed,
        # or the pool's shutdown would wait for it for ever
        deadline = time.monotonic() + STOP_GRACE
        for child in children:
            child.join(max(0.0, deadline - time.monotonic()))
            if child.is_alive():
                child.kill()
                child.join()
        pool.shutdown(wait=True, cancel_futures=True)
        for fut, it in pending.items():
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                finish(it, fut.result(), state_dir, entries, prog)
        raise


def run_dask(todo, command, options, jobs, scheduler, state_dir, entries, prog, fail_fast) -> None:
    """The items as Dask tasks, on a LocalCluster (``scheduler="local"``) or the scheduler at that address."""
    from .errors import UsageError

    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UsageError("a Dask scheduler needs the distributed package: pip install 'meshlevel[distributed]'") \
            from None
    cluster = None
    if scheduler == "local":
        cluster = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
    client = Client(cluster if cluster is not None else scheduler)
    token = uuid.uuid4().hex[:8]
    futures = {}
    try:
        for it in todo:
            fut = client.submit(command, it, options, key=f"meshlevel-batch-{token}-{it.id}", pure=False,
                                retries=RETRIES)
            futures[fut.key] = (fut, it)
        prog.update(running=len(todo))
        for fut in as_completed([f for f, _ in futures.values()]):
            it = futures[fut.key][1]
            if finish(it, fut.result(), state_dir, entries, prog) and fail_fast:
                rest = [f for f, i in futures.values() if i.id not in entries]
                client.cancel(rest)
                for f in rest:
                    entries[futures[f.key][1].id] = cancelled(futures[f.key][1], "not run: --fail-fast after a "
                                                             "failure")
                break
    except BaseException:
        client.cancel([f for f, i in futures.values() if i.id not in entries])
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def batch_report(items, entries, wall, jobs, scheduler, stopped) -> dict:
    """The batch report: every item in order, counts, exit code (0, 1 if any failed; 130/143 stopped)."""
    listed = []
    for it in items:
        e = entries.get(it.id)
        if e is None:
            e = cancelled(it, "not run: the batch was stopped" if stopped is not None else "not run")
        listed.append(e)
    counts = {s: sum(e["status"] == s for e in listed) for s in STATUSES}
    counts["total"] = len(listed)
    if stopped is not None:  # Ctrl-C, the caller's SIGTERM exception (a BaseException), or an error
        code = 130 if isinstance(stopped, KeyboardInterrupt) else 1 if isinstance(stopped, Exception) else 143
    else:
        still_failed = sum(e.get("previous_status") == "failed" for e in listed)
        code = 1 if counts["failed"] or counts["cancelled"] or still_failed else 0
    from . import __version__

    return {"schema": REPORT_SCHEMA, "command": "batch", "meshlevel": __version__, "exit_code": code,
            "stopped": None if stopped is None else type(stopped).__name__, "jobs": jobs, "scheduler": scheduler,
            "wall_seconds": wall, "counts": counts, "items": listed}


def as_dict(item: Item) -> dict:
    """An item as plain data (for logs and tests)."""
    return asdict(item)
