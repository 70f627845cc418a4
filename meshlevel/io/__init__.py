"""Reading and writing meshes and per-vertex data files.

Public API
    ``read_surface(path) -> Surface``, ``write_surface(surface, path)``,
    ``read_field(path, n_vertices=None) -> ndarray``, ``write_field(values, path)``,
    ``is_data_path(path)``, ``is_mesh_path(path)``, ``is_writable_mesh_path(path)``,
    ``atomic_output(path)``, ``referenced_files(path)`` (the other files reading a file
    opens: GIfTI external data, glTF buffers, a NIfTI level set's field volumes).

Formats (module: library)
    ======================  ==========================  ========================
    format                  module                      library
    ======================  ==========================  ========================
    .ply (ascii/binary)     ply                         numpy (own reader)
    .vtk legacy             vtk                         numpy (meshio cannot)
    .obj .off .stl          obj_off_stl                 numpy
    GIfTI .gii(.gz)         gifti                       nibabel
    FreeSurfer surf/curv    freesurfer                  nibabel
    .mgh .mgz               freesurfer                  nibabel
    .annot (read only)      freesurfer                  nibabel
    .npy .txt .csv          sidecar                     numpy
    .glb .gltf .3mf .dae    scene (read only)           trimesh
    .npz level sets         levelset                    numpy, zipfile
    NIfTI .nii(.gz)         nifti, levelset             nibabel
    CIFTI-2 dense .d*.nii   cifti (grayordinates)       nibabel.cifti2
    ======================  ==========================  ========================

Importing this package costs numpy only; nibabel is imported by the GIfTI,
FreeSurfer and MGH functions and trimesh by :mod:`.scene` when they are first
called.  tests/test_corpus.py checks every reader against the reference
library of its format (plyfile, meshio, VTK, trimesh, nibabel) value for value.

Errors
    A missing input, a folder or unreadable file given as input, an unknown
    extension, a CIFTI file, a data file given as a mesh (or the reverse), a
    read-only format given as output and a missing output folder raise
    :class:`UsageError`; corrupt or truncated content, a header announcing
    more than the file holds (checked before allocating), NaN/inf
    coordinates, out-of-range face indices, a field whose length does not
    match the mesh, and a file naming another file outside its own folder
    (GIfTI external data, glTF buffers: see :func:`referenced_files`) raise
    :class:`DataError`, with a one-line message naming the file.  NaNs inside
    fields are returned as read.
"""

from __future__ import annotations

import contextlib
import os

import numpy as np

from ..errors import DataError, MeshlevelError, UsageError, from_os_error
from ..geometry.surface import Surface
from . import _paths
from ._common import as_field, check_geometry, check_input_file, one_line
from ._paths import drop_suffix, is_data_path, is_mesh_path, is_volume_path, is_writable_mesh_path, mesh_format
from .atomic import OutputPlan, atomic_output, same_file
from .data_header import DataHeader
from .formats import DATA, FORMATS, VOLUME, Format, format_named, formats_of
from .nifti import cifti_error, is_cifti_name

__all__ = [
    "atomic_output",
    "drop_suffix",
    "format_of",
    "is_data_path",
    "is_mesh_path",
    "is_writable_mesh_path",
    "check_input_file",
    "read_field",
    "read_field_and_header",
    "DataHeader",
    "read_surface",
    "stored_precision",
    "write_field",
    "write_surface",
    "is_volume_path",
    "mesh_format",
    "carries_fields",
    "OutputPlan",
    "same_file",
    "referenced_files",
]

def carries_fields(path: str) -> bool:
    """Whether a mesh file of this name stores per-vertex fields (PLY, VTK) or geometry only."""
    fmt = _paths.mesh_format(path)
    return fmt is not None and format_named(fmt).carries_fields


def format_of(path: str) -> Format | None:
    """The registered format a path names by its suffix (any kind; the FreeSurfer formats, known
    by name words, are :func:`mesh_format`'s and :func:`_paths.data_format`'s), or None."""
    low = os.path.basename(os.fspath(path)).lower()
    hits = [(len(suf), f) for f in FORMATS for suf in f.suffixes
            if low.endswith(suf) and len(low) > len(suf)]
    return max(hits, key=lambda h: h[0])[1] if hits else None


def _refuse_cifti(path: str) -> None:
    """UsageError for a CIFTI file (``.dscalar.nii``, ...) given where a mesh or per-vertex data goes."""
    if is_cifti_name(path):
        raise cifti_error(path)


def referenced_files(path: str, *, volume_data: bool = False) -> list[str]:
    """The files besides ``path`` itself that reading ``path`` opens: declare them as inputs.

    Parameters
    ----------
    path : str
        A mesh, per-vertex data or level-set file, as a command is given it.
    volume_data : bool
        ``path`` (NIfTI) is read as volume data (``smooth --surface``), not as a level set:
        then it reads no other file.

    Returns
    -------
    list of str
        In the order the reader opens them, without duplicates, each as
        ``os.path.join(os.path.dirname(path), name)`` (absolute when ``path`` is):

        * GIfTI (``.gii``): the external data files of its ExternalFileBinary arrays;
        * glTF/GLB: its buffer and image files; COLLADA (``.dae``): its texture images;
        * a NIfTI level set (``.nii``/``.nii.gz``): the field volumes ``STEM.NAME.nii.gz``
          beside it (the reader finds them by that pattern);
        * any other format: none (PLY, VTK, OBJ, OFF, STL, FreeSurfer, MGH, .npy, text and
          ``.npz`` files hold everything; meshlevel's OBJ reader ignores ``mtllib``, and a
          NIfTI ``.hdr``/``.img`` pair is not accepted).

        Only files the reader would open are listed: a name the reader refuses (absolute, or
        outside the folder of ``path``: the reader refuses the whole file) is left out, and a
        listed file need not exist (the reader then reports it missing). Listing parses only
        headers (no data is decoded). A missing, unreadable or damaged ``path`` gives ``[]``:
        its reader reports what is wrong.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        return []
    fmt = format_of(path)
    if fmt is None or fmt.references is None or (volume_data and fmt.kind == VOLUME):
        return []
    return fmt.references(path)


def _unknown(path: str, what: str, supported: str) -> UsageError:
    return UsageError(f"unknown {what} file type: {path} (supported: {supported})")


def read_surface(path: str) -> Surface:
    """Read a mesh with every per-vertex field its file carries.

    Parameters
    ----------
    path : str
        ``.ply``, ``.obj``, ``.off``, ``.stl``, ``.vtk``, ``.surf.gii``/``.gii``/
        ``.gii.gz`` or a FreeSurfer surface (``lh.pial``, ``rh.white``, ...);
        through trimesh (see :mod:`meshlevel.io.scene`): ``.glb``, ``.gltf``,
        ``.3mf``, ``.dae``, ``.zae``, ``.3dxml``, ``.xaml``.

    Returns
    -------
    Surface
        vertices (#V, 3) float64 in the file's world coordinates, faces
        (#F, 3) int64 (polygons fan-triangulated), fields and kinds as the
        format provides them (see each format module), ``source=path``.

    Raises
    ------
    UsageError
        Missing file, unknown extension, or a data file instead of a mesh.
    DataError
        Corrupt, truncated or unsupported content; NaN/inf coordinates; face
        indices out of range.
    """
    path = os.fspath(path)
    check_input_file(path)
    fmt = _paths.mesh_format(path)
    if fmt is None or fmt == "freesurfer":
        sniff = _paths.sniff_freesurfer(path)
        if sniff == "curv" or (fmt is None and _paths.data_format(path)):
            raise UsageError(f"{path} is a per-vertex data file, not a mesh (give it as a field)")
        if sniff == "surface":
            fmt = "freesurfer"
        elif fmt is None:
            _refuse_cifti(path)
            raise _unknown(path, "mesh", _paths.MESH_EXTENSIONS_TEXT)
        else:
            raise DataError(f"cannot read {path} as a FreeSurfer surface: no FreeSurfer magic number")
    try:
        with np.errstate(all="ignore"):  # damaged values are refused below, not warned about
            surface = format_named(fmt).read(path)
    except MeshlevelError:
        raise
    except Exception as err:  # any failure on a bad file is the file's fault
        raise DataError(f"cannot read {path} as {format_named(fmt).title}: {one_line(err)}") from err
    check_geometry(surface.vertices, surface.faces, path)
    for name, values in surface.fields.items():
        if values.shape[0] != surface.n_vertices:
            raise DataError(
                f"{path}: field '{name}' has {values.shape[0]} values "
                f"but the mesh has {surface.n_vertices} vertices"
            )
    surface.source = path
    return surface


def write_surface(surface: Surface, path: str) -> None:
    """Write a mesh (and, where the format holds them, its fields) atomically.

    Parameters
    ----------
    surface : Surface
        The mesh.
    path : str
        Output file; the format follows the name.  PLY and VTK store all
        fields with names and kinds (colours as 8-bit); GIfTI ``.surf.gii``,
        FreeSurfer, OBJ, OFF and STL store geometry only.

    Raises
    ------
    UsageError
        Unknown or data-file extension, missing output folder.
    DataError
        The surface cannot be expressed in the format (e.g. a field name that
        collides with a PLY coordinate property).
    """
    path = os.fspath(path)
    fmt = _paths.mesh_format(path)
    if fmt is None:
        if _paths.data_format(path):
            raise UsageError(f"{path} names a per-vertex data file; a mesh needs one of: {_paths.MESH_EXTENSIONS_TEXT}")
        raise _unknown(path, "mesh", _paths.MESH_EXTENSIONS_TEXT)
    form = format_named(fmt)
    if form.write is None:
        raise UsageError(
            f"writing {os.path.splitext(path)[1]} is not supported ({path}: read only, through {form.via}); "
            f"write one of: {_paths.WRITABLE_MESH_TEXT}"
        )
    with atomic_output(path) as tmp, _write_errors(path):
        form.write(surface, tmp, path)


@contextlib.contextmanager
def _write_errors(path: str):
    """Writers' exceptions as user-facing errors: bad values are data errors, the file system's
    refusals (no space, read-only, permission) environment errors about ``path``."""
    try:
        yield
    except ValueError as err:
        raise DataError(f"cannot write {path}: {one_line(err)}") from err
    except OSError as err:
        raise from_os_error(err, path, "write") from err


def read_field(path: str, n_vertices: int | None = None) -> np.ndarray:
    """Read a per-vertex data file: :func:`read_field_and_header`'s values."""
    return read_field_and_header(path, n_vertices)[0]


def read_field_and_header(path: str, n_vertices: int | None = None) -> tuple[np.ndarray, DataHeader | None]:
    """Read a per-vertex data file, and its header where the format has one worth keeping.

    Parameters
    ----------
    path : str
        ``.npy``, ``.txt``/``.csv``, GIfTI ``.func.gii``/``.shape.gii``/
        ``.label.gii`` (or any ``.gii``/``.gii.gz`` with data arrays), a
        FreeSurfer curv file (``lh.thickness``, ``*.curv``, ``*.sulc``, ...),
        ``.mgh``/``.mgz``, a FreeSurfer annotation ``.annot`` (label
        indices: see :func:`meshlevel.io.freesurfer.read_annot`).
    n_vertices : int, optional
        The mesh's vertex count; a different length raises DataError.

    Returns
    -------
    values : (#V,) or (#V, K) float64
        NaNs are returned as read.
    header : DataHeader or None
        GIfTI (intents, file and array metadata) and MGH/MGZ (TR, geometry): what
        :func:`write_field` copies onto a result of the same format; None for the others.

    Raises
    ------
    UsageError
        Missing file, unknown extension, or a mesh file instead of data.
    DataError
        Corrupt content, or a length different from ``n_vertices``.
    """
    path = os.fspath(path)
    check_input_file(path)
    fmt = _paths.data_format(path)
    mesh = _paths.mesh_format(path)
    if fmt is None and mesh == "gifti" and ".surf.gii" not in path.lower():
        fmt = "gifti-data"  # a plain .gii / .gii.gz (nilearn's sulc_left.gii.gz): use its data arrays
    if fmt is None or fmt == "curv":
        sniff = _paths.sniff_freesurfer(path)
        if sniff == "surface" and fmt == "curv" and _paths.freesurfer_magic(path) == _paths.NEW_CURV_MAGIC:
            sniff = "curv"  # a curv name and the curv magic: a curv file, whole or cut short (read_curv says)
        if sniff == "surface" or (fmt is None and mesh not in (None, "freesurfer")):
            raise UsageError(f"{path} is a mesh, not a per-vertex data file")
        if sniff == "curv":
            fmt = "curv"
        elif fmt is None:
            _refuse_cifti(path)
            raise _unknown(path, "data", _paths.DATA_EXTENSIONS_TEXT)
    header = None
    form = format_named(fmt)
    try:
        with np.errstate(all="ignore"):  # NaNs are returned as read, casts of damaged values refused later
            if form.read_header is not None:
                values, header = form.read_header(path)
                values = as_field(values)
            else:
                values = as_field(form.read(path))
    except MeshlevelError:
        raise
    except Exception as err:  # any failure on a bad file is the file's fault
        raise DataError(f"cannot read {path} as {form.title}: {one_line(err)}") from err
    if values.ndim not in (1, 2):
        raise DataError(f"{path}: data of shape {values.shape} is not one row per vertex")
    if n_vertices is not None:
        if values.ndim == 2 and values.shape[0] == 1 and values.shape[1] == n_vertices != 1:
            values = values[0]  # a single text row holding one value per vertex
        if values.shape[0] != n_vertices:
            raise DataError(f"field in {path} has {values.shape[0]} values but the mesh has {n_vertices} vertices")
    return values, header


def stored_precision(path: str) -> str:
    """The precision :func:`write_field` stores values in at ``path`` (vocabulary.PRECISIONS): "float32" for
    GIfTI, MGH/MGZ and FreeSurfer curv data files, "float64" for every other name (``.npy``, text, meshes)."""
    fmt = _paths.data_format(os.fspath(path))
    return format_named(fmt).precision if fmt is not None else "float64"


def write_field(values: np.ndarray, path: str, header: DataHeader | None = None) -> None:
    """Write per-vertex values atomically; the format follows the name.

    ``header`` (from :func:`read_field_and_header`) is copied onto the output when it is of the
    header's format with as many columns: a GIfTI's intents and metadata, an MGH's TR and geometry.

    Parameters
    ----------
    values : (#V,) or (#V, K) array
    path : str
        ``.npy`` (float64), ``.txt``/``.csv`` (17 digits), ``.func.gii``/
        ``.shape.gii`` (float32 GIfTI), ``.mgh``/``.mgz`` (float32), or a
        FreeSurfer curv file (float32, one column): ``*.curv``,
        ``*.thickness``, ``*.sulc``, ... or a name without an extension.

    Raises
    ------
    UsageError
        Unknown or mesh extension, missing output folder.
    DataError
        Values that the format cannot hold (e.g. several columns in a curv file).
    """
    path = os.fspath(path)
    values = np.asarray(values)
    if values.ndim not in (1, 2):
        raise DataError(f"per-vertex values must be (#V,) or (#V, K), got shape {values.shape}")
    fmt = _paths.data_format(path)
    if fmt is None:
        mesh = _paths.mesh_format(path)
        name_parts = os.path.basename(path).lower().split(".")
        has_surface_word = any(p.startswith(w) for p in name_parts[1:] for w in _paths.SURF_WORDS)
        if mesh == "freesurfer" and not has_surface_word:
            fmt = "curv"  # no (known) extension: FreeSurfer's own overlay format
        elif mesh is not None:
            raise UsageError(f"{path} names a mesh; per-vertex data needs one of: {_paths.DATA_EXTENSIONS_TEXT}")
        else:
            raise _unknown(path, "data", _paths.DATA_EXTENSIONS_TEXT)
    form = format_named(fmt)
    if form.write is None:
        said = max((suf for suf in form.suffixes if path.lower().endswith(suf)), key=len, default=form.shown)
        raise UsageError(f"writing {said} is not supported ({path}); write one of: "
                         f"{', '.join(f.shown for f in formats_of(DATA) if f.write is not None)}")
    if fmt != "gifti-data":  # GIfTI converts each array to float32 as it writes it: no float64 copy of float32 data
        values = np.asarray(values, dtype=np.float64)
    with atomic_output(path) as tmp, _write_errors(path):
        form.write(values, tmp, path, header)
