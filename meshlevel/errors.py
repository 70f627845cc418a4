"""Errors a user can cause, each carrying the exit code the CLI returns and its class.

``UsageError`` (exit 2) is a mistake in how the tool was called: an unknown
option value, a negative time, a missing output folder.  ``DataError`` (exit 1)
is a problem with what the files contain: NaNs, a field of the wrong length,
a mesh the operators cannot handle.  ``EnvironmentalError`` (exit 1) is a
failure of the machine, not of the request: a full disk, a read-only file
system, a permission, a lost connection; the same command may succeed when
run again. The CLI prints the message on one line, the library parameters it
names spelled as the CLI's flags (:meth:`MeshlevelError.named`), and exits
with ``err.exit_code``; anything else is a bug and keeps its traceback.

Each class has a ``category`` ("usage", "data", "environment"): what a
batch or a report records of a failure (:func:`error_record`). Usage and
data errors are final (the same inputs fail the same way); environment
errors are worth a rerun.
"""

from __future__ import annotations

import errno as _errno
import os
import re

#: The categories of :func:`error_record`, and whether a rerun may succeed.
CATEGORIES = {"usage": False, "data": False, "environment": True}


def _spell(text: str, spell) -> str:
    """``text`` with every ``{name}`` replaced by ``spell(name)``."""
    return re.sub(r"\{([a-z_]+)\}", lambda m: spell(m.group(1)), text)


class MeshlevelError(Exception):
    """Base class of user-facing errors."""

    exit_code = 1
    category = "data"

    def named(self, spell) -> str:
        """The message with the library parameters it names spelled by ``spell`` (the CLI: as its flags);
        the message itself for errors that name none."""
        return str(self)


class UsageError(MeshlevelError):
    """The command or function was called wrongly (exit code 2)."""

    exit_code = 2
    category = "usage"


class DataError(MeshlevelError):
    """The input data cannot be processed as asked (exit code 1).

    With ``parameters=True`` the message may name library parameters as ``{name}``, as
    ParameterError's do ("repair it, or allow them ({allow_nonmanifold})"): ``str(err)`` spells
    them as the library does, :meth:`named` as the caller asks (the CLI: its flags).
    """

    exit_code = 1
    category = "data"

    def __init__(self, message: str = "", *, parameters: bool = False) -> None:
        self.template = message if parameters else None
        super().__init__(_spell(message, str) if parameters else message)

    def named(self, spell) -> str:
        return _spell(self.template, spell) if self.template is not None else str(self)


class EnvironmentalError(MeshlevelError):
    """The machine refused: no space, a read-only file system, a permission, a lost connection (exit 1).

    ``reason`` is the system's words ("No space left on device"), ``path``
    the file the user knows (an OUTPUT, not its temporary; None when no file
    is concerned), ``errno`` the error number (None when there is none) and
    ``action`` what was being done ("write", "read", "connect").
    """

    exit_code = 1
    category = "environment"

    def __init__(self, reason: str, path: str | None = None, *, errno: int | None = None,
                 action: str = "write") -> None:
        self.reason = reason
        self.path = path
        self.errno = errno
        self.action = action
        super().__init__(self.message())

    def message(self) -> str:
        where = f" {self.path}" if self.path else ""
        return f"cannot {self.action}{where}: {self.reason}"

    def about(self, path: str | None) -> EnvironmentalError:
        """The same error about ``path`` instead (an OUTPUT for its temporary)."""
        err = EnvironmentalError(self.reason, path, errno=self.errno, action=self.action)
        err.__cause__ = self.__cause__
        return err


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


#: Error numbers of a refused write: the file system, not the request.
WRITE_ERRNOS = frozenset(getattr(_errno, n) for n in ("ENOSPC", "EDQUOT", "EFBIG", "EROFS", "EPIPE")
                         if hasattr(_errno, n))


def from_os_error(err: OSError, path: str | None = None, action: str | None = None) -> EnvironmentalError:
    """An OSError as an :class:`EnvironmentalError`: its reason, about ``path`` (default: the file
    the error names). ``action`` defaults to "connect" for a connection refused, reset or timed
    out, "write" for the errors of a refused write (no space, read-only, quota, file size) and
    "access" otherwise.

    Examples
    --------
    >>> import errno, os
    >>> str(from_os_error(OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)), "out.ply"))
    'cannot write out.ply: No space left on device'
    """
    if isinstance(err, EnvironmentalError):
        return err if path is None else err.about(path)
    name = path if path is not None else (os.fsdecode(err.filename) if err.filename is not None else None)
    reason = err.strerror or (" ".join(str(err).split()) or type(err).__name__)
    if action is None:
        if isinstance(err, (ConnectionError, TimeoutError)) or "Comm" in type(err).__name__ \
                or (err.errno is None and "connect" in str(err).lower()):
            # a scheduler or a worker out of reach: distributed's CommClosedError, and the plain
            # OSError "Timed out trying to connect to tcp://…" of its connect()
            action = "connect"
        else:
            action = "write" if err.errno in WRITE_ERRNOS else "access"
    out = EnvironmentalError(reason, name, errno=err.errno, action=action)
    out.__cause__ = err
    return out


def error_record(err: BaseException) -> dict:
    """What a report or a batch record says of a failure: ``{"class", "message", "exit_code",
    "retry"}`` — the class a :data:`CATEGORIES` key, ``retry`` whether a rerun may succeed.

    Examples
    --------
    >>> error_record(UsageError("--time must be ≥ 0"))["class"]
    'usage'
    >>> error_record(OSError(28, "No space left on device"))["retry"]
    True
    """
    if isinstance(err, OSError):
        err = from_os_error(err)
    if isinstance(err, MeshlevelError):
        category, code, message = err.category, err.exit_code, str(err)
    else:
        category, code, message = "data", 1, " ".join(str(err).split()) or type(err).__name__
    return {"class": category, "message": message, "exit_code": code, "retry": CATEGORIES.get(category, False)}

