"""Results reused across the items of a batch worker: a function of arrays, memoized by content.

by_content(maxsize) -> decorator; enable() turns the memo on in this process (batch workers do)

A batch often smooths many data files on one surface (every subject's data on fsaverage5): a
worker that sees the same mesh again reuses its operator instead of rebuilding it. Off by
default, so that a single-file run pays nothing (no hashing); on, a call's key is the SHA-1 of
every argument's bytes, shape and dtype (arrays) or its repr (other values), and a hit returns
copies, so a caller that modifies its result cannot change the memo.

Known bugs
    The memo holds up to ``maxsize`` results per function in memory (the last ones used).
"""

from __future__ import annotations

import copy
import functools
import hashlib
from collections import OrderedDict

import numpy as np

ENABLED = {"on": False}


def enable(on: bool = True) -> None:
    """Turn memoization on (or off) for every ``by_content`` function in this process."""
    ENABLED["on"] = on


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
    """Memoize a function of arrays by content while :func:`enable` is on (see the module header).

    Examples
    --------
    >>> @by_content(2)
    ... def total(a):
    ...     return a.sum()
    >>> enable(); int(total(np.arange(4))); enable(False)
    6
    """

    def wrap(fn):
        memo: OrderedDict[str, object] = OrderedDict()

        @functools.wraps(fn)
        def inner(*args, **kwargs):
            if not ENABLED["on"]:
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
