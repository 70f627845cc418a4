"""Shared helpers of the format readers: polygon fans, checks, error wording.

Known bugs / limitations
    * Fan triangulation is exact only for convex (or star-shaped from the
      first corner) polygons; concave polygons may get flipped triangles.
"""

from __future__ import annotations

import contextlib
import logging
import os

import numpy as np

from ..errors import DataError, UsageError
from ..geometry.check import check_vertices
from ..geometry.grid import default_max_memory, format_bytes


def fan_triangulate(counts: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Triangulate polygons given as a flat index list, fanning from each first corner.

    Parameters
    ----------
    counts : (#P,) int
        Number of corners of each polygon (polygons with < 3 corners are dropped).
    flat : (sum(counts),) int
        Corner indices of all polygons, concatenated.

    Returns
    -------
    (#F, 3) int64
        Triangles; a polygon with c corners gives c - 2 triangles
        ``(p0, p_j, p_j+1)``, in polygon order.
    """
    counts = np.asarray(counts, dtype=np.int64)
    flat = np.asarray(flat)
    if flat.dtype.kind not in "iuf":
        flat = flat.astype(np.int64)
    if counts.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if counts.sum() != flat.size:
        raise ValueError("polygon corner counts do not match the index list")
    if np.all(counts == 3):
        return flat.reshape(-1, 3).astype(np.int64)
    first = np.zeros(counts.size, dtype=np.int64)
    np.cumsum(counts[:-1], out=first[1:])
    ntri = np.maximum(counts - 2, 0)
    tri_first = np.zeros(counts.size, dtype=np.int64)
    np.cumsum(ntri[:-1], out=tri_first[1:])
    # Column by column into the result, so that the temporaries are one
    # index array and one gathered column (not an index table per corner):
    # triangle t of polygon p is (p0, p_j, p_j+1) with
    # flat index of p_j = first[p] + (t - tri_first[p]) + 1.
    out = np.empty((int(ntri.sum()), 3), dtype=np.int64)
    idx = np.repeat(first, ntri)
    out[:, 0] = flat[idx]
    idx = np.repeat(first - tri_first + 1, ntri)
    idx += np.arange(idx.size)
    out[:, 1] = flat[idx]
    idx += 1
    out[:, 2] = flat[idx]
    return out


def check_geometry(vertices: np.ndarray, faces: np.ndarray, path: str) -> None:
    """Raise DataError for non-finite coordinates or face indices out of range."""
    check_vertices(vertices, path)
    bad = ~np.isfinite(vertices).all(axis=1)
    if bad.any():
        raise DataError(
            f"{path}: {int(bad.sum())} vertices have NaN or infinite coordinates "
            f"(first: vertex {int(np.argmax(bad))})"
        )
    if faces.size and (faces.min() < 0 or faces.max() >= vertices.shape[0]):
        raise DataError(
            f"{path}: face indices range over [{int(faces.min())}, {int(faces.max())}] "
            f"but the mesh has {vertices.shape[0]} vertices"
        )


def check_input_file(path: str) -> None:
    """UsageError for a missing input, a folder, or an unreadable file."""
    if not os.path.exists(path):
        raise UsageError(f"no such file: {path}")
    if os.path.isdir(path):
        raise UsageError(f"{path} is a folder, not a file")
    if not os.access(path, os.R_OK):
        raise UsageError(f"cannot read {path}: permission denied")


def confined_path(owner: str, name: str, what: str) -> str:
    """The path of a file that the file ``owner`` names inside itself (a GIfTI external data file, a
    glTF buffer), held to one rule: ``name`` is relative and resolves (symlinks followed) inside the
    folder of ``owner``, subfolders included.

    Parameters
    ----------
    owner : str
        The file whose content names the other one.
    name : str
        The name as the file gives it.
    what : str
        What the named file is, for the message ("external data file").

    Returns
    -------
    str
        ``os.path.join(os.path.dirname(owner), name)``: the path a reader opens (absolute when
        ``owner`` is).

    Raises
    ------
    DataError
        An empty or absolute name, or one that leaves the folder (``../x``, a symlink out of it):
        refused, never opened.
    """
    shown = repr(name)  # the file's own bytes: never let them break the one-line message
    if not isinstance(name, str) or not name.strip():
        raise DataError(f"{owner}: its {what} has no name")
    if os.path.isabs(name) or "\0" in name:
        raise DataError(f"{owner}: its {what} {shown} is an absolute path: refused "
                        "(only names relative to the file's own folder are read)")
    folder = os.path.dirname(os.fspath(owner))
    target = os.path.join(folder, name)
    root = os.path.realpath(folder or ".")
    real = os.path.realpath(target)
    if os.path.commonpath([root, real]) != root:
        raise DataError(f"{owner}: its {what} {shown} lies outside the file's folder: refused "
                        "(only names relative to the file's own folder are read)")
    return target


def memory_limit() -> int:
    """The bytes one array read from a file may take: the default memory limit
    (meshlevel.geometry.grid.default_max_memory, half the physical memory)."""
    return default_max_memory()


def gunzip(raw: bytes, path: str) -> bytes:
    """The decompressed bytes of a gzip file (every member), refused (DataError) past the memory
    limit instead of inflating without bound: a few kilobytes can announce gigabytes."""
    import gzip
    import io

    limit = memory_limit()
    parts, total = [], 0
    with gzip.GzipFile(fileobj=io.BytesIO(raw)) as g:
        while True:
            part = g.read(1 << 24)  # in slices: read(n) would take n bytes up front
            if not part:
                break
            total += len(part)
            if total > limit:
                raise DataError(f"{path}: decompresses to more than the memory limit ({format_bytes(limit)}): "
                                "a damaged or hostile file")
            parts.append(part)
    return b"".join(parts)


def check_declared_size(path: str, count: int, itemsize: int, what: str) -> None:
    """DataError when a header announces more values than memory can hold, before anything is allocated."""
    need = int(count) * int(itemsize)
    limit = memory_limit()
    if need > limit:
        raise DataError(f"{path}: {what} announces {int(count):,} values ({format_bytes(need)}), more than "
                        f"the memory limit ({format_bytes(limit)}): a damaged or hostile header")


@contextlib.contextmanager
def quiet_nibabel():
    """nibabel's header repairs ("qform_code -1 not valid; setting to 0") not printed while reading:
    its messages go to its logger ``nibabel.global``, which has no handler of its own, so Python's
    last-resort handler would print them as extra stderr lines. The logger's level is restored after."""
    log = logging.getLogger("nibabel.global")
    old = log.level
    log.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        log.setLevel(old)


def one_line(err: BaseException) -> str:
    """An exception as one short line for a DataError message."""
    msg = " ".join(str(err).split())
    if len(msg) > 200:
        msg = msg[:197] + "..."
    name = type(err).__name__
    if isinstance(err, ValueError) and type(err) is ValueError and msg:
        return msg  # our readers' own messages; the type adds nothing
    return f"{name}: {msg}" if msg else name


def as_field(values: np.ndarray) -> np.ndarray:
    """float64, (#V,) for one channel, (#V, C) otherwise."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim == 2 and values.shape[1] == 1:
        values = values[:, 0]
    return values


def read_bytes(path: str) -> bytes:
    with open(path, "rb") as f:
        return f.read()


def split_counted(flat: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Split ``n`` count-prefixed lists ``[c0, i.., c1, i.., ...]`` into counts and items.

    The start of each list depends on all counts before it; instead of a
    Python walk, the uniform case is checked directly and the general case
    uses pointer doubling (about log2(n) vectorized passes).

    Returns
    -------
    counts : (n,) int64
    items : (sum(counts),) int64
        The list entries without the counts, concatenated.
    """
    flat = np.asarray(flat, dtype=np.int64)
    m = flat.size
    if n == 0:
        if m:
            raise ValueError(f"{m} numbers where no lists were announced")
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if m == 0:
        raise ValueError("empty list data")
    c0 = int(flat[0])
    if c0 >= 0 and m == n * (c0 + 1) and np.all(flat[:: c0 + 1] == c0):
        items = flat.reshape(n, c0 + 1)[:, 1:].reshape(-1)
        return np.full(n, c0, dtype=np.int64), items
    pos = np.arange(m + 1)
    step = np.ones(m + 1, dtype=np.int64)
    step[:m] = 1 + np.maximum(flat, 0)
    jump = np.minimum(pos + step, m)
    reach = np.zeros(m + 1, dtype=bool)
    reach[0] = True
    for _ in range(max(1, int(np.ceil(np.log2(max(n, 2)))))):
        reach[jump[reach]] = True
        jump = jump[jump]
    starts = np.flatnonzero(reach[:m])
    if starts.size < n:
        raise ValueError(f"expected {n} lists but the data ends early")
    starts = starts[:n]
    counts = flat[starts]
    if np.any(counts < 0):
        raise ValueError("negative list length")
    end = starts[-1] + 1 + counts[-1]
    if end != m:
        raise ValueError(f"list data has {m} numbers but the counts add up to {end}")
    keep = np.ones(m, dtype=bool)
    keep[starts] = False
    return counts, flat[keep]


def strips_to_triangles(counts: np.ndarray, flat: np.ndarray) -> np.ndarray:
    """Triangles of triangle strips, flipping every other one to keep the orientation."""
    counts = np.asarray(counts, dtype=np.int64)
    flat = np.asarray(flat, dtype=np.int64)
    first = np.zeros(counts.size, dtype=np.int64)
    if counts.size:
        np.cumsum(counts[:-1], out=first[1:])
    ntri = np.maximum(counts - 2, 0)
    strip = np.repeat(np.arange(counts.size), ntri)
    tri_first = np.zeros(counts.size, dtype=np.int64)
    if counts.size:
        np.cumsum(ntri[:-1], out=tri_first[1:])
    j = np.arange(strip.size) - tri_first[strip]
    base = first[strip] + j
    tri = np.stack([flat[base], flat[base + 1], flat[base + 2]], axis=1)
    odd = (j % 2) == 1
    tri[odd] = tri[odd][:, [1, 0, 2]]
    return tri
