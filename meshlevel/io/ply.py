"""PLY (Stanford polygon file) meshes with per-vertex properties, in numpy.

Reads
    ``.ply`` in ``ascii``, ``binary_little_endian`` and ``binary_big_endian``
    format.  Element ``vertex`` gives ``vertices`` (#V, 3) from x, y, z and one
    field per other property:

    * char/uchar/short/ushort/int/uint/float/double properties -> scalar
      fields (#V,) float64, named as the property;
    * in ASCII files a ``float`` property's value is the float32 nearest its
      text (the declared type; binary files and plyfile give the same);
    * ``red, green, blue`` (or ``diffuse_red, ...``) -> one field ``"rgb"``
      (#V, 3) in [0, 1] with kind ``"rgb"`` (integers are divided by 255 for
      uchar, 65535 for ushort; float colours are kept as they are);
      ``alpha`` becomes a scalar field ``"alpha"`` scaled the same way;
    * ``name_0, name_1, ..., name_{K-1}`` (K >= 2) -> one vector field
      ``name`` (#V, K) with kind ``"vector"`` (this is how we write vector
      fields);
    * other triples such as ``nx, ny, nz`` or ``vx, vy, vz`` stay separate
      scalar fields: nothing in the file says they form a vector, and a
      normal is not data to be smoothed.

    Element ``face`` (list property ``vertex_indices`` or ``vertex_index``)
    gives ``faces`` (#F, 3) int64.  Polygons of any corner count, mixed in
    any order (a quad or pentagon first, then triangles), are
    fan-triangulated from their first corner: a c-gon ``(p0 .. p_{c-1})``
    gives the c - 2 triangles ``(p0, p_j, p_{j+1})`` in order (the corpus
    test fans plyfile's polygons the same way and compares value for value).
    Other elements (edges, materials, ...) are
    skipped.  The header ends at the first line that is exactly
    ``end_header`` (a comment may contain the word).
Writes
    ``binary_little_endian``: x, y, z and scalar fields as ``double``, vector
    fields as ``double`` properties ``name_0 .. name_{K-1}``, the first rgb
    field as ``uchar red, green, blue``; faces as ``list uchar int
    vertex_indices``.  ``comment meshlevel kind NAME KIND`` lines record every
    field's name and kind (``comment meshlevel rgb NAME`` the colour's), so a
    round trip restores names and kinds.  Field names are written as
    printable ASCII (:func:`ply_name`: other bytes, spaces and ``%`` as
    ``%XX`` of their UTF-8), which plyfile and meshio read; our reader
    decodes them in files that carry the ``written by meshlevel`` comment.

Known bugs / limitations
    * Colours are stored with 8 bits: an rgb field comes back rounded to
      multiples of 1/255 (and clipped to [0, 1]).
    * A field named like a coordinate (``x``) or colour channel (``red``)
      cannot be written (DataError).
    * Fan triangulation is exact only for convex (or star-shaped from the
      first corner) polygons.
    * List properties on vertices are skipped.  Records of different sizes
      (mixed polygons) are located by pointer doubling in windows of
      ``_WINDOW`` candidate positions: about log2(_WINDOW) vectorized passes
      over the element's bytes, with working memory bounded by the window
      and the output; all-triangle or all-quad files take the direct strided
      path (:func:`read_layout` tells which path a file takes).

PLY is parsed here rather than through meshio or plyfile (slower to import
and to read large binary files); tests/test_corpus.py checks this reader
against plyfile value for value.
"""

from __future__ import annotations

import math
import re

import numpy as np

from ..errors import DataError
from ..geometry.surface import Surface
from ._common import as_field, fan_triangulate
from ._text import parse_numbers

_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_COLOUR_NAMES = (("red", "green", "blue"), ("diffuse_red", "diffuse_green", "diffuse_blue"))
_ALPHA_NAMES = ("alpha", "diffuse_alpha")
_FACE_LISTS = ("vertex_indices", "vertex_index")
_END_HEADER = re.compile(rb"(?:\A|\n)(end_header)[ \t\r]*(?:\n|\Z)")
#: Candidate record starts examined per pointer-doubling window (bounds the
#: working memory of a variable-size element to a few MB, whatever its size).
_WINDOW = 1 << 16


class _Prop:
    def __init__(self, name: str, dtype: np.dtype, count_dtype: np.dtype | None = None):
        self.name = name
        self.dtype = dtype
        self.count_dtype = count_dtype  # None for a scalar property

    @property
    def is_list(self) -> bool:
        return self.count_dtype is not None


class _Element:
    def __init__(self, name: str, count: int):
        self.name = name
        self.count = count
        self.props: list[_Prop] = []


# ---------------------------------------------------------------------------
# header
# ---------------------------------------------------------------------------


def _parse_header(data: bytes) -> tuple[str, list[_Element], list[str], int]:
    if not data.startswith(b"ply"):
        raise ValueError("not a PLY file (no 'ply' magic line)")
    # The header ends at the first line that is exactly "end_header" (a
    # comment may contain the word); the body starts after its newline.
    m = _END_HEADER.search(data)
    if m is None:
        raise ValueError("no 'end_header' line")
    end = m.start(1)
    body_start = m.end()
    try:
        lines = data[:end].decode("utf-8").splitlines()
    except UnicodeDecodeError:
        lines = data[:end].decode("latin-1").splitlines()
    fmt = None
    elements: list[_Element] = []
    comments: list[str] = []
    for raw in lines[1:]:
        words = raw.split()
        if not words:
            continue
        key = words[0]
        if key == "format":
            if len(words) < 2 or words[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise ValueError(f"unknown PLY format line '{raw.strip()}'")
            fmt = words[1]
        elif key == "comment":
            comments.append(raw.strip()[len("comment") :].strip())
        elif key == "obj_info":
            continue
        elif key == "element":
            if len(words) != 3:
                raise ValueError(f"bad element line '{raw.strip()}'")
            count = int(words[2])
            if count < 0:
                raise ValueError(f"negative element count in '{raw.strip()}'")
            elements.append(_Element(words[1], count))
        elif key == "property":
            if not elements:
                raise ValueError("property before any element")
            if len(words) == 5 and words[1] == "list":
                if words[2] not in _TYPES or words[3] not in _TYPES:
                    raise ValueError(f"unknown type in '{raw.strip()}'")
                elements[-1].props.append(
                    _Prop(words[4], np.dtype(_TYPES[words[3]]), np.dtype(_TYPES[words[2]]))
                )
            elif len(words) == 3 and words[1] in _TYPES:
                elements[-1].props.append(_Prop(words[2], np.dtype(_TYPES[words[1]])))
            else:
                raise ValueError(f"bad property line '{raw.strip()}'")
        else:
            raise ValueError(f"unknown header line '{raw.strip()}'")
    if fmt is None:
        raise ValueError("no 'format' line")
    return fmt, elements, comments, body_start


# ---------------------------------------------------------------------------
# bodies: positions are byte offsets (binary) or token indices (ascii)
# ---------------------------------------------------------------------------


class _BinaryBody:
    def __init__(self, data: bytes, start: int, byteorder: str):
        self.data = data
        self.buf = np.frombuffer(data, dtype=np.uint8)
        self.length = len(data)
        self.start = start
        self.order = byteorder

    def size(self, dt: np.dtype) -> int:
        return dt.itemsize

    def dtype(self, dt: np.dtype) -> np.dtype:
        return dt.newbyteorder(self.order)

    def gather(self, offsets: np.ndarray, dt: np.dtype) -> np.ndarray:
        """Values of type dt at arbitrary byte offsets (clipped into the buffer).

        Built one byte plane at a time, so the temporaries are one offset
        array and the result, not an (n, itemsize) index table.
        """
        k = dt.itemsize
        offsets = np.clip(offsets, 0, max(self.length - k, 0))
        raw = np.empty((offsets.size, k), dtype=np.uint8)
        for b in range(k):
            raw[:, b] = self.buf[offsets + b] if self.length else 0
        return raw.view(self.dtype(dt)).reshape(-1)

    def ranges(self, lo: np.ndarray, hi: np.ndarray, dt: np.dtype) -> np.ndarray:
        """Values of type dt in the disjoint byte ranges [lo, hi), concatenated in order."""
        return _take_ranges(self.buf, lo, hi).view(self.dtype(dt))

    def strided(self, offset: int, n: int, stride: int, dt: np.dtype, count: int = 1) -> np.ndarray:
        """(n, count) values of type dt starting at offset, one row every stride bytes."""
        if n == 0:
            return np.zeros((0, count), dtype=self.dtype(dt))
        if not self.fits(offset, n, stride, count * dt.itemsize):
            raise ValueError("the file is truncated")
        return np.ndarray(
            (n, count), dtype=self.dtype(dt), buffer=self.data, offset=offset, strides=(stride, dt.itemsize)
        )

    def fits(self, offset: int, n: int, stride: int, width: int) -> bool:
        """Whether n rows of ``width`` units, ``stride`` apart from ``offset``, lie in the body."""
        return offset + (n - 1) * stride + width <= self.length


class _AsciiBody:
    def __init__(self, data: bytes, start: int):
        self.values = parse_numbers(data[start:])
        self.length = self.values.size
        self.start = 0

    def size(self, dt: np.dtype) -> int:
        return 1

    @staticmethod
    def typed(values: np.ndarray, dt: np.dtype) -> np.ndarray:
        """A ``float`` property's text as the float32 nearest it (its declared type, as plyfile reads it)."""
        return values.astype(np.float32) if dt == np.float32 else values

    def gather(self, offsets: np.ndarray, dt: np.dtype) -> np.ndarray:
        if self.length == 0:
            return np.zeros(offsets.shape)
        return self.typed(self.values[np.clip(offsets, 0, self.length - 1)], dt)

    def ranges(self, lo: np.ndarray, hi: np.ndarray, dt: np.dtype) -> np.ndarray:
        return self.typed(_take_ranges(self.values, lo, hi), dt)

    def strided(self, offset: int, n: int, stride: int, dt: np.dtype, count: int = 1) -> np.ndarray:
        if n and not self.fits(offset, n, stride, count):
            raise ValueError("the file is truncated (fewer numbers than the header announces)")
        idx = offset + np.arange(n)[:, None] * stride + np.arange(count)
        return self.typed(self.values[idx].reshape(n, count), dt)

    def fits(self, offset: int, n: int, stride: int, width: int) -> bool:
        return offset + (n - 1) * stride + width <= self.length


def _take_ranges(a: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``a[lo[0]:hi[0]], a[lo[1]:hi[1]], ...`` concatenated; the ranges are disjoint and ascending.

    A mask over the span the ranges cover (one byte per entry) replaces a
    per-item index array, so the temporaries stay at about the span's size.
    """
    if lo.size == 0:
        return a[:0]
    first, last = int(lo[0]), int(hi[-1])
    if last > a.size:
        raise ValueError("the file is truncated")
    diff = np.zeros(last - first + 1, dtype=np.int8)
    # lo and hi are each free of repeats, so plain fancy-index updates are
    # exact; an empty range (lo == hi) cancels out.
    diff[lo - first] += 1
    diff[hi - first] -= 1
    inside = np.cumsum(diff[:-1], dtype=np.int8).view(bool)
    return a[first:last][inside]


def _walk(body, props: list[_Prop], starts: np.ndarray):
    """Read every property of records beginning at ``starts``; return values and record ends."""
    off = starts.astype(np.int64, copy=True)
    out = {}
    for p in props:
        if p.is_list:
            cnt = body.gather(off, p.count_dtype).astype(np.int64)
            off = off + body.size(p.count_dtype)
            out[p.name] = (off.copy(), np.maximum(cnt, 0))
            off = off + np.maximum(cnt, 0) * body.size(p.dtype)
        else:
            out[p.name] = body.gather(off, p.dtype)
            off = off + body.size(p.dtype)
    return out, off


def _chain(body, props: list[_Prop], start: int, n: int) -> np.ndarray:
    """Start positions of n variable-size records.

    Every record's end depends on all records before it.  Within a window of
    ``_WINDOW`` candidate positions, the record that would start at each
    position is measured at once and the chain from the window's first
    (known) start is followed by pointer doubling (log2(_WINDOW) vectorized
    passes); the window's last record end is the next window's start.  The
    windows keep the working memory bounded and proportional to the output
    (one Python pass per window, not per record).
    """
    found: list[np.ndarray] = []
    total = 0
    s = start
    passes = max(1, math.ceil(math.log2(_WINDOW + 1)))
    while total < n:
        if s >= body.length:
            raise ValueError("the file is truncated")
        w = min(_WINDOW, body.length - s)
        _, nxt = _walk(body, props, np.arange(s, s + w, dtype=np.int64))
        # Index w is a sink: records that end beyond the window go there.
        jump = np.empty(w + 1, dtype=np.int64)
        np.minimum(nxt - s, w, out=jump[:w])
        jump[w] = w
        reach = np.zeros(w + 1, dtype=bool)
        reach[0] = True
        for _ in range(passes):
            reach[jump[reach]] = True
            jump = jump[jump]
        starts = np.flatnonzero(reach[:w])[: n - total] + s
        found.append(starts)
        total += starts.size
        s = int(nxt[starts[-1] - s])
    return np.concatenate(found)


def _read_element(body, el: _Element, pos: int):
    """Values of element ``el`` starting at ``pos``: scalars (#n,), lists (counts, flat)."""
    n = el.count
    if n == 0:
        empty = {p.name: (np.zeros(0, np.int64), np.zeros(0)) if p.is_list else np.zeros(0) for p in el.props}
        return empty, pos, "strided"
    first, end0 = _walk(body, el.props, np.array([pos]))
    stride = int(end0[0]) - pos
    # Try the common case first: every record as long as the first one.  If
    # the first record is the largest (a quad before triangles), n records of
    # its length do not fit in the file: that is a variable-size element, not
    # a truncated file, and the walk below decides.
    out = {}
    uniform = body.fits(pos, n, stride, stride)
    if not uniform and not any(p.is_list for p in el.props):
        raise ValueError("the file is truncated")  # fixed-size records that do not fit
    off = pos
    for p in el.props if uniform else ():
        if p.is_list:
            cnt = body.strided(off, n, stride, p.count_dtype)[:, 0]
            c0 = int(first[p.name][1][0])
            if np.any(cnt != cnt[0]):
                uniform = False
                break
            off += body.size(p.count_dtype)
            items = body.strided(off, n, stride, p.dtype, c0) if c0 else np.zeros((n, 0))
            out[p.name] = (np.full(n, c0, dtype=np.int64), items.reshape(-1))
            off += c0 * body.size(p.dtype)
        else:
            out[p.name] = body.strided(off, n, stride, p.dtype)[:, 0]
            off += body.size(p.dtype)
    if uniform:
        return out, pos + n * stride, "strided"
    return (*_read_variable(body, el, pos), "variable")


def _read_variable(body, el: _Element, pos: int):
    """Values of an element whose records differ in size (polygons of mixed corner counts)."""
    n = el.count
    starts = _chain(body, el.props, pos, n)
    vals, ends = _walk(body, el.props, starts)
    if ends[-1] > body.length:
        raise ValueError("the file is truncated")
    out = {}
    for p in el.props:
        if p.is_list:
            item_off, cnt = vals[p.name]
            out[p.name] = (cnt, body.ranges(item_off, item_off + cnt * body.size(p.dtype), p.dtype))
        else:
            out[p.name] = vals[p.name]
    return out, int(ends[-1])


# ---------------------------------------------------------------------------
# vertex properties -> fields
# ---------------------------------------------------------------------------


def _parse_comments(comments: list[str]) -> tuple[dict[str, str], str | None]:
    """Field kinds and the colour's name from our ``comment meshlevel ...`` lines."""
    kinds: dict[str, str] = {}
    rgb_name = None
    decode = _field_name if _WRITER_MARK in comments else str
    for c in comments:
        words = c.split()
        if len(words) >= 4 and words[0] == "meshlevel" and words[1] == "kind":
            kinds[decode(words[2])] = words[3]
        elif len(words) >= 3 and words[0] == "meshlevel" and words[1] == "rgb":
            rgb_name = decode(words[2])
    return kinds, rgb_name


def _colour_scale(dt: np.dtype) -> float:
    if dt.kind in "ui":
        return float(np.iinfo(dt).max)
    return 1.0


def _vertex_fields(el: _Element, cols: dict, comments: list[str]):
    declared, rgb_name = _parse_comments(comments)
    scalars = [p for p in el.props if not p.is_list and p.name not in ("x", "y", "z")]
    names = [p.name for p in scalars]
    dtypes = {p.name: p.dtype for p in scalars}
    fields: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    used: set[str] = set()

    for triple in _COLOUR_NAMES:
        if all(t in dtypes for t in triple):
            scale = _colour_scale(dtypes[triple[0]])
            name = rgb_name or "rgb"
            fields[name] = np.stack([as_field(cols[t]) for t in triple], axis=1) / scale
            kinds[name] = "rgb"
            used.update(triple)
            for a in _ALPHA_NAMES:
                if a in dtypes and dtypes[a].kind in "ui":
                    fields["alpha"] = as_field(cols[a]) / _colour_scale(dtypes[a])
                    kinds["alpha"] = "scalar"
                    used.add(a)
            break

    # name_0 .. name_{K-1} written by us (or anyone) -> one vector field
    groups: dict[str, int] = {}
    for nm in names:
        head, sep, tail = nm.rpartition("_")
        if sep and head and tail.isdigit() and str(int(tail)) == tail:
            groups[head] = max(groups.get(head, -1), int(tail))
    vector_of: dict[str, str] = {}
    for head, top in groups.items():
        if top < 1 or top >= len(names):  # name_0 .. name_top cannot all be properties of this element
            continue
        members = [f"{head}_{i}" for i in range(top + 1)]
        if not all(m in dtypes and m not in used for m in members):
            continue
        if declared and head not in declared and all(m in declared for m in members):
            continue  # the writer said these are separate scalars
        if head in dtypes:
            continue
        for m in members:
            vector_of[m] = head

    for nm in names:
        if nm in used:
            continue
        if nm in vector_of:
            head = vector_of[nm]
            if head not in fields:
                members = [f"{head}_{i}" for i in range(groups[head] + 1)]
                fields[head] = np.stack([as_field(cols[m]) for m in members], axis=1)
                kinds[head] = "vector"
            continue
        fields[nm] = as_field(cols[nm])
    for nm, kind in declared.items():
        if nm in fields and kind in ("scalar", "vector", "rgb"):
            kinds[nm] = kind
    # Keep the file's property order (the colour triple was collected first).
    rank = {nm: i for i, nm in enumerate(names)}
    first_prop = {nm: rank.get(nm, rank.get(f"{nm}_0", 0)) for nm in fields}
    for nm, kind in kinds.items():
        if kind == "rgb":
            first_prop[nm] = min(rank[t] for t in names if t in used) if used else 0
    fields = {nm: fields[nm] for nm in sorted(fields, key=lambda k: first_prop[k])}
    return fields, kinds


def _read_body(path: str):
    """Header and all element values of a PLY file, and how each element was read."""
    with open(path, "rb") as f:
        data = f.read()
    fmt, elements, comments, body_start = _parse_header(data)
    if fmt == "ascii":
        body = _AsciiBody(data, body_start)
        pos = 0
    else:
        body = _BinaryBody(data, body_start, "<" if fmt == "binary_little_endian" else ">")
        pos = body_start
    vertex_el = next((e for e in elements if e.name == "vertex"), None)
    if vertex_el is None:
        raise ValueError("no 'vertex' element")
    for c in ("x", "y", "z"):
        if c not in [p.name for p in vertex_el.props if not p.is_list]:
            raise ValueError(f"vertex element has no '{c}' property")
    cols_of: dict[str, dict] = {}
    layout: dict[str, str] = {}
    for el in elements:
        cols, pos, how = _read_element(body, el, pos)
        cols_of.setdefault(el.name, cols)
        layout.setdefault(el.name, how)
    if fmt == "ascii" and pos != body.length:
        raise ValueError(f"{body.length - pos} numbers more than the header announces")
    return fmt, elements, comments, cols_of, layout


def read_layout(path: str) -> dict[str, str]:
    """How each element of a PLY file is read: ``"strided"`` or ``"variable"``.

    ``"strided"``: every record has the size of the first one and the values
    are read as strided views of the file (the fast path: all-triangle or
    all-quad faces, any vertex element); ``"variable"``: records differ in
    size (mixed polygons) and are located by windowed pointer doubling.

    Parameters
    ----------
    path : str
        A ``.ply`` file.

    Returns
    -------
    dict
        Element name -> ``"strided"`` or ``"variable"``, in file order.

    Examples
    --------
    >>> read_layout("mesh.ply")  # doctest: +SKIP
    {'vertex': 'strided', 'face': 'strided'}
    """
    return _read_body(path)[4]


def read_ply(path: str) -> Surface:
    """Read a PLY mesh (ascii or binary) with all vertex properties as fields.

    Parameters
    ----------
    path : str
        The ``.ply`` file.

    Returns
    -------
    Surface
        vertices (#V, 3) float64, faces (#F, 3) int64, fields as described in
        the module docstring.

    Raises
    ------
    ValueError
        For malformed or truncated files (the caller makes it a DataError).
    """
    _, elements, comments, cols_of, _ = _read_body(path)
    vertex_el = next(e for e in elements if e.name == "vertex")
    vc = cols_of["vertex"]
    vertices = np.stack([np.asarray(vc[c], dtype=np.float64) for c in ("x", "y", "z")], axis=1)
    faces = np.zeros((0, 3), dtype=np.int64)
    face_el = next((e for e in elements if e.name == "face"), None)
    if face_el is not None and face_el.count:
        lst = next((p.name for p in face_el.props if p.is_list and p.name in _FACE_LISTS), None)
        if lst is None:
            lst = next((p.name for p in face_el.props if p.is_list), None)
        if lst is None:
            raise ValueError("face element has no vertex index list")
        counts, flat = cols_of["face"][lst]
        if flat.dtype.kind == "f" and np.any(flat != np.round(flat)):
            raise ValueError("non-integer face indices")
        faces = fan_triangulate(counts, flat)
    if _WRITER_MARK in comments:
        # our own file: property names and the names in our comments are %-encoded (see ply_name)
        for p in vertex_el.props:
            if p.name not in ("x", "y", "z"):
                vc[_field_name(p.name)] = vc.pop(p.name)
                p.name = _field_name(p.name)
    fields, kinds = _vertex_fields(vertex_el, vc, comments)
    return Surface(vertices, faces, fields, kinds, source=str(path))


# ---------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------

_RESERVED = {"x", "y", "z", "red", "green", "blue"}
#: Printable ASCII but ``%``: what a PLY property name may hold unchanged.
_NAME_SAFE = "".join(chr(c) for c in range(0x21, 0x7F) if chr(c) != "%")
_WRITER_MARK = "written by meshlevel"


def ply_name(name: str) -> str:
    """A field name as a PLY property name: printable ASCII, reversible.

    PLY headers are ASCII and split on whitespace, so every UTF-8 byte of the
    name outside ``!``..``~`` (spaces, accents, ...) and ``%`` itself is
    written as ``%XX`` (as URLs and VTK legacy names do): ``"Dicke (µm)"``
    becomes ``"Dicke%20(%C2%B5m)"``.  :func:`read_ply` decodes the names of
    files that carry our ``written by meshlevel`` comment; other readers
    (plyfile, meshio) show the encoded name.  An empty name is written as
    ``field``.

    Examples
    --------
    >>> ply_name("cortical thickness")
    'cortical%20thickness'
    """
    from urllib.parse import quote

    return quote(name, safe=_NAME_SAFE, encoding="utf-8", errors="strict") or "field"


def _field_name(prop: str) -> str:
    """The field name of a property name written by :func:`ply_name`."""
    from urllib.parse import unquote

    return unquote(prop, encoding="utf-8", errors="strict") if "%" in prop else prop


def write_ply(surface: Surface, path: str) -> None:
    """Write a binary little-endian PLY (see the module docstring for the layout).

    Parameters
    ----------
    surface : Surface
        Mesh and fields to store.
    path : str
        Destination file (the caller passes the temporary path of
        :func:`atomic_output`).
    """
    n = surface.n_vertices
    columns: list[tuple[str, str, np.ndarray]] = [
        ("x", "f8", surface.vertices[:, 0]),
        ("y", "f8", surface.vertices[:, 1]),
        ("z", "f8", surface.vertices[:, 2]),
    ]
    comments = [_WRITER_MARK]
    colour = None
    names = list(surface.fields)
    # Prefer a field literally named rgb for the one red/green/blue slot.
    rgb_fields = [nm for nm in names if surface.kind(nm) == "rgb" and np.ndim(surface.fields[nm]) == 2
                  and surface.fields[nm].shape[1] == 3]
    if rgb_fields:
        colour = "rgb" if "rgb" in rgb_fields else rgb_fields[0]
    taken = {"x", "y", "z"}
    for nm in names:
        values = as_field(surface.fields[nm])
        kind = surface.kind(nm)
        safe = ply_name(nm)
        if nm == colour:
            continue
        if safe in _RESERVED:
            raise DataError(f"cannot write field '{nm}' to PLY: the name is taken by a vertex property")
        comments.append(f"meshlevel kind {safe} {kind}")
        if values.ndim == 1:
            props = [(safe, values)]
        else:
            props = [(f"{safe}_{i}", values[:, i]) for i in range(values.shape[1])]
        for pname, col in props:
            if pname in taken:
                raise DataError(f"cannot write field '{nm}' to PLY: property '{pname}' is used twice")
            taken.add(pname)
            columns.append((pname, "f8", col))
    if colour is not None:
        safe = ply_name(colour)
        comments.append(f"meshlevel kind {safe} rgb")
        if safe != "rgb":
            comments.append(f"meshlevel rgb {safe}")
        c = np.clip(np.rint(np.asarray(surface.fields[colour], dtype=np.float64) * 255.0), 0, 255)
        c = np.nan_to_num(c, nan=0.0).astype(np.uint8)
        for i, ch in enumerate(("red", "green", "blue")):
            columns.append((ch, "u1", c[:, i]))

    ptype = {"f8": "double", "u1": "uchar"}
    header = ["ply", "format binary_little_endian 1.0"]
    header += [f"comment {c}" for c in comments]
    header.append(f"element vertex {n}")
    header += [f"property {ptype[t]} {nm}" for nm, t, _ in columns]
    header.append(f"element face {surface.n_faces}")
    header.append("property list uchar int vertex_indices")
    header.append("end_header")
    vdt = np.dtype([(nm, "<" + t) for nm, t, _ in columns])
    vrec = np.empty(n, dtype=vdt)
    for nm, _, col in columns:
        vrec[nm] = col
    if n >= 2**31:
        raise DataError("PLY int face indices cannot address more than 2**31 vertices")
    frec = np.empty(surface.n_faces, dtype=[("n", "u1"), ("v", "<i4", (3,))])
    frec["n"] = 3
    frec["v"] = surface.faces
    with open(path, "wb") as f:
        f.write(("\n".join(header) + "\n").encode("ascii"))
        f.write(vrec.tobytes())
        f.write(frec.tobytes())
