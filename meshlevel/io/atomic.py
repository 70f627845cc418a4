"""All-or-nothing output files.

Writes
    any file: the writer fills a temporary file in the output folder, which
    replaces the target with ``os.replace`` only when the writer succeeded.

Known bugs / limitations
    * The temporary file is named ``.meshlevel-tmp-PID-HOST-XXXXXXXX.<name>``
      (:func:`temporary_prefix`) so that writers that choose compression or
      format by suffix (nibabel: ``.mgz``, ``.gii``) behave as for the real
      name, and so that a clean-up can tell a temporary of meshlevel, and
      whether the process that made it still runs (:func:`abandoned`), from
      a user's own files.
    * A crash that kills the interpreter (SIGKILL, power loss) can leave a
      temporary behind; it never replaces the target, and
      :func:`remove_abandoned` removes it once its process is gone.
    * The final file gets the usual ``0o666 & ~umask`` permissions (or keeps
      those of the file it replaces); reading the umask is not thread-safe.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import socket
import stat
import tempfile
from collections.abc import Iterator

from ..errors import WRITE_ERRNOS, EnvironmentalError, UsageError, from_os_error

#: How every temporary file and folder of meshlevel's writers begins.
TEMPORARY_PREFIX = ".meshlevel-tmp-"

#: The machine, in a temporary's name: a process id means something only on the machine it ran on
#: (a folder shared by the nodes of a cluster holds temporaries of processes of several machines).
HOST_TAG = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]

OWNER = re.compile(re.escape(TEMPORARY_PREFIX) + r"([0-9]+)-([0-9a-f]{6})-")


def temporary_prefix() -> str:
    """``.meshlevel-tmp-PID-HOST-``: the start of the name of a temporary this process makes
    (HOST: :data:`HOST_TAG`); ``tempfile`` adds random characters after it."""
    return f"{TEMPORARY_PREFIX}{os.getpid()}-{HOST_TAG}-"


def temporary_owner(name: str) -> tuple[int, str] | None:
    """(process id, host tag) of the process that made the temporary named ``name`` (a file or
    folder name, not a path), or None when ``name`` is not a temporary of meshlevel."""
    m = OWNER.match(name)
    return (int(m.group(1)), m.group(2)) if m else None


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` of this machine runs (on Linux a zombie, dead but not yet reaped,
    does not)."""
    if os.path.isdir("/proc/self"):
        try:
            with open(f"/proc/{pid}/stat") as f:
                return f.read().rsplit(")", 1)[1].split()[0] not in ("Z", "X")
        except FileNotFoundError:
            return False
        except (OSError, IndexError):
            pass
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def abandoned(name: str) -> bool:
    """Whether ``name`` is a temporary of meshlevel made on this machine by a process that is gone
    (killed before it could remove it). A temporary of another machine is never abandoned here."""
    owner = temporary_owner(name)
    return owner is not None and owner[1] == HOST_TAG and not process_alive(owner[0])


def remove_abandoned(folder: str) -> list[str]:
    """Remove the abandoned temporaries (:func:`abandoned`; files, and folders with what they hold)
    directly inside ``folder``; the paths removed. Anything else, a user's ``.tmp-backup/``
    included, is left alone; a folder that cannot be listed is skipped."""
    removed = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not abandoned(name):
            continue
        path = os.path.join(folder, name)
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path, ignore_errors=True)
        else:
            with contextlib.suppress(OSError):
                os.unlink(path)
        if not os.path.lexists(path):
            removed.append(path)
    return removed


def check_output_path(path: str) -> str:
    """The output's folder, after checking it exists and the target is not a folder."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    shown = os.path.dirname(path) or "."
    if not os.path.isdir(folder):
        raise UsageError(f"output folder '{shown}' does not exist")
    if os.path.isdir(path):
        raise UsageError(f"output {path} is a folder")
    return folder


def _final_mode(path: str) -> int:
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        mask = os.umask(0)
        os.umask(mask)
        return 0o666 & ~mask


@contextlib.contextmanager
def atomic_output(path: str) -> Iterator[str]:
    """Yield a temporary path next to ``path``; move it onto ``path`` if the block succeeds.

    Parameters
    ----------
    path : str
        The final output file.  Its folder must exist.

    Yields
    ------
    str
        A fresh temporary file path in the same folder ending with the
        basename of ``path`` (e.g. ``.meshlevel-tmp-4242-3fa2c1-ab12cd34.out.ply``).

    Raises
    ------
    UsageError
        If the output folder does not exist.
    EnvironmentalError
        If the file system refuses (no space, read-only, permission): an OSError of the block
        or of the rename, naming ``path`` rather than the temporary.
    """
    folder = check_output_path(path)
    base = os.path.basename(os.fspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=temporary_prefix(), suffix="." + base, dir=folder)
    except OSError as err:
        raise from_os_error(err, os.fspath(path), "write") from None
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, _final_mode(path))
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(err, (OSError, EnvironmentalError)) and _names_temporary(err, tmp):
            raise _writing(err, os.fspath(path)) from None
        raise


def _writing(err: BaseException, path: str) -> EnvironmentalError:
    """An OSError (or EnvironmentalError) met while writing the output ``path``, about ``path``."""
    env = from_os_error(err)
    return EnvironmentalError(env.reason, path, errno=env.errno, action="write")


def _names_temporary(err: BaseException, tmp: str) -> bool:
    """Whether an OSError (or EnvironmentalError) of a writer is about its temporary ``tmp``: it
    names it, or names no file and is a refused write (no space, read-only, quota)."""
    name = err.path if isinstance(err, EnvironmentalError) else err.filename
    if name is None:
        return err.errno in WRITE_ERRNOS
    return os.fsdecode(name) == tmp


def same_file(a: str, b: str) -> bool:
    """Whether two paths name one file: the same resolved path (symlinks, ``./``, ``..``) or,
    for files that exist, the same inode (hard links)."""
    a, b = os.fspath(a), os.fspath(b)
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


class OutputPlan:
    """The files one command reads and writes: checked apart, written aside, committed together.

    A command declares every path it reads (:meth:`read`) and writes
    (:meth:`write`), then calls :meth:`check` before any work: no written path
    may be a read one or another written one (:func:`same_file`). Inside
    :meth:`commit_on_success` each output is written to :meth:`temp` — a file
    of the same name in a hidden folder ``.meshlevel-tmp-PID-HOST-XXXXXXXX`` beside the target, so
    that writers choosing a format by name behave as for the real name — and
    all outputs are renamed onto their targets together only when the block
    ends without an exception. Any exception (KeyboardInterrupt and the CLI's
    SIGTERM exception included) removes every temporary and leaves the
    targets as they were. Background writers registered with :meth:`wait_for`
    are joined before the clean-up, so none writes after it.

    SIGINT and SIGTERM are blocked while the renames run, so that all outputs
    or none appear. A signal that arrived meanwhile is then delivered
    (``late_signals="deliver"``, for library callers that must stop), or
    discarded (``"discard"``: a command about to exit 0, which has succeeded —
    its outputs are complete — and must not exit 130 beside them). The signal
    mask is restored either way.

    Examples
    --------
    >>> import tempfile, os
    >>> d = tempfile.mkdtemp()
    >>> plan = OutputPlan()
    >>> out = plan.write("OUTPUT", os.path.join(d, "a.txt"))
    >>> plan.check()
    >>> with plan.commit_on_success():
    ...     open(plan.temp(out), "w").write("x")
    1
    >>> sorted(os.listdir(d))
    ['a.txt']

    Known bugs
    ----------
    SIGKILL or a power loss can leave a temporary folder behind; it never
    replaces a target (:func:`remove_abandoned` removes it once its process is gone).
    """

    def __init__(self, late_signals: str = "deliver") -> None:
        if late_signals not in ("deliver", "discard"):
            raise ValueError(f"late_signals must be 'deliver' or 'discard', got {late_signals!r}")
        self.late_signals = late_signals
        self.committed = False  # True once every output has been renamed onto its target
        self.reads: list[tuple[str, str]] = []
        self.writes: list[tuple[str, str]] = []
        self._temps: dict[str, str] = {}
        self._dirs: list[str] = []
        self._threads: list = []
        self._siblings: dict[str, list[str]] = {}
        self._latest: str | None = None  # the output whose temporary was asked for last

    def read(self, label: str, path: str | None) -> str | None:
        """Declare an input (``label`` names it in messages, e.g. ``"--field-file"``); None is ignored."""
        if path is not None:
            self.reads.append((label, os.fspath(path)))
        return path

    def write(self, label: str, path: str | None) -> str | None:
        """Declare an output; None is ignored. Returns ``path``."""
        if path is not None:
            self.writes.append((label, os.fspath(path)))
        return path

    def add_siblings(self, path: str, siblings: list[str], label: str = "OUTPUT's field file") -> None:
        """Declare files a writer of ``path`` puts beside it (``STEM.NAME.nii.gz``) and check them
        at once: they are written into ``path``'s temporary folder and committed with it."""
        path = os.fspath(path)
        new = [os.fspath(s) for s in siblings if os.fspath(s) != path]
        start = len(self.writes)
        self.writes.extend((label, s) for s in new)
        self._siblings.setdefault(path, []).extend(new)
        self._check_from(start)

    def check(self) -> None:
        """Refuse (UsageError) a written path that is a read one or another written one, or a
        written path whose folder does not exist or that is a folder."""
        self._check_from(0)

    def _check_from(self, start: int) -> None:
        for i in range(start, len(self.writes)):
            wl, w = self.writes[i]
            check_output_path(w)
            for rl, r in self.reads:
                if same_file(w, r):
                    raise UsageError(f"{wl} {w} is the {rl} {r}: inputs are never modified")
            for wl2, w2 in self.writes[:i]:
                if same_file(w, w2):
                    raise UsageError(f"{wl} {w} is the {wl2} {w2}: each output needs its own path")

    def temp(self, path: str) -> str:
        """The temporary path the declared output ``path`` is written to (inside commit_on_success)."""
        path = os.fspath(path)
        if path not in self._temps:
            if not any(w == path for _, w in self.writes):
                raise ValueError(f"{path} was not declared as an output")
            folder = check_output_path(path)
            try:
                d = tempfile.mkdtemp(prefix=temporary_prefix(), dir=folder)
            except OSError as err:
                raise from_os_error(err, path, "write") from None
            self._dirs.append(d)
            self._temps[path] = os.path.join(d, os.path.basename(path))
        self._latest = path
        return self._temps[path]

    def shown(self, err: BaseException) -> BaseException:
        """An OSError or EnvironmentalError raised while writing the temporaries, as an
        EnvironmentalError naming the output the user gave instead of its temporary (a file in
        a temporary folder is its output, or the sibling of that name). A refused write that
        names no file (no space on ``write()``) is the latest output whose temporary was asked
        for. Other exceptions are returned as they are."""
        if not isinstance(err, (OSError, EnvironmentalError)):
            return err
        env = from_os_error(err)
        if env.path is None:
            return _writing(env, self._latest) if env.errno in WRITE_ERRNOS and self._latest else env
        name = os.path.abspath(env.path)
        for path, tmp in self._temps.items():
            folder = os.path.dirname(tmp)
            if name == folder or name.startswith(folder + os.sep):
                inside = os.path.relpath(name, folder).split(os.sep)[0]
                sibling = [s for s in self._siblings.get(path, []) if os.path.basename(s) == inside]
                return _writing(env, sibling[0] if sibling else path)
        return env

    def wait_for(self, thread) -> None:
        """Join ``thread`` (a writer of a temporary) before any clean-up or commit."""
        self._threads.append(thread)

    def _join(self) -> None:
        for t in self._threads:
            t.join()
        self._threads.clear()

    def _discard(self) -> None:
        for d in self._dirs:
            shutil.rmtree(d, ignore_errors=True)
        self._dirs.clear()
        self._temps.clear()

    @contextlib.contextmanager
    def commit_on_success(self) -> Iterator[OutputPlan]:
        """Run the block; rename every written temporary onto its target if it succeeds, else remove them."""
        import signal

        try:
            yield self
            self._join()
        except BaseException as err:
            old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
            try:
                self._join()
                shown = self.shown(err)  # before the clean-up forgets which temporary is whose
                self._discard()
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, old)
            if shown is not err:
                raise shown from None
            raise
        moves = [(t, p) for p, t in self._temps.items()]
        for p, sib in self._siblings.items():
            if p in self._temps:
                moves += [(os.path.join(os.path.dirname(self._temps[p]), os.path.basename(s)), s) for s in sib]
        missing = [p for t, p in moves if not os.path.exists(t)]
        if missing:
            self._discard()
            raise RuntimeError(f"outputs not written: {', '.join(missing)}")
        # from here on the command has succeeded: a signal waits until every output is renamed
        stop = {signal.SIGINT, signal.SIGTERM}
        old = signal.pthread_sigmask(signal.SIG_BLOCK, stop)
        try:
            for tmp, path in moves:
                try:
                    os.chmod(tmp, _final_mode(path))
                    os.replace(tmp, path)
                except OSError as err:  # the file system changed under the command (read-only, removed)
                    shown = from_os_error(err, path, "write")
                    self._discard()
                    raise shown from None
            self.committed = True
            self._discard()
            if self.late_signals == "discard":
                while signal.sigtimedwait(stop, 0) is not None:
                    pass
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)
