"""Geometry-only meshes: Wavefront OBJ, OFF and STL, in numpy.

meshio and trimesh can read these, but neither fits: meshio's OBJ reader is a
per-line Python loop, its OFF reader accepts only triangles and an exact
``OFF`` line, and its failures end in ``sys.exit``; trimesh is slow to
import and, by default, merges/reorders vertices (which would break the
vertex order side-car data files rely on).  These formats are simple text
or fixed records, so they are parsed here with vectorized numpy.

Reads
    * ``.obj``: ``v`` lines (x y z; a trailing ``r g b`` on every ``v`` line
      becomes an ``"rgb"`` field) and ``f`` lines (``i``, ``i/t``, ``i//n``,
      ``i/t/n``; negative = relative indices), polygons fan-triangulated.
      ``vt``, ``vn``, ``l``, groups and materials are ignored.  A ``\\``
      ending a line continues it on the next (the break counts as a space).
    * ``.off`` (also ``COFF``, ``NOFF``, ``CNOFF``, ``STOFF`` headers, ``#``
      comments, counts on the header line, the edge count optional):
      vertices in file order, faces of any size (trailing face colours
      ignored); ``COFF`` vertex colours become an ``"rgb"`` field.
    * ``.stl`` binary or ASCII (keywords in any case: ``SOLID``, ``FACET
      NORMAL``, ``VERTEX``, ...; an ASCII file must end its last facet with
      ``endsolid``, so one cut between facets is refused): triangle soup
      whose exactly equal corners are merged (vertices numbered in order of
      first appearance).
Writes
    geometry only (fields are not stored): OBJ and OFF as text with 17
    significant digits (exact round trip), STL binary (float32).

Known bugs / limitations
    * STL stores float32 and no shared vertices: a round trip is exact only
      to float32 precision, and corners that differ by rounding stay apart.
    * OBJ/OFF colours are read only when every vertex line has them; values
      above 1 are taken as 0-255 and divided by 255.
    * ``4OFF``/``nOFF`` (homogeneous or n-dimensional) files are refused.
    * Binary STL attribute bytes (used by some tools for facet colours) are ignored.
"""

from __future__ import annotations

import re

import numpy as np

from ..geometry.surface import Surface
from ._common import fan_triangulate
from ._text import Tokens

_CONTINUATION = re.compile(rb"\\[ \t]*\r?\n")


def _line_ranks(tok: Tokens) -> tuple[np.ndarray, np.ndarray]:
    """Per token: its rank within its line (0 = first) and the index of the line's first token."""
    n = len(tok)
    is_first = np.ones(n, dtype=bool)
    is_first[1:] = tok.line[1:] != tok.line[:-1]
    first_idx = np.flatnonzero(is_first)
    owner = np.cumsum(is_first) - 1
    rank = np.arange(n) - first_idx[owner]
    return rank, first_idx[owner]


def _colours(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=np.float64)
    return values / 255.0 if values.size and values.max() > 1.0 else values


# ---------------------------------------------------------------------------
# OBJ
# ---------------------------------------------------------------------------


def read_obj(path: str) -> Surface:
    """Read a Wavefront OBJ mesh.

    Returns
    -------
    Surface
        vertices (#V, 3) from the ``v`` lines in file order, faces (#F, 3)
        int64, and an ``"rgb"`` field if every ``v`` line carries a colour.
    """
    with open(path, "rb") as f:
        data = f.read()
    if b"\\" in data:
        # A backslash ending a line continues it on the next: the line break
        # becomes a space (the break separated words; joining them would glue
        # "2", backslash, newline, "3" into 23, as trimesh does).
        data = _CONTINUATION.sub(b" ", data)
    tok = Tokens(data, comment=b"#")
    if len(tok) == 0:
        raise ValueError("empty file")
    rank, head = _line_ranks(tok)
    is_v = tok.equals(b"v", case_insensitive=False)
    is_f = tok.equals(b"f", case_insensitive=False)
    v_line = is_v[head] & (rank > 0)
    f_line = is_f[head] & (rank > 0)
    v_heads = np.flatnonzero(is_v & (rank == 0))
    n_v = v_heads.size
    if n_v == 0:
        raise ValueError("no 'v' lines")
    v_len = np.bincount(np.searchsorted(v_heads, np.flatnonzero(v_line), side="right") - 1, minlength=n_v)
    if np.any(v_len < 3):
        raise ValueError("a 'v' line has fewer than 3 coordinates")
    vertices = tok.select_numbers(v_line & (rank <= 3)).reshape(n_v, 3)
    fields, kinds = {}, {}
    if np.all(v_len == 6):
        fields["rgb"] = _colours(tok.select_numbers(v_line & (rank >= 4)).reshape(n_v, 3))
        kinds["rgb"] = "rgb"

    f_heads = np.flatnonzero(is_f & (rank == 0))
    faces = np.zeros((0, 3), dtype=np.int64)
    if f_heads.size:
        counts = np.bincount(
            np.searchsorted(f_heads, np.flatnonzero(f_line), side="right") - 1, minlength=f_heads.size
        )
        idx = tok.select_numbers(f_line, blank_after=b"/")
        if idx.size != counts.sum() or np.any(idx != np.round(idx)) or np.any(idx == 0):
            raise ValueError("bad vertex indices on an 'f' line")
        idx = idx.astype(np.int64)
        # A negative index counts back from the last vertex defined so far.
        v_before = np.searchsorted(v_heads, f_heads)
        rel = np.repeat(v_before, counts)
        idx = np.where(idx > 0, idx - 1, rel + idx)
        faces = fan_triangulate(counts, idx)
    return Surface(vertices, faces, fields, kinds, source=str(path))


def _format_rows(fmt: str, a: np.ndarray) -> str:
    # One %-format call for the whole array is ~10x faster than np.savetxt.
    if a.shape[0] == 0:
        return ""
    return (fmt * a.shape[0]) % tuple(a.ravel().tolist())


def write_obj(surface: Surface, path: str) -> None:
    """Write geometry as OBJ text (``v`` and 1-based ``f`` lines); fields are not stored."""
    text = _format_rows("v %.17g %.17g %.17g\n", surface.vertices)
    text += _format_rows("f %d %d %d\n", surface.faces + 1)
    with open(path, "w", encoding="ascii") as f:
        f.write("# written by meshlevel\n")
        f.write(text)


# ---------------------------------------------------------------------------
# OFF
# ---------------------------------------------------------------------------


def read_off(path: str) -> Surface:
    """Read an OFF mesh (``OFF``/``COFF``/``NOFF``/``CNOFF``/``STOFF``).

    Returns
    -------
    Surface
        vertices (#V, 3), faces (#F, 3) int64 (polygons fan-triangulated),
        an ``"rgb"`` field for COFF colours.
    """
    with open(path, "rb") as f:
        tok = Tokens(f.read(), comment=b"#")
    if len(tok) == 0:
        raise ValueError("empty file")
    key = tok.text(0)
    if not key.endswith("OFF"):
        raise ValueError("not an OFF file (first word is not OFF)")
    opts = key[:-3]
    if "4" in opts or "n" in opts:
        raise ValueError(f"{key} (homogeneous / n-dimensional) files are not supported")
    if len(tok) < 3:
        raise ValueError("missing vertex/face counts")
    # The count line holds "#V #F #E" or, as many writers leave out the edge
    # count that no reader uses, "#V #F".
    body_first = int(np.searchsorted(tok.line, tok.line[1], side="right"))
    if body_first - 1 not in (2, 3):
        raise ValueError("bad vertex/face count line (expected '#V #F' or '#V #F #E')")
    counts = tok.numbers(1, body_first - 1)
    n_v, n_f = int(counts[0]), int(counts[1])
    if n_v < 0 or n_f < 0 or counts[0] != n_v or counts[1] != n_f:
        raise ValueError("bad vertex/face counts")
    line_ids = tok.line[body_first:]
    if line_ids.size:
        starts = np.flatnonzero(np.r_[True, line_ids[1:] != line_ids[:-1]]) + body_first
    else:
        starts = np.zeros(0, dtype=np.int64)
    if starts.size < n_v + n_f:
        raise ValueError(f"expected {n_v} vertex and {n_f} face lines, found {starts.size} lines")
    line_len = np.diff(np.r_[starts, len(tok)])
    v_starts, v_len = starts[:n_v], line_len[:n_v]
    if np.any(v_len < 3):
        raise ValueError("a vertex line has fewer than 3 coordinates")
    sel = np.zeros(len(tok), dtype=bool)
    for k in range(3):
        sel[v_starts + k] = True
    vertices = tok.select_numbers(sel).reshape(n_v, 3)
    fields, kinds = {}, {}
    offset = 3 + (3 if "N" in opts else 0)
    if "C" in opts and n_v and np.all(v_len >= offset + 3):
        sel = np.zeros(len(tok), dtype=bool)
        for k in range(3):
            sel[v_starts + offset + k] = True
        fields["rgb"] = _colours(tok.select_numbers(sel).reshape(n_v, 3))
        kinds["rgb"] = "rgb"
    faces = np.zeros((0, 3), dtype=np.int64)
    if n_f:
        f_starts, f_len = starts[n_v : n_v + n_f], line_len[n_v : n_v + n_f]
        head_sel = np.zeros(len(tok), dtype=bool)
        head_sel[f_starts] = True
        corner = tok.select_numbers(head_sel)
        if np.any(corner != np.round(corner)) or np.any(corner < 0) or np.any(corner > f_len - 1):
            raise ValueError("bad face line (corner count does not match)")
        corner = corner.astype(np.int64)
        # the corner indices: ranks 1..corner of each face line
        owner = np.repeat(np.arange(n_f), corner)
        first = np.zeros(n_f, dtype=np.int64)
        np.cumsum(corner[:-1], out=first[1:])
        pick = f_starts[owner] + 1 + (np.arange(owner.size) - first[owner])
        sel = np.zeros(len(tok), dtype=bool)
        sel[pick] = True
        idx = tok.select_numbers(sel)
        if np.any(idx != np.round(idx)):
            raise ValueError("non-integer face indices")
        faces = fan_triangulate(corner, idx.astype(np.int64))
    return Surface(vertices, faces, fields, kinds, source=str(path))


def write_off(surface: Surface, path: str) -> None:
    """Write geometry as OFF text; fields are not stored."""
    text = f"OFF\n{surface.n_vertices} {surface.n_faces} 0\n"
    text += _format_rows("%.17g %.17g %.17g\n", surface.vertices)
    text += _format_rows("3 %d %d %d\n", surface.faces)
    with open(path, "w", encoding="ascii") as f:
        f.write(text)


# ---------------------------------------------------------------------------
# STL
# ---------------------------------------------------------------------------

_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("corners", "<f4", (3, 3)), ("attr", "<u2")])


def _merge_corners(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (first-appearance order) and faces of a (#F, 3, 3) triangle soup."""
    # Adding 0.0 turns -0.0 into 0.0 so that the byte keys of equal corners agree.
    pts = np.ascontiguousarray(corners.reshape(-1, 3)) + corners.dtype.type(0.0)
    keys = pts.view(np.dtype((np.void, pts.dtype.itemsize * 3))).reshape(-1)
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    new_id = np.empty_like(order)
    new_id[order] = np.arange(order.size)
    vertices = pts[first[order]].astype(np.float64)
    faces = new_id[inverse.reshape(-1)].reshape(-1, 3)
    return vertices, faces


def read_stl(path: str) -> Surface:
    """Read a binary or ASCII STL, merging identical corners into shared vertices."""
    with open(path, "rb") as f:
        data = f.read()
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0]) if len(data) >= 84 else -1
    looks_ascii = data.lstrip()[:5].lower() == b"solid" and b"facet" in data[:1000].lower()
    # Binary files may also begin with "solid", so the size decides first;
    # some exporters pad binary files, so a longer file is binary too unless it reads as text.
    if n >= 0 and (len(data) == 84 + 50 * n or (len(data) > 84 + 50 * n and not looks_ascii)):
        rec = np.frombuffer(data, dtype=_STL_RECORD, count=n, offset=84)
        vertices, faces = _merge_corners(rec["corners"])
        return Surface(vertices, faces, source=str(path))
    if not looks_ascii:
        raise ValueError("neither a binary STL (file shorter than its triangle count) nor ASCII ('solid ... facet')")
    tok = Tokens(data)
    # Keywords in any case (SOLID, FACET NORMAL, VERTEX, ... as some CAD tools write).
    at = np.flatnonzero(tok.equals(b"vertex"))
    n_facet = int(np.count_nonzero(tok.equals(b"facet")))
    n_end = int(np.count_nonzero(tok.equals(b"endfacet")))
    ends = np.flatnonzero(tok.equals(b"endsolid"))
    # A file cut between two facets still parses; its missing 'endsolid' tells.
    if ends.size == 0 or (at.size and ends[-1] < at[-1]):
        raise ValueError("the file is truncated (no 'endsolid' after the last facet)")
    if not (n_facet == n_end == at.size // 3):
        raise ValueError(f"{n_facet} 'facet' and {n_end} 'endfacet' lines for {at.size} vertices")
    sel = np.zeros(len(tok), dtype=bool)
    for k in (1, 2, 3):
        if at.size and at[-1] + k >= len(tok):
            raise ValueError("the file is truncated")
        sel[at + k] = True
    pts = tok.select_numbers(sel)
    if pts.size != 3 * at.size or at.size % 3:
        raise ValueError("vertex lines do not form triangles")
    vertices, faces = _merge_corners(pts.reshape(-1, 3, 3))
    return Surface(vertices, faces, source=str(path))


def write_stl(surface: Surface, path: str) -> None:
    """Write a binary STL (float32 corners and facet normals); fields are not stored."""
    corners = surface.vertices[surface.faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    normal = np.divide(normal, length, out=np.zeros_like(normal), where=length > 0)
    rec = np.zeros(surface.n_faces, dtype=_STL_RECORD)
    rec["normal"] = normal
    rec["corners"] = corners
    header = b"binary STL written by meshlevel".ljust(80, b" ")
    with open(path, "wb") as f:
        f.write(header)
        f.write(np.uint32(surface.n_faces).tobytes())
        f.write(rec.tobytes())
