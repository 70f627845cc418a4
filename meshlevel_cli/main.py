"""`meshlevel` command line: parse, call the library, print.

Data and numbers go to stdout; talk (summaries, warnings, progress) to stderr. Exit codes, which a
Makefile can rely on: 0 success, 1 bad data or a failure of the environment (no space, read-only,
permission, a lost connection: worth a rerun), 2 bad usage, 130 interrupted (SIGINT), 143 terminated
(SIGTERM). An interrupted or failed command leaves no output and no temporary file
(meshlevel.io.OutputPlan).

A failure is one line on stderr, ``meshlevel: error: …``, whatever raised it: the library's errors
(meshlevel.errors), any OSError (as an environment error naming the user's file, never a temporary),
an arithmetic overflow or division by zero, memory exhaustion. The exit is :class:`CommandFailed`,
a SystemExit that carries the failure's record (``error``: class, message, exit code, whether a rerun
may succeed; meshlevel.errors.error_record) for a caller that runs commands in-process (the batch).
Python warnings raised during a command (numpy's RuntimeWarnings) are held: after a success each is
one ``meshlevel: warning:`` line, said once; after a failure they are dropped, the error line says
what went wrong. A closed pipe on stdout (``meshlevel info x.ply | head -1``) ends the command
quietly with exit 1.
"""

from __future__ import annotations

import contextlib
import contextvars
import importlib
import signal
import sys
import warnings

import click

from meshlevel.errors import CATEGORIES, WRITE_ERRNOS, EnvironmentalError, MeshlevelError, ParameterError, from_os_error
from meshlevel.version import __version__

from .commands import COMMANDS
from .spelling import flag_message

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


class Terminated(BaseException):
    """SIGTERM (what `timeout`, SLURM, `docker stop` and Dask send), raised like KeyboardInterrupt
    so that every clean-up on the way out runs."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


#: The signal whose interrupt a weakref callback or __del__ swallowed, sent again by _raise_pending.
_PENDING: list[int] = []


def _raise_pending(signum, frame) -> None:
    """Send the swallowed signal again: its handler raises here, in ordinary code, or, where the signal is
    blocked (an output plan's renames), once it is unblocked."""
    if _PENDING:
        signal.raise_signal(_PENDING.pop())


def _redeliver_signals(unraisable) -> None:
    """sys.unraisablehook during a command: a KeyboardInterrupt or Terminated raised where Python cannot
    raise it (a weakref callback or __del__ that the signal interrupted) is not lost with an "Exception
    ignored" traceback: it is raised again by a SIGALRM a moment later, in the code the callback interrupted
    (raised in the hook itself, it would be unraisable again)."""
    if isinstance(unraisable.exc_value, (KeyboardInterrupt, Terminated)):
        try:
            signal.signal(signal.SIGALRM, _raise_pending)
            _PENDING[:] = [signal.SIGINT if isinstance(unraisable.exc_value, KeyboardInterrupt) else signal.SIGTERM]
            signal.setitimer(signal.ITIMER_REAL, 1e-4)
            return
        except ValueError:  # not the main thread: nothing can raise it in the command's thread
            pass
    sys.__unraisablehook__(unraisable)


class CommandFailed(SystemExit):
    """The exit of a failed command; ``error`` is its record (meshlevel.errors.error_record's keys)."""

    def __init__(self, error: dict) -> None:
        super().__init__(error["exit_code"])
        self.error = error


def _fail(message: str, code: int, category: str = "data") -> None:
    click.echo(f"meshlevel: error: {message}", err=True)
    raise CommandFailed({"class": category, "message": message, "exit_code": code,
                         "retry": CATEGORIES.get(category, False)})


#: The warnings of the command running in this thread (None: no command, warnings shown as Python shows them).
HELD: contextvars.ContextVar[list | None] = contextvars.ContextVar("meshlevel_held_warnings", default=None)


def _hold_warning(message, category, filename, lineno, file=None, line=None) -> None:
    held = HELD.get()
    if held is None:
        _hold_warning.previous(message, category, filename, lineno, file, line)
    else:
        held.append(" ".join(str(message).split()))


@contextlib.contextmanager
def held_warnings():
    """Hold the Python warnings of the block (this thread's only); yields their messages."""
    if warnings.showwarning is not _hold_warning:
        _hold_warning.previous = warnings.showwarning
        warnings.showwarning = _hold_warning
    held: list[str] = []
    token = HELD.set(held)
    try:
        yield held
    finally:
        HELD.reset(token)


def _os_failure(err: OSError) -> None:
    """Fail (one line, exit 1) on an OSError that reached the command group.

    Writes of files go through meshlevel.io, which names them (meshlevel.errors.from_os_error); a
    refused write that names no file is stdout's (a full disk under ``> file``, a closed pipe).
    stdout is then pointed at /dev/null, so that the interpreter's last flush stays quiet; a
    closed pipe ends quietly (its reader is gone: ``| head``).
    """
    import errno
    import os

    if err.filename is not None or err.errno not in WRITE_ERRNOS:
        env = from_os_error(err)
        _fail(str(env), env.exit_code, env.category)
    with contextlib.suppress(OSError, ValueError, AttributeError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    if err.errno == errno.EPIPE:
        raise CommandFailed({"class": "environment", "message": "standard output closed", "exit_code": 1,
                             "retry": True}) from None
    env = EnvironmentalError(err.strerror or str(err), "standard output", errno=err.errno)
    _fail(str(env), env.exit_code, env.category)


def _numeric_message(err: ArithmeticError) -> str:
    what = {ZeroDivisionError: "a division by zero", FloatingPointError: "a floating-point error"}
    detail = " ".join(str(err).split())
    return (f"{what.get(type(err), 'a number out of range')} ({type(err).__name__}{': ' + detail if detail else ''}): "
            "a value given is too large or too small for this computation")


class Group(click.Group):
    """The command group: every failure as one line and an exit code (module header); its commands
    are loaded when they run (meshlevel_cli/commands.py)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attribute, _ = COMMANDS[name]
        return getattr(importlib.import_module(module), attribute)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The commands' one-line summaries, without loading them."""
        limit = formatter.width - 6 - max(len(n) for n in COMMANDS)
        rows = [(n, click.Command(n, help=COMMANDS[n][2]).get_short_help_str(limit)) for n in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)

    def invoked(self, ctx: click.Context) -> click.Command | None:
        """The subcommand being run (its options spell the library's parameters in messages)."""
        name = ctx.invoked_subcommand
        return self.get_command(ctx, name) if name else None

    def invoke(self, ctx):
        old = None
        try:
            old = signal.signal(signal.SIGTERM, _on_sigterm)
        except ValueError:  # not the main thread (an embedding application): its own handler stays
            pass
        old_hook, sys.unraisablehook = sys.unraisablehook, _redeliver_signals
        try:
            with held_warnings() as held:
                result = super().invoke(ctx)
                sys.stdout.flush()  # a full disk under `> file` fails here, inside the error handling
            for message in dict.fromkeys(held):
                click.echo(f"meshlevel: warning: {message}", err=True)
            return result
        except click.UsageError as err:  # a subcommand's flags: one line too, not click's usage block
            if type(err).__name__ == "NoArgsIsHelpError":  # no arguments: click shows the help
                raise
            where = err.ctx.command_path if err.ctx is not None else "meshlevel"
            _fail(f"{err.format_message().rstrip('.')} (see '{where} --help')", err.exit_code, "usage")
        except ParameterError as err:
            _fail(flag_message(err, self.invoked(ctx)), err.exit_code, err.category)
        except MeshlevelError as err:
            _fail(flag_message(err, self.invoked(ctx)), err.exit_code, err.category)
        except OSError as err:
            _os_failure(err)
        except (OverflowError, ZeroDivisionError, FloatingPointError) as err:
            _fail(_numeric_message(err), 1, "data")
        except MemoryError:
            _fail("out of memory", 1, "environment")
        except (KeyboardInterrupt, Terminated) as err:
            plans = ctx.meta.get("output_plans", [])
            if plans and all(p.committed for p in plans):
                sys.exit(0)  # every output was already committed: the command has succeeded
            interrupted = isinstance(err, KeyboardInterrupt)
            click.echo(f"meshlevel: {'interrupted' if interrupted else 'terminated'}", err=True)
            sys.exit(130 if interrupted else 143)
        finally:
            sys.unraisablehook = old_hook
            if _PENDING:  # a swallowed interrupt not raised again before the command ended
                _PENDING.clear()
                with contextlib.suppress(ValueError):
                    signal.setitimer(signal.ITIMER_REAL, 0)
            if old is not None:
                signal.signal(signal.SIGTERM, old)


@click.group(cls=Group, context_settings=CONTEXT)
@click.version_option(__version__, "-V", "--version", prog_name="meshlevel")
def main() -> None:
    """Regularize data painted on surfaces with PDE flows (heat, TV, Perona–Malik, Beltrami).

    Meshes: PLY, OBJ, OFF, STL, VTK legacy, GIfTI, FreeSurfer (and GLB/glTF, 3MF, DAE read through
    trimesh, VTU through meshio). Per-vertex data: fields of the mesh file, or side-car files
    (.npy .txt .csv .func.gii .shape.gii .time.gii .mgh curv); CIFTI-2 dense files (smooth, info).
    Each command's --help and errors list the suffixes it takes (meshlevel/io/formats.py).

    Exit codes: 0 success, 1 bad data, 2 bad usage, 130 interrupted, 143 terminated.
    Run `meshlevel COMMAND --help` for each command.
    """



def entry() -> None:
    """The ``meshlevel`` console script: :data:`main`, after which a late SIGINT or SIGTERM (one that
    arrives while the interpreter exits) cannot turn a finished command's status into a signal's."""
    try:
        try:
            main()
        except OSError as err:  # before a command runs: --help or --version on a full disk
            _os_failure(err)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)

if __name__ == "__main__":  # pragma: no cover
    entry()
