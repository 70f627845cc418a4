"""meshlevel batch smooth|convert: one command over many inputs, on local cores or a Dask cluster.

Each item is the single-file command itself (``meshlevel smooth INPUT OUTPUT OPTIONS``) run in a
worker process that imported meshlevel once: :func:`run_item` calls the command group in process, so
an item's outputs are the bytes the single-file command writes. The scheduling, resuming and
reporting are :mod:`meshlevel.batch`'s.
"""

from __future__ import annotations

import glob
import io
import json
import os
import re
import sys
import threading
import time

import click

from meshlevel.batch import FINAL, STOP, Item, check_inside, failure_class, options_hash, run, stopping
from meshlevel.errors import UsageError, error_record
from meshlevel.io import drop_suffix, referenced_files
from meshlevel.io.atomic import remove_abandoned
from meshlevel.reuse import sharing

from .convert import convert
from .flags import quiet_option
from .loading import parse_field_file
from .smooth import smooth

#: The name templates of --output and of the command's option values.
TEMPLATES = ("stem", "name", "parent", "dir", "subject")
TEMPLATE = re.compile(r"\{(" + "|".join(TEMPLATES) + r")\}")

#: The default --output of each command.
DEFAULT_OUTPUT = {"smooth": "{stem}.smoothed.ply", "convert": "{stem}.npz"}

#: Parameters of the single-file commands that the batch sets itself.
OWN = ("input", "output", "report_path", "quiet")


class StderrRouter(io.TextIOBase):
    """``sys.stderr`` (or ``sys.stdout``) that sends each thread's writes to its own file (an item's
    log), or to the original stream: Dask runs items on threads of one process, which share them."""

    encoding = "utf-8"
    errors = "replace"

    def __init__(self, original, local: threading.local) -> None:
        self.original = original
        self.local = local

    def target(self):
        return getattr(self.local, "file", None) or self.original

    def write(self, s: str) -> int:
        return self.target().write(s)

    def flush(self) -> None:
        self.target().flush()

    def isatty(self) -> bool:
        return False if getattr(self.local, "file", None) else self.original.isatty()


ROUTER_LOCK = threading.Lock()


def router() -> threading.local:
    """The thread-local target of ``sys.stderr`` and ``sys.stdout`` (its ``file``: this thread's log),
    both routed on first use."""
    with ROUTER_LOCK:
        if not isinstance(sys.stderr, StderrRouter):
            local = threading.local()
            sys.stderr = StderrRouter(sys.stderr, local)
            sys.stdout = StderrRouter(sys.stdout, local)
        return sys.stderr.local


def invoke(args: list[str]) -> tuple[int, BaseException | None]:
    """Run ``meshlevel ARGS`` in this process; its exit status (the single-file command's) and the
    error it reported (what the command group's one-line message was about), if known."""
    import importlib

    # by name: the command group (meshlevel_cli/main.py, whose Group maps errors to exit codes) registers this module
    main = importlib.import_module("meshlevel_cli.main").main

    try:
        main.main(args=list(args), prog_name="meshlevel", standalone_mode=False)
        return 0, None
    except SystemExit as err:  # the group's exit after its one line, raised while handling the error
        code = err.code if isinstance(err.code, int) else (0 if err.code is None else 1)
        return code, err.__context__
    except click.ClickException as err:  # usage errors: printed as the command prints them
        err.show()
        return err.exit_code, err
    except click.exceptions.Abort:
        return 130, None
    except Exception as err:  # a bug: the traceback goes to the item's log, the batch goes on
        import traceback

        traceback.print_exc(file=sys.stderr)
        return 1, err


def item_folders(items) -> list[str]:
    """The folders a batch's items write into (outputs, logs, files beside the outputs)."""
    paths = [p for it in items for p in (*it.outputs, *([it.log] if it.log else []))]
    paths += [h for it in items for h, _ in it.writes_like]
    return sorted({os.path.dirname(os.path.abspath(p)) for p in paths})


def remove_leftovers(items) -> list[str]:
    """Remove the temporaries of meshlevel beside the items' outputs, logs and records whose process is
    gone (:func:`meshlevel.io.atomic.abandoned`: a worker killed mid-item); the paths removed.
    A temporary of a running process, and anything not named like a temporary of meshlevel, stays."""

    return [p for folder in item_folders(items) for p in remove_abandoned(folder)]


def last_error(log_path: str | None) -> str:
    """The command's one-line message: the last ``meshlevel: error:`` / ``Error:`` line of its log."""
    if not log_path or not os.path.exists(log_path):
        return ""
    with open(log_path, errors="replace") as f:
        lines = [ln.strip() for ln in f if ln.strip()]
    for ln in reversed(lines):
        for head in ("meshlevel: error: ", "Error: "):
            if ln.startswith(head):
                return ln[len(head):]
        if ln in ("meshlevel: interrupted", "meshlevel: terminated"):
            return ln[len("meshlevel: "):]
    return lines[-1] if lines else ""


def run_item(item, options: dict) -> dict:
    """Run one item (a :class:`meshlevel.batch.Item` whose ``args`` are ``meshlevel``'s arguments)
    with its messages in ``item.log``; the result :func:`meshlevel.batch.run` expects, a failure with
    its class (:func:`meshlevel.batch.failure_class`)."""
    import socket

    worker = f"{socket.gethostname()}:{os.getpid()}"
    stopped = {"status": "cancelled", "exit_code": None, "message": "not run: the worker was stopped",
               "seconds": None, "worker": worker}
    if stopping():  # an item of this worker was interrupted, or its batch stops: the items queued are not started
        return stopped

    remove_leftovers([item])
    t0 = time.perf_counter()
    target = router()
    if stopping():  # asked to stop meanwhile
        return stopped
    try:
        os.makedirs(os.path.dirname(item.log), exist_ok=True)
        log = open(item.log, "w")
    except OSError as err:
        return {"status": "failed", "exit_code": None, "failure": "environment", "seconds": 0.0, "worker": worker,
                "message": f"cannot write its log {item.log}: {err.strerror}"}
    lost, code, error = None, None, None
    try:
        with log:
            target.file = log
            try:
                with sharing():  # the items of a worker share the operators of a mesh they have in common
                    code, error = invoke(item.args)
            finally:
                target.file = None
    except OSError as err:  # the log's lines refused as it is written or closed (a full disk)
        lost = err
    seconds = time.perf_counter() - t0
    status = "ok" if code == 0 else "interrupted" if code in (130, 143) else "failed"
    if status == "interrupted":
        STOP.set()
    report, inputs, path = None, [], None
    if code == 0 and options.get("report"):
        path = options["report"].format(id=item.id)
        try:
            with open(path) as f:
                report = json.load(f)
            inputs = [r["path"] for r in report.get("inputs", [])]
        except (OSError, ValueError, TypeError, KeyError, AttributeError):  # its outputs are committed: not a failure
            report, inputs = None, []
    result = {"status": status, "exit_code": code, "message": "" if code == 0 else last_error(item.log),
              "seconds": seconds, "report": report, "report_path": path, "inputs": inputs, "worker": worker}
    if status == "failed":
        result["failure"] = failure_class(code, error, item.inputs)
    if lost is not None and status != "interrupted":
        result.update(log_lost(item, code, error, lost))
    return result


def log_lost(item, code: int | None, error: BaseException | None, lost: OSError) -> dict:
    """What changes in the result of an item whose log could not be written (a full disk): its
    message says so after the command's own (which the log would have held). A command that
    succeeded, or whose end is unknown (the log refused a line while it ran, which ended it), is a
    failure of the environment: a rerun runs it again and writes the log."""

    what = f"its log {item.log} could not be written: {lost.strerror or lost}"
    if code == 0 or code is None:
        return {"status": "failed", "exit_code": None, "failure": "environment", "message": what}
    said = error_record(error)["message"] if error is not None else ""
    return {"message": f"{said} ({what})" if said else what}


def stem_of(name: str) -> str:
    """The file name without its format suffix (meshlevel.io.drop_suffix: the longest registered one)."""
    return drop_suffix(name)


def name_fields(path: str, subject: str | None) -> dict:
    """The template values of one input: stem, name, parent, dir, subject."""
    folder = os.path.dirname(path)
    return {"stem": stem_of(os.path.basename(path)), "name": os.path.basename(path),
            "parent": os.path.basename(os.path.abspath(folder or ".")), "dir": folder or ".", "subject": subject}


def fill(text: str, values: dict, what: str) -> str:
    """``text`` with its templates replaced; a {subject} without a subject is a usage error."""

    def one(m):
        v = values[m.group(1)]
        if v is None:
            raise UsageError(f"{what} '{text}' uses {{subject}}, but the input {values['name']} was not matched by "
                             "a {subject} placeholder (write INPUT as e.g. 'subjects/{subject}/surf/lh.white')")
        return v

    return TEMPLATE.sub(one, text)


def expand(pattern: str) -> list[tuple[str, str | None]]:
    """(path, subject) of the files an INPUT names: a path, a glob, or a glob with one {subject}
    placeholder (matching one path component) whose matched text is the item's subject."""

    if "{subject}" in pattern:
        if pattern.count("{subject}") > 1:
            raise UsageError(f"INPUT '{pattern}': one {{subject}} placeholder at most")
        head, tail = pattern.split("{subject}")
        rx = re.compile("".join(re.escape(p).replace(r"\*", "[^/]*").replace(r"\?", "[^/]") if i % 2 == 0 else p
                                for i, p in enumerate([head, "([^/]+)", tail])) + r"\Z")
        found = sorted(glob.glob(head + "*" + tail))
        return [(p, rx.match(p).group(1)) for p in found if rx.match(p)]
    if glob.has_magic(pattern) and not os.path.lexists(pattern):  # a file named [ab].ply is itself
        return [(p, None) for p in sorted(glob.glob(pattern))]
    return [(pattern, None)]  # a missing file is an item that fails, recorded like any missing input


def read_list(path: str) -> list[dict]:
    """Items of --from-list: one path a line (blank lines and # comments skipped), or a CSV (a .csv
    file, or a first line holding an ``input`` column) whose columns are ``input``, optional
    ``output`` (a template), ``subject``, and options of the command (``field-file`` or
    ``--field-file``: the value is given to that option; empty cells are left out)."""
    import csv

    try:
        with open(path, newline="") as f:
            text = f.read()
    except OSError as err:
        raise UsageError(f"--from-list {path}: {err.strerror}") from None
    first = text.splitlines()[0] if text.strip() else ""
    if path.lower().endswith(".csv") or "input" in [c.strip() for c in first.split(",")]:
        rows = list(csv.DictReader(io.StringIO(text)))
        if rows and "input" not in rows[0]:
            raise UsageError(f"--from-list {path}: a CSV needs an 'input' column")
        out = []
        for row in rows:
            extra = []
            for k, v in row.items():
                if k in ("input", "output", "subject") or k is None or v is None or v.strip() == "":
                    continue
                extra += ["--" + k.strip().lstrip("-"), v.strip()]
            out.append({"input": row["input"].strip(), "output": (row.get("output") or "").strip() or None,
                        "subject": (row.get("subject") or "").strip() or None, "args": extra})
        return out
    return [{"input": ln.strip(), "output": None, "subject": None, "args": []}
            for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]


def option_tokens(ctx: click.Context, params: list[click.Parameter]) -> list[str]:
    """The command-line tokens of the command's options the user gave (in the command's order),
    rebuilt from their parsed values: each item's command parses exactly these."""
    from click.core import ParameterSource

    out: list[str] = []
    for p in params:
        if ctx.get_parameter_source(p.name) not in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT):
            continue
        value = ctx.params[p.name]
        opt = max(p.opts, key=len)
        if p.is_flag:
            if value == p.flag_value or value is True:
                out.append(opt)
            elif p.secondary_opts:
                out.append(max(p.secondary_opts, key=len))
            continue
        for v in (value if p.multiple else [value]):
            out += [opt, *(map(token, v) if isinstance(v, tuple) else [token(v)])]
    return out


def canonical(tokens: list[str], params: list[click.Option], command: str) -> list[list[str]]:
    """``tokens`` (the shared options, then an item's own from --from-list) as units (an option and
    its values) grouped by option and in the command's order of options, so that one option set is
    one argument list (and one hash) however it was given; an option the command does not have is a
    usage error."""

    rank = {opt: (i, p) for i, p in enumerate(params) for opt in (*p.opts, *p.secondary_opts)}
    units, k = [], 0
    while k < len(tokens):
        if tokens[k] not in rank:
            raise UsageError(f"{tokens[k]} is not an option of meshlevel {command}")
        i, p = rank[tokens[k]]
        width = 1 if p.is_flag else 1 + p.nargs
        units.append((i, tokens[k:k + width]))
        k += width
    return [unit for _, unit in sorted(units, key=lambda u: u[0])]


#: Options of the commands whose value is a file the command reads (--field-file: NAME=FILE or FILE).
READ_OPTIONS = ("--field-file", "--region", "--surface", "--like", "--onto", "--left-surface", "--right-surface",
                "--cerebellum-surface")

#: Options whose value is a folder the command writes files into: (option, how those files begin).
FOLDER_OPTIONS = (("--snapshot-dir", "frame_"),)

#: The suffixes of level sets written as NIfTI, which put one STEM.FIELD.nii.gz beside the file per field.
NIFTI = (".nii", ".nii.gz")


def item_reads(input: str, units: list[list[str]]) -> list[str]:
    """Every file one item reads: INPUT, the files of READ_OPTIONS, the field volumes beside a NIfTI
    INPUT (a NIfTI level set's STEM.FIELD.nii.gz) and the files those refer to
    (:func:`meshlevel.batch.referenced`)."""

    paths = [input]
    for opt, *values in units:
        if opt == "--field-file":
            paths.append(parse_field_file(values[0])[1])
        elif opt in READ_OPTIONS:
            paths += values
    paths += [r for p in list(paths) for r in referenced_files(p)]  # a NIfTI level set's field volumes too
    return list(dict.fromkeys(paths))


def item_writes_like(output: str, units: list[list[str]]) -> tuple[tuple[str, str], ...]:
    """The files one item may write besides OUTPUT (:attr:`meshlevel.batch.Item.writes_like`): a NIfTI
    OUTPUT's field volumes, the frames of FOLDER_OPTIONS."""
    out = []
    if output.lower().endswith(NIFTI):
        out.append((os.path.join(os.path.dirname(output), stem_of(os.path.basename(output)) + "."), ".nii.gz"))
    starts = dict(FOLDER_OPTIONS)
    out += [(os.path.join(values[0], starts[opt]), "") for opt, *values in units if opt in starts]
    return tuple(out)


def token(v) -> str:
    """A parsed value as the command line spells it (floats by repr: read back to the same float)."""
    return repr(v) if isinstance(v, float) else str(v)


def draw(counts: dict) -> None:
    eta = counts.get("eta")
    left = "" if eta is None else f", ETA {int(eta) // 60}:{int(eta) % 60:02d}"
    click.echo(f"\rbatch: {counts['done'] + counts['skipped']}/{counts['total']} done, {counts['failed']} failed, "
               f"{counts['running']} running{left}   ", err=True, nl=False)


#: How the batch's lines name each class of failure (meshlevel.batch.FAILURES).
FAILURE_WORDS = {"data": "bad data", "usage": "bad usage", "environment": "environment: a rerun tries it again",
                 "internal": "internal error: the traceback is in the log"}


def report_failures(rep: dict) -> None:
    """One line per failed item (now, or before and not run again) and per record not written."""
    for e in rep["items"]:
        if e["status"] == "failed" or e.get("previous_status") == "failed":
            again = "" if e["status"] == "failed" else "; not run again: same inputs and options, --force retries"
            kind = FAILURE_WORDS.get(e.get("failure"), "failed")
            click.echo(f"meshlevel: batch: {e['id']}: {e['message']} (exit {e['exit_code']}, {kind}; log {e['log']}"
                       f"{again})", err=True)
        if e.get("record_error"):
            click.echo(f"meshlevel: batch: {e['id']}: {e['record_error']}", err=True)


def batch_command(command: click.Command) -> click.Command:
    """``meshlevel batch NAME``: the command's own options, plus the batch's."""
    name = command.name
    passed = [p for p in command.params if isinstance(p, click.Option) and p.name not in OWN]

    def callback(**kw):
        ctx = click.get_current_context()
        out_dir = kw["output_dir"]
        if not kw["inputs"] and not kw["from_list"]:
            raise UsageError("no INPUTS: give files or globs, or --from-list FILE")
        if kw["jobs"] is not None and kw["jobs"] < 1:
            raise UsageError(f"--jobs must be ≥ 1, got {kw['jobs']}")
        if kw["jobs"] is not None and kw["scheduler"] not in (None, "local"):
            raise UsageError("--jobs sets the local workers (or those of --scheduler local); a running Dask cluster "
                             "has its own")
        common = option_tokens(ctx, passed)
        entries = []
        for pattern in kw["inputs"]:
            found = expand(pattern)
            if not found:
                raise UsageError(f"INPUT '{pattern}' matches no file")
            entries += [{"input": p, "subject": s, "output": None, "args": []} for p, s in found]
        if kw["from_list"]:
            entries += read_list(kw["from_list"])
        # nothing is created before the whole plan was checked (meshlevel.batch.run checks the rest)
        state = os.path.join(out_dir, ".meshlevel-batch")
        report_of = os.path.join(state, "{id}.report.json")
        items, seen = [], {}
        for e in entries:
            values = name_fields(e["input"], e["subject"])
            rel = fill(e["output"] or kw["output"], values, "--output")
            output = os.path.join(out_dir, rel)
            if os.path.abspath(output) in seen:
                raise UsageError(f"inputs {seen[os.path.abspath(output)]} and {e['input']} both give the output "
                                 f"{output}: use {{parent}} or {{subject}} in --output")
            seen[os.path.abspath(output)] = e["input"]
            units = [[fill(t, values, "option value") for t in unit]
                     for unit in canonical([*common, *e["args"]], passed, name)]
            args = [t for unit in units for t in unit]
            item_id = rel.replace(os.sep, "__")
            report = report_of.format(id=item_id)
            items.append(Item(id=item_id, args=(name, e["input"], output, *args, "--report", report),
                              inputs=tuple(item_reads(e["input"], units)), outputs=(output, report),
                              options_hash=options_hash(name, args), writes_like=item_writes_like(output, units),
                              log=os.path.join(out_dir, "logs", item_id + ".log")))
        check_inside(items, out_dir)
        talk_progress = draw if sys.stderr.isatty() and not kw["quiet"] else None
        try:
            rep = run(items, run_item, {"report": report_of}, jobs=kw["jobs"], scheduler=kw["scheduler"],
                      state_dir=state, report_path=os.path.join(out_dir, "batch-report.json"), force=kw["force"],
                      fail_fast=kw["fail_fast"], progress=talk_progress)
        except BaseException:
            # a signal: what a worker killed mid-write left is removed (only temporaries whose process is
            # gone: those of a Dask task still running stay, for it or for the rerun)
            remove_leftovers(items)
            raise
        if talk_progress:
            click.echo("", err=True)
        remove_leftovers(items)
        report_failures(rep)
        c = rep["counts"]
        before = sum(e.get("previous_status") == "failed" for e in rep["items"])
        again = sum(e.get("failure") not in FINAL for e in rep["items"] if e["status"] == "failed")
        if not kw["quiet"] or c["failed"] or before:
            click.echo(f"batch {name}: {c['total']} items: {c['ok']} done, {c['skipped'] - before} up to date, "
                       f"{c['failed'] + before} failed{f' ({before} before, not run again)' if before else ''}"
                       f"{f' ({again} of the environment, tried again by a rerun)' if again else ''}, "
                       f"{c['cancelled']} cancelled; report {os.path.join(out_dir, 'batch-report.json')}", err=True)
        if rep["exit_code"]:
            sys.exit(rep["exit_code"])

    own = [
        click.Argument(["inputs"], nargs=-1),
        click.Option(["--output-dir", "-d", "output_dir"], required=True, type=click.Path(), metavar="DIR",
                     help="Folder of the outputs (created), with batch-report.json, logs/ and the records "
                          ".meshlevel-batch/ of finished items. One batch at a time runs in a DIR."),
        click.Option(["--output", "-o", "output"], default=DEFAULT_OUTPUT[name], show_default=True,
                     metavar="TEMPLATE", help="Each item's OUTPUT, relative to DIR and inside it: one that resolves "
                                              "outside (.., an absolute path, a symlink) is refused; sub-folders "
                                              "are created."),
        click.Option(["--from-list", "from_list"], type=click.Path(), default=None, metavar="FILE",
                     help="Inputs one path a line, or a CSV with columns input[, output, subject, OPTION…] "
                          "(paths relative to the current folder)."),
        click.Option(["--jobs", "-j", "jobs"], type=int, default=None,
                     help="Worker processes (local, or of --scheduler local). Default: the usable cores."),
        click.Option(["--scheduler", "scheduler"], default=None, metavar="ADDRESS",
                     help="Run on a Dask cluster: a scheduler address (tcp://host:8786), or 'local' for a "
                          "LocalCluster of --jobs workers on this machine. Needs meshlevel[distributed]."),
        click.Option(["--force", "force"], is_flag=True, help="Run items whose outputs are up to date too."),
        click.Option(["--fail-fast", "fail_fast"], is_flag=True,
                     help="Stop at the first failed item (items not started are recorded as cancelled)."),
    ]
    help_text = f"""Run `meshlevel {name}` on every input: INPUT → DIR/TEMPLATE, the same options for all.

    \b
    INPUTS are files or globs (quote them), or come from --from-list. An INPUT that names an existing
    file is that file, even with glob characters in its name ([ab].ply); a glob character can also be
    escaped in brackets: '[[]ab].ply' matches the file [ab].ply. Templates, in --output and in
    the {name} options' values (e.g. --field-file):
      {{name}}     the input's file name                  lh.white, s01.ply
      {{stem}}     the name without its format suffix     lh.white, s01
      {{parent}}   the name of the input's folder         surf
      {{dir}}      the input's folder as given            subjects/s01/surf
      {{subject}}  what the {{subject}} placeholder of INPUT matched (one path component):
                 INPUT 'subjects/{{subject}}/surf/lh.white' with
                 --field-file 'subjects/{{subject}}/surf/lh.thickness' -o '{{subject}}.lh.thickness.mgh'

    \b
    One plan for the whole batch: before anything runs (and before DIR is made), every file an item
    writes is checked against every file any item reads (INPUT, --field-file, --region, --surface,
    --like, --onto, and the files they refer to) and every file another item writes, with symlinks,
    ./ and .. resolved; a collision is refused (exit 2) naming both items.

    \b
    Each item is `meshlevel {name} INPUT OUTPUT OPTIONS` with its messages in DIR/logs/ITEM.log;
    its outputs are committed only when it succeeds. Its record in DIR/.meshlevel-batch/, written
    after the commit, holds the identity (size, mtime, ctime, inode) of its inputs and outputs: an
    item is skipped when it ran with the same options and no input or output changed since (an
    input replaced by an older file counts as changed). A failure of the item's data or usage is
    not run again on the same inputs; a failure of the environment (disk full, read-only,
    permission, a missing input file, a lost worker) is, by the next run. --force runs every item.
    DIR/batch-report.json lists every item: status, exit code, failure class, message, seconds,
    transfer errors, options hash. The workers die with the batch, however it ends; temporaries
    (.meshlevel-tmp-PID-…) a killed worker left are removed once their process is gone.

    \b
    Exit status: 0 all items succeeded or were up to date; 1 an item failed (the others ran), or the
    Dask scheduler cannot be reached; 2 bad usage before any item ran (or another batch is running
    in DIR); 130/143 interrupted (no partial output; a rerun finishes what is missing).

    \b
    Examples:
      meshlevel batch smooth 'meshes/*.ply' -d out --field u --fwhm 10 -j 4
      meshlevel batch smooth 'subjects/{{subject}}/surf/lh.white' -d out -o '{{subject}}.lh.sm.mgh' \\
          --field-file 'subjects/{{subject}}/surf/lh.thickness' --fwhm 10 --scheduler tcp://head:8786
      meshlevel batch convert --from-list items.csv -d levelsets --resolution 128
    """
    quiet = quiet_option(lambda: None).__click_params__[0]
    return click.Command(name, callback=callback, params=[*own, quiet, *passed], help=help_text,
                         context_settings={"max_content_width": 100},
                         short_help=f"`meshlevel {name}` over many inputs, in parallel, resumable.")


@click.group(context_settings={"max_content_width": 100, "help_option_names": ["-h", "--help"]})
def batch() -> None:
    """Run smooth or convert over many inputs, on local cores or a Dask cluster (resumable, make-like)."""


def add_commands(commands: list[click.Command]) -> None:
    """Register ``batch NAME`` for each single-file command."""
    for c in commands:
        batch.add_command(batch_command(c))


add_commands([smooth, convert])
