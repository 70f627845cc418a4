"""Results reused across the items of a batch worker: a function of arrays, memoized by content.

by_content(maxsize) -> decorator
sharing() -> context manager: within it, the memo serves (a batch worker runs each item in one)

A batch often smooths many data files on one surface (every subject's data on fsaverage5): a
worker that sees the same mesh again reuses its operator instead of rebuilding it. Outside a
:func:`sharing` block (a single-file run) nothing is hashed nor kept; inside, a call's key is the SHA-1 of
every argument's bytes, shape and dtype (arrays) or its repr (other values), and a hit returns
copies, so a caller that modifies its result cannot change the memo.

Known bugs
    The memo holds up to ``maxsize`` results per function in memory (the last ones used).
"""

from __future__ import annotations

import contextlib
import contextvars
import copy
import functools
import hashlib
from collections import OrderedDict

import numpy as np

#: Whether the memo serves the calls of this thread (a context variable: set only by :func:`sharing`).
SHARING: contextvars.ContextVar[bool] = contextvars.ContextVar("meshlevel_reuse_sharing", default=False)


@contextlib.contextmanager
def sharing():
    """Within the block, every ``by_content`` function serves repeated arguments from its memo."""
    token = SHARING.set(True)
    try:
        yield
    finally:
        SHARING.reset(token)


def content_key(args: tuple, kwargs: dict) -> str:
    """SHA-1 of the arguments: arrays by bytes, shape and dtype; anything else by repr."""
    h = hashlib.sha1()
    for a in (*args, *sorted(kwargs.items())):
        if isinstance(a, np.ndarray):
            h.update(f"{a.shape}{a.dtype.str}".encode())
            h.update(np.ascontiguousarray(a).data)
        else:
            h.update(repr(a).encode())
        h.update(b"\0")
    return h.hexdigest()


def by_content(maxsize: int = 4):
    """Memoize a function of arrays by content within :func:`sharing` (see the module header).

    Examples
    --------
    >>> @by_content(2)
    ... def total(a):
    ...     return a.sum()
    >>> with sharing():
    ...     int(total(np.arange(4)))
    6
    """

    def wrap(fn):
        memo: OrderedDict[str, object] = OrderedDict()

        @functools.wraps(fn)
        def inner(*args, **kwargs):
            if not SHARING.get():
                return fn(*args, **kwargs)
            key = content_key(args, kwargs)
            if key in memo:
                memo.move_to_end(key)
            else:
                memo[key] = fn(*args, **kwargs)
                while len(memo) > maxsize:
                    memo.popitem(last=False)
            return copy.deepcopy(memo[key])

        return inner

    return wrap
