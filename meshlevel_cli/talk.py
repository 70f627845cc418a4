"""Talk on stderr: messages, warnings and a progress line, quiet when asked or not a terminal."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator

import click

from .spelling import spell_flags


class Talk:
    """stderr messages and a progress line.

    ``say`` is silenced by ``-q``; ``warn`` and ``always`` are not (warnings and the transfer error are
    what a run cost, which a quiet run must still show). Progress is drawn only on a terminal.
    """

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self.tty = sys.stderr.isatty()
        self._shown = False
        self._held: list[str] | None = None

    @contextlib.contextmanager
    def held(self) -> Iterator[None]:
        """Hold the messages of the block: said when it ends, dropped when it raises (a failed
        command's summary of a result it did not write would only hide its error line)."""
        outer, self._held = self._held, []
        try:
            yield
        except BaseException:
            self._held = outer
            raise
        held, self._held = self._held, outer
        for msg in held:
            self.always(msg)

    def say(self, msg: str) -> None:
        if not self.quiet:
            self.always(msg)

    def always(self, msg: str) -> None:
        if self._held is not None:
            self._held.append(msg)
            return
        self._end()
        click.echo(msg, err=True)

    def warn(self, msg: str) -> None:
        """A warning; a library parameter it names is spelled as the running command's flag."""

        ctx = click.get_current_context(silent=True)
        self.always(f"meshlevel: warning: {spell_flags(msg, ctx.command if ctx else None)}")

    def warn_all(self, warnings: list[str]) -> None:
        """Each of a report's warnings, one line each."""
        for w in warnings:
            self.warn(w)

    def progress(self, label: str) -> Callable[[float], None] | None:
        """A callback drawing ``label: 42.0%`` (None when quiet or not a terminal)."""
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
