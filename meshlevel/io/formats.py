"""The format registry: one :class:`Format` per file format, the only place formats are listed.

FORMATS
    Every format meshlevel reads or writes, meshes, per-vertex data and
    volumes alike. The suffix tables of :mod:`._paths`, the dispatch of
    ``read_surface``/``write_surface``/``read_field``/``write_field``/
    ``referenced_files``, the help texts and the batch's suffixes are
    derived from it.
format_named(name) -> Format
    The format of a key ("ply", "gifti-data", ...).

Adding a format: one module holding its reader (and writer), one entry in
FORMATS, one test (tests/test_formats.py shows the pattern) — nothing else
changes.

See also: meshlevel.io (the public readers and writers), meshlevel.io._paths
(which format a path is).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from .cifti_names import CIFTI_SUFFIXES
from .freesurfer import (
    read_annot,
    read_curv,
    read_freesurfer_surface,
    read_mgh,
    read_mgh_header,
    write_curv,
    write_freesurfer_surface,
    write_mgh,
)
from .gifti import (
    external_files,
    read_gifti_data,
    read_gifti_data_header,
    read_gifti_surface,
    write_gifti_data,
    write_gifti_surface,
)
from .levelset import field_volume_files
from .obj_off_stl import read_obj, read_off, read_stl, write_obj, write_off, write_stl
from .ply import read_ply, write_ply
from .scene import external_files as scene_files
from .scene import read_scene
from .sidecar import read_npy, read_text, write_npy, write_text
from .vtk import read_vtk, write_vtk
from .vtu import read_vtu

__all__ = ["CIFTI", "DATA", "FORMATS", "MESH", "VOLUME", "Format", "format_named", "formats_of"]

MESH, DATA, VOLUME, CIFTI = "mesh", "data", "volume", "cifti"


@dataclass(frozen=True)
class Format:
    """One file format.

    Attributes
    ----------
    name : the key (``mesh_format``/``data_format`` return it)
    title : what a message calls a file of it ("cannot read x as {title}")
    kind : MESH, DATA, VOLUME or CIFTI (grayordinates: read by meshlevel.io.cifti)
    suffixes : lower-case file-name endings (the longest match wins); () for the FreeSurfer
        formats, which are known by their names' words and magic numbers (io._paths)
    shown : the suffixes as help texts write them
    read : mesh: path -> Surface; data: path -> (#V,) or (#V, K) values; None for volumes
        (meshlevel.io.levelset reads them)
    write : mesh: (surface, temporary, path) -> None; data: (values, temporary, path, header) ->
        None; None: read only
    read_header : data: path -> (values, DataHeader), for formats whose header a result keeps
    carries_fields : a mesh format storing per-vertex fields besides the geometry
    references : path -> the other files reading it opens (``referenced_files``)
    via : the library that reads it, said when a write is refused ("" for our own readers)
    precision : what a data format stores values in (vocabulary.PRECISIONS): the heat series of a
        result written to it stops at that precision's rounding unit
    """

    name: str
    title: str
    kind: str
    suffixes: tuple[str, ...]
    shown: str
    read: Callable | None = None
    write: Callable | None = None
    read_header: Callable | None = None
    carries_fields: bool = False
    references: Callable[[str], list[str]] | None = None
    via: str = ""
    precision: str = "float64"


def gifti_surface_writer(surface, tmp: str, path: str) -> None:
    write_gifti_surface(surface, tmp, gz=path.lower().endswith(".gz"))


def gifti_data_writer(values, tmp: str, path: str, header) -> None:
    low = path.lower()
    write_gifti_data(values, tmp, shape=".shape.gii" in low, gz=low.endswith(".gz"), header=header, name=path)


FORMATS: tuple[Format, ...] = (
    Format("ply", "PLY", MESH, (".ply",), ".ply", read_ply, lambda s, tmp, path: write_ply(s, tmp),
           carries_fields=True),
    Format("vtk", "VTK legacy", MESH, (".vtk",), ".vtk", read_vtk, lambda s, tmp, path: write_vtk(s, tmp),
           carries_fields=True),
    Format("obj", "OBJ", MESH, (".obj",), ".obj", read_obj, lambda s, tmp, path: write_obj(s, tmp)),
    Format("off", "OFF", MESH, (".off",), ".off", read_off, lambda s, tmp, path: write_off(s, tmp)),
    Format("stl", "STL", MESH, (".stl",), ".stl", read_stl, lambda s, tmp, path: write_stl(s, tmp)),
    Format("gifti", "GIfTI", MESH, (".surf.gii", ".surf.gii.gz", ".gii", ".gii.gz"), ".surf.gii/.gii/.gii.gz",
           read_gifti_surface, gifti_surface_writer, references=external_files),
    Format("freesurfer", "a FreeSurfer surface", MESH, (), "FreeSurfer surfaces (lh.pial, rh.white, *.inflated, "
           "... or no extension)", read_freesurfer_surface, lambda s, tmp, path: write_freesurfer_surface(s, tmp)),
    Format("scene", "a mesh (through trimesh)", MESH, (".glb", ".gltf", ".3mf", ".3dxml", ".xaml", ".dae", ".zae"),
           ".glb/.gltf/.3mf/.dae/.zae/.3dxml/.xaml", read_scene, references=scene_files, via="trimesh"),
    Format("vtu", "VTK XML UnstructuredGrid (through meshio)", MESH, (".vtu",), ".vtu", read_vtu,
           carries_fields=True, via="meshio"),
    Format("npy", "NumPy .npy", DATA, (".npy",), ".npy", read_npy, lambda v, tmp, path, h: write_npy(v, tmp)),
    Format("txt", "text", DATA, (".txt",), ".txt", read_text, lambda v, tmp, path, h: write_text(v, tmp, " ")),
    Format("csv", "CSV", DATA, (".csv",), ".csv", read_text, lambda v, tmp, path, h: write_text(v, tmp, ",")),
    Format("gifti-data", "GIfTI", DATA, (".func.gii", ".shape.gii", ".time.gii", ".func.gii.gz", ".shape.gii.gz",
           ".time.gii.gz"), ".func.gii/.shape.gii/.time.gii", read_gifti_data, gifti_data_writer,
           read_header=read_gifti_data_header, references=external_files, precision="float32"),
    Format("gifti-label", "GIfTI", DATA, (".label.gii", ".label.gii.gz"), ".label.gii", read_gifti_data,
           references=external_files),
    Format("mgh", "MGH", DATA, (".mgh", ".mgz"), ".mgh/.mgz", read_mgh,
           lambda v, tmp, path, h: write_mgh(v, tmp, header=h), read_header=read_mgh_header, precision="float32"),
    Format("curv", "a FreeSurfer curv file", DATA, (), "FreeSurfer curv files (lh.curv, lh.thickness, *.sulc, ...)",
           read_curv, lambda v, tmp, path, h: write_curv(v, tmp), precision="float32"),
    Format("annot", "a FreeSurfer annotation", DATA, (".annot",), "FreeSurfer .annot", read_annot),
    Format("npz", "a level set (.npz)", VOLUME, (".npz",), ".npz"),
    Format("nifti", "NIfTI", VOLUME, (".nii", ".nii.gz"), ".nii/.nii.gz", references=field_volume_files),
    Format("cifti", "CIFTI-2", CIFTI, CIFTI_SUFFIXES, ".dtseries.nii/.dscalar.nii"),
)

BY_NAME = {f.name: f for f in FORMATS}


def format_named(name: str) -> Format:
    """The registered format of key ``name`` (KeyError for an unknown key)."""
    return BY_NAME[name]


def formats_of(kind: str) -> tuple[Format, ...]:
    """The formats of one kind (MESH, DATA, VOLUME or CIFTI), in FORMATS' order."""
    return tuple(f for f in FORMATS if f.kind == kind)
