"""Processes that die with the process that started them: a batch's forkserver and its workers.

die_with_parent(parent) -> None
    From now on this process is killed (SIGKILL) when its parent ``parent`` ends, however it ends
    (``kill -9`` included); killed at once if ``parent`` has already ended.

Imported in a process whose environment has :data:`PARENT_VARIABLE` set (to ``PID``, or
``PID poll``; how :mod:`meshlevel.batch` starts its forkserver, which imports this module before
it forks any worker), the import ties the process to process PID, which must be its parent (if
it is not, PID has ended already and the process is killed), and keeps this process's id in
:data:`SERVER`, which the forked workers inherit: each worker's initializer ties it to the server
in turn. A killed batch so leaves no process behind that would go on writing its outputs (and, a
rerun having started meanwhile, overwrite the rerun's).

How: on Linux the kernel's parent-death signal (``prctl(PR_SET_PDEATHSIG)``, set through
``ctypes``); elsewhere, or with ``poll``, a daemon thread that looks at the parent's id every
:data:`POLL` seconds.

Known bugs: the kernel's signal follows the parent *thread* that started the process, and fires
when that thread ends; a batch run from another thread than the main one (a library caller)
therefore asks for ``poll``.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

#: The environment variable naming the parent a process imported in it must die with.
PARENT_VARIABLE = "MESHLEVEL_DIE_WITH_PARENT"

#: Seconds between two looks at the parent where the kernel has no parent-death signal.
POLL = 0.2

#: PR_SET_PDEATHSIG of <linux/prctl.h>.
PR_SET_PDEATHSIG = 1

#: The process id of the process this module's import tied to its parent (a forkserver), else None.
SERVER: int | None = None


def kernel_death_signal() -> bool:
    """Ask the kernel (Linux) to SIGKILL this process when its parent ends; whether it could."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def die_with_parent(parent: int, kernel: bool = True) -> None:
    """Kill this process when process ``parent``, its parent, ends (now, if it has already ended:
    this process then has another parent); ``kernel=False``: by polling, not by the kernel's signal."""
    if not (kernel and kernel_death_signal()):
        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(POLL)
            os.kill(os.getpid(), signal.SIGKILL)

        threading.Thread(target=watch, name="meshlevel-lifeline", daemon=True).start()
    if os.getppid() != parent:  # it ended before the death signal was set
        os.kill(os.getpid(), signal.SIGKILL)


def tie_to_environment() -> None:
    """The import's work: die with the parent :data:`PARENT_VARIABLE` names, if it is this
    process's parent (a process started otherwise is left alone)."""
    global SERVER
    value = os.environ.get(PARENT_VARIABLE, "").split()
    if value and value[0].isdigit():
        die_with_parent(int(value[0]), kernel="poll" not in value[1:])
        SERVER = os.getpid()


tie_to_environment()
