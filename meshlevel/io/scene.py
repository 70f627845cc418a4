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

import numpy as np

from ..errors import UsageError
from ..surface import Surface
from ._common import as_field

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

    scene = trimesh.load_scene(path, process=False)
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
