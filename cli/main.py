"""`meshlevel` command line: parse, call the library, print.

Data and numbers go to stdout; talk (summaries, warnings, progress) to stderr. Exit codes, which a
Makefile can rely on: 0 success, 1 bad data, 2 bad usage, 130 interrupted (SIGINT), 143 terminated
(SIGTERM). An interrupted or failed command leaves no output and no temporary file
(meshlevel.io.OutputPlan).
"""

from __future__ import annotations

import signal
import sys

import click

from meshlevel import __version__

from .batch import add_commands, batch
from .compare import compare
from .convert import convert
from .flags import flag_message
from .info import info
from .noise import noise
from .render import render
from .retinotopy import gradient, vfs
from .smooth import smooth

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


class Terminated(BaseException):
    """SIGTERM (what `timeout`, SLURM, `docker stop` and Dask send), raised like KeyboardInterrupt
    so that every clean-up on the way out runs."""


def _on_sigterm(signum, frame) -> None:
    raise Terminated()


def _fail(message: str, code: int) -> None:
    click.echo(f"meshlevel: error: {message}", err=True)
    sys.exit(code)


class Group(click.Group):
    """The command group: library errors, interrupts and memory exhaustion as one line and an exit code."""

    def invoke(self, ctx):
        from meshlevel.errors import MeshlevelError, ParameterError

        old = None
        try:
            old = signal.signal(signal.SIGTERM, _on_sigterm)
        except ValueError:  # not the main thread (an embedding application): its own handler stays
            pass
        try:
            return super().invoke(ctx)
        except ParameterError as err:
            _fail(flag_message(err), err.exit_code)
        except MeshlevelError as err:
            _fail(flag_message(err), err.exit_code)
        except MemoryError:
            _fail("out of memory", 1)
        except (KeyboardInterrupt, Terminated) as err:
            plans = ctx.meta.get("output_plans", [])
            if plans and all(p.committed for p in plans):
                sys.exit(0)  # every output was already committed: the command has succeeded
            interrupted = isinstance(err, KeyboardInterrupt)
            click.echo(f"meshlevel: {'interrupted' if interrupted else 'terminated'}", err=True)
            sys.exit(130 if interrupted else 143)
        finally:
            if old is not None:
                signal.signal(signal.SIGTERM, old)


@click.group(cls=Group, context_settings=CONTEXT)
@click.version_option(__version__, "-V", "--version", prog_name="meshlevel")
def main() -> None:
    """Regularize data painted on surfaces with PDE flows (heat, TV, Perona–Malik, Beltrami).

    Meshes: PLY, OBJ, OFF, STL, VTK legacy, GIfTI, FreeSurfer (and GLB/glTF, 3MF, DAE read through
    trimesh). Per-vertex data: fields of the mesh file, or side-car .npy/.txt/.csv/.func.gii/
    .shape.gii/curv/.mgh files.

    Exit codes: 0 success, 1 bad data, 2 bad usage, 130 interrupted, 143 terminated.
    Run `meshlevel COMMAND --help` for each command.
    """


for _command in (smooth, convert, info, noise, compare, render, gradient, vfs):
    main.add_command(_command)
add_commands([smooth, convert])
main.add_command(batch)


def entry() -> None:
    """The ``meshlevel`` console script: :data:`main`, after which a late SIGINT or SIGTERM (one that
    arrives while the interpreter exits) cannot turn a finished command's status into a signal's."""
    try:
        main()
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)

if __name__ == "__main__":  # pragma: no cover
    entry()
