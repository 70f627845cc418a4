"""Meshes in formats our own readers lack (glTF/GLB, 3MF, COLLADA, ...), read through trimesh.

Reads
    ``.glb``, ``.gltf`` (with its ``.bin`` buffers and no further
    dependency), ``.3mf``, ``.3dxml``, ``.xaml`` (need lxml), ``.dae``,
    ``.zae`` (need pycollada) -- ``pip install 'meshlevel[formats]'`` brings
    both.  The file is loaded with ``trimesh.load_scene(path,
    process=False)``, so no vertex is merged, dropped or reordered; the
    scene's triangle meshes are placed by its node transforms (world
    coordinates) and concatenated in the file's mesh order (a mesh placed
    by several nodes appears once per node):

    * vertices (#V, 3) float64, faces (#F, 3) int64 as trimesh gives them
      (glTF primitives are triangles already; 3MF/COLLADA polygons are
      triangulated by trimesh);
    * vertex colours (trimesh ``visual.kind == "vertex"``, e.g. glTF
      ``COLOR_0``) -> an ``"rgb"`` field (#V, 3) in [0, 1] (8-bit values /
      255, like PLY colours) with kind ``"rgb"``, and ``"alpha"`` (#V,) when
      any vertex is not opaque;
    * other per-vertex attributes trimesh exposes (``vertex_attributes``,
      e.g. glTF custom attributes ``_TEMPERATURE``) -> fields named as in the
      file: (#V,) scalar or (#V, K) vector.
Writes
    nothing: these formats are read only (write ``.ply`` to keep fields).
Other files
    A ``.gltf``/``.glb`` names its buffers and images by URI, a ``.dae`` its
    texture images: :func:`external_files` lists those, and trimesh is given a
    resolver that serves exactly them, each held to the rule of
    :func:`meshlevel.io._common.confined_path` (relative, resolving inside the
    file's folder): an absolute name, ``../`` or a symlink out of the folder is
    refused (DataError), and nothing else is opened (trimesh's own resolver
    would fall back to a name's last component).  ``data:`` URIs are read
    from the file itself.  3MF, ZAE and 3DXML are zip archives that hold
    their parts.

Our own PLY, OBJ, OFF, STL, VTK, GIfTI and FreeSurfer readers stay in use for
those formats: they are stricter on bad geometry and keep the file's vertex
order without a scene graph in between (tests/test_corpus.py compares them
with the reference libraries).

Known bugs / limitations
    * trimesh stores vertex colours as 8 bits: float glTF colours come back
      rounded to multiples of 1/255.
    * Texture colours (UV-mapped images) are not per-vertex data and are not
      read; nor are point clouds or lines inside a scene (only triangle
      meshes count).
    * A scene whose meshes carry different attributes keeps only what every
      mesh has: no ``"rgb"`` unless all meshes have vertex colours (trimesh
      would give the others a default grey), and the vertex attributes
      trimesh keeps when concatenating.
"""

from __future__ import annotations

import json
import os

import numpy as np

from ..errors import DataError, UsageError
from ..geometry.surface import Surface
from ._common import as_field, confined_path

#: Extension -> (format name, the optional package trimesh needs for it, or None).
FORMATS = {
    ".glb": ("glTF binary", None),
    ".gltf": ("glTF", None),
    ".3mf": ("3MF", "lxml"),
    ".3dxml": ("3DXML", "lxml"),
    ".xaml": ("XAML", "lxml"),
    ".dae": ("COLLADA", "collada"),
    ".zae": ("COLLADA (zipped)", "collada"),
}


def _needs(path: str) -> str | None:
    low = path.lower()
    for suffix, (_, module) in FORMATS.items():
        if low.endswith(suffix):
            return module
    return None


_GLB_MAGIC = b"glTF"
_WHAT = "referenced file"


def _gltf_header(path: str) -> dict | None:
    """The JSON of a ``.gltf`` file or of a ``.glb``'s first chunk, or None if there is none."""
    with open(path, "rb") as f:
        head = f.read(20)
        if head[:4] == _GLB_MAGIC:
            if len(head) < 20 or head[16:20] != b"JSON":
                return None
            n = int.from_bytes(head[12:16], "little")
            if n > os.path.getsize(path):
                return None
            text = f.read(n)
        else:
            text = head + f.read()
    tree = json.loads(text.decode("utf-8"))
    return tree if isinstance(tree, dict) else None


def _uris(path: str) -> list[str]:
    """The names (not ``data:`` URIs) a glTF/GLB file's buffers and images, or a COLLADA file's
    images, give for files beside it, in file order, as written (trimesh does not decode them)."""
    low = path.lower()
    names: list[str] = []
    if low.endswith((".gltf", ".glb")):
        tree = _gltf_header(path) or {}
        for key in ("buffers", "images"):
            items = tree.get(key, [])
            for item in items if isinstance(items, list) else []:
                uri = item.get("uri") if isinstance(item, dict) else None
                if isinstance(uri, str) and "base64," not in uri:  # trimesh decodes those itself
                    names.append(uri)
    elif low.endswith(".dae"):
        from xml.parsers import expat

        stack: list[str] = []
        text: list[str] = []

        def local(tag: str) -> str:
            return tag.rsplit("}", 1)[-1].rsplit(" ", 1)[-1]

        def start(tag, attrs):
            stack.append(local(tag))
            text.clear()

        def end(tag):
            # pycollada's CImage: the text of <image><init_from> (COLLADA 1.4) or <init_from><ref> (1.5)
            if stack[-2:] == ["image", "init_from"] or stack[-3:] == ["image", "init_from", "ref"]:
                name = "".join(text).strip()
                if name:
                    names.append(name)
            stack.pop()
            text.clear()

        parser = expat.ParserCreate(namespace_separator=" ")
        parser.StartElementHandler, parser.EndElementHandler = start, end
        parser.CharacterDataHandler = text.append
        with open(path, "rb") as f:
            parser.ParseFile(f)
    return list(dict.fromkeys(names))


def external_files(path: str) -> list[str]:
    """The files beside it that :func:`read_scene` reads for ``path`` (glTF buffers and images,
    COLLADA texture images), as ``os.path.join(os.path.dirname(path), name)``, in file order.

    Only names that resolve inside the file's folder are listed (the others are refused by the
    reader). A file that cannot be parsed gives ``[]`` (the reader reports what is wrong).
    """
    out = []
    try:
        names = _uris(path)
    except Exception:  # any failure on a bad file is reported by the reader
        return []
    for name in names:
        try:
            out.append(confined_path(path, name, _WHAT))
        except DataError:
            continue
    return out


def _resolver(path: str):
    """A trimesh resolver serving the files :func:`external_files` lists for ``path`` and no other:
    a name outside the file's folder is a DataError, any name the file does not declare is refused."""
    import trimesh.resolvers

    allowed = {}
    for name in _uris(path):
        allowed[name] = confined_path(path, name, _WHAT)  # DataError for a name outside the folder

    class Declared(trimesh.resolvers.Resolver):
        def __init__(self) -> None:
            pass

        def get(self, name: str) -> bytes:
            target = allowed.get(name)
            if target is None:
                raise DataError(f"{path}: asks for {name!r}, which it does not name as a buffer or image: refused")
            with open(target, "rb") as f:
                return f.read()

        def write(self, name: str, data) -> None:
            raise DataError(f"{path}: reading it may not write {name!r}")

        def namespaced(self, namespace: str):
            raise DataError(f"{path}: asks for the folder {namespace!r}: refused")

        def keys(self):
            return iter(allowed)

    return Declared()


def read_scene(path: str) -> Surface:
    """Read the triangle meshes of a glTF/GLB, 3MF, COLLADA, ... file as one surface.

    Parameters
    ----------
    path : str
        A file with one of the extensions in :data:`FORMATS`.

    Returns
    -------
    Surface
        vertices (#V, 3) float64, faces (#F, 3) int64, fields ``"rgb"``
        (#V, 3) in [0, 1] (and ``"alpha"``) for vertex colours and one field
        per other vertex attribute (see the module docstring).

    Raises
    ------
    UsageError
        The optional package the format needs is not installed.
    ValueError
        The file holds no triangle mesh, or trimesh cannot read it (the caller
        makes it a DataError).

    References
    ----------
    .. [1] trimesh.load_scene, https://trimesh.org/trimesh.exchange.load.html
    .. [2] glTF 2.0 mesh attributes, https://registry.khronos.org/glTF/specs/2.0/glTF-2.0.html#meshes

    Examples
    --------
    >>> s = read_scene("scan.glb")  # doctest: +SKIP
    >>> s.fields["rgb"].shape  # doctest: +SKIP
    (5023, 3)
    """
    module = _needs(path)
    if module is not None:
        import importlib.util

        if importlib.util.find_spec(module) is None:
            package = "pycollada" if module == "collada" else module
            raise UsageError(
                f"reading {path} needs the Python package {package} "
                f"(pip install {package}, or pip install 'meshlevel[formats]')"
            )
    import trimesh

    scene = trimesh.load_scene(path, process=False, resolver=_resolver(path))
    # Every placement (scene node) of a triangle mesh, in the file's mesh order (the scene graph's own
    # node order is not the file's), moved by its node transform.
    rank = {name: i for i, name in enumerate(scene.geometry)}
    nodes = sorted(scene.graph.nodes_geometry, key=lambda nd: (rank.get(scene.graph[nd][1], len(rank)), nd))
    meshes = []
    for node in nodes:
        transform, name = scene.graph[node]
        g = scene.geometry.get(name)
        if isinstance(g, trimesh.Trimesh) and len(g.faces):
            meshes.append(g.copy().apply_transform(transform))
    if not meshes:
        raise ValueError("the file holds no triangle mesh")
    mesh = meshes[0] if len(meshes) == 1 else trimesh.util.concatenate(meshes)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64).reshape(-1, 3)
    n = vertices.shape[0]
    fields: dict[str, np.ndarray] = {}
    kinds: dict[str, str] = {}
    visual = getattr(mesh, "visual", None)
    # Only colours every mesh of the scene carries: trimesh fills the others with a default grey.
    coloured = all(getattr(getattr(g, "visual", None), "kind", None) == "vertex" for g in meshes)
    if coloured and visual is not None and getattr(visual, "kind", None) == "vertex":
        colours = np.asarray(visual.vertex_colors)
        if colours.shape[:1] == (n,) and colours.shape[1] >= 3:
            fields["rgb"] = colours[:, :3].astype(np.float64) / 255.0
            kinds["rgb"] = "rgb"
            if colours.shape[1] == 4 and np.any(colours[:, 3] != 255):
                fields["alpha"] = colours[:, 3].astype(np.float64) / 255.0
                kinds["alpha"] = "scalar"
    for name, values in getattr(mesh, "vertex_attributes", {}).items():
        values = np.asarray(values)
        if name in fields or name == "color" or values.shape[:1] != (n,) or values.ndim > 2:
            continue
        if values.dtype.kind not in "biuf":
            continue
        fields[name] = as_field(values)
        kinds[name] = "scalar" if fields[name].ndim == 1 else "vector"
    return Surface(vertices, faces, fields, kinds, source=str(path))
