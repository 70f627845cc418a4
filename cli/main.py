"""`meshlevel` command line: parse, call the library, print.

Data and numbers go to stdout; talk (summaries, warnings, progress) to
stderr. Exit codes: 0 success, 1 bad data, 2 bad usage.
"""

from __future__ import annotations

import os
import sys
import time

import click

from meshlevel import __version__

CONTEXT = {"help_option_names": ["-h", "--help"], "max_content_width": 100}


class Talk:
    """stderr messages and a progress line, quiet when asked or not a terminal."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self._shown = False

    def say(self, msg: str) -> None:
        if not self.quiet:
            self._end()
            click.echo(msg, err=True)

    def warn(self, msg: str) -> None:
        self._end()
        click.echo(f"meshlevel: warning: {msg}", err=True)

    def progress(self, label: str):
        if self.quiet or not self.tty:
            return None

        def cb(frac: float) -> None:
            click.echo(f"\r{label}: {100 * min(frac, 1):5.1f}%", err=True, nl=False)
            self._shown = True

        return cb

    def _end(self) -> None:
        if self._shown:
            click.echo("", err=True)
            self._shown = False


def _fail(err) -> None:
    click.echo(f"meshlevel: error: {err}", err=True)
    sys.exit(err.exit_code)


class Group(click.Group):
    def invoke(self, ctx):
        from meshlevel.errors import MeshlevelError

        try:
            return super().invoke(ctx)
        except MeshlevelError as err:
            _fail(err)
        except MemoryError:
            click.echo("meshlevel: error: out of memory", err=True)
            sys.exit(1)
        except KeyboardInterrupt:
            click.echo("meshlevel: interrupted", err=True)
            sys.exit(130)


@click.group(cls=Group, context_settings=CONTEXT)
@click.version_option(__version__, "-V", "--version", prog_name="meshlevel")
def main() -> None:
    """Regularize data painted on surfaces with PDE flows (heat, TV, Perona–Malik, Beltrami).

    Meshes: PLY, OBJ, OFF, STL, VTK legacy, GIfTI, FreeSurfer. Per-vertex data: fields of the
    mesh file, or side-car .npy/.txt/.csv/.func.gii/.shape.gii/curv/.mgh files.

    Run `meshlevel COMMAND --help` for each command.
    """


from . import commands, convert  # noqa: E402,F401  (registers the commands)
from . import render, retinotopy  # noqa: E402,F401  (render, gradient, vfs)

if __name__ == "__main__":  # pragma: no cover
    main()
