"""All-or-nothing output files.

Writes
    any file: the writer fills a temporary file in the output folder, which
    replaces the target with ``os.replace`` only when the writer succeeded.

Known bugs / limitations
    * The temporary file is named ``.tmp-XXXXXXXX.<name>`` so that writers
      that choose compression or format by suffix (nibabel: ``.mgz``,
      ``.gii``) behave as for the real name.
    * A crash that kills the interpreter (SIGKILL, power loss) can leave a
      ``.tmp-*`` file behind; it never replaces the target.
    * The final file gets the usual ``0o666 & ~umask`` permissions (or keeps
      those of the file it replaces); reading the umask is not thread-safe.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator

from ..errors import UsageError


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
        basename of ``path`` (e.g. ``.tmp-ab12cd34.out.ply``).

    Raises
    ------
    UsageError
        If the output folder does not exist or cannot be written to.
    """
    folder = check_output_path(path)
    base = os.path.basename(os.fspath(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix="." + base, dir=folder)
    except PermissionError:
        raise UsageError(f"cannot write to output folder '{folder}': permission denied") from None
    os.close(fd)
    try:
        yield tmp
        os.chmod(tmp, _final_mode(path))
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
