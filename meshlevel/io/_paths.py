"""Which format a path is, from its name (and, for FreeSurfer names, its first bytes).

Meshes
    ``.ply .obj .off .stl .vtk``; GIfTI ``.surf.gii``/``.gii``/``.gii.gz``;
    read only, through trimesh: ``.glb .gltf .3mf .3dxml .xaml .dae .zae``;
    FreeSurfer surfaces: names without an extension, ``lh.*``/``rh.*``, or
    with a surface word (``pial``, ``white``, ``inflated``, ``orig``,
    ``smoothwm``, ``sphere``, ``midthickness``, ...).
Data (per-vertex fields)
    ``.npy .txt .csv``; GIfTI ``.func.gii .shape.gii .label.gii`` (optionally
    ``.gz``); ``.mgh .mgz``; FreeSurfer annotations ``.annot`` (read only);
    FreeSurfer curv files: a name with a curv word
    (``curv``, ``thickness``, ``sulc``, ``area``, ``volume``, ``jacobian_white``,
    ``H``, ``K``, ...), e.g. ``lh.thickness``, ``sub01.sulc``, ``lh.area.pial``.

Known bugs / limitations
    * ``lh.pial`` (surface) and ``lh.curv`` (data) differ only by name; a
      curv word anywhere after the first dot wins (``lh.area.pial`` is data).
      When reading, FreeSurfer's magic number decides (0xFFFFFE / 0xFFFFFD
      triangle / quad surface, 0xFFFFFF plus a matching size: new curv).
"""

from __future__ import annotations

import os

from .cifti_names import is_cifti_name
from .formats import DATA, FORMATS, MESH, VOLUME, format_named, formats_of

#: suffix -> format key, derived from the registry (io.formats.FORMATS).
MESH_SUFFIXES = {suf: f.name for f in formats_of(MESH) for suf in f.suffixes}
DATA_SUFFIXES = {suf: f.name for f in formats_of(DATA) for suf in f.suffixes}
# Name parts that mark a FreeSurfer per-vertex data (curv/"morph") file.
CURV_WORDS = ("curv", "thickness", "sulc", "area", "volume", "jacobian", "avg_curv", "h", "k")
# Name parts that mark a FreeSurfer surface (prefix match: pial_semi_inflated, orig.nofix).
SURF_WORDS = (
    "pial",
    "white",
    "inflated",
    "orig",
    "smoothwm",
    "sphere",
    "qsphere",
    "midthickness",
    "graymid",
    "mid",
    "reg",
)
# Things we refuse by name because they look like ours but are not.
_OTHER = (".nii", ".nii.gz", ".npz", ".label", ".patch", ".gz")


def _shown(kind: str, writable: bool | None = None) -> str:
    """The registry's formats of ``kind`` as a help text lists them (``writable``: only those written
    (True), only the read-only ones (False), or all (None))."""
    return ", ".join(f.shown for f in formats_of(kind) if writable is None or (f.write is not None) == writable)


MESH_EXTENSIONS_TEXT = f"{_shown(MESH, True)}, and read only: {_shown(MESH, False)}"
WRITABLE_MESH_TEXT = _shown(MESH, True)
DATA_EXTENSIONS_TEXT = f"{_shown(DATA, True)}, and read only: {_shown(DATA, False)}"

TRIANGLE_MAGIC = 0xFFFFFE
QUAD_MAGIC = 0xFFFFFF
NEW_QUAD_MAGIC = 0xFFFFFD
NEW_CURV_MAGIC = 0xFFFFFF


def _name(path: str) -> str:
    return os.path.basename(os.fspath(path)).lower()


def _suffix_match(name: str, table: dict[str, str]) -> str | None:
    # Longest suffix first so ".func.gii" beats ".gii".
    for suf in sorted(table, key=len, reverse=True):
        if name.endswith(suf) and len(name) > len(suf):
            return table[suf]
    return None


def _parts(name: str) -> list[str]:
    return [p for p in name.split(".") if p]


def is_curv_name(path: str) -> bool:
    """A FreeSurfer curv-format data name such as ``lh.thickness`` or ``x.sulc``."""
    parts = _parts(_name(path))
    if len(parts) < 2:
        return False
    for p in parts[1:]:
        if p in ("h", "k"):
            return True
        if any(p.startswith(w) for w in CURV_WORDS if len(w) > 1):
            return True
    return False


def is_freesurfer_surface_name(path: str) -> bool:
    """A FreeSurfer geometry name: no extension, ``lh.*``/``rh.*``, or a surface word."""
    name = _name(path)
    if _suffix_match(name, MESH_SUFFIXES) or _suffix_match(name, DATA_SUFFIXES):
        return False
    if is_curv_name(name) or any(name.endswith(s) for s in _OTHER):
        return False
    parts = _parts(name)
    if "." not in name.strip("."):
        return True
    if parts[0] in ("lh", "rh"):
        return True
    return any(p.startswith(w) for p in parts[1:] for w in SURF_WORDS)


def _is_gifti_data_name(name: str) -> bool:
    # "lh.thickness.gii": a plain .gii whose stem is a curv name holds data.
    for suf in (".gii", ".gii.gz"):
        if name.endswith(suf) and not name.endswith(".surf" + suf):
            return is_curv_name(name[: -len(suf)])
    return False


def mesh_format(path: str) -> str | None:
    """Format key of a mesh path by name (io.formats: ply, gifti, freesurfer, ...), or None."""
    name = _name(path)
    if _suffix_match(name, DATA_SUFFIXES) or _is_gifti_data_name(name):
        return None
    fmt = _suffix_match(name, MESH_SUFFIXES)
    if fmt:
        return fmt
    if is_freesurfer_surface_name(name):
        return "freesurfer"
    return None


def data_format(path: str) -> str | None:
    """Format key of a data path by name (io.formats: npy, gifti-data, mgh, curv, ...), or None."""
    name = _name(path)
    fmt = _suffix_match(name, DATA_SUFFIXES)
    if fmt:
        return fmt
    if _is_gifti_data_name(name):
        return "gifti-data"
    if _suffix_match(name, MESH_SUFFIXES):
        return None
    if is_curv_name(name):
        return "curv"
    return None


def is_data_path(path: str) -> bool:
    """Whether an output path names a per-vertex data file rather than a mesh.

    Decided by name only: ``.npy .txt .csv .func.gii .shape.gii .label.gii
    .mgh .mgz`` and FreeSurfer curv names (``lh.thickness``, ``*.curv``,
    ``*.sulc``, ``*.thickness``, ...).
    """
    return data_format(path) is not None


def is_mesh_path(path: str) -> bool:
    """Whether a path names a mesh file (see the module docstring for the names)."""
    return mesh_format(path) is not None


def freesurfer_magic(path: str) -> int | None:
    """The first three bytes of a file as a big-endian number (FreeSurfer's magic), or None."""
    try:
        with open(path, "rb") as f:
            head = f.read(3)
    except OSError:
        return None
    return int.from_bytes(head, "big") if len(head) == 3 else None


def is_writable_mesh_path(path: str) -> bool:
    """Whether a path names a mesh format we can write (the read-only trimesh formats cannot be).

    Lets a caller refuse an output such as ``out.glb`` before any work is done.

    Examples
    --------
    >>> is_writable_mesh_path("out.ply"), is_writable_mesh_path("out.glb")
    (True, False)
    """
    fmt = mesh_format(path)
    return fmt is not None and format_named(fmt).write is not None


def sniff_freesurfer(path: str) -> str | None:
    """``"surface"``, ``"curv"`` or None from a FreeSurfer file's magic number."""
    try:
        with open(path, "rb") as f:
            head = f.read(15)
        size = os.path.getsize(path)
    except OSError:
        return None
    if len(head) < 3:
        return None
    magic = int.from_bytes(head[:3], "big")
    if magic in (TRIANGLE_MAGIC, NEW_QUAD_MAGIC):
        return "surface"
    if magic == NEW_CURV_MAGIC and len(head) == 15:
        nvert = int.from_bytes(head[3:7], "big")
        per_vertex = int.from_bytes(head[11:15], "big")
        if per_vertex >= 1 and size == 15 + 4 * nvert * per_vertex:
            return "curv"
        # The old quad surface format shares the magic number.
        return "surface"
    return None


VOLUME_SUFFIXES = tuple(suf for f in formats_of(VOLUME) for suf in f.suffixes)
#: Every registered suffix, the longest first.
ALL_SUFFIXES = tuple(sorted({suf for fmt in FORMATS for suf in fmt.suffixes}, key=len, reverse=True))


def drop_suffix(name: str) -> str:
    """The file name without the longest registered format suffix it ends with (``lh.thickness.mgh`` ->
    ``lh.thickness``, ``s.surf.gii`` -> ``s``); a name without one (FreeSurfer ``lh.white``) as it is."""
    low = name.lower()
    for suf in ALL_SUFFIXES:
        if low.endswith(suf) and len(name) > len(suf):
            return name[: -len(suf)]
    return name

def is_volume_path(path: str) -> bool:
    """Whether a path names a level-set / volume file: ``.npz``, ``.nii``, ``.nii.gz`` (not a CIFTI name)."""
    return _name(path).lower().endswith(VOLUME_SUFFIXES) and not is_cifti_name(path)
