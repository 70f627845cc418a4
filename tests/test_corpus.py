"""The format corpus: every file variant our readers claim, written by the reference library, read by
ours and by the reference, compared value for value; and the files we write, read back by them.

References: plyfile (PLY), trimesh (OBJ, OFF, STL, GLB/3MF), meshio (VTK legacy), nibabel (GIfTI,
FreeSurfer surface/curv/annot, MGH), numpy (npy/txt/csv).  ``pytest -s tests/test_corpus.py`` prints
the table ``variant | ours | reference | agree``, one row per variant.

Comparison rules
    * vertices: exactly equal as float64 (the files hold float32 or text that both parse alike);
    * faces: polygons fan-triangulated from their first corner, as we do (the reference's polygons are
      fanned here by :func:`fan`); where the reference triangulates or orders differently itself
      (trimesh splits a quad (a, b, c, d) as (a, b, c), (c, d, a) and puts triangles before quads in
      OFF files), both are compared as sets of oriented triangles (:func:`triangle_set`), which is
      the same surface;
    * STL is a triangle soup: the corner coordinates of every triangle are compared (we merge equal
      corners, trimesh with ``process=False`` does not);
    * fields: each of the reference's per-vertex arrays, in our convention (8-bit colours / 255).

A row whose ``agree`` is not "yes" is an expected disagreement; its text says who is right and why.
"""

from __future__ import annotations

import gzip
import json
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

# The references are test dependencies (the 'test' extra): a missing one is an import error, not a skip.
import meshio
import nibabel as nib
import nibabel.freesurfer as fs
import numpy as np
import plyfile
import trimesh

from meshlevel.errors import MeshlevelError
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_field, read_surface, write_field, write_surface

RNG = np.random.default_rng(20)
# A small open surface: a 5 x 4 grid of points, bumped, as float32 values (what binary files hold).
_gx, _gy = np.meshgrid(np.linspace(0.0, 2.0, 5), np.linspace(0.0, 1.5, 4), indexing="ij")
POINTS = np.stack([_gx.ravel(), _gy.ravel(), 0.3 * np.sin(_gx.ravel() * 2) * _gy.ravel()], 1)
POINTS = POINTS.astype(np.float32).astype(np.float64)
NV = POINTS.shape[0]
_id = np.arange(NV).reshape(5, 4)
_a, _b, _c, _d = _id[:-1, :-1].ravel(), _id[1:, :-1].ravel(), _id[1:, 1:].ravel(), _id[:-1, 1:].ravel()
QUADS = np.stack([_a, _b, _c, _d], 1)  # 12 quads
TRIS = np.concatenate([QUADS[:, [0, 1, 2]], QUADS[:, [0, 2, 3]]])
# Mixed polygons: a pentagon (two quads' outline) first, then quads and triangles.
MIXED = [[0, 4, 8, 9, 5, 1][:5]] + [list(q) for q in QUADS[4:8]] + [list(t) for t in TRIS[:6]]
COLOURS = RNG.integers(0, 256, (NV, 3)).astype(np.uint8)
SCALAR = RNG.standard_normal(NV).astype(np.float32)


def fan(polygons) -> np.ndarray:
    """(p0, p_j, p_j+1) for each polygon: the triangulation both sides are compared under."""
    return np.array([(p[0], p[j], p[j + 1]) for p in polygons for j in range(1, len(p) - 1)], dtype=np.int64)


def triangle_set(faces: np.ndarray) -> np.ndarray:
    """Triangles rotated to start at their smallest index (orientation kept), sorted: order-free."""
    f = np.asarray(faces, dtype=np.int64)
    k = np.argmin(f, axis=1)
    rot = np.stack([f[np.arange(len(f)), (k + i) % 3] for i in range(3)], 1)
    return rot[np.lexsort(rot.T[::-1])]


@dataclass
class Ref:
    """What the reference library reads: vertices, triangulated faces and fields, or one field."""

    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    fields: dict = field(default_factory=dict)
    values: np.ndarray | None = None
    faces_as_set: bool = False  # the reference orders/rotates triangles differently (see module doc)
    soup: bool = False  # STL: compare corner coordinates


@dataclass
class Case:
    name: str
    make: Callable[[str], str]  # writes the variant into a folder, returns the path we read
    reference: Callable[[str], Ref]  # the reference library's reading (raises if it refuses)
    library: str
    data: bool = False  # a per-vertex data file (read_field) rather than a mesh
    note: str = ""  # shown in the agree column: how they agree, or who is right and why they do not
    outcome: str = "same"  # "same", "ours refuses" (we are right to), "both refuse"
    atol: float = 0.0


# ---------------------------------------------------------------------------
# writers of the variants (the reference libraries, or the bytes a format prescribes)
# ---------------------------------------------------------------------------


def ply_variant(encoding: str, polygons=None, colours: str | None = None, comments=(), extra=None,
                list_types=("u1", "i4"), list_name="vertex_indices", coord="f4", obj_info=()):
    def make(folder: str) -> str:
        props = [("x", coord), ("y", coord), ("z", coord)]
        if colours == "uchar":
            props += [("red", "u1"), ("green", "u1"), ("blue", "u1"), ("alpha", "u1")]
        elif colours == "ushort":
            props += [("red", "u2"), ("green", "u2"), ("blue", "u2")]
        elif colours == "float":
            props += [("red", "f4"), ("green", "f4"), ("blue", "f4")]
        if extra:
            props += [(n, "f4") for n in extra]
        v = np.empty(NV, dtype=props)
        for i, c in enumerate("xyz"):
            v[c] = POINTS[:, i]
        if colours == "uchar":
            v["red"], v["green"], v["blue"] = COLOURS.T
            v["alpha"] = np.arange(NV) * 10
        elif colours == "ushort":
            v["red"], v["green"], v["blue"] = (COLOURS.astype(np.uint16) * 257).T
        elif colours == "float":
            v["red"], v["green"], v["blue"] = (COLOURS / 255.0).astype(np.float32).T
        for j, n in enumerate(extra or ()):
            v[n] = SCALAR * (j + 1)
        polys = polygons if polygons is not None else [list(t) for t in TRIS]
        f = np.empty(len(polys), dtype=[(list_name, "O")])
        f[list_name] = [np.asarray(p, dtype=list_types[1]) for p in polys]
        els = [plyfile.PlyElement.describe(v, "vertex"),
               plyfile.PlyElement.describe(f, "face", len_types={list_name: list_types[0]},
                                           val_types={list_name: list_types[1]})]
        if "edges" in comments:
            e = np.array([(0, 1), (1, 2)], dtype=[("vertex1", "i4"), ("vertex2", "i4")])
            els.append(plyfile.PlyElement.describe(e, "edge"))
        path = os.path.join(folder, "v.ply")
        plyfile.PlyData(els, text=encoding == "ascii", byte_order=">" if "big" in encoding else "<",
                        comments=[c for c in comments if c != "edges"], obj_info=list(obj_info)).write(path)
        return path

    return make


def ref_plyfile(path: str) -> Ref:
    d = plyfile.PlyData.read(path)
    v = d["vertex"].data
    names = v.dtype.names
    fields = {}
    if "red" in names:
        scale = {"u1": 255.0, "u2": 65535.0}.get(v.dtype["red"].str[1:], 1.0)
        fields["rgb"] = np.stack([v[c].astype(np.float64) for c in ("red", "green", "blue")], 1) / scale
        if "alpha" in names:
            fields["alpha"] = v["alpha"] / 255.0
    for n in names:
        if n not in ("x", "y", "z", "red", "green", "blue", "alpha"):
            fields[n] = v[n].astype(np.float64)
    face = d["face"].data
    lst = face.dtype.names[0]
    return Ref(np.stack([v[c].astype(np.float64) for c in "xyz"], 1), fan(face[lst]), fields)


def trimesh_file(ext: str, mesh_faces=TRIS, colours=False, **export):
    def make(folder: str) -> str:
        m = trimesh.Trimesh(POINTS, mesh_faces, process=False,
                            vertex_colors=np.c_[COLOURS, np.full(NV, 255, np.uint8)] if colours else None)
        path = os.path.join(folder, f"v.{ext}")
        m.export(path, **export)
        return path

    return make


def text_file(name: str, text: str | bytes):
    def make(folder: str) -> str:
        path = os.path.join(folder, name)
        with open(path, "wb") as f:
            f.write(text.encode() if isinstance(text, str) else text)
        return path

    return make


def ref_trimesh(as_set: bool = False, soup: bool = False, colours: bool = False):
    def read(path: str) -> Ref:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # trimesh's texture code on a vt without an image
            m = trimesh.load(path, process=False, maintain_order=True, force="mesh")
        if len(m.faces) == 0:
            raise ValueError("trimesh found no mesh")
        fields = {}
        if colours and m.visual.kind == "vertex":
            fields["rgb"] = m.visual.vertex_colors[:, :3] / 255.0
        return Ref(np.asarray(m.vertices, np.float64), np.asarray(m.faces), fields, faces_as_set=as_set, soup=soup)

    return read


def obj_text(face_fmt="{}", polygons=None, continuation=False, negative=False, colours=False, head="") -> str:
    rows = [f"v {p[0]!r} {p[1]!r} {p[2]!r}"
            + (" {!r} {!r} {!r}".format(*(np.array(c) / 255.0).tolist()) if colours else "")
            for p, c in zip(POINTS.tolist(), COLOURS.tolist())]
    out = ["# obj", *head.splitlines(), *rows]
    polys = polygons if polygons is not None else [list(q) for q in QUADS]
    for k, p in enumerate(polys):
        idx = [(i - NV if negative else i + 1) for i in p]
        line = "f " + " ".join(face_fmt.format(i) for i in idx)
        if continuation and k % 2 == 0:
            _, i0, rest = line.split(" ", 2)
            line = f"f {i0} \\\n  {rest}"  # f <i> \ <newline> <j> <k> ...
        out.append(line)
    return "\n".join(out) + "\n"


def off_text(header="OFF", counts: str | None = "{v} {f} 0", polygons=None) -> str:
    polys = polygons if polygons is not None else [list(q) for q in QUADS]
    rows = [f"{p[0]!r} {p[1]!r} {p[2]!r}" for p in POINTS.tolist()]
    head = [header.format(v=NV, f=len(polys)), "# made for the corpus"]
    if counts is not None:
        head.append(counts.format(v=NV, f=len(polys)))
    return "\n".join(head + rows + [f"{len(p)} " + " ".join(map(str, p)) for p in polys]) + "\n"


def stl_ascii(upper=False, cut=False, solid_name="corpus") -> str:
    lines = [f"solid {solid_name}"]
    for t in POINTS[TRIS]:
        lines += ["  facet normal 0 0 1", "    outer loop"]
        lines += [f"      vertex {p[0]!r} {p[1]!r} {p[2]!r}" for p in t.tolist()]
        lines += ["    endloop", "  endfacet"]
    lines.append(f"endsolid {solid_name}")
    text = "\n".join(lines) + "\n"
    if cut:
        text = text[: text.rindex("  facet normal")]
    return text.upper() if upper else text


def meshio_vtk(version: str, binary: bool, quads=False, data=False):
    def make(folder: str) -> str:
        cells = [("quad", QUADS)] if quads else [("triangle", TRIS)]
        pd = {"thickness": SCALAR.astype(np.float64), "flow": RNG.standard_normal((NV, 3))} if data else {}
        path = os.path.join(folder, "v.vtk")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            meshio.vtk.write(path, meshio.Mesh(POINTS, cells, point_data=pd), version, binary=binary)
        return path

    return make


def ref_meshio(path: str) -> Ref:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = meshio.read(path)
    faces = np.concatenate([fan(c.data) for c in m.cells if c.type in ("triangle", "quad", "polygon")])
    return Ref(np.asarray(m.points, np.float64), faces, {k: np.asarray(v, np.float64) for k, v in m.point_data.items()})


def vtk_polydata(version: int, binary: bool, strips: bool = False, colours: bool = False):
    """A POLYDATA file written by VTK itself (vtkPolyDataWriter), mixed polygons or strips, with data."""

    def make(folder: str) -> str:
        from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
        from vtkmodules.vtkCommonCore import vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkIOLegacy import vtkPolyDataWriter

        pd = vtkPolyData()
        pts = vtkPoints()
        pts.SetData(numpy_to_vtk(POINTS.copy(), deep=True))
        pd.SetPoints(pts)
        polys = [_id[i, :] for i in range(5)] if strips else MIXED  # a strip per grid row... or polygons
        if strips:
            polys = [np.ravel(np.stack([_id[i], _id[i + 1]], 1)) for i in range(4)]
        offsets = np.r_[0, np.cumsum([len(p) for p in polys])].astype(np.int64)
        conn = np.concatenate([np.asarray(p) for p in polys]).astype(np.int64)
        ca = vtkCellArray()
        ca.SetData(numpy_to_vtkIdTypeArray(offsets, deep=True), numpy_to_vtkIdTypeArray(conn, deep=True))
        pd.SetStrips(ca) if strips else pd.SetPolys(ca)
        t = numpy_to_vtk(SCALAR.astype(np.float64), deep=True)
        t.SetName("cortical thickness")
        pd.GetPointData().SetScalars(t)
        v = numpy_to_vtk(np.stack([SCALAR, -SCALAR, 2 * SCALAR], 1).astype(np.float32), deep=True)
        v.SetName("flow")
        pd.GetPointData().SetVectors(v)
        if colours:
            c = numpy_to_vtk(COLOURS.copy(), deep=True)
            c.SetName("colors")
            pd.GetPointData().AddArray(c)
        path = os.path.join(folder, "v.vtk")
        w = vtkPolyDataWriter()
        w.SetFileName(path)
        w.SetInputData(pd)
        w.SetFileVersion(version)
        w.SetFileTypeToBinary() if binary else w.SetFileTypeToASCII()
        w.Write()
        return path

    return make


def ref_vtk(path: str) -> Ref:
    """VTK's own legacy reader: points, polygons (fanned) or strips (split, alternate ones flipped), point data."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOLegacy import vtkGenericDataObjectReader

    with open(path, "rb") as f:
        raw = f.read()
    r = vtkGenericDataObjectReader()
    r.SetFileName(path)
    r.ReadAllScalarsOn()
    r.ReadAllVectorsOn()
    r.ReadAllColorScalarsOn()
    r.ReadAllFieldsOn()
    r.Update()
    out = r.GetOutput()
    if out is None or out.GetPoints() is None:
        raise ValueError("VTK read no points")
    pts = vtk_to_numpy(out.GetPoints().GetData()).astype(np.float64)

    def cells(ca):
        off = vtk_to_numpy(ca.GetOffsetsArray())
        conn = vtk_to_numpy(ca.GetConnectivityArray())
        return [conn[off[i]:off[i + 1]] for i in range(len(off) - 1)]

    faces = fan(cells(out.GetPolys())) if out.GetPolys().GetNumberOfCells() else np.zeros((0, 3), np.int64)
    if out.GetStrips().GetNumberOfCells():
        tri = []
        for s in cells(out.GetStrips()):
            tri += [(s[j + 1], s[j], s[j + 2]) if j % 2 else (s[j], s[j + 1], s[j + 2]) for j in range(len(s) - 2)]
        faces = np.concatenate([faces, np.array(tri, np.int64)])
    data = out.GetPointData()
    fields = {}
    for i in range(data.GetNumberOfArrays()):
        a = data.GetArray(i)
        values = vtk_to_numpy(a).astype(np.float64)
        # COLOR_SCALARS are bytes VTK keeps as 0..255; ours are in [0, 1] (other uchar arrays stay as they are)
        fields[a.GetName()] = values / 255.0 if f"COLOR_SCALARS {a.GetName()} ".encode() in raw else values
    return Ref(pts, faces, fields)


def gifti_surface(encoding: str, name="v.surf.gii", gz=False, data_array=False):
    def make(folder: str) -> str:
        das = [nib.gifti.GiftiDataArray(POINTS.astype(np.float32), intent="NIFTI_INTENT_POINTSET",
                                        datatype="NIFTI_TYPE_FLOAT32", encoding=encoding),
               nib.gifti.GiftiDataArray(TRIS.astype(np.int32), intent="NIFTI_INTENT_TRIANGLE",
                                        datatype="NIFTI_TYPE_INT32", encoding=encoding)]
        if data_array:
            das.append(nib.gifti.GiftiDataArray(SCALAR, intent="NIFTI_INTENT_SHAPE", datatype="NIFTI_TYPE_FLOAT32",
                                                encoding=encoding, meta={"Name": "thickness"}))
        raw = nib.gifti.GiftiImage(darrays=das).to_bytes()
        path = os.path.join(folder, name)
        with open(path, "wb") as f:
            f.write(gzip.compress(raw) if gz else raw)
        return path

    return make


def gifti_external_surface(folder: str) -> str:
    from test_io import gifti_external

    path = os.path.join(folder, "ext.surf.gii")
    gifti_external(path, [("NIFTI_INTENT_POINTSET", POINTS.astype(np.float32)),
                          ("NIFTI_INTENT_TRIANGLE", TRIS.astype(np.int32))])
    return path


def gifti_external_data(folder: str) -> str:
    from test_io import gifti_external

    path = os.path.join(folder, "ext.func.gii")
    gifti_external(path, [("NIFTI_INTENT_NONE", SCALAR)], "BigEndian")
    return path


def gifti_external_named(where: str):
    """GIfTI data whose external file is named ``where``: "sub" (a subfolder), "up" (``../``) or "absolute"."""
    def make(folder: str) -> str:
        from test_io import gifti_external

        name = {"sub": "sub/v.dat", "up": "../v-of-" + os.path.basename(folder) + ".dat",
                "absolute": os.path.join(os.path.dirname(folder), "abs-" + os.path.basename(folder) + ".dat")}[where]
        os.makedirs(os.path.join(folder, "sub"), exist_ok=True)
        path = os.path.join(folder, "ext.func.gii")
        gifti_external(path, [("NIFTI_INTENT_NONE", SCALAR)], dat=name)
        return path

    return make


def ref_nibabel_gifti(path: str) -> Ref:
    with open(path, "rb") as f:
        raw = f.read()
    img = (nib.gifti.GiftiImage.from_bytes(gzip.decompress(raw)) if raw[:2] == b"\x1f\x8b"
           else nib.load(path))
    pts = [d.data for d in img.darrays if d.intent == 1008]
    tris = [d.data for d in img.darrays if d.intent == 1009]
    other = [d for d in img.darrays if d.intent not in (1008, 1009)]
    if not pts:
        cols = [np.asarray(d.data, np.float64) for d in other]
        return Ref(values=cols[0] if len(cols) == 1 else np.stack(cols, 1))
    fields = {(d.meta.get("Name") or f"darray{i + 2}"): np.asarray(d.data, np.float64) for i, d in enumerate(other)}
    return Ref(np.asarray(pts[0], np.float64), np.asarray(tris[0], np.int64), fields)


def fs_surface(folder: str) -> str:
    path = os.path.join(folder, "lh.pial")
    fs.write_geometry(path, POINTS.astype(np.float32), TRIS.astype(np.int32))
    return path


def ref_fs_surface(path: str) -> Ref:
    v, f = fs.read_geometry(path)
    return Ref(np.asarray(v, np.float64), np.asarray(f, np.int64))


def fs_curv(folder: str) -> str:
    path = os.path.join(folder, "lh.thickness")
    with open(path, "wb") as f:
        fs.write_morph_data(f, SCALAR)
    return path


def fs_annot(folder: str) -> str:
    path = os.path.join(folder, "lh.aparc.annot")
    labels = (np.arange(NV) % 4) - 1  # -1 .. 2: one unlabelled vertex in four
    ctab = np.array([[25, 5, 25, 0, 0], [25, 100, 40, 0, 0], [220, 20, 100, 0, 0]])
    fs.write_annot(path, labels, ctab, [b"unknown", b"bankssts", b"cuneus"], fill_ctab=True)
    return path


def mgh(name: str, channels: int = 1):
    def make(folder: str) -> str:
        data = SCALAR if channels == 1 else np.stack([SCALAR * k for k in range(1, channels + 1)], 1)
        shape = (NV, 1, 1) if channels == 1 else (NV, 1, 1, channels)
        path = os.path.join(folder, name)
        nib.save(nib.MGHImage(data.astype(np.float32).reshape(shape), np.eye(4)), path)
        return path

    return make


def ref_values(reader: Callable[[str], np.ndarray]):
    return lambda path: Ref(values=np.asarray(reader(path), np.float64).squeeze())


def numpy_file(name: str, kind: str):
    def make(folder: str) -> str:
        path = os.path.join(folder, name)
        vals = np.stack([SCALAR, SCALAR * 2], 1).astype(np.float64)
        if kind == "npy":
            np.save(path, SCALAR)
        elif kind == "txt":
            np.savetxt(path, vals, fmt="%.17g")
        else:
            np.savetxt(path, vals, fmt="%.17g", delimiter=",", header="a,b", comments="")
        return path

    return make


def ref_numpy(path: str) -> Ref:
    if path.endswith(".npy"):
        return Ref(values=np.load(path).astype(np.float64))
    if path.endswith(".csv"):
        return Ref(values=np.loadtxt(path, delimiter=",", skiprows=1))
    return Ref(values=np.loadtxt(path))


def scene_file(ext: str):
    def make(folder: str) -> str:
        m = trimesh.Trimesh(POINTS, TRIS, process=False, vertex_colors=np.c_[COLOURS, np.full(NV, 255, np.uint8)])
        path = os.path.join(folder, f"scan.{ext}")
        if ext == "gltf":  # a .gltf with its .bin buffer beside it
            for name, blob in m.export(file_type="gltf").items():
                with open(os.path.join(folder, "scan.gltf" if name == "model.gltf" else name), "wb") as f:
                    f.write(blob)
        else:
            m.export(path)
        return path

    return make


def ref_scene(path: str) -> Ref:
    m = trimesh.load_scene(path, process=False).to_mesh()
    fields = {"rgb": m.visual.vertex_colors[:, :3] / 255.0} if m.visual.kind == "vertex" else {}
    return Ref(np.asarray(m.vertices, np.float64), np.asarray(m.faces, np.int64), fields)


def npy_claiming_more(folder: str) -> str:
    """A .npy whose header announces 10^12 values over the file's 80 bytes of data."""
    path = os.path.join(folder, "big.npy")
    np.save(path, SCALAR)
    with open(path, "rb") as f:
        raw = f.read()
    head_len = int.from_bytes(raw[8:10], "little")
    header = raw[10:10 + head_len].replace(f"({NV},)".encode(), b"(1000000000000,)")
    header = header.rstrip(b" \n").ljust(head_len - 1) + b"\n"
    with open(path, "wb") as f:
        f.write(raw[:10] + header + raw[10 + head_len:])
    return path


def mgh_claiming_more(folder: str) -> str:
    """An MGH overlay whose header announces 2^20 × 20 × 1 frames of floats, holding 20."""
    path = mgh("big.mgh")(folder)
    with open(path, "r+b") as f:
        f.seek(4)
        f.write((2**20).to_bytes(4, "big"))
    return path


def annot_claiming_more(folder: str) -> str:
    """An annotation announcing 2^24 vertices (128 MiB of pairs) in a file of a few hundred bytes."""
    path = fs_annot(folder)
    with open(path, "r+b") as f:
        f.write((2**24).to_bytes(4, "big"))
    return path


def ply_far_numbered_property(folder: str) -> str:
    """``t_0`` beside ``t_2000000``: two scalars (not the first and last of 2,000,001 channels)."""
    return ply_variant("binary_little_endian", extra=("t_0", "t_2000000"))(folder)


def gltf_absolute_buffer(folder: str) -> str:
    """A .gltf naming its buffer by an absolute path elsewhere, a file of the same name beside it."""
    path = scene_file("gltf")(folder)
    with open(path) as f:
        tree = json.load(f)
    name = tree["buffers"][0]["uri"]
    elsewhere = os.path.join(os.path.dirname(folder), "elsewhere-" + os.path.basename(folder))
    os.makedirs(elsewhere, exist_ok=True)
    with open(os.path.join(folder, name), "rb") as src, open(os.path.join(elsewhere, name), "wb") as dst:
        dst.write(src.read())
    tree["buffers"][0]["uri"] = os.path.join(elsewhere, name)
    with open(path, "w") as f:
        json.dump(tree, f)
    return path


def bad_index_ply(folder: str) -> str:
    path = ply_variant("binary_little_endian", polygons=[[0, 1, 2], [0, 2, NV + 5]])(folder)
    return path


# ---------------------------------------------------------------------------
# the corpus
# ---------------------------------------------------------------------------

TRI_SET = "yes, as triangle sets (trimesh fans quads as (a,b,c),(c,d,a); in OFF it puts triangles first)"

CASES = [
    # PLY, written and read by plyfile
    Case("ply ascii triangles", ply_variant("ascii"), ref_plyfile, "plyfile"),
    Case("ply binary LE triangles", ply_variant("binary_little_endian"), ref_plyfile, "plyfile"),
    Case("ply binary BE triangles", ply_variant("binary_big_endian"), ref_plyfile, "plyfile"),
    Case("ply ascii uchar rgba", ply_variant("ascii", colours="uchar"), ref_plyfile, "plyfile"),
    Case("ply binary LE uchar rgba", ply_variant("binary_little_endian", colours="uchar"), ref_plyfile, "plyfile"),
    Case("ply binary BE ushort rgb", ply_variant("binary_big_endian", colours="ushort"), ref_plyfile, "plyfile"),
    Case("ply binary LE float rgb", ply_variant("binary_little_endian", colours="float"), ref_plyfile, "plyfile"),
    Case("ply ascii mixed, pentagon first", ply_variant("ascii", MIXED), ref_plyfile, "plyfile"),
    Case("ply binary LE mixed, pentagon first", ply_variant("binary_little_endian", MIXED), ref_plyfile, "plyfile"),
    Case("ply binary BE mixed, pentagon first", ply_variant("binary_big_endian", MIXED), ref_plyfile, "plyfile"),
    Case("ply ascii quads", ply_variant("ascii", [list(q) for q in QUADS]), ref_plyfile, "plyfile"),
    Case("ply binary LE quads, uint counts", ply_variant("binary_little_endian", [list(q) for q in QUADS],
                                                        list_types=("u4", "i4")), ref_plyfile, "plyfile"),
    Case("ply binary BE mixed, 'vertex_index' ushort", ply_variant("binary_big_endian", MIXED, list_types=("u1", "u2"),
                                                                  list_name="vertex_index"), ref_plyfile, "plyfile"),
    Case("ply ascii 'end_header' in a comment", ply_variant("ascii", comments=["see end_header below"]),
         ref_plyfile, "plyfile"),
    Case("ply binary LE 'end_header' in a comment + obj_info",
         ply_variant("binary_little_endian", MIXED, comments=["no end_header here"], obj_info=["end_header too"]),
         ref_plyfile, "plyfile"),
    Case("ply binary LE edge element after faces", ply_variant("binary_little_endian", comments=["edges"]),
         ref_plyfile, "plyfile"),
    Case("ply binary LE double coords, normals, quality", ply_variant("binary_little_endian", coord="f8",
                                                                     extra=("nx", "ny", "nz", "quality")),
         ref_plyfile, "plyfile"),
    Case("ply binary LE (trimesh writer, colours)", trimesh_file("ply", colours=True), ref_plyfile, "plyfile"),
    Case("ply binary LE t_0 beside t_2000000", ply_far_numbered_property, ref_plyfile, "plyfile",
         note="yes: two scalar fields"),
    Case("ply ascii (trimesh writer)", trimesh_file("ply", encoding="ascii"), ref_plyfile, "plyfile"),
    Case("ply face index out of range", bad_index_ply, ref_plyfile, "plyfile",
         outcome="ours refuses",
         note="ours is right to refuse: a face names a vertex the file lacks (plyfile checks no geometry)"),
    # OBJ, OFF, STL against trimesh
    Case("obj triangles (trimesh writer)", trimesh_file("obj", include_normals=False), ref_trimesh(), "trimesh"),
    Case("obj quads", text_file("q.obj", obj_text()), ref_trimesh(as_set=True), "trimesh", note=TRI_SET),
    Case("obj v/vt/vn entries", text_file("t.obj", obj_text(face_fmt="{}/1/1", head="vt 0 0\nvn 0 0 1")),
         ref_trimesh(as_set=True), "trimesh", note=TRI_SET),
    Case("obj negative indices", text_file("n.obj", obj_text(negative=True)), ref_trimesh(as_set=True), "trimesh",
         note=TRI_SET),
    Case("obj backslash continuation", text_file("c.obj", obj_text(continuation=True)), ref_trimesh(as_set=True),
         "trimesh", note=TRI_SET),
    Case("obj vertex colours", text_file("col.obj", obj_text(polygons=[list(t) for t in TRIS], colours=True)),
         ref_trimesh(colours=True), "trimesh", atol=0.5 / 255),
    Case("off triangles (trimesh writer)", trimesh_file("off"), ref_trimesh(), "trimesh"),
    Case("off quads", text_file("q.off", off_text()), ref_trimesh(as_set=True), "trimesh", note=TRI_SET),
    Case("off without edge count", text_file("e.off", off_text(counts="{v} {f}")), ref_trimesh(as_set=True),
         "trimesh", note=TRI_SET),
    Case("off counts on the header line", text_file("h.off", off_text(header="OFF {v} {f} 0", counts=None)),
         ref_trimesh(as_set=True), "trimesh", note=TRI_SET),
    Case("stl binary (trimesh writer)", trimesh_file("stl"), ref_trimesh(soup=True), "trimesh"),
    Case("stl ascii (trimesh writer)", trimesh_file("stl", file_type="stl_ascii"), ref_trimesh(soup=True), "trimesh"),
    Case("stl ascii upper case", text_file("u.stl", stl_ascii(upper=True)), ref_trimesh(soup=True), "trimesh"),
    Case("stl ascii cut between facets", text_file("c.stl", stl_ascii(cut=True)), ref_trimesh(soup=True), "trimesh",
         outcome="both refuse", note="yes, both refuse: no 'endsolid', the file ends early (trimesh finds no mesh)"),
    # VTK legacy, written and read by meshio
    Case("vtk 4.2 ascii triangles + data", meshio_vtk("4.2", False, data=True), ref_meshio, "meshio"),
    Case("vtk 4.2 binary triangles + data", meshio_vtk("4.2", True, data=True), ref_meshio, "meshio"),
    Case("vtk 5.1 ascii quads", meshio_vtk("5.1", False, quads=True), ref_meshio, "meshio"),
    Case("vtk 5.1 binary triangles + data", meshio_vtk("5.1", True, data=True), ref_meshio, "meshio"),
    # VTK legacy POLYDATA, written and read by VTK
    Case("vtk polydata 4.2 ascii mixed + data", vtk_polydata(42, False), ref_vtk, "vtk"),
    Case("vtk polydata 4.2 binary mixed + data", vtk_polydata(42, True), ref_vtk, "vtk"),
    Case("vtk polydata 5.1 ascii mixed + data", vtk_polydata(51, False), ref_vtk, "vtk"),
    Case("vtk polydata 5.1 binary mixed + data + uchar", vtk_polydata(51, True, colours=True), ref_vtk, "vtk"),
    Case("vtk polydata 4.2 binary triangle strips", vtk_polydata(42, True, strips=True), ref_vtk, "vtk"),
    # GIfTI, written and read by nibabel
    Case("gifti surface base64", gifti_surface("GIFTI_ENCODING_B64BIN"), ref_nibabel_gifti, "nibabel"),
    Case("gifti surface gzip base64 + data array", gifti_surface("GIFTI_ENCODING_B64GZ", data_array=True),
         ref_nibabel_gifti, "nibabel"),
    Case("gifti surface ascii", gifti_surface("GIFTI_ENCODING_ASCII"), ref_nibabel_gifti, "nibabel"),
    Case("gifti surface external binary", gifti_external_surface, ref_nibabel_gifti, "nibabel"),
    Case("gifti .gii.gz (nilearn style)", gifti_surface("GIFTI_ENCODING_B64GZ", name="v.gii.gz", gz=True),
         ref_nibabel_gifti, "nibabel"),
    Case("gifti func data external big-endian", gifti_external_data, ref_nibabel_gifti, "nibabel", data=True),
    Case("gifti func data external in a subfolder", gifti_external_named("sub"), ref_nibabel_gifti, "nibabel",
         data=True),
    Case("gifti func data external '../' (outside its folder)", gifti_external_named("up"), ref_nibabel_gifti,
         "nibabel", data=True, outcome="ours refuses",
         note="ours is right to refuse: the file names data outside its folder (nibabel reads any name)"),
    Case("gifti func data external, absolute name", gifti_external_named("absolute"), ref_nibabel_gifti,
         "nibabel", data=True, outcome="ours refuses",
         note="ours is right to refuse: an absolute external name can reach any file (nibabel reads it)"),
    # FreeSurfer, written and read by nibabel
    Case("freesurfer triangle surface", fs_surface, ref_fs_surface, "nibabel"),
    Case("freesurfer curv", fs_curv, ref_values(fs.read_morph_data), "nibabel", data=True),
    Case("freesurfer annot", fs_annot, ref_values(lambda p: fs.read_annot(p)[0]), "nibabel", data=True),
    Case("mgh overlay", mgh("t.mgh"), ref_values(lambda p: nib.load(p).get_fdata()), "nibabel", data=True),
    Case("mgz overlay, 3 frames", mgh("t.mgz", 3), ref_values(lambda p: nib.load(p).get_fdata()), "nibabel",
         data=True),
    Case("mgh header announcing 2^20 x 20 values", mgh_claiming_more, ref_values(lambda p: nib.load(p).get_fdata()),
         "nibabel", data=True, outcome="both refuse",
         note="yes, both refuse: the file is truncated (ours from the header, before allocating)"),
    Case("annot announcing 2^24 vertices", annot_claiming_more, ref_values(lambda p: fs.read_annot(p)[0]), "nibabel",
         data=True, outcome="both refuse",
         note="yes, both refuse: the pairs are not there (ours from the header, before allocating)"),
    # side-car data, numpy
    Case("npy float32", numpy_file("t.npy", "npy"), ref_numpy, "numpy", data=True),
    Case("txt two columns", numpy_file("t.txt", "txt"), ref_numpy, "numpy", data=True),
    Case("csv with a header row", numpy_file("t.csv", "csv"), ref_numpy, "numpy", data=True),
    Case("npy header announcing 10^12 values", npy_claiming_more, ref_numpy, "numpy", data=True,
         outcome="both refuse",
         note="yes, both refuse: the file is truncated (ours from the header, before allocating)"),
    # through trimesh
    Case("glb vertex colours", scene_file("glb"), ref_scene, "trimesh"),
    Case("gltf + .bin vertex colours", scene_file("gltf"), ref_scene, "trimesh"),
    Case("3mf", scene_file("3mf"), ref_scene, "trimesh"),
    Case("dae (COLLADA)", scene_file("dae"), ref_scene, "trimesh"),
    Case("gltf buffer named by an absolute path", gltf_absolute_buffer, ref_scene, "trimesh", outcome="ours refuses",
         note="ours is right to refuse: trimesh reads the file of the same last name in the folder instead"),
]


# ---------------------------------------------------------------------------
# what we write, read back by the references
# ---------------------------------------------------------------------------


def written_surface() -> Surface:
    s = Surface(POINTS, TRIS)
    s.add_field("thickness", SCALAR.astype(np.float64))
    s.add_field("flow", np.stack([SCALAR, -SCALAR, 2 * SCALAR], 1).astype(np.float64), "vector")
    s.add_field("rgb", COLOURS / 255.0, "rgb")
    return s


def back_plyfile(path: str, s: Surface) -> Ref:
    d = plyfile.PlyData.read(path)
    v = d["vertex"].data
    rgb = np.stack([v[c] for c in ("red", "green", "blue")], 1) / 255.0
    flow = np.stack([v[f"flow_{i}"] for i in range(3)], 1)
    return Ref(np.stack([v[c] for c in "xyz"], 1), fan(d["face"].data["vertex_indices"]),
               {"thickness": v["thickness"], "flow": flow, "rgb": rgb})


def back_plyfile_names(path: str, s: Surface) -> Ref:
    """plyfile reads our %-encoded property names (meshlevel.io.ply.ply_name); decoded, they are ours."""
    from urllib.parse import unquote

    v = plyfile.PlyData.read(path)["vertex"].data
    f = plyfile.PlyData.read(path)["face"].data["vertex_indices"]
    return Ref(np.stack([v[c] for c in "xyz"], 1), fan(f), {unquote(n): v[n] for n in v.dtype.names if n not in "xyz"})


def back_meshio(path: str, s: Surface) -> Ref:
    r = ref_meshio(path)
    if path.endswith(".ply"):  # meshio keeps PLY properties as they are
        pd = r.fields
        r.fields = {"thickness": pd["thickness"], "flow": np.stack([pd[f"flow_{i}"] for i in range(3)], 1),
                    "rgb": np.stack([pd[c] for c in ("red", "green", "blue")], 1) / 255.0}
    return r


def back_trimesh(path: str, s: Surface) -> Ref:
    r = ref_trimesh(soup=path.endswith(".stl"), colours=path.endswith(".ply"))(path)
    return r


def back_gifti(path: str, s: Surface) -> Ref:
    return ref_nibabel_gifti(path)


def back_fs(path: str, s: Surface) -> Ref:
    return ref_fs_surface(path)


# name, our output file, reference library, reader, what of the surface the format keeps
WRITES = [
    ("write ply -> plyfile", "o.ply", "plyfile", back_plyfile, "fields"),
    ("write ply -> meshio", "o.ply", "meshio", back_meshio, "fields", ["field rgb"],
     "meshio is wrong: it reads PLY uchar as int8 (228 -> -28); plyfile and trimesh read our bytes as written"),
    ("write ply -> trimesh", "o.ply", "trimesh", back_trimesh, "rgb"),
    ("write ply, non-ASCII names -> plyfile", "o.ply", "plyfile", back_plyfile_names, "names"),
    ("write vtk -> vtk", "o.vtk", "vtk", lambda p, s: ref_vtk(p), "fields"),
    ("write obj -> trimesh", "o.obj", "trimesh", back_trimesh, "geometry"),
    ("write off -> trimesh", "o.off", "trimesh", back_trimesh, "geometry"),
    ("write stl -> trimesh", "o.stl", "trimesh", back_trimesh, "soup"),
    ("write surf.gii -> nibabel", "o.surf.gii", "nibabel", back_gifti, "geometry"),
    ("write lh.pial -> nibabel", "lh.pial", "nibabel", back_fs, "geometry"),
]
DATA_WRITES = [
    ("write func.gii -> nibabel", "o.func.gii", "nibabel", ref_nibabel_gifti),
    ("write shape.gii.gz -> nibabel", "o.shape.gii.gz", "nibabel", ref_nibabel_gifti),
    ("write curv -> nibabel", "rh.curv", "nibabel", ref_values(fs.read_morph_data)),
    ("write mgz -> nibabel", "o.mgz", "nibabel", ref_values(lambda p: nib.load(p).get_fdata())),
    ("write npy -> numpy", "o.npy", "numpy", ref_numpy),
    ("write txt -> numpy", "o.txt", "numpy", ref_numpy),
]


# ---------------------------------------------------------------------------
# comparing and the table
# ---------------------------------------------------------------------------


def describe(obj) -> str:
    if isinstance(obj, BaseException):
        return f"refuses ({type(obj).__name__})"
    if isinstance(obj, Surface):
        names = ",".join(obj.fields)
        return f"V={obj.n_vertices} F={obj.n_faces}" + (f" [{names}]" if names else "")
    if isinstance(obj, Ref) and obj.values is None:
        names = ",".join(obj.fields)
        return f"V={len(obj.vertices)} F={len(obj.faces)}" + (f" [{names}]" if names else "")
    values = obj.values if isinstance(obj, Ref) else obj
    return f"{values.shape[0]} values" + (f" x {values.shape[1]}" if values.ndim == 2 else "")


def close(a, b, atol: float) -> bool:
    a, b = np.asarray(a, np.float64), np.asarray(b, np.float64)
    return a.shape == b.shape and bool(np.allclose(a, b, rtol=0, atol=atol, equal_nan=True))


def differences(ours, ref: Ref, atol: float, fields=None) -> list[str]:
    """What differs between our reading and the reference's (empty: they agree value for value)."""
    if ref.values is not None:
        vals = ours if isinstance(ours, np.ndarray) else None
        return [] if vals is not None and close(vals, ref.values, atol) else ["values"]
    out = []
    if ref.soup:
        if not close(ours.vertices[ours.faces], ref.vertices[ref.faces], atol):
            out.append("triangle corners")
    else:
        if not close(ours.vertices, ref.vertices, atol):
            out.append("vertices")
        same = (np.array_equal(triangle_set(ours.faces), triangle_set(ref.faces)) if ref.faces_as_set
                else np.array_equal(ours.faces, ref.faces))
        if not same:
            out.append("faces")
    for name, values in ref.fields.items():
        if fields is not None and name not in fields:
            continue
        if name not in ours.fields or not close(ours.fields[name], values, atol):
            out.append(f"field {name}")
    if fields is None and not ref.soup:
        out += [f"extra field {n}" for n in ours.fields if n not in ref.fields]
    return out


def run_case(case: Case, folder: str) -> tuple[str, str, str, bool]:
    path = case.make(folder)
    try:
        ours = read_field(path) if case.data else read_surface(path)
    except MeshlevelError as err:
        ours = err
    try:
        ref = case.reference(path)
    except Exception as err:  # the reference refusing is a result, whatever it raises
        ref = err
    ours_refused, ref_refused = isinstance(ours, BaseException), isinstance(ref, BaseException)
    if case.outcome == "ours refuses":
        ok = ours_refused and not ref_refused
        agree = case.note if ok else "NO: expected ours to refuse"
    elif case.outcome == "both refuse":
        ok = ours_refused and ref_refused
        agree = case.note if ok else "NO: expected both to refuse"
    elif ours_refused or ref_refused:
        ok, agree = False, f"NO: {ours if ours_refused else ref}"
    else:
        diff = differences(ours, ref, case.atol)
        ok = not diff
        agree = (case.note or "yes") if ok else "NO: " + ", ".join(diff)
    return describe(ours), f"{case.library}: {describe(ref)}", agree, ok


def run_write(name, filename, library, reader, keeps, *rest) -> tuple[str, str, str, bool]:
    *expected_diff, folder = rest
    differs, note = expected_diff if expected_diff else ([], "")
    s = written_surface()
    if keeps == "names":
        s = Surface(POINTS, TRIS)
        s.add_field("Dicke (µm)", SCALAR.astype(np.float64))
        s.add_field("100% ω", -SCALAR.astype(np.float64))
    path = os.path.join(folder, filename)
    write_surface(s, path)
    ref = reader(path, s)
    expected = Surface(s.vertices, s.faces)
    wanted = {"fields": ["thickness", "flow", "rgb"], "rgb": ["rgb"], "names": list(s.fields)}
    for n in wanted.get(keeps, []):
        expected.add_field(n, s.fields[n], s.kind(n))
    if filename.endswith((".stl", ".gii", ".pial")):  # float32 formats: what we meant is the float32 value
        expected.vertices = expected.vertices.astype(np.float32).astype(np.float64)
    diff = differences(expected, ref, 0.0, fields=list(expected.fields))
    if diff == differs:
        return describe(expected), f"{library}: {describe(ref)}", note or "yes", True
    return describe(expected), f"{library}: {describe(ref)}", "NO: " + ", ".join(diff or ["no difference"]), False


def run_data_write(name, filename, library, reader, folder: str) -> tuple[str, str, str, bool]:
    vals = SCALAR.astype(np.float64) if not filename.endswith((".gii", ".gz", ".txt")) else \
        np.stack([SCALAR, 3 * SCALAR], 1).astype(np.float64)
    path = os.path.join(folder, filename)
    write_field(vals, path)
    ref = reader(path)
    ok = close(vals, ref.values, 0.0)
    return describe(vals), f"{library}: {describe(ref)}", "yes" if ok else "NO: values", ok


def test_format_corpus(tmp_path):
    rows = []
    for i, case in enumerate(CASES):
        folder = tmp_path / f"r{i}"
        folder.mkdir()
        rows.append((case.name, *run_case(case, str(folder))))
    for i, w in enumerate(WRITES):
        folder = tmp_path / f"w{i}"
        folder.mkdir()
        rows.append((w[0], *run_write(*w, str(folder))))
    for i, w in enumerate(DATA_WRITES):
        folder = tmp_path / f"d{i}"
        folder.mkdir()
        rows.append((w[0], *run_data_write(*w, str(folder))))
    widths = [max(len(r[k]) for r in rows + [("variant", "ours", "reference", "agree", True)]) for k in range(3)]
    lines = ["variant".ljust(widths[0]) + " | " + "ours".ljust(widths[1]) + " | " + "reference".ljust(widths[2])
             + " | agree"]
    lines += [f"{r[0].ljust(widths[0])} | {r[1].ljust(widths[1])} | {r[2].ljust(widths[2])} | {r[3]}" for r in rows]
    print("\n" + "\n".join(lines))
    print(f"{sum(r[4] for r in rows)} of {len(rows)} variants as expected")
    bad = [f"{r[0]}: {r[3]}" for r in rows if not r[4]]
    assert not bad, "\n".join(bad)
    assert len(CASES) >= 40
