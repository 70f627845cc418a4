"""VTK legacy ``.vtk`` surfaces with POINT_DATA, in numpy.

meshio (5.3.5) was tried first and is not used because it cannot read what
people bring: it refuses ``DATASET POLYDATA`` (the thesis's format and what
VTK/ParaView write for surfaces), discards ``COLOR_SCALARS`` (and in ASCII
files reads them as binary, so the following sections fail to parse),
rejects ``SCALARS`` with more than 4 components, and calls ``sys.exit(1)``
on a file it cannot read.  Its writer only produces UNSTRUCTURED_GRID.  So
both directions are implemented here.

Reads
    ASCII and BINARY (big-endian) legacy files, versions 2.0 - 5.1:
    ``DATASET POLYDATA`` (POLYGONS fan-triangulated, TRIANGLE_STRIPS split;
    VERTICES and LINES skipped) and ``DATASET UNSTRUCTURED_GRID`` (triangle,
    quad and polygon cells; vertex and line cells skipped).  Version 5.1
    ``OFFSETS``/``CONNECTIVITY`` cell blocks are understood.  POINT_DATA
    attributes become fields (#V,) or (#V, K) float64:

    * ``SCALARS name type [numComp]`` (any numComp) -> scalar (1) or vector;
    * ``VECTORS``, ``NORMALS``, ``TEXTURE_COORDINATES``, ``TENSORS`` -> vector;
    * ``COLOR_SCALARS name n`` -> kind ``"rgb"`` for n = 3 (n = 4: rgb plus a
      scalar ``name_alpha``; n = 1: scalar); values in [0, 1] (binary bytes
      are divided by 255);
    * ``FIELD`` arrays with one tuple per point -> scalar or vector.

    CELL_DATA, lookup tables, METADATA blocks and dataset-level FIELD data
    are read past and dropped.  Names are un-escaped (``%20`` -> space).
    ASCII values of a ``float`` array are rounded to float32, the declared
    type (as VTK reads them), so ASCII and BINARY files agree.
Writes
    BINARY ``DATASET POLYDATA`` (version 3.0 header): POINTS double,
    POLYGONS, and POINT_DATA with ``SCALARS name double 1`` for scalar
    fields, ``VECTORS name double`` for 3-channel vector fields, ``SCALARS
    name double K`` for other vector fields with K <= 4, FIELD arrays for
    K > 4, and ``COLOR_SCALARS name 3`` for rgb fields, so every field comes
    back with its name and kind.

Known bugs / limitations
    * Binary COLOR_SCALARS hold bytes: rgb fields come back rounded to
      multiples of 1/255 and clipped to [0, 1].
    * A scalar-kind field with several channels comes back as a vector.
    * ``bit`` and ``string`` arrays (anywhere in the file) and
      STRUCTURED_*/RECTILINEAR_GRID datasets are refused with a DataError.
"""

from __future__ import annotations

import re
import urllib.parse

import numpy as np

from ..geometry.surface import Surface
from ._common import as_field, fan_triangulate, split_counted, strips_to_triangles
from ._text import Tokens

_TYPES = {
    "unsigned_char": "u1",
    "char": "i1",
    "unsigned_short": "u2",
    "short": "i2",
    "unsigned_int": "u4",
    "int": "i4",
    "unsigned_long": "u8",
    "long": "i8",
    "float": "f4",
    "double": "f8",
    "vtkidtype": "i4",
    "vtktypeint8": "i1",
    "vtktypeuint8": "u1",
    "vtktypeint16": "i2",
    "vtktypeuint16": "u2",
    "vtktypeint32": "i4",
    "vtktypeuint32": "u4",
    "vtktypeint64": "i8",
    "vtktypeuint64": "u8",
    "vtktypefloat32": "f4",
    "vtktypefloat64": "f8",
}
# VTK cell type ids that are surface cells
_TRIANGLE, _STRIP, _POLYGON, _QUAD = 5, 6, 7, 9
_LOWER_DIM = {1, 2, 3, 4}  # vertex, poly-vertex, line, poly-line


def _dtype(name: str) -> np.dtype:
    key = name.lower()
    if key == "bit":
        raise ValueError("'bit' arrays are not supported")
    if key not in _TYPES:
        raise ValueError(f"unknown data type '{name}'")
    return np.dtype(_TYPES[key])


class _Cursor:
    """Reads keyword lines and number blocks from an ASCII or BINARY legacy file."""

    def __init__(self, data: bytes, start: int, ascii: bool):
        self.data = data
        self.ascii = ascii
        if ascii:
            self.tok = Tokens(data[start:])
            self.ti = 0
        else:
            self.pos = start

    def _byte_pos(self) -> int:
        if self.ascii:
            return int(self.tok.start[self.ti]) if self.ti < len(self.tok) else len(self.tok.buf)
        return self.pos

    def line(self) -> list[str] | None:
        """The next non-empty line as words, or None at the end of the file."""
        if self.ascii:
            if self.ti >= len(self.tok):
                return None
            words, self.ti = self.tok.line_texts(self.ti)
            return words
        while self.pos < len(self.data):
            nl = self.data.find(b"\n", self.pos)
            if nl < 0:
                nl = len(self.data)
            raw = self.data[self.pos : nl]
            self.pos = nl + 1
            if raw.strip():
                return raw.decode("latin-1").split()
        return None

    def peek(self) -> str | None:
        """The first word of the next non-empty line without consuming it."""
        if self.ascii:
            return self.tok.text(self.ti) if self.ti < len(self.tok) else None
        save = self.pos
        words = self.line()
        self.pos = save
        return words[0] if words else None

    def numbers(self, n: int, dt: np.dtype) -> np.ndarray:
        if self.ascii:
            out = self.tok.numbers(self.ti, n)
            self.ti += n
            # A value declared float is the float32 nearest the text, as VTK and binary files hold it.
            return out.astype(np.float32) if dt == np.float32 else out
        be = dt.newbyteorder(">")
        nbytes = n * be.itemsize
        if self.pos + nbytes > len(self.data):
            raise ValueError("the file is truncated")
        out = np.frombuffer(self.data, dtype=be, count=n, offset=self.pos)
        self.pos += nbytes
        return out

    def colours(self, n: int) -> np.ndarray:
        """COLOR_SCALARS / LOOKUP_TABLE values in [0, 1] (ASCII floats, binary bytes)."""
        if self.ascii:
            return self.numbers(n, np.dtype("f8"))
        return self.numbers(n, np.dtype("u1")) / 255.0

    def skip_metadata(self) -> None:
        """Skip a METADATA block, which ends at the first empty line."""
        at = self._byte_pos()
        buf = self.tok.buf.tobytes() if self.ascii else self.data
        m = re.compile(rb"\n[ \t\r]*\n").search(buf, at)
        end = m.end() if m else len(buf)
        if self.ascii:
            self.ti = int(np.searchsorted(self.tok.start, end))
        else:
            self.pos = end


def _name(word: str) -> str:
    return urllib.parse.unquote(word)


def _read_cells(cur: _Cursor, words: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(counts, flat) of a POLYGONS/CELLS-like block, legacy or 5.1 layout."""
    n, size = int(words[1]), int(words[2])
    if cur.peek() == "OFFSETS":
        off_words = cur.line()
        offsets = cur.numbers(n, _dtype(off_words[1])).astype(np.int64)
        conn_words = cur.line()
        if not conn_words or conn_words[0] != "CONNECTIVITY":
            raise ValueError("OFFSETS without CONNECTIVITY")
        flat = cur.numbers(size, _dtype(conn_words[1])).astype(np.int64)
        if offsets.size == 0:
            return np.zeros(0, np.int64), flat
        if offsets[0] != 0 or offsets[-1] != flat.size or np.any(np.diff(offsets) < 0):
            raise ValueError("inconsistent OFFSETS")
        return np.diff(offsets), flat
    flat = cur.numbers(size, np.dtype("i4")).astype(np.int64)
    return split_counted(flat, n)


def _attribute(cur: _Cursor, words: list[str], n: int) -> list[tuple[str, np.ndarray, str]]:
    """Read one POINT_DATA/CELL_DATA attribute; return (name, values, kind) items."""
    key = words[0].upper()
    if key == "SCALARS":
        name, dt = _name(words[1]), _dtype(words[2])
        k = int(words[3]) if len(words) > 3 else 1
        if cur.peek() is not None and cur.peek().upper() == "LOOKUP_TABLE":
            cur.line()
        vals = cur.numbers(n * k, dt).astype(np.float64).reshape(n, k)
        return [(name, vals, "scalar" if k == 1 else "vector")]
    if key == "COLOR_SCALARS":
        name, k = _name(words[1]), int(words[2])
        vals = cur.colours(n * k).reshape(n, k)
        if k == 3:
            return [(name, vals, "rgb")]
        if k == 4:
            return [(name, vals[:, :3], "rgb"), (name + "_alpha", vals[:, 3], "scalar")]
        return [(name, vals, "scalar" if k == 1 else "vector")]
    if key == "LOOKUP_TABLE":
        cur.colours(4 * int(words[2]))
        return []
    if key in ("VECTORS", "NORMALS"):
        vals = cur.numbers(3 * n, _dtype(words[2])).astype(np.float64).reshape(n, 3)
        return [(_name(words[1]), vals, "vector")]
    if key == "TEXTURE_COORDINATES":
        k = int(words[2])
        vals = cur.numbers(k * n, _dtype(words[3])).astype(np.float64).reshape(n, k)
        return [(_name(words[1]), vals, "vector")]
    if key in ("TENSORS", "TENSORS6"):
        k = 9 if key == "TENSORS" else 6
        vals = cur.numbers(k * n, _dtype(words[2])).astype(np.float64).reshape(n, k)
        return [(_name(words[1]), vals, "vector")]
    if key == "FIELD":
        out = []
        for _ in range(int(words[2])):
            aw = cur.line()
            while aw and aw[0].upper() == "METADATA":
                cur.skip_metadata()
                aw = cur.line()
            if not aw or len(aw) < 4:
                raise ValueError("bad FIELD array line")
            k, m = int(aw[1]), int(aw[2])
            vals = cur.numbers(k * m, _dtype(aw[3])).astype(np.float64).reshape(m, k)
            if m == n:
                out.append((_name(aw[0]), vals, "scalar" if k == 1 else "vector"))
        return out
    raise ValueError(f"unknown section '{words[0]}'")


def read_vtk(path: str) -> Surface:
    """Read a legacy VTK surface with its POINT_DATA as fields.

    Parameters
    ----------
    path : str
        The ``.vtk`` file (ASCII or BINARY, POLYDATA or UNSTRUCTURED_GRID).

    Returns
    -------
    Surface
        vertices (#V, 3) float64, faces (#F, 3) int64, fields and kinds as
        described in the module docstring.

    Raises
    ------
    ValueError
        For malformed, truncated or unsupported files (the caller makes it a
        DataError).
    """
    with open(path, "rb") as f:
        data = f.read()
    head = []
    pos = 0
    for _ in range(3):
        nl = data.find(b"\n", pos)
        if nl < 0:
            raise ValueError("file ends in the header")
        head.append(data[pos:nl].decode("latin-1").strip())
        pos = nl + 1
    if not head[0].lower().startswith("# vtk datafile"):
        raise ValueError("not a VTK legacy file (no '# vtk DataFile' line)")
    mode = head[2].upper()
    if mode not in ("ASCII", "BINARY"):
        raise ValueError(f"third line must be ASCII or BINARY, not '{head[2][:20]}'")
    cur = _Cursor(data, pos, mode == "ASCII")

    dataset = None
    points = None
    polys: list[np.ndarray] = []
    cells = None
    cell_types = None
    section = None  # "POINT_DATA" / "CELL_DATA" / None
    n_items = 0
    fields: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    while True:
        words = cur.line()
        if words is None:
            break
        key = words[0].upper()
        if key == "DATASET":
            dataset = words[1].upper()
            if dataset not in ("POLYDATA", "UNSTRUCTURED_GRID"):
                raise ValueError(f"DATASET {dataset} is not a surface (need POLYDATA or UNSTRUCTURED_GRID)")
        elif key == "POINTS":
            n = int(words[1])
            points = cur.numbers(3 * n, _dtype(words[2])).astype(np.float64).reshape(n, 3)
        elif key in ("POLYGONS", "TRIANGLE_STRIPS", "VERTICES", "LINES"):
            counts, flat = _read_cells(cur, words)
            if key == "POLYGONS":
                polys.append(fan_triangulate(counts, flat))
            elif key == "TRIANGLE_STRIPS":
                polys.append(strips_to_triangles(counts, flat))
        elif key == "CELLS":
            cells = _read_cells(cur, words)
        elif key == "CELL_TYPES":
            cell_types = cur.numbers(int(words[1]), np.dtype("i4")).astype(np.int64)
        elif key in ("POINT_DATA", "CELL_DATA"):
            section, n_items = key, int(words[1])
        elif key == "METADATA":
            cur.skip_metadata()
        elif key == "FIELD" and section is None:
            _attribute(cur, words, -1)  # dataset-level field data: read past it
        elif key in (
            "SCALARS", "COLOR_SCALARS", "LOOKUP_TABLE", "VECTORS", "NORMALS",
            "TEXTURE_COORDINATES", "TENSORS", "TENSORS6", "FIELD",
        ):
            if section is None:
                raise ValueError(f"{key} outside POINT_DATA/CELL_DATA")
            items = _attribute(cur, words, n_items)
            if section == "POINT_DATA":
                for name, vals, kind in items:
                    vals = vals[:, 0] if vals.ndim == 2 and vals.shape[1] == 1 else vals
                    fields[name] = np.ascontiguousarray(vals, dtype=np.float64)
                    kinds[name] = kind
        else:
            raise ValueError(f"unknown section '{words[0]}'")

    if points is None:
        raise ValueError("no POINTS section")
    if cells is not None:
        if cell_types is None or cell_types.size != cells[0].size:
            raise ValueError("CELLS without a matching CELL_TYPES section")
        counts, flat = cells
        types = cell_types
        bad = ~np.isin(types, [_TRIANGLE, _STRIP, _POLYGON, _QUAD] + sorted(_LOWER_DIM))
        if bad.any():
            raise ValueError(f"volume cells (VTK type {int(types[bad][0])}) are not a surface")
        first = np.zeros(counts.size, dtype=np.int64)
        np.cumsum(counts[:-1], out=first[1:])
        keep_poly = np.isin(types, [_TRIANGLE, _POLYGON, _QUAD])
        keep_strip = types == _STRIP
        for mask, fn in ((keep_poly, fan_triangulate), (keep_strip, strips_to_triangles)):
            if mask.any():
                sel = np.repeat(mask, counts)
                polys.append(fn(counts[mask], flat[sel]))
    faces = np.concatenate(polys) if polys else np.zeros((0, 3), dtype=np.int64)
    n_vertices = points.shape[0]
    for name, vals in fields.items():
        if vals.shape[0] != n_vertices:
            raise ValueError(f"POINT_DATA '{name}' has {vals.shape[0]} values for {n_vertices} points")
    return Surface(points, faces, fields, kinds, source=str(path))


def _quote(name: str) -> str:
    # VTK (>= 8) percent-encodes these in legacy names; readers decode them.
    out = urllib.parse.quote(name, safe="!$&'()*+,-./:;=?@_~[]")
    return out or "field"


def write_vtk(surface: Surface, path: str) -> None:
    """Write a BINARY legacy VTK POLYDATA file with every field as POINT_DATA.

    Parameters
    ----------
    surface : Surface
        Mesh and fields.
    path : str
        Destination (the temporary path of :func:`atomic_output`).
    """
    n = surface.n_vertices
    be = ">f8"
    parts: list[bytes] = [
        b"# vtk DataFile Version 3.0\n",
        b"written by meshlevel\n",
        b"BINARY\n",
        b"DATASET POLYDATA\n",
        f"POINTS {n} double\n".encode(),
        surface.vertices.astype(be).tobytes(),
        b"\n",
    ]
    f = surface.n_faces
    cells = np.empty((f, 4), dtype=">i4")
    cells[:, 0] = 3
    cells[:, 1:] = surface.faces
    parts += [f"POLYGONS {f} {4 * f}\n".encode(), cells.tobytes(), b"\n"]
    big: list[tuple[str, np.ndarray]] = []
    if surface.fields:
        parts.append(f"POINT_DATA {n}\n".encode())
    for name, values in surface.fields.items():
        values = as_field(values)
        kind = surface.kind(name)
        q = _quote(name)
        k = 1 if values.ndim == 1 else values.shape[1]
        if kind == "rgb" and 1 <= k <= 4:
            c = np.nan_to_num(np.clip(np.rint(values * 255.0), 0, 255)).astype(np.uint8)
            parts += [f"COLOR_SCALARS {q} {k}\n".encode(), c.tobytes(), b"\n"]
        elif k == 1:
            parts += [f"SCALARS {q} double 1\nLOOKUP_TABLE default\n".encode(), values.astype(be).tobytes(), b"\n"]
        elif k == 3:
            parts += [f"VECTORS {q} double\n".encode(), values.astype(be).tobytes(), b"\n"]
        elif k <= 4:
            parts += [
                f"SCALARS {q} double {k}\nLOOKUP_TABLE default\n".encode(),
                values.astype(be).tobytes(),
                b"\n",
            ]
        else:
            big.append((q, values))
    if big:
        parts.append(f"FIELD FieldData {len(big)}\n".encode())
        for q, values in big:
            parts += [f"{q} {values.shape[1]} {n} double\n".encode(), values.astype(be).tobytes(), b"\n"]
    with open(path, "wb") as fh:
        fh.writelines(parts)
