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
    ExternalFileBinary.  An external data file must be named relative to the
    ``.gii`` file and resolve (symlinks followed) inside the ``.gii``'s
    folder; an absolute name, ``../``, or a symlink out of the folder is
    refused (DataError) before nibabel opens anything, as is an external
    file shorter than the array it should hold.  :func:`external_files`
    lists them (meshlevel.io.referenced_files: declared inputs).
    Headers are checked before nibabel acts on them: a ``Dimensionality``
    outside 0..7 and arrays announcing more values than memory holds are
    refused.
Writes
    * surfaces: a pointset (float32) and a triangle (int32) array only --
      GIfTI geometry files carry no data, so fields are not stored (write
      them to a ``.func.gii``/``.shape.gii``);
    * data: float32 arrays, GZipBase64Binary, ``.gz`` names gzipped; with the
      header of the field's own GIfTI (data_header.DataHeader, as many
      columns) its file metadata and each array's intent, metadata and
      columns, else one array a column, intent NIFTI_INTENT_SHAPE for
      ``.shape.gii``, NIFTI_INTENT_TIME_SERIES for ``.time.gii`` and
      NIFTI_INTENT_NONE otherwise.

nibabel is the GIfTI decoder, and the encoder of surfaces; data files are
written array by array in nibabel's document layout with its own metadata
elements (write_gifti_data), deflated at a fast level by threads, without the
whole document as one string. nibabel's import is paid on the first GIfTI
file a run touches.

Known bugs / limitations
    * Coordinates and values are stored as float32 (what GIfTI readers such as
      Connectome Workbench expect): a round trip is exact to float32 only.
    * Coordinates are taken as stored; a pointset's ``CoordinateSystemTransformMatrix``
      is not applied (world coordinates stay as in the file).
    * ``.label.gii`` label tables are not read (only the integer keys) and
      ``.label.gii`` cannot be written.
    * A ``.gii.gz`` file is decompressed in memory (refused past the memory
      limit), so its arrays cannot be ExternalFileBinary (nibabel finds
      external files from a path).
    * A GZipBase64Binary array is inflated by nibabel in one call: an array
      whose compressed data inflate far beyond its declared size takes that
      memory before the size is found wrong.
"""

from __future__ import annotations

import gzip
import os
import stat
import warnings
import zlib
from collections.abc import Callable

import numpy as np

from ..errors import DataError, UsageError
from ..geometry.surface import Surface
from ..threads import held_signals
from ._common import as_field, check_declared_size, confined_path, gunzip
from .data_header import DataHeader, GiftiArrayHeader

_POINTSET = 1008
_TRIANGLE = 1009


#: GIfTI allows up to 6 dimensions, NIfTI 7: more is a damaged header (nibabel would loop over it).
_MAX_DIMENSIONALITY = 7
_EXTERNAL = "External"  # nibabel's label of the ExternalFileBinary encoding
_WHAT = "external data file"


def _parser_class():
    """nibabel's GIfTI parser, checking each DataArray's header before nibabel acts on it."""
    from nibabel.gifti.parse_gifti_fast import GiftiImageParser
    from nibabel.gifti.util import gifti_encoding_codes
    from nibabel.nifti1 import data_type_codes

    class CheckedParser(GiftiImageParser):
        """Refuses (DataError) a DataArray whose dimensions, size or external file are not acceptable.

        nibabel reads an array's data when its ``<Data>`` element closes, after the ``<DataArray>``
        start tag this handler sees: checks here come before any data is read or decoded.
        """

        def __init__(self, path: str, **kw) -> None:
            super().__init__(**kw)
            self.path = path
            self.from_bytes = False

        def refuse(self, text: str) -> DataError:
            return DataError(f"cannot read {self.path} as GIfTI: {text}")

        def StartElementHandler(self, name, attrs):
            if name == "DataArray":
                try:
                    ndim = int(attrs.get("Dimensionality", 0))
                except ValueError:
                    ndim = -1
                if not 0 <= ndim <= _MAX_DIMENSIONALITY:
                    raise self.refuse(f"a DataArray declares Dimensionality={attrs.get('Dimensionality')!r} "
                                      "(GIfTI allows 1 to 6)")
            super().StartElementHandler(name, attrs)
            if name == "DataArray":
                self.check(self.img.darrays[-1])

        def check(self, da) -> None:
            dims = [int(d) for d in da.dims]
            if any(d < 0 for d in dims):
                raise self.refuse(f"a DataArray declares negative dimensions {dims}")
            count = int(np.prod(dims, dtype=object)) if dims else 0
            itemsize = data_type_codes.dtype[da.datatype].itemsize
            check_declared_size(self.path, count, itemsize, "a DataArray")
            if gifti_encoding_codes.label[da.encoding] != _EXTERNAL:
                return
            if self.from_bytes:
                raise self.refuse(f"a gzipped GIfTI cannot use an {_WHAT} (ExternalFileBinary): refused")
            ext = confined_path(self.path, da.ext_fname, _WHAT)
            name = repr(da.ext_fname)
            try:
                st = os.stat(ext)
            except OSError:
                raise self.refuse(f"its {_WHAT} {name} does not exist") from None
            if not stat.S_ISREG(st.st_mode):
                raise self.refuse(f"its {_WHAT} {name} is not a regular file")
            offset, need = int(da.ext_offset), count * itemsize
            if offset < 0 or offset + need > st.st_size:
                raise self.refuse(f"its {_WHAT} {name} has {st.st_size} bytes, the array needs {need} "
                                  f"from offset {offset}")

    return CheckedParser


def _load(path: str):
    """The nibabel GiftiImage of a ``.gii`` or ``.gii.gz``, every DataArray header checked first
    (module docstring): external data files resolve inside the file's folder only."""
    with open(path, "rb") as f, warnings.catch_warnings():
        # a NumberOfDataArrays that miscounts is not used: no warning line beside the output
        warnings.filterwarnings("ignore", message="Actual # of data arrays")
        magic = f.read(2)
        f.seek(0)
        parser = _parser_class()(path, mmap=False)
        if magic == b"\x1f\x8b":
            parser.from_bytes = True
            parser.parse(string=gunzip(f.read(), path))
        else:
            parser.parse(fptr=f)
    if parser.img is None:
        raise DataError(f"cannot read {path} as GIfTI: no <GIFTI> element")
    return parser.img


def external_files(path: str) -> list[str]:
    """The external data files a ``.gii`` file's ExternalFileBinary arrays name, as the reader
    opens them (``os.path.join(os.path.dirname(path), name)``), in file order, without duplicates.

    Only names the reader accepts (inside the file's folder) are listed; the file's header is
    parsed by expat without decoding any data. A gzipped file, a file that cannot be read or
    parsed, and one with no external arrays give ``[]`` (the reader reports what is wrong).
    """
    from xml.parsers import expat

    from nibabel.gifti.util import gifti_encoding_codes

    found: list[str] = []

    def start(name, attrs):
        if name != "DataArray":
            return
        try:
            external = gifti_encoding_codes.label[attrs.get("Encoding", "")] == _EXTERNAL
        except KeyError:
            return
        if not external:
            return
        try:
            target = confined_path(path, attrs.get("ExternalFileName", ""), _WHAT)
        except DataError:
            return
        if target not in found:
            found.append(target)

    try:
        with open(path, "rb") as f:
            if f.read(2) == b"\x1f\x8b":
                return []
            f.seek(0)
            parser = expat.ParserCreate()
            parser.buffer_size = 1 << 20  # the data are skipped, not decoded: large reads go faster
            parser.StartElementHandler = start
            parser.ParseFile(f)
    except (OSError, expat.ExpatError):
        pass
    return found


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
    return read_gifti_data_header(path)[0]


def _meta_pairs(meta) -> tuple[tuple[str, str], ...]:
    return tuple((str(k), str(v)) for k, v in (meta or {}).items())


def read_gifti_data_header(path: str) -> tuple[np.ndarray, DataHeader]:
    """The data arrays of a GIfTI file as (#V,) or (#V, K) float64, and its header (file metadata,
    each data array's intent and metadata: data_header.DataHeader)."""
    img = _load(path)
    cols, arrays = [], []
    for da in img.darrays:
        if da.intent in (_POINTSET, _TRIANGLE):
            continue
        data = np.asarray(da.data)
        if data.ndim == 1:
            data = data[:, None]
        elif data.ndim != 2:
            raise ValueError(f"a data array has shape {data.shape}, expected one value per vertex")
        cols.append(data)
        arrays.append(GiftiArrayHeader(int(da.intent), _meta_pairs(da.meta), int(data.shape[1])))
    if not cols:
        raise UsageError(f"{path} is a mesh (GIfTI geometry without data arrays), not a per-vertex data file")
    n = {c.shape[0] for c in cols}
    if len(n) != 1:
        raise DataError(f"{path}: its data arrays have different lengths ({', '.join(map(str, sorted(n)))} values)")
    # one float64 array filled array by array: no float64 copy of each array beside the whole
    values = np.empty((n.pop(), sum(c.shape[1] for c in cols)))
    c = 0
    for data in cols:
        values[:, c:c + data.shape[1]] = data
        c += data.shape[1]
    file_meta = _meta_pairs(img.meta)
    del cols, img
    values = as_field(values)
    columns = 1 if values.ndim == 1 else values.shape[1]
    return values, DataHeader("gifti", columns, file_meta, tuple(arrays))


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


#: The intent of a data file written without a header, by its name (``.time.gii``: a time series).
_NAME_INTENTS = ((".shape.gii", "NIFTI_INTENT_SHAPE"), (".time.gii", "NIFTI_INTENT_TIME_SERIES"))


def write_gifti_data(values: np.ndarray, path: str, shape: bool = False, gz: bool = False,
                     header: DataHeader | None = None, name: str | None = None) -> None:
    """Write (#V,) or (#V, K) values as float32 GIfTI data arrays (GZipBase64Binary).

    With ``header`` (read from a GIfTI of as many columns: DataHeader.fits), the file's metadata and
    each array's intent, metadata and columns are the header's; without, one array a column, intent
    by the name of ``path`` (or ``name``, the name the temporary ``path`` stands for: ``.shape.gii``
    NIFTI_INTENT_SHAPE, ``.time.gii`` NIFTI_INTENT_TIME_SERIES, else NIFTI_INTENT_NONE; ``shape``
    forces SHAPE).

    The document is nibabel's (its own elements for the metadata, label table and coordinate
    system; the DataArray attributes in its order), written array by array (:func:`stream_gifti_data`):
    nibabel reads it back to the same arrays, intents and metadata as a file nibabel itself wrote.
    """
    values = np.asarray(values)
    if values.dtype != np.float32:
        values = np.asarray(values, dtype=np.float64)
    cols = values[:, None] if values.ndim == 1 else values
    if header is not None and header.fits("gifti", cols.shape[1]):
        layout = [(a.intent, dict(a.meta), a.columns) for a in header.gifti_arrays]
        file_meta = dict(header.gifti_meta)
    else:
        low = os.path.basename(name or path).lower()
        intent = "NIFTI_INTENT_SHAPE" if shape else next((i for suf, i in _NAME_INTENTS if suf in low),
                                                          "NIFTI_INTENT_NONE")
        layout = [(intent, {}, 1)] * cols.shape[1]
        file_meta = {}
    opener = gzip.open if gz else open
    with opener(path, "wb") as f:
        stream_gifti_data(cols, layout, file_meta, f.write)


#: deflate as GZipBase64Binary arrays are written: level 1 with zlib's run-length strategy (Z_RLE: matches
#: at distance one only). On measured values the low mantissa bytes are noise that no match finder
#: shortens, so nearly all of deflate's gain is its Huffman coding, which Z_RLE keeps; runs of one
#: value (a masked wall's zeros) still collapse. Any inflater reads the stream.
DEFLATE_LEVEL, DEFLATE_STRATEGY = 1, zlib.Z_RLE
#: DataArrays compressed at a time by the writer's threads (zlib releases the GIL): what it holds at once.
_WRITE_WINDOW = 32


def _deflate(raw: bytes) -> bytes:
    c = zlib.compressobj(DEFLATE_LEVEL, zlib.DEFLATED, zlib.MAX_WBITS, 8, DEFLATE_STRATEGY)
    return c.compress(raw) + c.flush()


def stream_gifti_data(cols: np.ndarray, layout: list, file_meta: dict, write: Callable[[bytes], object]) -> None:
    """The GIfTI document of the (#V, K) ``cols`` as float32 GZipBase64Binary arrays, passed to ``write``
    piece by piece: the header, then one DataArray at a time (its columns converted to float32 and
    compressed as it is written, :data:`DEFLATE_LEVEL`), so that no copy of the whole document is held.

    ``layout`` lists (intent name or code, metadata dict, columns) per DataArray, columns summing to K;
    ``file_meta`` is the file's metadata.
    """
    import base64
    from concurrent.futures import ThreadPoolExecutor

    import nibabel as nib
    from nibabel.nifti1 import intent_codes

    n = cols.shape[0]
    write(b'<?xml version="1.0" encoding="UTF-8"?>\n'
          b'<!DOCTYPE GIFTI SYSTEM "http://www.nitrc.org/frs/download.php/115/gifti.dtd">\n')
    write(f'<GIFTI Version="1.0" NumberOfDataArrays="{len(layout)}">'.encode())
    write(nib.gifti.GiftiMetaData(file_meta).to_xml())
    write(nib.gifti.GiftiLabelTable().to_xml())
    coordsys = nib.gifti.GiftiCoordSystem().to_xml()
    starts = np.concatenate([[0], np.cumsum([k for _, _, k in layout])]).astype(int)

    def payload(i: int) -> bytes:
        a, k = starts[i], layout[i][2]
        block = cols[:, a] if k == 1 else cols[:, a:a + k]
        return base64.b64encode(_deflate(np.ascontiguousarray(block, dtype="<f4").tobytes()))

    def open_tag(i: int) -> bytes:
        intent, meta, k = layout[i]
        dims = f' Dim0="{n}"' if k == 1 else f' Dim0="{n}" Dim1="{k}"'
        return (f'<DataArray Intent="{intent_codes.niistring[intent]}" DataType="NIFTI_TYPE_FLOAT32" '
                f'ArrayIndexingOrder="RowMajorOrder" Dimensionality="{1 if k == 1 else 2}" '
                f'Encoding="GZipBase64Binary" Endian="LittleEndian" ExternalFileName="" ExternalFileOffset="0"'
                f'{dims}>').encode() + nib.gifti.GiftiMetaData(meta).to_xml() + coordsys + b"<Data>"

    workers = max(1, min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1, 4))
    with ThreadPoolExecutor(workers) as pool:
        for w in range(0, len(layout), _WRITE_WINDOW):
            part = range(w, min(w + _WRITE_WINDOW, len(layout)))
            with held_signals():  # the pool's workers start as it is given work
                results = pool.map(payload, part)
            for i, data in zip(part, results):
                write(open_tag(i))
                write(data)
                write(b"</Data></DataArray>")
    write(b"</GIFTI>")
