"""Errors a user can cause, each carrying the exit code the CLI returns.

``UsageError`` (exit 2) is a mistake in how the tool was called: an unknown
option value, a negative time, a missing output folder.  ``DataError`` (exit 1)
is a problem with what the files contain: NaNs, a field of the wrong length,
a mesh the operators cannot handle.  The CLI prints ``str(err)`` on one line
and exits with ``err.exit_code``; anything else is a bug and keeps its
traceback.
"""


class MeshlevelError(Exception):
    """Base class of user-facing errors."""

    exit_code = 1


class UsageError(MeshlevelError):
    """The command or function was called wrongly (exit code 2)."""

    exit_code = 2


class DataError(MeshlevelError):
    """The input data cannot be processed as asked (exit code 1)."""

    exit_code = 1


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
        import re

        text = re.sub(r"\{([a-z_]+)\}", lambda m: spell(m.group(1)), self.problem)
        return f"{spell(self.parameter)} {text}"
