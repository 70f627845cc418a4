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
    Every encoding nibabel reads: ASCII, Base64Binary, GZipBase64Binary and
    ExternalFileBinary (the external file is found relative to the ``.gii``
    file, as nibabel does when given the file's path).
Writes
    * surfaces: a pointset (float32) and a triangle (int32) array only --
      GIfTI geometry files carry no data, so fields are not stored (write
      them to a ``.func.gii``/``.shape.gii``);
    * data: one float32 array per column, intent NIFTI_INTENT_SHAPE for
      ``.shape.gii`` and NIFTI_INTENT_NONE otherwise, GZipBase64Binary.
      ``.gz`` names are gzipped.

nibabel is the one GIfTI codec (decoding and encoding): its import is paid
on the first GIfTI file a run touches.

Known bugs / limitations
    * Coordinates and values are stored as float32 (what GIfTI readers such as
      Connectome Workbench expect): a round trip is exact to float32 only.
    * Coordinates are taken as stored; a pointset's ``CoordinateSystemTransformMatrix``
      is not applied (world coordinates stay as in the file).
    * ``.label.gii`` label tables are not read (only the integer keys) and
      ``.label.gii`` cannot be written.
    * A ``.gii.gz`` file is decompressed in memory, so its arrays cannot
      be ExternalFileBinary (nibabel finds external files from a path).
"""

from __future__ import annotations

import gzip

import numpy as np

from ..errors import UsageError
from ..surface import Surface
from ._common import as_field

_POINTSET = 1008
_TRIANGLE = 1009


def _load(path: str):
    """The nibabel GiftiImage of a ``.gii`` (by path: external data files resolve) or ``.gii.gz``."""
    import nibabel as nib

    with open(path, "rb") as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        with open(path, "rb") as f:
            return nib.gifti.GiftiImage.from_bytes(gzip.decompress(f.read()))
    return nib.gifti.GiftiImage.from_filename(path)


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
    """Write (#V,) or (#V, K) values as K float32 GIfTI data arrays (GZipBase64Binary)."""
    import nibabel as nib

    values = np.asarray(values, dtype=np.float64)
    cols = values[:, None] if values.ndim == 1 else values
    intent = "NIFTI_INTENT_SHAPE" if shape else "NIFTI_INTENT_NONE"
    darrays = [
        nib.gifti.GiftiDataArray(
            np.ascontiguousarray(cols[:, c], dtype=np.float32),
            intent=intent,
            datatype="NIFTI_TYPE_FLOAT32",
            encoding="GIFTI_ENCODING_B64GZ",
        )
        for c in range(cols.shape[1])
    ]
    _save(nib.gifti.GiftiImage(darrays=darrays), path, gz)
