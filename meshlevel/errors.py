"""Errors a user can cause, each carrying the exit code the CLI returns.

``UsageError`` (exit 2) is a mistake in how the tool was called: an unknown
option value, a negative time, a missing output folder.  ``DataError`` (exit 1)
is a problem with what the files contain: NaNs, a field of the wrong length,
a mesh the operators cannot handle.  The CLI prints the message on one line,
the library parameters it names spelled as the CLI's flags
(:meth:`MeshlevelError.named`), and exits with ``err.exit_code``; anything
else is a bug and keeps its traceback.
"""

import re


def _spell(text: str, spell) -> str:
    """``text`` with every ``{name}`` replaced by ``spell(name)``."""
    return re.sub(r"\{([a-z_]+)\}", lambda m: spell(m.group(1)), text)


class MeshlevelError(Exception):
    """Base class of user-facing errors."""

    exit_code = 1

    def named(self, spell) -> str:
        """The message with the library parameters it names spelled by ``spell`` (the CLI: as its flags);
        the message itself for errors that name none."""
        return str(self)


class UsageError(MeshlevelError):
    """The command or function was called wrongly (exit code 2)."""

    exit_code = 2


class DataError(MeshlevelError):
    """The input data cannot be processed as asked (exit code 1).

    With ``parameters=True`` the message may name library parameters as ``{name}``, as
    ParameterError's do ("repair it, or allow them ({allow_nonmanifold})"): ``str(err)`` spells
    them as the library does, :meth:`named` as the caller asks (the CLI: its flags).
    """

    exit_code = 1

    def __init__(self, message: str = "", *, parameters: bool = False) -> None:
        self.template = message if parameters else None
        super().__init__(_spell(message, str) if parameters else message)

    def named(self, spell) -> str:
        return _spell(self.template, spell) if self.template is not None else str(self)


class ParameterError(UsageError):
    """A library parameter has a value it cannot take (exit code 2).

    ``parameter`` is the library's name of it (``"time"``, ``"voxel_size"``);
    ``problem`` completes the sentence ("must be ≥ 0, got -1") and may name
    other parameters as ``{name}`` ("needs {dt}"). ``str(err)`` names the
    library parameters; the CLI names its own flags instead with :meth:`named`.
    """

    def __init__(self, parameter: str, problem: str) -> None:
        self.parameter = parameter
        self.problem = problem
        super().__init__(self.named(lambda name: name))

    def named(self, spell) -> str:
        """The message with every parameter spelled by ``spell(name)`` (e.g. ``"dt"`` → ``"--dt"``)."""
        return f"{spell(self.parameter)} {_spell(self.problem, spell)}"
