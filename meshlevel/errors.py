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
    ``problem`` completes the sentence ("must be ≥ 0, got -1"). ``str(err)``
    names the library parameter; the CLI names its own flag instead with
    :meth:`named`.
    """

    def __init__(self, parameter: str, problem: str) -> None:
        self.parameter = parameter
        self.problem = problem
        super().__init__(f"{parameter} {problem}")

    def named(self, name: str) -> str:
        """The message with ``name`` (e.g. ``"--time"``) in place of the parameter."""
        return f"{name} {self.problem}"
