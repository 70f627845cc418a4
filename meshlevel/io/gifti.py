"""GIfTI surfaces (``.surf.gii``) and per-vertex data (``.func/.shape/.label.gii``) via nibabel.

Reads
    * surfaces: the ``NIFTI_INTENT_POINTSET`` array -> vertices (#V, 3)
      float64, the ``NIFTI_INTENT_TRIANGLE`` array -> faces (#F, 3) int64;
      any other array with one value per vertex becomes a field (named by
      its ``Name`` metadata, else ``darray<i>``).  Gzipped files (``.gii.gz``,
      as shipped by nilearn) are accepted.
    * data: every array that is neither a pointset nor a triangle list,
      stacked as columns -> (#V,) for one array, (#V, K) for K arrays (a
      2-D array contributes all its columns).
Writes
    * surfaces: a pointset (float32) and a triangle (int32) array only --
      GIfTI geometry files carry no data, so fields are not stored (write
      them to a ``.func.gii``/``.shape.gii``);
    * data: one float32 array per column, intent NIFTI_INTENT_SHAPE for
      ``.shape.gii`` and NIFTI_INTENT_NONE otherwise.  ``.gz`` names are
      gzipped.

Known bugs / limitations
    * Coordinates and values are stored as float32 (what GIfTI readers such as
      Connectome Workbench expect): a round trip is exact to float32 only.
    * Coordinates are taken as stored; a pointset's ``CoordinateSystemTransformMatrix``
      is not applied (world coordinates stay as in the file).
    * ``.label.gii`` label tables are not read (only the integer keys) and
      ``.label.gii`` cannot be written.

Speed: the common encodings (Base64Binary, GZipBase64Binary; any endian or
indexing order) are read and data files written by a small stdlib-XML
codec here (`_fast_darrays`, `_fast_data_bytes`), since importing nibabel
costs 0.1 s — a third of a whole smoothing run on fsaverage5; anything else
(ASCII, external files) goes through nibabel. Read of 164k vertices ~0.04 s;
writing geometry goes through nibabel (~0.4 s, the zlib compression).
"""

from __future__ import annotations

import gzip

import numpy as np

from ..errors import UsageError
from ..surface import Surface
from ._common import as_field

_POINTSET = 1008
_TRIANGLE = 1009
_SHAPE = 2005
_NONE = 0
_INTENTS = {"NIFTI_INTENT_POINTSET": _POINTSET, "NIFTI_INTENT_TRIANGLE": _TRIANGLE,
            "NIFTI_INTENT_SHAPE": _SHAPE, "NIFTI_INTENT_NONE": _NONE}
_DTYPES = {"NIFTI_TYPE_FLOAT32": "f4", "NIFTI_TYPE_FLOAT64": "f8", "NIFTI_TYPE_INT32": "i4",
           "NIFTI_TYPE_UINT8": "u1", "NIFTI_TYPE_INT16": "i2", "NIFTI_TYPE_INT8": "i1",
           "NIFTI_TYPE_UINT16": "u2", "NIFTI_TYPE_UINT32": "u4", "NIFTI_TYPE_INT64": "i8"}


class _FastArray:
    """The two things callers use of a nibabel GiftiDataArray: intent, data, meta."""

    def __init__(self, intent: int, data: np.ndarray, meta: dict) -> None:
        self.intent, self.data, self.meta = intent, data, meta


def _fast_darrays(raw: bytes):
    """Data arrays of a GIfTI document, or None when an encoding needs nibabel."""
    import base64
    import xml.etree.ElementTree as ET
    import zlib

    try:
        root = ET.fromstring(raw)
    except ET.ParseError:
        return None
    out = []
    for da in root.iter("DataArray"):
        a = da.attrib
        enc = a.get("Encoding", "")
        if enc not in ("Base64Binary", "GZipBase64Binary") or a.get("ExternalFileName"):
            return None
        intent = _INTENTS.get(a.get("Intent", "NIFTI_INTENT_NONE"))
        dt = _DTYPES.get(a.get("DataType", ""))
        if intent is None and not a.get("Intent", "").startswith("NIFTI_INTENT_"):
            return None
        if dt is None:
            return None
        ndim = int(a.get("Dimensionality", "1"))
        dims = tuple(int(a[f"Dim{k}"]) for k in range(ndim))
        text = (da.findtext("Data") or "").encode()
        buf = base64.b64decode(text)
        if enc == "GZipBase64Binary":
            buf = zlib.decompress(buf)
        order = "<" if a.get("Endian", "LittleEndian") == "LittleEndian" else ">"
        data = np.frombuffer(buf, dtype=order + dt)
        if data.size != int(np.prod(dims)):
            raise ValueError(f"a data array holds {data.size} values, its header says {dims}")
        data = data.reshape(dims, order="F" if a.get("ArrayIndexingOrder") == "ColumnMajorOrder" else "C")
        meta = {md.findtext("Name"): md.findtext("Value") for md in da.iter("MD")} if da.find("MetaData") is not None else {}
        out.append(_FastArray(_NONE if intent is None else intent, data, meta))
    return out


def _fast_data_bytes(cols: np.ndarray, intent: str) -> bytes:
    """A GIfTI document with one float32 GZipBase64Binary array per column (what nibabel writes)."""
    import base64
    import zlib

    n, k = cols.shape
    parts = ['<?xml version="1.0" encoding="UTF-8"?>\n<!DOCTYPE GIFTI SYSTEM "http://www.nitrc.org/frs/download.php/115/gifti.dtd">\n',
             f'<GIFTI Version="1.0" NumberOfDataArrays="{k}">\n<MetaData/>\n<LabelTable/>\n']
    for c in range(k):
        payload = base64.b64encode(zlib.compress(np.ascontiguousarray(cols[:, c], dtype="<f4").tobytes(), 6)).decode()
        parts.append(f'<DataArray Intent="{intent}" DataType="NIFTI_TYPE_FLOAT32" ArrayIndexingOrder="RowMajorOrder" '
                     f'Dimensionality="1" Dim0="{n}" Encoding="GZipBase64Binary" Endian="LittleEndian" '
                     f'ExternalFileName="" ExternalFileOffset="">\n<MetaData/>\n<Data>{payload}</Data>\n</DataArray>\n')
    parts.append("</GIFTI>\n")
    return "".join(parts).encode()


class _FastImage:
    def __init__(self, darrays) -> None:
        self.darrays = darrays


def _load(path: str):
    with open(path, "rb") as f:
        raw = f.read()
    if raw[:2] == b"\x1f\x8b":
        raw = gzip.decompress(raw)
    fast = _fast_darrays(raw)
    if fast is not None:
        return _FastImage(fast)
    import nibabel as nib

    return nib.gifti.GiftiImage.from_bytes(raw)


def _array_name(da, i: int) -> str:
    name = str(da.meta.get("Name", "") or "").strip() if da.meta is not None else ""
    if name == "None":
        name = ""
    return name or f"darray{i}"


def read_gifti_surface(path: str) -> Surface:
    """Read a GIfTI surface with any extra per-vertex arrays as fields.

    Returns
    -------
    Surface
        vertices (#V, 3) float64, faces (#F, 3) int64.

    Raises
    ------
    UsageError
        If the file has no pointset (it is a data file).
    """
    img = _load(path)
    points = [da for da in img.darrays if da.intent == _POINTSET]
    tris = [da for da in img.darrays if da.intent == _TRIANGLE]
    if not points:
        raise UsageError(f"{path} is a per-vertex data file (GIfTI without a pointset), not a mesh")
    vertices = np.asarray(points[0].data, dtype=np.float64)
    if tris:
        faces = np.asarray(tris[0].data, dtype=np.int64).reshape(-1, 3)
    else:
        faces = np.zeros((0, 3), dtype=np.int64)
    fields = {}
    for i, da in enumerate(img.darrays):
        if da.intent in (_POINTSET, _TRIANGLE):
            continue
        data = np.asarray(da.data)
        if data.shape[:1] == (vertices.shape[0],) and data.ndim <= 2:
            fields[_array_name(da, i)] = as_field(data)
    return Surface(vertices, faces, fields, source=str(path))


def read_gifti_data(path: str) -> np.ndarray:
    """Read the data arrays of a GIfTI file as (#V,) or (#V, K) float64."""
    img = _load(path)
    cols = []
    for da in img.darrays:
        if da.intent in (_POINTSET, _TRIANGLE):
            continue
        data = np.asarray(da.data, dtype=np.float64)
        if data.ndim == 1:
            data = data[:, None]
        elif data.ndim != 2:
            raise ValueError(f"a data array has shape {data.shape}, expected one value per vertex")
        cols.append(data)
    if not cols:
        raise UsageError(f"{path} is a mesh (GIfTI geometry without data arrays), not a per-vertex data file")
    n = {c.shape[0] for c in cols}
    if len(n) != 1:
        raise ValueError(f"data arrays of different lengths {sorted(n)}")
    return as_field(np.concatenate(cols, axis=1))


def _save(img, path: str, gz: bool) -> None:
    raw = img.to_bytes()
    if gz:
        raw = gzip.compress(raw)
    with open(path, "wb") as f:
        f.write(raw)


def write_gifti_surface(surface: Surface, path: str, gz: bool = False) -> None:
    """Write the geometry (float32 pointset, int32 triangles) of ``surface``; fields are dropped."""
    import nibabel as nib

    coords = nib.gifti.GiftiDataArray(
        surface.vertices.astype(np.float32),
        intent="NIFTI_INTENT_POINTSET",
        datatype="NIFTI_TYPE_FLOAT32",
    )
    tris = nib.gifti.GiftiDataArray(
        surface.faces.astype(np.int32),
        intent="NIFTI_INTENT_TRIANGLE",
        datatype="NIFTI_TYPE_INT32",
    )
    _save(nib.gifti.GiftiImage(darrays=[coords, tris]), path, gz)


def write_gifti_data(values: np.ndarray, path: str, shape: bool = False, gz: bool = False) -> None:
    """Write (#V,) or (#V, K) values as K float32 GIfTI data arrays."""
    values = np.asarray(values, dtype=np.float64)
    cols = values[:, None] if values.ndim == 1 else values
    raw = _fast_data_bytes(cols, "NIFTI_INTENT_SHAPE" if shape else "NIFTI_INTENT_NONE")
    if gz:
        raw = gzip.compress(raw)
    with open(path, "wb") as f:
        f.write(raw)
