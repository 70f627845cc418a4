"""FreeSurfer surfaces, curv ("morph") files and MGH/MGZ overlays via nibabel.

Reads
    * surfaces (``lh.pial``, ``rh.white``, ``*.inflated``, ...; triangle or quad
      files): ``nibabel.freesurfer.read_geometry`` -> vertices (#V, 3)
      float64 in the file's (tkr-RAS) coordinates, faces (#F, 3) int64;
    * curv files (``lh.curv``, ``lh.thickness``, ``*.sulc``, ...):
      ``read_morph_data`` -> (#V,) float64;
    * ``.mgh``/``.mgz`` overlays: data of shape (#V, 1, 1[, K]) -> (#V,) or
      (#V, K) float64 (any shape with one non-singleton axis besides K works);
    * annotations (``lh.aparc.annot``): ``read_annot`` -> (#V,) float64 label
      indices into the file's colour table, -1 for unlabelled vertices (read
      only: writing one needs the names and colours a field does not carry).
Writes
    * surfaces with ``write_geometry`` (float32 coordinates, no fields);
    * curv files with ``write_morph_data`` (float32, one value per vertex);
    * ``.mgh``/``.mgz`` as a (#V, 1, 1[, K]) float32 image with identity affine.

Known bugs / limitations
    * Everything is float32 on disk: round trips are exact to float32 only.
    * A surface's volume geometry footer (``volume_info``, c_ras) is not kept:
      coordinates are written as given and the footer is omitted, so tools that
      need scanner RAS must be given the original surface's geometry.
    * Curv files record a face count that we do not know; 0 is written
      (FreeSurfer ignores it when loading overlays).
    * Curv files hold one value per vertex; (#V, K) data must go to ``.mgh``
      or ``.func.gii`` instead.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError
from ..geometry.surface import Surface
from ._common import as_field, check_declared_size, gunzip, quiet_nibabel
from .data_header import DataHeader


def read_freesurfer_surface(path: str) -> Surface:
    """Read a FreeSurfer triangle (or quad) surface file.

    Returns
    -------
    Surface
        vertices (#V, 3) float64, faces (#F, 3) int64, no fields.
    """
    from nibabel.freesurfer import read_geometry

    coords, faces = read_geometry(path)
    return Surface(np.asarray(coords, dtype=np.float64), np.asarray(faces, dtype=np.int64), source=str(path))


def write_freesurfer_surface(surface: Surface, path: str) -> None:
    """Write the geometry as a FreeSurfer triangle file (float32); fields are not stored."""
    from nibabel.freesurfer import write_geometry

    if surface.n_vertices >= 2**31:
        raise ValueError("too many vertices for a FreeSurfer surface")
    write_geometry(
        path,
        surface.vertices.astype(np.float32),
        surface.faces.astype(np.int32),
        create_stamp="created by meshlevel",
    )


def read_curv(path: str) -> np.ndarray:
    """Read a FreeSurfer curv-format file as (#V,) float64."""
    import os

    from nibabel.freesurfer import read_morph_data

    # nibabel reads short files without complaint; check the size the header implies.
    with open(path, "rb") as f:
        head = f.read(15)
    size = os.path.getsize(path)
    if head[:3] == b"\xff\xff\xff":
        if len(head) < 15:
            raise ValueError("the file is truncated")
        nvert, per_vertex = int.from_bytes(head[3:7], "big"), int.from_bytes(head[11:15], "big")
        expected = 15 + 4 * nvert * per_vertex
    else:
        nvert = int.from_bytes(head[:3], "big")  # the old format: int16 values / 100
        expected = 6 + 2 * nvert
    if size < expected:
        raise ValueError(
            f"the curv file is truncated: its header announces {nvert} vertices "
            f"({expected} bytes), the file has {size} bytes"
        )
    if size != expected:
        raise ValueError(f"not a curv file: {size} bytes where the header implies {expected}")
    return np.asarray(read_morph_data(path), dtype=np.float64)


def read_label(path: str) -> np.ndarray:
    """The vertex indices of a FreeSurfer label file (``lh.cortex.label``): (#L,) int64.

    The ASCII format: a comment line, the number of rows, then one row a vertex (index, x, y, z, value).

    Raises
    ------
    DataError
        A file that is not a label file (a count that does not match its rows, indices not integers).
    """
    with open(path, encoding="utf-8", errors="replace") as f:
        lines = f.read().splitlines()
    if len(lines) < 2 or not lines[1].strip().isdigit():
        raise DataError(f"{path} is not a FreeSurfer label file: its second line is not a vertex count")
    n = int(lines[1].strip())
    rows = [ln.split() for ln in lines[2:] if ln.strip()]
    if len(rows) != n:
        raise DataError(f"{path}: the label announces {n} vertices and holds {len(rows)} rows")
    try:
        index = np.array([int(r[0]) for r in rows], dtype=np.int64)
    except (ValueError, IndexError):
        raise DataError(f"{path}: a row's first column is not a vertex index") from None
    return index


def read_annot(path: str) -> np.ndarray:
    """Read a FreeSurfer annotation (``lh.aparc.annot``) as per-vertex label indices.

    Parameters
    ----------
    path : str
        A ``.annot`` file.

    Returns
    -------
    (#V,) float64
        For each vertex, the index of its label in the file's colour table
        (0 .. #labels - 1, as ``nibabel.freesurfer.read_annot`` gives it),
        and -1 for a vertex that carries no label (or a colour the table
        does not list).  The label names and colours are not kept; read
        them with nibabel when needed.  The values are categories: smoothing
        them as numbers mixes unrelated labels.

    References
    ----------
    .. [1] nibabel.freesurfer.io.read_annot,
       https://nipy.org/nibabel/reference/nibabel.freesurfer.html

    Examples
    --------
    >>> labels = read_annot("lh.aparc.annot")  # doctest: +SKIP
    """
    from nibabel.freesurfer import read_annot as nib_read_annot

    _check_annot_layout(path)
    labels, _ctab, _names = nib_read_annot(path)
    return np.asarray(labels, dtype=np.float64)


def _check_annot_layout(path: str) -> None:
    """ValueError unless every count in an annotation's header fits the bytes that follow it.

    nibabel allocates what each count announces before reading (``np.fromfile``), so a damaged
    count would allocate gigabytes; this walks the layout nibabel reads (FreeSurfer's
    ``read_annotation.m``: vertex/label pairs, then an old- or new-style colour table) over the
    file's bytes first, a step per colour-table entry.
    """
    import os

    size = os.path.getsize(path)
    with open(path, "rb") as f:
        head = f.read(4)
        if len(head) < 4:
            raise ValueError("the file is truncated")
        vnum = int.from_bytes(head, "big", signed=True)
        if vnum < 0 or 4 + 8 * vnum > size:
            raise ValueError(f"the header announces {vnum} vertices ({8 * vnum} bytes), the file has {size} bytes")
        f.seek(4 + 8 * vnum)
        rest = f.read()
    pos = 0

    def integer() -> int:
        nonlocal pos
        if pos + 4 > len(rest):
            raise ValueError("the colour table is truncated")
        pos += 4
        return int.from_bytes(rest[pos - 4:pos], "big", signed=True)

    def skip(n: int, what: str) -> None:
        nonlocal pos
        if n < 0 or pos + n > len(rest):
            raise ValueError(f"the colour table is truncated ({what} of {n} bytes)")
        pos += n

    if not integer():
        return  # no colour table: nibabel says so
    entries = integer()
    new_format = entries <= 0
    if not new_format:  # old format: the count, then the table's file name, then the entries
        check_declared_size(path, entries, 20, "its colour table")
        skip(integer(), "a file name")
    else:
        if entries != -2:
            return  # nibabel refuses an unknown version itself
        check_declared_size(path, max(integer(), 0), 20, "its colour table")
        skip(integer(), "a file name")
        entries = integer()
    if entries < 0 or entries * (24 if new_format else 20) > len(rest) - pos:
        raise ValueError(f"the colour table announces {entries} entries, more than the file holds")
    for _ in range(entries):  # one step per label (tens to thousands), bounded by the file's size
        if new_format:
            skip(4, "a label index")
        skip(integer(), "a label name")
        skip(16, "a colour")


def write_curv(values: np.ndarray, path: str) -> None:
    """Write (#V,) values as a FreeSurfer curv file (new format, float32)."""
    from nibabel.freesurfer import write_morph_data

    values = as_field(values)
    if values.ndim != 1:
        raise ValueError(
            f"a FreeSurfer curv file holds one value per vertex, not {values.shape[1]}; "
            "use .mgh or .func.gii for several channels"
        )
    with open(path, "wb") as f:
        write_morph_data(f, values.astype(np.float32))


#: MGH: where the data begin, and the bytes per value of each type code (uchar, int, float, short).
_MGH_DATA_START = 284
_MGH_ITEMSIZE = {0: 1, 1: 4, 3: 4, 4: 2}


def read_mgh(path: str) -> np.ndarray:
    """Read an MGH/MGZ overlay as (#V,) or (#V, K) float64."""
    return read_mgh_header(path)[0]


def read_mgh_header(path: str) -> tuple[np.ndarray, DataHeader]:
    """An MGH/MGZ overlay as (#V,) or (#V, K) float64, and its header (TR, flip angle, TE, TI, geometry)."""
    import nibabel as nib

    # Load from bytes: nibabel's lazy file proxy would keep the file open.
    with open(path, "rb") as f:
        raw = f.read()
    if raw[:2] == b"\x1f\x8b":
        raw = gunzip(raw, path)
    # nibabel allocates the array its header announces before reading it: check the bytes are there
    if len(raw) >= _MGH_DATA_START:
        dims = np.frombuffer(raw, ">i4", 4, 4).astype(np.int64)
        itemsize = _MGH_ITEMSIZE.get(int.from_bytes(raw[20:24], "big", signed=True))
        if itemsize is not None and (dims.min() < 0 or
                                     _MGH_DATA_START + int(np.prod(dims, dtype=object)) * itemsize > len(raw)):
            raise ValueError(f"the file is truncated: its header announces {' x '.join(map(str, dims))} values "
                             f"of {itemsize} bytes, the file holds {len(raw) - _MGH_DATA_START} bytes of data")
    with quiet_nibabel():
        img = nib.MGHImage.from_bytes(raw)
    data = np.asarray(img.dataobj, dtype=np.float64)
    if data.ndim == 4:
        k = data.shape[3]
        spatial = data.reshape(-1, k) if np.count_nonzero(np.array(data.shape[:3]) > 1) <= 1 else None
        if spatial is None:
            raise ValueError(f"MGH data of shape {data.shape} is a volume, not a surface overlay")
        values = as_field(spatial)
    elif np.count_nonzero(np.array(data.shape) > 1) > 1:
        raise ValueError(f"MGH data of shape {data.shape} is a volume, not a surface overlay")
    else:
        values = data.reshape(-1)
    columns = 1 if values.ndim == 1 else values.shape[1]
    return values, DataHeader("mgh", columns, mgh=img.header.copy())


def write_mgh(values: np.ndarray, path: str, header: DataHeader | None = None) -> None:
    """Write (#V,) or (#V, K) values as a (#V, 1, 1[, K]) float32 MGH/MGZ image; with the header of an
    MGH of as many frames (DataHeader.fits), its TR, flip angle, TE, TI and geometry."""
    import nibabel as nib

    values = as_field(values)
    shape = (values.shape[0], 1, 1) if values.ndim == 1 else (values.shape[0], 1, 1, values.shape[1])
    columns = 1 if values.ndim == 1 else values.shape[1]
    if header is not None and header.fits("mgh", columns) and header.mgh is not None:
        img = nib.MGHImage(values.astype(np.float32).reshape(shape), None, header=header.mgh.copy())
    else:
        img = nib.MGHImage(values.astype(np.float32).reshape(shape), np.eye(4))
    img.to_filename(path)
