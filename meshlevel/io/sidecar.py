"""Plain per-vertex data files: ``.npy``, ``.txt``, ``.csv``.

Reads
    * ``.npy`` (no pickles): (#V,) or (#V, K); a (#V, 1) array is squeezed;
    * ``.txt``/``.csv``: one row per vertex, one or more columns, separated
      by commas, semicolons, tabs or spaces; an optional header line (the
      first line, if its entries are not all numbers) is skipped, as are
      ``#`` comments and empty lines.  ``nan``/``inf`` entries are read as such.
Writes
    * ``.npy`` float64;
    * ``.txt`` space-separated, ``.csv`` comma-separated, 17 significant
      digits (exact round trip), no header.

Known bugs / limitations
    * A one-line text file with many entries is read as one row; the caller
      (``read_field`` with ``n_vertices``) accepts it as a single column when
      the count matches the mesh.
    * The header line, if any, is not used to name columns.
    * Separators are collapsed, so an empty CSV cell (``1,,3``) is not a
      missing value; such rows are then reported as having too few columns.
"""

from __future__ import annotations

import os
import re

import numpy as np

from ._common import as_field
from ._text import Tokens, parse_numbers


def read_npy(path: str) -> np.ndarray:
    """Read a ``.npy`` array as (#V,) or (#V, K) float64.

    The header is checked before any data is read: numbers only (no pickles, no structured
    types), one or two dimensions, and as many data bytes in the file as the shape announces
    (numpy would allocate the announced array first).
    """
    with open(path, "rb") as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        else:
            raise ValueError(f".npy format version {version[0]}.{version[1]} holds no plain numbers")
        if dtype.hasobject or dtype.kind not in "biuf":
            raise ValueError(f"array of type {dtype} is not numeric")
        if len(shape) == 0 or len(shape) > 2:
            raise ValueError(f"array of shape {shape} is not per-vertex data ((#V,) or (#V, K))")
        need = int(np.prod(shape, dtype=object)) * dtype.itemsize
        have = os.fstat(f.fileno()).st_size - f.tell()
        if need > have:
            raise ValueError(f"the file is truncated: its header announces shape {shape} ({need} bytes of data), "
                             f"the file holds {have}")
        f.seek(0)
        a = np.lib.format.read_array(f, allow_pickle=False)
    return as_field(a)


_TO_SPACE = bytes.maketrans(b",;\t\r", b"    ")


def read_text(path: str) -> np.ndarray:
    """Read a text/CSV table (one row per vertex) as (#V,) or (#V, K) float64."""
    with open(path, "rb") as f:
        data = f.read()
    data = re.sub(rb"#[^\n]*", b"", data).translate(_TO_SPACE)
    first = re.search(rb"\S[^\n]*", data)
    if first is None:
        raise ValueError("no data rows")
    try:
        parse_numbers(first.group())
    except ValueError:
        data = data[first.end() :]  # a header line
    tok = Tokens(data)
    if len(tok) == 0:
        raise ValueError("no data rows")
    _, per_row = np.unique(tok.line, return_counts=True)
    if np.any(per_row != per_row[0]):
        bad = int(np.argmax(per_row != per_row[0]))
        raise ValueError(f"data row {bad + 1} has {per_row[bad]} columns, the first has {per_row[0]}")
    values = tok.numbers(0, len(tok))
    return as_field(values.reshape(per_row.size, int(per_row[0])))


def write_npy(values: np.ndarray, path: str) -> None:
    """Write float64 values as ``.npy``."""
    with open(path, "wb") as f:
        np.save(f, np.asarray(values, dtype=np.float64), allow_pickle=False)


def write_text(values: np.ndarray, path: str, delimiter: str = " ") -> None:
    """Write one row per vertex with 17 significant digits."""
    a = np.asarray(values, dtype=np.float64)
    a = a[:, None] if a.ndim == 1 else a
    row = delimiter.join(["%.17g"] * a.shape[1]) + "\n"
    text = (row * a.shape[0]) % tuple(a.ravel().tolist()) if a.size else ""
    with open(path, "w", encoding="ascii") as f:
        f.write(text)
