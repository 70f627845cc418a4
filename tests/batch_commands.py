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
