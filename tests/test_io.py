"""Tests of meshlevel.io: round trips, hand-written files in each format, errors."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import warnings

import numpy as np
import pytest

from meshlevel.errors import DataError, UsageError
from meshlevel.geometry.surface import Surface
from meshlevel.io import (
    atomic_output,
    is_data_path,
    is_mesh_path,
    read_field,
    read_surface,
    write_field,
    write_surface,
)


def _grid(nx: int = 6, ny: int = 7) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.meshgrid(np.linspace(-1.3, 2.1, nx), np.linspace(0.1, 3.7, ny), indexing="ij")
    v = np.stack([x.ravel(), y.ravel(), np.sin(3 * x.ravel()) * np.cos(y.ravel()) / 3], axis=1)
    idx = np.arange(nx * ny).reshape(nx, ny)
    a, b, c, d = (idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel())
    f = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    return v + 1e-3 / 7, f  # digits that need all 17 significant places


@pytest.fixture
def surface() -> Surface:
    v, f = _grid()
    rng = np.random.default_rng(1)
    s = Surface(v, f, source="test")
    s.add_field("thickness", rng.standard_normal(len(v)))
    s.add_field("flow", rng.standard_normal((len(v), 3)), "vector")
    s.add_field("uv", rng.standard_normal((len(v), 2)), "vector")
    s.add_field("rgb", rng.integers(0, 256, (len(v), 3)) / 255.0, "rgb")
    return s


def _assert_f32(a: np.ndarray, b: np.ndarray) -> None:
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b, dtype=np.float32).astype(np.float64))


# ---------------------------------------------------------------------------
# round trips
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("ext", ["ply", "vtk"])
def test_round_trip_with_fields(surface, tmp_path, ext):
    path = str(tmp_path / f"out.{ext}")
    write_surface(surface, path)
    r = read_surface(path)
    np.testing.assert_array_equal(r.vertices, surface.vertices)
    np.testing.assert_array_equal(r.faces, surface.faces)
    assert r.faces.dtype == np.int64 and r.faces.shape[1] == 3
    assert set(r.fields) == set(surface.fields)
    for name, values in surface.fields.items():
        np.testing.assert_array_equal(r.fields[name], values, err_msg=name)
        assert r.kind(name) == surface.kind(name), name
    assert r.source == path


def test_ply_vector_channels_and_colour_layout(surface, tmp_path):
    path = str(tmp_path / "out.ply")
    write_surface(surface, path)
    with open(path, "rb") as f:
        header = f.read(2000).split(b"end_header")[0].decode()
    assert "format binary_little_endian 1.0" in header
    for prop in ("double x", "double thickness", "double flow_0", "double flow_2", "double uv_1",
                 "uchar red", "uchar green", "uchar blue", "list uchar int vertex_indices"):
        assert f"property {prop}" in header


def test_ply_rgb_quantized_and_named(tmp_path):
    v, f = _grid(3, 3)
    s = Surface(v, f)
    s.add_field("colour", np.full((9, 3), 0.5), "rgb")
    s.add_field("alpha", np.linspace(0, 1, 9))
    path = str(tmp_path / "c.ply")
    write_surface(s, path)
    r = read_surface(path)
    assert r.kind("colour") == "rgb"
    np.testing.assert_allclose(r.fields["colour"], 128 / 255)
    np.testing.assert_array_equal(r.fields["alpha"], s.fields["alpha"])


def test_vtk_wide_vector_field(tmp_path):
    v, f = _grid(3, 4)
    s = Surface(v, f)
    wide = np.arange(12 * 6, dtype=float).reshape(12, 6) / 7
    s.add_field("wide", wide, "vector")
    s.add_field("my data", np.arange(12.0))
    path = str(tmp_path / "w.vtk")
    write_surface(s, path)
    r = read_surface(path)
    np.testing.assert_array_equal(r.fields["wide"], wide)
    np.testing.assert_array_equal(r.fields["my data"], np.arange(12.0))
    assert r.kind("wide") == "vector"


@pytest.mark.parametrize("ext", ["obj", "off"])
def test_round_trip_text_geometry(surface, tmp_path, ext):
    path = str(tmp_path / f"out.{ext}")
    write_surface(surface, path)
    r = read_surface(path)
    np.testing.assert_array_equal(r.vertices, surface.vertices)
    np.testing.assert_array_equal(r.faces, surface.faces)


def test_round_trip_stl_merges_vertices(surface, tmp_path):
    path = str(tmp_path / "out.stl")
    write_surface(surface, path)
    r = read_surface(path)
    assert r.n_vertices == surface.n_vertices
    assert r.n_faces == surface.n_faces
    # vertices are renumbered by first appearance; compare triangle corners
    _assert_f32(r.vertices[r.faces], surface.vertices[surface.faces])


@pytest.mark.parametrize("name", ["out.surf.gii", "out.gii", "out.surf.gii.gz", "lh.pial", "rh.white", "brain"])
def test_round_trip_float32_geometry(surface, tmp_path, name):
    path = str(tmp_path / name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_surface(surface, path)
        r = read_surface(path)
    _assert_f32(r.vertices, surface.vertices)
    np.testing.assert_array_equal(r.faces, surface.faces)
    assert r.fields == {}


@pytest.mark.parametrize(
    "name, exact",
    [("f.npy", True), ("f.txt", True), ("f.csv", True), ("f.func.gii", False),
     ("f.shape.gii", False), ("f.func.gii.gz", False), ("f.mgh", False), ("f.mgz", False)],
)
@pytest.mark.parametrize("columns", [1, 3])
def test_round_trip_fields(tmp_path, name, exact, columns):
    rng = np.random.default_rng(2)
    values = rng.standard_normal((50, columns)) * 1e3
    if columns == 1:
        values = values[:, 0]
    path = str(tmp_path / name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        write_field(values, path)
        r = read_field(path, n_vertices=50)
    assert r.dtype == np.float64 and r.shape == values.shape
    if exact:
        np.testing.assert_array_equal(r, values)
    else:
        _assert_f32(r, values)


@pytest.mark.parametrize("name", ["lh.thickness", "rh.curv", "sub01.sulc", "lh.area.pial", "overlay"])
def test_round_trip_curv(tmp_path, name):
    values = np.linspace(-2, 3, 40) / 3
    path = str(tmp_path / name)
    write_field(values, path)
    _assert_f32(read_field(path, 40), values)


def test_curv_refuses_several_columns(tmp_path):
    with pytest.raises(DataError, match="one value per vertex"):
        write_field(np.zeros((5, 2)), str(tmp_path / "lh.thickness"))
    assert os.listdir(tmp_path) == []


# ---------------------------------------------------------------------------
# hand-written files
# ---------------------------------------------------------------------------

ASCII_PLY = """ply
format ascii 1.0
comment made by hand
element vertex 5
property float x
property float y
property float z
property uchar red
property uchar green
property uchar blue
property uchar alpha
property float nx
property float ny
property float nz
property int label
property double q_0
property double q_1
element face 3
property list uchar int vertex_indices
property uchar flag
element edge 1
property int vertex1
property int vertex2
end_header
0 0 0 255 0 0 255 0 0 1 7 1 2
1 0 0 0 255 0 51 0 0 1 8 3 4
1 1 0 0 0 255 0 0 0 1 9 5 6
0 1 0 10 20 30 40 0 0 1 10 7 8
0.5 0.5 1 1 2 3 4 0 0 1 11 9 10
4 0 1 2 3 1
3 0 1 4 0
5 0 1 2 3 4 2
0 1
"""
EXPECTED_FACES = [[0, 1, 2], [0, 2, 3], [0, 1, 4], [0, 1, 2], [0, 2, 3], [0, 3, 4]]


def _check_hand_ply(s: Surface) -> None:
    np.testing.assert_array_equal(s.vertices[4], [0.5, 0.5, 1])
    np.testing.assert_array_equal(s.faces, EXPECTED_FACES)
    assert s.kind("rgb") == "rgb"
    np.testing.assert_allclose(s.fields["rgb"][3], [10 / 255, 20 / 255, 30 / 255])
    np.testing.assert_allclose(s.fields["alpha"][:2], [1, 0.2])
    np.testing.assert_array_equal(s.fields["label"], [7, 8, 9, 10, 11])
    np.testing.assert_array_equal(s.fields["nz"], np.ones(5))
    assert "nx" in s.fields and s.kind("nx") == "scalar"  # normals stay scalars
    np.testing.assert_array_equal(s.fields["q"], [[1, 2], [3, 4], [5, 6], [7, 8], [9, 10]])
    assert s.kind("q") == "vector"


def test_read_ascii_ply(tmp_path):
    path = tmp_path / "hand.ply"
    path.write_text(ASCII_PLY)
    _check_hand_ply(read_surface(str(path)))


def _binary_ply(order: str) -> bytes:
    """ASCII_PLY re-encoded as binary (mixed polygon sizes: exercises the variable-length walk)."""
    lines = ASCII_PLY.split("end_header\n")
    header = lines[0].replace("format ascii 1.0", f"format binary_{order}_endian 1.0") + "end_header\n"
    rows = [r.split() for r in lines[1].strip().splitlines()]
    e = "<" if order == "little" else ">"
    out = bytearray(header.encode())
    for r in rows[:5]:
        out += struct.pack(e + "3f4B3fi2d", *map(float, r[:3]), *map(int, r[3:7]),
                           *map(float, r[7:10]), int(r[10]), *map(float, r[11:13]))
    for r in rows[5:8]:
        n = int(r[0])
        out += struct.pack(f"{e}B{n}iB", n, *map(int, r[1 : n + 1]), int(r[n + 1]))
    out += struct.pack(e + "2i", 0, 1)
    return bytes(out)


@pytest.mark.parametrize("order", ["little", "big"])
def test_read_binary_ply_mixed_polygons(tmp_path, order):
    path = tmp_path / "hand.ply"
    path.write_bytes(_binary_ply(order))
    _check_hand_ply(read_surface(str(path)))


def test_read_ply_is_fast_path_for_large_meshes(tmp_path):
    """All-triangle files (ours, any size) take the strided path; one quad among them makes the face
    element variable-size, and both paths give the same triangles."""
    from meshlevel.io.ply import read_layout

    v, f = _grid(60, 60)
    half = len(f) // 2
    f = np.concatenate([f[[0, half]], np.delete(f, [0, half], axis=0)])  # (a, b, c), (a, c, d) first
    s = Surface(v, f)
    s.add_field("t", v[:, 0])
    path = str(tmp_path / "g.ply")
    write_surface(s, path)
    assert read_layout(path) == {"vertex": "strided", "face": "strided"}
    r = read_surface(path)
    np.testing.assert_array_equal(r.faces, f)
    # the same mesh with its first two triangles (a, b, c), (a, c, d) written as the quad (a, b, c, d)
    with open(path, "rb") as fh:
        data = fh.read()
    head, body = data.split(b"end_header\n", 1)
    nv = v.shape[0]
    vbytes = body[: nv * 4 * 8]
    quad = np.r_[f[0], f[1][2]].astype("<i4")
    assert f[1][0] == f[0][0] and f[1][1] == f[0][2]
    rest = np.empty(len(f) - 2, dtype=[("n", "u1"), ("v", "<i4", (3,))])
    rest["n"], rest["v"] = 3, f[2:]
    head = head.replace(f"element face {len(f)}".encode(), f"element face {len(f) - 1}".encode())
    mixed = str(tmp_path / "mixed.ply")
    with open(mixed, "wb") as fh:
        fh.write(head + b"end_header\n" + vbytes + b"\x04" + quad.tobytes() + rest.tobytes())
    assert read_layout(mixed) == {"vertex": "strided", "face": "variable"}
    np.testing.assert_array_equal(read_surface(mixed).faces, f)


VTK_POLYDATA = """# vtk DataFile Version 5.1
vtk output
ASCII
DATASET POLYDATA
FIELD FieldData 1
TIME 1 1 double
0.5
POINTS 5 float
0 0 0 1 0 0 1 1 0 0 1 0 0.5 0.5 1
METADATA
INFORMATION 0

POLYGONS 3 7
OFFSETS vtktypeint64
0 4 7
CONNECTIVITY vtktypeint64
0 1 2 3 0 1 4
POINT_DATA 5
SCALARS my%20data double
LOOKUP_TABLE default
1 2 3 4 5
COLOR_SCALARS colour 3
1 0 0  0 1 0  0 0 1  1 1 1  0.5 0.5 0.5
SCALARS five float 5
LOOKUP_TABLE default
1 2 3 4 5 1 2 3 4 5 1 2 3 4 5 1 2 3 4 5 1 2 3 4 5
NORMALS Normals float
0 0 1 0 0 1 0 0 1 0 0 1 0 0 1
VECTORS wind double
1 0 0 1 0 0 1 0 0 1 0 0 1 0 0
FIELD FieldData 2
a 2 5 float
1 2 3 4 5 6 7 8 9 10
METADATA
INFORMATION 1
NAME L2_NORM_RANGE LOCATION vtkDataArray
DATA 2 0 0

b 1 5 int
1 2 3 4 5
CELL_DATA 2
SCALARS cs int 1
LOOKUP_TABLE default
7 8
"""


def test_read_vtk_polydata_ascii(tmp_path):
    path = tmp_path / "p.vtk"
    path.write_text(VTK_POLYDATA)
    s = read_surface(str(path))
    np.testing.assert_array_equal(s.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    np.testing.assert_array_equal(s.fields["my data"], [1, 2, 3, 4, 5])
    assert s.kind("colour") == "rgb"
    np.testing.assert_array_equal(s.fields["colour"][4], [0.5, 0.5, 0.5])
    assert s.fields["five"].shape == (5, 5) and s.kind("five") == "vector"
    assert s.kind("wind") == "vector" and s.kind("Normals") == "vector"
    np.testing.assert_array_equal(s.fields["a"], np.arange(1, 11).reshape(5, 2))
    np.testing.assert_array_equal(s.fields["b"], [1, 2, 3, 4, 5])
    assert "cs" not in s.fields and "TIME" not in s.fields


def test_read_vtk_legacy_cells_and_unstructured_grid(tmp_path):
    legacy = VTK_POLYDATA.replace(
        "POLYGONS 3 7\nOFFSETS vtktypeint64\n0 4 7\nCONNECTIVITY vtktypeint64\n0 1 2 3 0 1 4\n",
        "POLYGONS 2 9\n4 0 1 2 3\n3 0 1 4\n",
    ).replace("Version 5.1", "Version 3.0")
    (tmp_path / "l.vtk").write_text(legacy)
    s = read_surface(str(tmp_path / "l.vtk"))
    np.testing.assert_array_equal(s.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    ugrid = legacy.replace("DATASET POLYDATA", "DATASET UNSTRUCTURED_GRID").replace(
        "POLYGONS 2 9\n4 0 1 2 3\n3 0 1 4\n", "CELLS 3 12\n4 0 1 2 3\n3 0 1 4\n2 0 4\nCELL_TYPES 3\n9 5 3\n"
    ).replace("CELL_DATA 2", "CELL_DATA 3").replace("7 8\n", "7 8 9\n")
    (tmp_path / "u.vtk").write_text(ugrid)
    u = read_surface(str(tmp_path / "u.vtk"))
    np.testing.assert_array_equal(u.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 4]])
    assert set(u.fields) == set(s.fields)


def test_read_obj_off_ascii_stl(tmp_path):
    (tmp_path / "q.obj").write_text(
        "# c\nmtllib x.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0  # tail\nv 0 1 0\nvt 0 0\nvn 0 0 1\n"
        "g g\nf 1/1/1 2/1/1 3/1/1 4/1/1\nf -4//1 -3//1 -1//1\nl 1 2\n"
    )
    s = read_surface(str(tmp_path / "q.obj"))
    np.testing.assert_array_equal(s.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 3]])
    (tmp_path / "q.off").write_text(
        "COFF\n# c\n4 2 0\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n0 1 0 0 0 0 255\n"
        "4 0 1 2 3 1 0 0\n3 0 1 3\n"
    )
    o = read_surface(str(tmp_path / "q.off"))
    np.testing.assert_array_equal(o.faces, [[0, 1, 2], [0, 2, 3], [0, 1, 3]])
    np.testing.assert_array_equal(o.fields["rgb"][1], [0, 1, 0])
    tri = "facet normal 0 0 1\nouter loop\nvertex {}\nvertex {}\nvertex {}\nendloop\nendfacet\n"
    (tmp_path / "a.stl").write_text(
        "solid x\n" + tri.format("0 0 0", "1 0 0", "1 1 0") + tri.format("0 0 0", "1 1 0", "0 1 -0") + "endsolid x\n"
    )
    t = read_surface(str(tmp_path / "a.stl"))
    assert t.n_vertices == 4
    np.testing.assert_array_equal(t.faces, [[0, 1, 2], [0, 2, 3]])


def _fsaverage5(name: str) -> str:
    nilearn = pytest.importorskip("nilearn")
    path = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5", name)
    if not os.path.exists(path):
        pytest.skip(f"{name} not shipped with this nilearn")
    return path


def test_read_nilearn_fsaverage5():
    s = read_surface(_fsaverage5("pial_left.gii.gz"))
    assert (s.n_vertices, s.n_faces) == (10242, 20480)
    assert s.faces.dtype == np.int64
    sulc = read_field(_fsaverage5("sulc_left.gii.gz"), n_vertices=10242)
    assert sulc.shape == (10242,) and sulc.dtype == np.float64
    with pytest.raises(DataError, match="10242 values but the mesh has 5 vertices"):
        read_field(_fsaverage5("sulc_left.gii.gz"), n_vertices=5)


def test_read_text_with_header_and_single_row(tmp_path):
    (tmp_path / "t.csv").write_text("a,b\n1,2\n3,4\r\n\n# note\n5,6\n")
    np.testing.assert_array_equal(read_field(str(tmp_path / "t.csv")), [[1, 2], [3, 4], [5, 6]])
    (tmp_path / "row.txt").write_text("1 2 3 nan\n")
    r = read_field(str(tmp_path / "row.txt"), n_vertices=4)
    assert r.shape == (4,) and np.isnan(r[3])
    (tmp_path / "ragged.txt").write_text("1\n2 3\n")
    with pytest.raises(DataError, match="columns"):
        read_field(str(tmp_path / "ragged.txt"))


# ---------------------------------------------------------------------------
# paths
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    "name, data, mesh",
    [
        ("x.npy", True, False), ("x.txt", True, False), ("x.csv", True, False),
        ("lh.func.gii", True, False), ("x.shape.gii", True, False), ("x.label.gii", True, False),
        ("x.mgh", True, False), ("x.mgz", True, False), ("lh.thickness", True, False),
        ("rh.curv", True, False), ("s.sulc", True, False), ("lh.white.H", True, False),
        ("lh.area.pial", True, False),
        ("x.ply", False, True), ("x.obj", False, True), ("x.off", False, True), ("x.stl", False, True),
        ("x.vtk", False, True), ("x.surf.gii", False, True), ("pial_left.gii.gz", False, True),
        ("lh.pial", False, True), ("rh.white", False, True), ("lh.sphere.reg", False, True),
        ("sub.inflated", False, True), ("x.orig", False, True), ("x.smoothwm", False, True),
        ("out/brain", False, True), ("x.xyz", False, False), ("x.nii.gz", False, False),
    ],
)
def test_path_kinds(name, data, mesh):
    assert is_data_path(name) is data
    assert is_mesh_path(name) is mesh


def test_freesurfer_magic_decides_on_read(surface, tmp_path):
    # same naming family, told apart by content
    write_surface(surface, str(tmp_path / "lh.mysurf"))
    write_field(surface.fields["thickness"], str(tmp_path / "lh.myoverlay"))
    assert read_surface(str(tmp_path / "lh.mysurf")).n_vertices == surface.n_vertices
    assert read_field(str(tmp_path / "lh.myoverlay")).shape == (surface.n_vertices,)
    with pytest.raises(UsageError, match="data file, not a mesh"):
        read_surface(str(tmp_path / "lh.myoverlay"))
    with pytest.raises(UsageError, match="is a mesh"):
        read_field(str(tmp_path / "lh.mysurf"))


# ---------------------------------------------------------------------------
# errors
# ---------------------------------------------------------------------------


def test_missing_input(tmp_path):
    path = str(tmp_path / "nope.ply")
    with pytest.raises(UsageError, match=f"^no such file: {path}$"):
        read_surface(path)
    with pytest.raises(UsageError, match="no such file"):
        read_field(str(tmp_path / "nope.npy"))


def test_unknown_extension(tmp_path):
    for name in ("m.xyz", "m.nii.gz"):
        (tmp_path / name).write_bytes(b"hello")
        with pytest.raises(UsageError, match=r"unknown mesh file type.*\.ply"):
            read_surface(str(tmp_path / name))
        with pytest.raises(UsageError, match=r"unknown data file type.*\.npy"):
            read_field(str(tmp_path / name))
    v, f = _grid(3, 3)
    with pytest.raises(UsageError, match="unknown mesh file type"):
        write_surface(Surface(v, f), str(tmp_path / "o.xyz"))
    with pytest.raises(UsageError, match="unknown data file type"):
        write_field(np.zeros(3), str(tmp_path / "o.xyz"))
    with pytest.raises(UsageError, match="names a mesh"):
        write_field(np.zeros(3), str(tmp_path / "o.ply"))
    with pytest.raises(UsageError, match="data file"):
        write_surface(Surface(v, f), str(tmp_path / "o.npy"))


def test_mesh_and_data_swapped(surface, tmp_path):
    write_field(surface.fields["thickness"], str(tmp_path / "t.npy"))
    with pytest.raises(UsageError, match="not a mesh"):
        read_surface(str(tmp_path / "t.npy"))
    write_surface(surface, str(tmp_path / "s.ply"))
    with pytest.raises(UsageError, match="is a mesh"):
        read_field(str(tmp_path / "s.ply"))


@pytest.mark.parametrize("cut", [10, 200, -7])
def test_truncated_binary_ply(surface, tmp_path, cut):
    path = tmp_path / "t.ply"
    write_surface(surface, str(path))
    data = path.read_bytes()
    path.write_bytes(data[:cut])
    with pytest.raises(DataError, match=r"^cannot read .*t\.ply as PLY: "):
        read_surface(str(path))


@pytest.mark.parametrize(
    "text",
    [
        ASCII_PLY.replace("1 1 0 0 0 255 0", "1 1 zero 0 0 255 0"),  # junk number
        ASCII_PLY.replace("0.5 0.5 1 1 2 3 4 0 0 1 11 9 10\n", ""),  # a row missing
        ASCII_PLY.replace("format ascii 1.0", "format weird 1.0"),
        ASCII_PLY.replace("end_header", "end"),
        "not a ply at all",
        ASCII_PLY.replace("element vertex 5", "element vertex 99999999999"),
    ],
)
def test_corrupt_ply(tmp_path, text):
    path = tmp_path / "c.ply"
    path.write_text(text)
    with pytest.raises(DataError) as err:
        read_surface(str(path))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("ext", ["vtk", "obj", "off", "stl", "surf.gii", "gii.gz"])
def test_corrupt_other_formats(surface, tmp_path, ext):
    path = tmp_path / f"c.{ext}"
    write_surface(surface, str(path))
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3] + b"\x00garbage")
    with pytest.raises(DataError) as err:
        read_surface(str(path))
    assert "\n" not in str(err.value)


def test_corrupt_freesurfer_and_fields(surface, tmp_path):
    write_surface(surface, str(tmp_path / "lh.pial"))
    data = (tmp_path / "lh.pial").read_bytes()
    (tmp_path / "lh.pial").write_bytes(data[:60])
    with pytest.raises(DataError):
        read_surface(str(tmp_path / "lh.pial"))
    for name in ("f.npy", "f.mgz", "f.func.gii", "lh.thickness"):
        (tmp_path / name).write_bytes(b"\x93NUMPY garbage" if name.endswith("npy") else b"garbage!" * 3)
        with pytest.raises(DataError):
            read_field(str(tmp_path / name))


def test_nan_coordinates_and_bad_indices(tmp_path):
    bad = ASCII_PLY.replace("0.5 0.5 1 1 2 3 4", "0.5 nan 1 1 2 3 4")
    (tmp_path / "n.ply").write_text(bad)
    with pytest.raises(DataError, match="NaN or infinite"):
        read_surface(str(tmp_path / "n.ply"))
    (tmp_path / "i.ply").write_text(ASCII_PLY.replace("3 0 1 4 0", "3 0 1 9 0"))
    with pytest.raises(DataError, match="face indices"):
        read_surface(str(tmp_path / "i.ply"))


def test_nan_in_field_is_read(tmp_path):
    v, f = _grid(3, 3)
    s = Surface(v, f)
    s.fields["t"] = np.r_[np.nan, np.arange(8.0)]
    write_surface(s, str(tmp_path / "n.ply"))
    assert np.isnan(read_surface(str(tmp_path / "n.ply")).fields["t"][0])


def test_wrong_field_length(tmp_path):
    path = str(tmp_path / "f.npy")
    write_field(np.zeros(7), path)
    with pytest.raises(DataError, match=f"^field in {path} has 7 values but the mesh has 8 vertices$"):
        read_field(path, n_vertices=8)


def test_output_folder_missing(surface, tmp_path):
    missing = tmp_path / "no" / "where"
    with pytest.raises(UsageError, match=f"^output folder '{missing}' does not exist$"):
        write_surface(surface, str(missing / "o.ply"))
    with pytest.raises(UsageError, match="does not exist"):
        write_field(np.zeros(3), str(missing / "o.npy"))
    with pytest.raises(UsageError, match="does not exist"), atomic_output(str(missing / "x.txt")):
        pass


def test_failing_writer_leaves_nothing(tmp_path):
    target = tmp_path / "out.ply"
    with pytest.raises(RuntimeError), atomic_output(str(target)) as tmp:
        assert os.path.dirname(tmp) == str(tmp_path)
        assert os.path.basename(tmp).startswith(f".meshlevel-tmp-{os.getpid()}-") and tmp.endswith(".out.ply")
        with open(tmp, "wb") as f:
            f.write(b"half")
        raise RuntimeError("writer failed")
    assert os.listdir(tmp_path) == []
    # an existing output is kept untouched when the new write fails
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError), atomic_output(str(target)) as tmp:
        raise RuntimeError("writer failed")
    assert target.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["out.ply"]


def test_unwritable_field_leaves_nothing(tmp_path):
    v, f = _grid(3, 3)
    s = Surface(v, f)
    s.add_field("x", np.zeros(9))  # collides with the PLY coordinate
    with pytest.raises(DataError, match="'x'"):
        write_surface(s, str(tmp_path / "o.ply"))
    assert os.listdir(tmp_path) == []


def test_atomic_output_replaces_and_sets_mode(tmp_path):
    target = tmp_path / "o.txt"
    with atomic_output(str(target)) as tmp, open(tmp, "w") as f:
        f.write("new")
    assert target.read_text() == "new"
    mask = os.umask(0)
    os.umask(mask)
    assert (os.stat(target).st_mode & 0o777) == (0o666 & ~mask)


def test_inputs_not_modified(surface, tmp_path):
    path = tmp_path / "s.ply"
    write_surface(surface, str(path))
    before = (path.read_bytes(), os.stat(path).st_mtime_ns)
    read_surface(str(path))
    assert (path.read_bytes(), os.stat(path).st_mtime_ns) == before


def test_import_is_cheap():
    code = ("import sys, meshlevel.io; "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'nibabel', 'meshio', 'trimesh', 'scipy'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_gifti_data_and_geometry_swapped(surface, tmp_path):
    write_field(surface.fields["thickness"], str(tmp_path / "t.func.gii"))
    os.rename(tmp_path / "t.func.gii", tmp_path / "t.gii")
    with pytest.raises(UsageError, match="data file"):
        read_surface(str(tmp_path / "t.gii"))
    write_surface(surface, str(tmp_path / "s.gii"))
    with pytest.raises(UsageError, match="is a mesh"):
        read_field(str(tmp_path / "s.gii"))


def test_ply_separate_numbered_scalars_and_point_cloud(tmp_path):
    v, _ = _grid(3, 3)
    s = Surface(v, np.zeros((0, 3)))
    s.add_field("a_0", np.arange(9.0))
    s.add_field("a_1", -np.arange(9.0))
    path = str(tmp_path / "p.ply")
    write_surface(s, path)
    r = read_surface(path)
    assert r.n_faces == 0 and sorted(r.fields) == ["a_0", "a_1"]


def test_binary_stl_with_solid_header(surface, tmp_path):
    path = tmp_path / "s.stl"
    write_surface(surface, str(path))
    data = path.read_bytes()
    path.write_bytes(b"solid but binary".ljust(80) + data[80:])
    assert read_surface(str(path)).n_faces == surface.n_faces


def gifti_external(path, arrays, order: str = "LittleEndian", dat: str | None = None) -> None:
    """A GIfTI file whose data arrays are ExternalFileBinary in ``<path>.dat`` (nibabel cannot write one).

    ``arrays``: list of (intent, ndarray) pairs; float32 and int32 only. ``dat``: the ExternalFileName
    instead (relative to the GIfTI's folder, or absolute), where the data are written.
    """
    dat = os.path.basename(path) + ".dat" if dat is None else dat
    e = "<" if order == "LittleEndian" else ">"
    blobs, parts, off = [], [], 0
    for intent, a in arrays:
        dt = {"f": "NIFTI_TYPE_FLOAT32", "i": "NIFTI_TYPE_INT32"}[a.dtype.kind]
        raw = np.ascontiguousarray(a, dtype=e + a.dtype.kind + "4").tobytes()
        dims = "".join(f' Dim{k}="{n}"' for k, n in enumerate(a.shape))
        parts.append(
            f'<DataArray Intent="{intent}" DataType="{dt}" ArrayIndexingOrder="RowMajorOrder" '
            f'Dimensionality="{a.ndim}"{dims} Encoding="ExternalFileBinary" Endian="{order}" '
            f'ExternalFileName="{dat}" ExternalFileOffset="{off}">\n<MetaData/>\n<Data></Data>\n</DataArray>\n'
        )
        blobs.append(raw)
        off += len(raw)
    xml = ('<?xml version="1.0" encoding="UTF-8"?>\n'
           f'<GIFTI Version="1.0" NumberOfDataArrays="{len(arrays)}">\n<MetaData/>\n<LabelTable/>\n'
           + "".join(parts) + "</GIFTI>\n")
    with open(path, "w") as f:
        f.write(xml)
    with open(os.path.join(os.path.dirname(path), dat), "wb") as f:
        f.write(b"".join(blobs))


@pytest.mark.parametrize("order", ["LittleEndian", "BigEndian"])
def test_gifti_external_file_binary(tmp_path, order):
    """ExternalFileBinary arrays (data in a side file) read as nibabel reads them from the path."""
    import nibabel as nib

    v, f = _grid(4, 5)
    thick = np.linspace(1.0, 3.0, v.shape[0]).astype(np.float32)
    surf = str(tmp_path / "ext.surf.gii")
    gifti_external(surf, [("NIFTI_INTENT_POINTSET", v.astype(np.float32)),
                          ("NIFTI_INTENT_TRIANGLE", f.astype(np.int32))], order)
    s = read_surface(surf)
    ref = nib.load(surf)
    np.testing.assert_array_equal(s.vertices, ref.darrays[0].data.astype(np.float64))
    np.testing.assert_array_equal(s.faces, f)
    data = str(tmp_path / "ext.func.gii")
    gifti_external(data, [("NIFTI_INTENT_NONE", thick)], order)
    np.testing.assert_array_equal(read_field(data, v.shape[0]), thick.astype(np.float64))
    os.remove(data + ".dat")
    with pytest.raises(DataError, match=r"^cannot read .*ext\.func\.gii as GIfTI: "):
        read_field(data)


@pytest.mark.parametrize("encoding", ["GIFTI_ENCODING_ASCII", "GIFTI_ENCODING_B64BIN", "GIFTI_ENCODING_B64GZ"])
@pytest.mark.parametrize("ordering", ["RowMajorOrder", "ColumnMajorOrder"])
def test_gifti_encodings_read_as_nibabel_reads_them(tmp_path, encoding, ordering):
    import nibabel as nib

    rng = np.random.default_rng(0)
    pts = rng.standard_normal((7, 3)).astype(np.float32)
    tri = np.array([[0, 1, 2], [2, 3, 4], [4, 5, 6]], dtype=np.int32)
    cols = rng.standard_normal((7, 2)).astype(np.float32)
    das = [nib.gifti.GiftiDataArray(pts, intent="NIFTI_INTENT_POINTSET", datatype="NIFTI_TYPE_FLOAT32",
                                    encoding=encoding, ordering=ordering),
           nib.gifti.GiftiDataArray(tri, intent="NIFTI_INTENT_TRIANGLE", datatype="NIFTI_TYPE_INT32",
                                    encoding=encoding, ordering=ordering),
           nib.gifti.GiftiDataArray(cols, intent="NIFTI_INTENT_NONE", datatype="NIFTI_TYPE_FLOAT32",
                                    encoding=encoding, ordering=ordering)]
    p = str(tmp_path / "x.surf.gii")
    nib.save(nib.gifti.GiftiImage(darrays=das), p)
    s = read_surface(p)
    ref = [d.data for d in nib.load(p).darrays]  # ASCII keeps fewer digits than float32: compare with nibabel
    np.testing.assert_allclose(ref[0], pts, rtol=1e-5)
    np.testing.assert_array_equal(s.vertices, ref[0].astype(np.float64))
    np.testing.assert_array_equal(s.faces, tri)
    np.testing.assert_array_equal(s.fields["darray2"], ref[2].astype(np.float64))


def test_gifti_written_data_is_read_by_nibabel(tmp_path):
    import nibabel as nib

    vals = np.random.default_rng(1).standard_normal((50, 2))
    for name in ("x.func.gii", "x.shape.gii.gz"):
        p = str(tmp_path / name)
        write_field(vals, p)
        img = nib.load(p)
        assert [d.intent for d in img.darrays] == [2005 if "shape" in name else 0] * 2
        np.testing.assert_array_equal(np.stack([d.data for d in img.darrays], 1), vals.astype(np.float32))
        np.testing.assert_array_equal(read_field(p), vals.astype(np.float32).astype(np.float64))


def _nibabel_document(cols, layout, file_meta) -> bytes:
    """The GIfTI document nibabel itself writes for float32 GZipBase64Binary arrays of ``cols`` as ``layout``
    ((intent, meta, columns) per array) says."""
    import nibabel as nib

    darrays, c = [], 0
    for intent, meta, k in layout:
        block = cols[:, c] if k == 1 else cols[:, c:c + k]
        c += k
        darrays.append(nib.gifti.GiftiDataArray(
            np.ascontiguousarray(block, dtype=np.float32), intent=intent, datatype="NIFTI_TYPE_FLOAT32",
            encoding="GIFTI_ENCODING_B64GZ", meta=nib.gifti.GiftiMetaData(meta) if meta else None))
    meta = nib.gifti.GiftiMetaData(file_meta) if file_meta else None
    return nib.gifti.GiftiImage(darrays=darrays, meta=meta).to_xml()


def _elements(doc: bytes) -> list:
    """Every element of a GIfTI document in order: (tag, attributes, text), the text of ``Data`` left out
    (deflate output differs between levels; the values are compared decoded)."""
    from xml.etree import ElementTree as ET

    return [(e.tag, dict(e.attrib), None if e.tag == "Data" else e.text)
            for e in ET.fromstring(doc).iter()]


@pytest.mark.parametrize("case", ["float64 columns", "float32 frames with metadata", "a 2-D array", "gzipped"])
def test_gifti_data_writer_matches_nibabels_document(tmp_path, case):
    """write_field's GIfTI is nibabel's document element for element (tags, attributes, metadata, the
    coordinate system) and nibabel reads it back to the same float32 values, NaN and inf included, intents
    and metadata as from the document nibabel itself writes."""
    import gzip

    import nibabel as nib

    from meshlevel.io.data_header import DataHeader, GiftiArrayHeader

    rng = np.random.default_rng(7)
    vals = rng.standard_normal((257, 5)) * 1e3
    vals[:40] = 0.0  # a run of one value (a masked wall)
    vals[50, 1], vals[51, 2], vals[52, 3] = np.nan, np.inf, -np.inf
    header, layout, file_meta = None, [("NIFTI_INTENT_NONE", {}, 1)] * 5, {}
    if case == "float32 frames with metadata":
        vals = vals.astype(np.float32)
        file_meta = {"TimeStep": "800", "AnatomicalStructurePrimary": "CortexLeft", "Note": 'a <b> & "c"'}
        metas = [{"Name": f"frame {k}", "Weird": "<&>'\""} if k % 2 else {} for k in range(5)]
        layout = [("NIFTI_INTENT_TIME_SERIES", m, 1) for m in metas]
    elif case == "a 2-D array":
        layout = [("NIFTI_INTENT_SHAPE", {"Name": "two"}, 2), ("NIFTI_INTENT_VECTOR", {}, 3)]
    if layout[0][1] or file_meta or case == "a 2-D array":
        codes = nib.nifti1.intent_codes
        header = DataHeader("gifti", 5, tuple(file_meta.items()),
                            tuple(GiftiArrayHeader(int(codes.code[i]), tuple(m.items()), k) for i, m, k in layout))
    name = "x.func.gii.gz" if case == "gzipped" else "x.func.gii"
    path = str(tmp_path / name)
    write_field(vals, path, header=header)
    with open(path, "rb") as f:
        ours = f.read()
    if case == "gzipped":
        ours = gzip.decompress(ours)
    reference = _nibabel_document(vals, layout, file_meta)
    assert _elements(ours) == _elements(reference)
    assert ours.startswith(reference[:reference.index(b"<GIFTI")])  # the XML declaration and doctype
    got, ref = nib.load(path), nib.GiftiImage.from_bytes(reference)
    assert dict(got.meta) == dict(ref.meta) == file_meta
    assert len(got.darrays) == len(ref.darrays) == len(layout)
    for a, b in zip(got.darrays, ref.darrays):
        assert (a.intent, a.datatype, a.encoding, a.dims, dict(a.meta)) == (b.intent, b.datatype, b.encoding, b.dims,
                                                                           dict(b.meta))
        assert a.data.dtype == np.float32
        np.testing.assert_array_equal(a.data, b.data)  # NaN compares equal to NaN here
    np.testing.assert_array_equal(read_field(path), vals.astype(np.float32).astype(np.float64))


def test_gifti_is_decoded_by_nibabel_only():
    """GIfTI is decoded by nibabel only: our data writer encodes, nothing of ours decodes (no base64 or zlib
    decoding, no XML parser but nibabel's and the header scan's expat)."""
    import inspect

    import meshlevel.io.gifti as g

    src = inspect.getsource(g)
    assert "b64decode" not in src and "zlib.decompress" not in src and "ElementTree" not in src


def test_levelset_npz_members_equal_np_load(tmp_path):
    """read_levelset reads the .npz members through zipfile + np.lib.format: the arrays equal np.load's,
    writing to them never touches the file, and a compressed .npz still reads."""
    import hashlib

    from test_implicit import sphere_levelset

    from meshlevel.io.levelset import read_levelset, write_levelset

    ls = sphere_levelset(16)
    ls.fields["u"] = np.linspace(0.0, 1.0, ls.n_band)
    path = str(tmp_path / "ls.npz")
    write_levelset(ls, path)
    with open(path, "rb") as fh:
        digest = hashlib.sha256(fh.read()).hexdigest()
    got = read_levelset(path)
    z = np.load(path)
    assert np.array_equal(got.band_index, z["band_index"])
    b = ls.band_index
    assert np.array_equal(got.psi.ravel()[b], ls.psi.ravel()[b])  # exact in the band, float32 elsewhere
    assert np.allclose(got.psi, ls.psi, rtol=1e-6, atol=0)
    for name in ls.fields:
        assert np.array_equal(got.fields[name], ls.fields[name])
    got.band_index[0] = -7  # our own memory, not the file's
    got.fields["u"][:] = 0.0
    with open(path, "rb") as fh:
        assert hashlib.sha256(fh.read()).hexdigest() == digest
    packed = str(tmp_path / "packed.npz")
    np.savez_compressed(packed, **{k: z[k] for k in z.files})
    again = read_levelset(packed)
    assert np.array_equal(again.band_index, z["band_index"]) and np.array_equal(again.psi, got.psi)


def test_levelset_reader_parses_no_zip_offsets():
    """The level-set reader uses zipfile/numpy APIs only, no hand-parsed local headers."""
    import inspect

    import meshlevel.io.levelset as m

    src = inspect.getsource(m)
    assert "header_offset" not in src and "PK\\x03\\x04" not in src and "memmap" not in src


@pytest.mark.parametrize("damage", ["truncated", "not a zip", "bad crc"])
def test_damaged_levelset_npz_is_one_line_error(tmp_path, damage):
    """A cut-short or foreign .npz: one-line error, exit 1, no output (zipfile's BadZipFile is a data error)."""
    from click.testing import CliRunner
    from test_implicit import sphere_levelset

    from meshlevel.io.levelset import write_levelset
    from meshlevel_cli.main import main

    good = str(tmp_path / "good.npz")
    write_levelset(sphere_levelset(16), good)
    bad = str(tmp_path / "bad.npz")
    with open(good, "rb") as fh:
        data = fh.read()
    if damage == "bad crc":  # one byte of ψ's data flipped: zipfile's CRC check refuses the member
        import zipfile

        with zipfile.ZipFile(good) as zf:
            info = zf.getinfo("psi_band.npy")
        data = bytearray(data)
        data[info.header_offset + 30 + len("psi_band.npy") + 200] ^= 0xFF
        data = bytes(data)
    with open(bad, "wb") as f:
        f.write(data[: len(data) // 3] if damage == "truncated" else b"hello\n" if damage == "not a zip" else data)
    for args in (["convert", bad, str(tmp_path / "out.ply")],
                 ["smooth", bad, str(tmp_path / "out.npz"), "--time", "0.1"]):
        r = CliRunner().invoke(main, args)
        assert r.exit_code == 1, r.output
        assert "not a meshlevel level set" in r.output and "Traceback" not in r.output
    assert not any(p.name.startswith("out") for p in tmp_path.iterdir())


def test_npz_members_written_from_memory_round_trip_through_np_load():
    """The level-set writer's own .npz members (4 MB slices, conversion through one buffer) read back
    with np.load, CRCs checked: big-endian, bool, Fortran-ordered, complex, text, and a float64 →
    float32 conversion larger than one slice."""
    import io
    import zipfile

    from meshlevel.io.levelset import _write_member

    rng = np.random.default_rng(0)
    arrs = {"be": np.arange(2_000_000, dtype=">f8"), "b": rng.random(5_000_000) > 0.5, "c": np.arange(10) * 1j,
            "f": np.asfortranarray(rng.random((1200, 1100))), "i32": np.arange(3_000_000, dtype=np.int32),
            "s": np.array("héllo"), "empty": np.zeros((0, 3))}
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        for k, v in arrs.items():
            _write_member(zf, k, v)
        _write_member(zf, "conv", arrs["f"], np.float32)
    buf.seek(0)
    z = np.load(buf)
    for k, v in arrs.items():
        assert z[k].dtype == v.dtype and z[k].shape == v.shape and np.array_equal(z[k], v), k
    assert z["conv"].dtype == np.float32 and np.array_equal(z["conv"], arrs["f"].astype(np.float32))
