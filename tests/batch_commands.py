"""Commands for :func:`meshlevel.batch.run` in tests, in a module of their own: the batch's workers
import a command's module (its forkserver preloads it), so it must be light and importable."""

import signal
import time


def deaf(item, options: dict) -> dict:
    """Sleep ``options["seconds"]`` with SIGTERM ignored, as a command committing its outputs lets a
    late SIGTERM go (it has succeeded); then succeed."""
    old = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        time.sleep(options["seconds"])
    finally:
        signal.signal(signal.SIGTERM, old)
    return {"status": "ok", "exit_code": 0, "message": "", "seconds": options["seconds"], "report": None}


def dies(item, options: dict) -> dict:
    """Kill this worker process (as the out-of-memory killer does) when the item is one of
    ``options["always"]``, or one of ``options["once"]`` run for the first time (a marker file in
    ``options["marks"]`` remembers it); else succeed at once."""
    import os

    mark = os.path.join(options["marks"], item.id)
    if item.id in options["always"] or (item.id in options["once"] and not os.path.exists(mark)):
        open(mark, "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
    return {"status": "ok", "exit_code": 0, "message": "", "seconds": 0.0, "report": None}
