"""Starting threads that a signal cannot wedge.

held_signals() -> context manager
    Within the block, SIGINT, SIGTERM and SIGALRM are blocked in the calling thread (and in the
    threads it starts); on leaving it, one that arrived meanwhile is delivered, in ordinary code.

Why: ``Thread.start()`` waits for the new thread on a condition whose lock the new thread needs.
A KeyboardInterrupt or the command line's Terminated raised in the caller at that moment leaves
the lock held: the new thread never runs, and the interpreter waits for it at exit for ever.
Start threads (and a thread pool's workers, which start on submit) inside this block.

Known bugs: signals are held only where pthread_sigmask exists (POSIX); elsewhere the block is a
no-op.
"""

from __future__ import annotations

import contextlib
import signal

__all__ = ["HELD", "held_signals"]

#: The signals the command line turns into exceptions (SIGALRM re-delivers a swallowed one).
HELD = frozenset(s for s in (getattr(signal, n, None) for n in ("SIGINT", "SIGTERM", "SIGALRM")) if s is not None)


@contextlib.contextmanager
def held_signals():
    """Block :data:`HELD` for the block (module header)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, HELD)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
