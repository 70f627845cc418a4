"""The ``meshlevel`` console script's first module: a signal during start-up ends the process quietly.

Importing the command line takes a noticeable time (numpy, the commands); a SIGINT or SIGTERM that
lands there would print a KeyboardInterrupt traceback. Nothing has been written yet, so the process
just exits with the signal's status (130, 143); once the commands are imported their own handling
(main.entry: temporaries removed, one line) takes over.
"""

import importlib
import os
import signal
import sys


def quiet_exit(signum: int, frame) -> None:
    """Leave with the signal's status (128 + its number), no traceback (SystemExit prints none)."""
    sys.exit(128 + signum)


#: The environment of a command-line process, set before numpy is imported (a user's own setting wins):
#: one BLAS thread, since meshlevel's hot loops are sparse products and small batched algebra, not
#: BLAS, and a thread pool's start-up is paid by every short run; no transparent huge pages for
#: numpy's large arrays, since when memory is fragmented the kernel compacts it to find them and
#: fresh arrays stall (benchmarks/README.md).
ENVIRONMENT = {"OPENBLAS_NUM_THREADS": "1", "NUMPY_MADVISE_HUGEPAGE": "0"}


def entry() -> None:
    """Set :data:`ENVIRONMENT`, install the quiet start-up handlers (not over a signal the parent
    ignores: a job started with ``&`` keeps ignoring SIGINT), import the command line, restore the
    handlers it had, run it."""
    for name, value in ENVIRONMENT.items():
        os.environ.setdefault(name, value)
    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    for s, handler in previous.items():
        if handler is not signal.SIG_IGN:
            signal.signal(s, quiet_exit)
    # the command line is imported here, under the quiet handlers: that is this module's purpose
    run = importlib.import_module("meshlevel_cli.main").entry
    for s, handler in previous.items():
        signal.signal(s, handler)
    run()
