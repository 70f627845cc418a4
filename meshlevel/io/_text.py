"""Vectorized tokenizing of whitespace-separated text (ASCII PLY, VTK, OBJ, OFF, STL).

Reads
    bytes of a text (or text part of a) file.
Gives
    a :class:`Tokens` table: byte start/end of every token and the line it is
    on, so readers can pick numbers by position or by line without a Python
    loop over lines.

Known bugs / limitations
    * Whitespace is any byte <= 0x20 (space, tab, CR, LF, control bytes).
    * Numbers are parsed with ``np.fromstring``; tokens that are not numbers
      raise ``ValueError`` (callers turn it into a DataError).
"""

from __future__ import annotations

import re
import warnings

import numpy as np


class Tokens:
    """Whitespace tokens of a byte buffer.

    Attributes
    ----------
    buf : (N,) uint8
        The text as bytes.
    start, end : (T,) int64
        Byte range ``[start, end)`` of each token.
    line : (T,) int64
        Zero-based line number of each token.
    """

    def __init__(self, data: bytes, comment: bytes | None = None) -> None:
        if comment is not None and comment in data:
            # Blank comments with a regex (C speed) before tokenizing; the
            # byte offsets of the result are then positions in this copy.
            data = re.sub(re.escape(comment) + rb"[^\n]*", b"", data)
        buf = np.frombuffer(data, dtype=np.uint8)
        self.buf = buf
        ws = buf <= 32
        prev_ws = np.empty_like(ws)
        prev_ws[:1] = True
        prev_ws[1:] = ws[:-1]
        next_ws = np.empty_like(ws)
        next_ws[-1:] = True
        next_ws[:-1] = ws[1:]
        self.start = np.flatnonzero(~ws & prev_ws)
        self.end = np.flatnonzero(~ws & next_ws) + 1
        # A token's line is the number of newlines before it.
        self.line = np.searchsorted(np.flatnonzero(buf == 10), self.start)

    def __len__(self) -> int:
        return int(self.start.size)

    def text(self, i: int) -> str:
        """Token ``i`` as a str."""
        return self.buf[self.start[i] : self.end[i]].tobytes().decode("latin-1")

    def line_texts(self, i: int) -> tuple[list[str], int]:
        """The tokens of the line token ``i`` is on, from ``i`` on, and the next token index."""
        j = int(np.searchsorted(self.line, self.line[i], side="right"))
        return [self.text(k) for k in range(i, j)], j

    def equals(self, word: bytes, case_insensitive: bool = True) -> np.ndarray:
        """Boolean mask of tokens that equal ``word``."""
        n = len(word)
        cand = np.flatnonzero(self.end - self.start == n)
        out = np.zeros(len(self), dtype=bool)
        if cand.size == 0:
            return out
        chars = self.buf[self.start[cand, None] + np.arange(n)]
        target = np.frombuffer(word, dtype=np.uint8)
        if case_insensitive:
            # Setting bit 0x20 lower-cases ASCII letters; digits are unchanged.
            chars = chars | 0x20
            target = target | 0x20
        out[cand[(chars == target).all(axis=1)]] = True
        return out

    def numbers(self, first: int, count: int, dtype=np.float64) -> np.ndarray:
        """Parse ``count`` consecutive tokens from index ``first`` as numbers."""
        if count == 0:
            return np.zeros(0, dtype=dtype)
        if first < 0 or first + count > len(self):
            raise ValueError(f"expected {count} numbers but the file ends early")
        a = self.start[first]
        b = self.end[first + count - 1]
        values = parse_numbers(self.buf[a:b].tobytes())
        if values.size != count:
            raise ValueError(f"expected {count} numbers, found {values.size}")
        return values.astype(dtype, copy=False)

    def select_numbers(self, mask: np.ndarray, blank_after: bytes | None = None) -> np.ndarray:
        """Parse the tokens selected by ``mask`` (in order) as float64.

        ``blank_after`` drops the rest of a token from that byte on, e.g.
        ``b"/"`` keeps only the vertex index of an OBJ ``f 3/7/2`` entry.
        """
        mask = np.asarray(mask, dtype=bool)
        lo = [self.start[~mask]]
        hi = [self.end[~mask]]
        if blank_after is not None:
            hits = np.flatnonzero(self.buf == ord(blank_after))
            owner = np.searchsorted(self.start, hits, side="right") - 1
            first = np.ones(hits.size, dtype=bool)
            first[1:] = owner[1:] != owner[:-1]
            hits, owner = hits[first], owner[first]
            keep = mask[owner]
            lo.append(hits[keep])
            hi.append(self.end[owner[keep]])
        return parse_numbers(_blank_ranges(self.buf, np.concatenate(lo), np.concatenate(hi)))


def _blank_ranges(buf: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bytes:
    """``buf`` with the disjoint, non-touching byte ranges ``[lo, hi)`` replaced by spaces."""
    if lo.size == 0:
        return buf.tobytes()
    diff = np.zeros(buf.size + 1, dtype=np.int8)
    diff[lo] = 1
    diff[hi] = -1
    inside = np.cumsum(diff[:-1], dtype=np.int8).view(bool)
    return np.where(inside, np.uint8(32), buf).tobytes()


def parse_numbers(text: bytes) -> np.ndarray:
    """All whitespace-separated numbers in ``text`` as float64; ValueError on junk."""
    if not text.strip():
        return np.zeros(0)
    with warnings.catch_warnings():
        # numpy reports unparsable text with a DeprecationWarning and a
        # truncated result; make it an error so corrupt files are noticed.
        warnings.simplefilter("error")
        try:
            return np.fromstring(text, dtype=np.float64, sep=" ")
        except (DeprecationWarning, ValueError):
            raise ValueError("non-numeric text where numbers were expected") from None
