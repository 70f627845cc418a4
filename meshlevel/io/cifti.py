"""CIFTI-2 dense files (grayordinates) through nibabel's ``cifti2``: read, check, write back in kind.

A dense CIFTI-2 file (HCP's and fMRIPrep's ``*_den-91k_bold.dtseries.nii``) is a NIfTI-2 file whose
data is a (maps, grayordinates) matrix and whose XML extension describes its two axes: along the
rows a series (``.dtseries.nii``: frames with a start, a step and a unit), scalar maps
(``.dscalar.nii``: names and metadata) or label maps (``.dlabel.nii``: label tables); along the
columns a brain-model axis, the grayordinates: for each structure either the vertices of a surface
(``CIFTI_STRUCTURE_CORTEX_LEFT``: which vertices of a mesh of how many) or the voxels of a volume
(``CIFTI_STRUCTURE_THALAMUS_LEFT``: their indices on a grid with one affine).

read_cifti(path) -> CiftiFile
    The file's matrix and its headers, the structures listed and checked (see Raises).
write_cifti(values, path, like)
    ``values`` with the headers of ``like``: the NIfTI-2 header and the XML extension are those of the
    input (nibabel writes the same header objects back), only the data differ.
is_cifti_name(path)
    Whether a name ends like a CIFTI-2 file (meshlevel.io._paths).

Only dense files with a brain-model axis along the columns are read: ``.dtseries.nii``,
``.dscalar.nii`` and ``.dlabel.nii`` (whose maps hold label keys: readable as labels, refused as data
to smooth by :func:`meshlevel.cifti_smooth.smooth_cifti`).

See also: meshlevel.cifti_smooth (smoothing every structure), wb_command -cifti-smoothing.

References
----------
CIFTI-2 file format specification, https://www.nitrc.org/projects/cifti/ (2014).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DataError, UsageError
from ._common import check_declared_size, check_input_file, quiet_nibabel
from .cifti_names import is_cifti_name

#: The dense CIFTI kinds meshlevel reads, by file name ending, and what their map axis is.
DENSE_KINDS = {".dtseries.nii": "series", ".dscalar.nii": "scalar", ".dlabel.nii": "label"}
#: A surface structure's affine is oblique when an off-diagonal entry exceeds this fraction of the largest one.
OBLIQUE_TOL = 1e-6


def cifti_kind(path: str) -> str | None:
    """``"series"``, ``"scalar"`` or ``"label"`` from a dense CIFTI file name, None for any other name."""
    low = os.path.basename(os.fspath(path)).lower()
    return next((k for s, k in DENSE_KINDS.items() if low.endswith(s)), None)


@dataclass(frozen=True)
class CiftiStructure:
    """One structure of a brain-model axis.

    Attributes
    ----------
    name : the CIFTI structure name, e.g. ``CIFTI_STRUCTURE_CORTEX_LEFT``
    surface : True for vertices of a surface, False for voxels of the volume
    columns : slice of the grayordinates (the matrix's columns) the structure holds
    vertices : (#S,) int64 vertex indices on the surface (surface structures), else None
    n_surface_vertices : the vertex count of the surface they belong to (surface structures), else 0
    voxels : (#S, 3) int64 voxel indices i, j, k on the volume grid (volume structures), else None
    """

    name: str
    surface: bool
    columns: slice
    vertices: np.ndarray | None = None
    n_surface_vertices: int = 0
    voxels: np.ndarray | None = None

    @property
    def size(self) -> int:
        """Grayordinates of the structure (vertices or voxels)."""
        return self.columns.stop - self.columns.start

    @property
    def short_name(self) -> str:
        """The name without ``CIFTI_STRUCTURE_`` (``CORTEX_LEFT``)."""
        return self.name.removeprefix("CIFTI_STRUCTURE_")


@dataclass(frozen=True, eq=False)
class CiftiFile:
    """A dense CIFTI-2 file as read.

    Attributes
    ----------
    path : the file read
    kind : "series", "scalar" or "label" (the map axis)
    values : (maps, grayordinates) array in the file's dtype (float32 for HCP and fMRIPrep)
    structures : tuple of CiftiStructure in the file's order
    volume_shape : (3,) the voxel grid's shape, or None without volume structures
    volume_affine : (4, 4) the grid's voxel-to-world affine (mm), or None
    header : nibabel's Cifti2Header (the XML extension), written back unchanged
    nifti_header : nibabel's Nifti2Header, written back unchanged
    """

    path: str
    kind: str
    values: np.ndarray
    structures: tuple[CiftiStructure, ...]
    volume_shape: tuple[int, int, int] | None
    volume_affine: np.ndarray | None
    header: Any
    nifti_header: Any

    @property
    def n_maps(self) -> int:
        """Rows of the matrix: frames of a series, scalar or label maps."""
        return int(self.values.shape[0])

    @property
    def map_axis(self):
        """nibabel's axis along the rows (SeriesAxis, ScalarAxis or LabelAxis)."""
        return self.header.get_axis(0)

    @property
    def voxel_size(self) -> np.ndarray | None:
        """(3,) the grid's spacing in mm (the affine is not oblique: read_cifti checked), or None."""
        return None if self.volume_affine is None else np.abs(np.diag(self.volume_affine)[:3])

    def describe(self) -> dict:
        """For reports and ``info``: kind, maps (with the series' start, step and unit), every structure."""
        out: dict = {"kind": self.kind, "maps": self.n_maps, "dtype": str(self.values.dtype),
                     "grayordinates": int(self.values.shape[1])}
        axis = self.map_axis
        if self.kind == "series":
            out.update(start=float(axis.start), step=float(axis.step), unit=str(axis.unit))
        else:
            out["map_names"] = [str(n) for n in axis.name[:10]]
        out["structures"] = [
            {"name": s.short_name, "model": "surface" if s.surface else "volume", "count": s.size,
             **({"surface_vertices": s.n_surface_vertices} if s.surface else {})} for s in self.structures]
        if self.volume_shape is not None:
            out["volume"] = {"shape": list(self.volume_shape), "voxel_size": self.voxel_size.tolist()}
        return out


def read_cifti(path: str) -> CiftiFile:
    """Read a dense CIFTI-2 file (``.dtseries.nii``, ``.dscalar.nii``, ``.dlabel.nii``).

    Returns
    -------
    CiftiFile
        Its (maps, grayordinates) values in the file's dtype and its headers.

    Raises
    ------
    UsageError
        A missing file, or a name that is not a dense CIFTI kind meshlevel reads.
    DataError
        A file nibabel cannot read as CIFTI-2, no brain-model axis along the columns, a map axis of
        another kind than the name says, a volume part whose affine is oblique (rotated: the voxel
        graph's spacing would not be the grid's axes), a voxel or a vertex listed twice (overlapping
        structures), vertex indices outside their surface; each one line naming the file.
    """
    import nibabel as nib
    from nibabel import cifti2

    path = os.fspath(path)
    check_input_file(path)
    kind = cifti_kind(path)
    if kind is None:
        raise UsageError(f"{path}: meshlevel reads the dense CIFTI files .dtseries.nii, .dscalar.nii and "
                         ".dlabel.nii")
    try:
        with quiet_nibabel():
            img = nib.load(path)
    except Exception as err:  # nibabel raises many kinds for a bad file
        raise DataError(f"cannot read {path} as CIFTI-2: {' '.join(str(err).split())[:200]}") from None
    if not isinstance(img, cifti2.Cifti2Image):
        raise DataError(f"{path} is not a CIFTI-2 file (no CIFTI-2 extension in a NIfTI-2 header)")
    try:
        rows, cols = img.header.get_axis(0), img.header.get_axis(1)
    except Exception as err:
        raise DataError(f"{path}: its CIFTI-2 axes cannot be read: {' '.join(str(err).split())[:200]}") from None
    wanted = {"series": cifti2.SeriesAxis, "scalar": cifti2.ScalarAxis, "label": cifti2.LabelAxis}[kind]
    if not isinstance(cols, cifti2.BrainModelAxis):
        raise DataError(f"{path}: no brain-model axis (grayordinates) along its columns, a dense file needs one")
    if not isinstance(rows, wanted):
        raise DataError(f"{path}: its maps are a {type(rows).__name__}, but the name says {kind} maps")
    shape = tuple(int(s) for s in img.shape)
    if len(shape) != 2 or shape != (len(rows), len(cols)):
        raise DataError(f"{path}: data of shape {shape} does not match its axes ({len(rows)} by {len(cols)})")
    check_declared_size(path, shape[0] * shape[1], int(np.dtype(img.get_data_dtype()).itemsize), "its header")
    structures = tuple(_structures(path, cols))
    affine = shape3 = None
    if any(not s.surface for s in structures):
        affine = np.asarray(cols.affine, dtype=np.float64)
        shape3 = tuple(int(s) for s in cols.volume_shape)
        _check_volume(path, affine, shape3, structures)
    try:
        with quiet_nibabel():
            values = np.asarray(img.dataobj)
    except Exception as err:
        raise DataError(f"cannot read {path}'s data: {' '.join(str(err).split())[:200]}") from None
    return CiftiFile(path, kind, values, structures, shape3, affine, img.header, img.nifti_header)


def _structures(path: str, axis) -> list[CiftiStructure]:
    """The structures of a BrainModelAxis, each checked: vertices within their surface, none twice."""
    out = []
    for name, cols, model in axis.iter_structures():
        name = str(name)
        start, stop, _ = cols.indices(len(axis))
        columns = slice(start, stop)
        if model.volume_mask.all():
            out.append(CiftiStructure(name, False, columns, voxels=np.asarray(model.voxel, dtype=np.int64)))
            continue
        if model.volume_mask.any():
            raise DataError(f"{path}: structure {name} mixes surface vertices and voxels")
        vertices = np.asarray(model.vertex, dtype=np.int64)
        n = int(axis.nvertices[name])
        if vertices.size and (vertices.min() < 0 or vertices.max() >= n):
            raise DataError(f"{path}: structure {name} lists vertices outside 0..{n - 1}")
        if np.unique(vertices).size != vertices.size:
            raise DataError(f"{path}: structure {name} lists a vertex twice")
        if any(s.name == name for s in out):
            raise DataError(f"{path}: structure {name} appears twice (its vertices overlap)")
        out.append(CiftiStructure(name, True, columns, vertices=vertices, n_surface_vertices=n))
    return out


def _check_volume(path: str, affine: np.ndarray, shape: tuple[int, int, int], structures) -> None:
    """Refuse an oblique (or singular) grid, voxels outside it and a voxel in two structures."""
    lin = affine[:3, :3]
    off = lin - np.diag(np.diag(lin))
    scale = float(np.abs(lin).max())
    if not np.all(np.isfinite(affine)) or scale == 0 or np.any(np.abs(np.diag(lin)) <= OBLIQUE_TOL * scale):
        raise DataError(f"{path}: the volume part's affine is singular or not finite")
    if np.abs(off).max() > OBLIQUE_TOL * scale:
        raise DataError(f"{path}: the volume part's affine is oblique (its voxel axes are rotated against the "
                        "world's): smoothing on the voxel grid needs axis-aligned voxels; resample it first")
    if any(n <= 0 for n in shape) or int(np.prod(shape, dtype=object)) >= 2**62:
        raise DataError(f"{path}: the volume grid {shape} is empty or beyond any memory")
    voxels = [s.voxels for s in structures if not s.surface]
    ijk = np.concatenate(voxels) if voxels else np.zeros((0, 3), np.int64)
    if ijk.size and (ijk.min() < 0 or np.any(ijk.max(axis=0) >= np.asarray(shape))):
        raise DataError(f"{path}: voxels outside the volume grid {shape}")
    linear = np.ravel_multi_index(ijk.T, shape)
    unique, counts = np.unique(linear, return_counts=True)
    if np.any(counts > 1):
        twice = unique[counts > 1]
        owner = [s.short_name for s in structures if not s.surface
                 and np.isin(np.ravel_multi_index(s.voxels.T, shape), twice).any()]
        raise DataError(f"{path}: {twice.size} voxels belong to more than one structure ({', '.join(owner)}): "
                        "the structures overlap")


def write_cifti(values: np.ndarray, path: str, like: CiftiFile) -> None:
    """Write (maps, grayordinates) ``values`` to ``path`` with the axes and headers of ``like``.

    The values are cast to ``like``'s dtype (a float32 input stays float32); the NIfTI-2 header and the
    CIFTI-2 XML are ``like``'s (the same nibabel objects written again: names, units, step, metadata and
    label tables as read). ``path`` is written as given (callers pass a temporary: meshlevel.io.atomic).
    """
    from nibabel import cifti2

    values = np.asarray(values)
    if values.shape != like.values.shape:
        raise DataError(f"cannot write {path}: values of shape {values.shape}, the file's axes are "
                        f"{like.values.shape}")
    dtype = like.values.dtype if like.values.dtype.kind == "f" else np.dtype(np.float32)
    with quiet_nibabel():
        img = cifti2.Cifti2Image(values.astype(dtype, copy=False), header=like.header,
                                 nifti_header=like.nifti_header)
        img.to_filename(path)


__all__ = ["CiftiFile", "CiftiStructure", "cifti_kind", "is_cifti_name", "read_cifti", "write_cifti", "DENSE_KINDS"]
