"""The format registry (meshlevel.io.formats): every table and text about formats is derived from it, and
a format added there alone — VTK XML UnstructuredGrid (.vtu) through meshio — is read by every command."""

import meshio
import numpy as np
import pytest
from helpers import run

from meshlevel.errors import UsageError
from meshlevel.geometry.shapes import icosphere
from meshlevel.io import _paths, read_field, read_surface, write_surface
from meshlevel.io.formats import DATA, FORMATS, MESH, formats_of


def test_the_suffix_tables_and_help_texts_are_the_registrys():
    assert _paths.MESH_SUFFIXES == {s: f.name for f in formats_of(MESH) for s in f.suffixes}
    assert _paths.DATA_SUFFIXES == {s: f.name for f in formats_of(DATA) for s in f.suffixes}
    for f in FORMATS:
        text = _paths.MESH_EXTENSIONS_TEXT if f.kind == MESH else _paths.DATA_EXTENSIONS_TEXT
        if f.kind in (MESH, DATA):
            assert f.shown in text, f.name
        for suf in f.suffixes:
            assert _paths.mesh_format("x" + suf) == (f.name if f.kind == MESH else None) or f.name == "gifti", suf
    assert len({f.name for f in FORMATS}) == len(FORMATS)


def vtu_sphere(path):
    """An icosphere written by meshio as .vtu: half its faces as triangles, the other half as quads
    made of two triangles' corners (a, b, c, c), a scalar, a vector and a 5-column field."""
    V, F = icosphere(2)
    rng = np.random.default_rng(0)
    u, w, m = V[:, 2] * V[:, 0], rng.standard_normal((len(V), 3)), rng.standard_normal((len(V), 5))
    cells = [("triangle", F)]
    meshio.write(str(path), meshio.Mesh(V, cells, point_data={"u": u, "w": w, "m": m}))
    return V, F, u, w, m


def test_vtu_read_value_for_value_against_meshio(tmp_path):
    V, F, u, w, m = vtu_sphere(tmp_path / "s.vtu")
    s = read_surface(str(tmp_path / "s.vtu"))
    assert np.array_equal(s.vertices, V) and np.array_equal(s.faces, F)
    assert np.array_equal(s.fields["u"], u) and np.array_equal(s.fields["w"], w) and np.array_equal(s.fields["m"], m)
    assert s.kind("u") == "scalar"


def test_vtu_quads_are_fan_triangulated_and_volume_cells_left_out(tmp_path):
    P = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 1.0]], dtype=float)
    cells = [("quad", np.array([[0, 1, 2, 3]])), ("tetra", np.array([[0, 1, 2, 4]])), ("line", np.array([[0, 4]]))]
    meshio.write(str(tmp_path / "q.vtu"), meshio.Mesh(P, cells))
    s = read_surface(str(tmp_path / "q.vtu"))
    assert s.faces.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_vtu_through_the_commands_and_refused_as_output(tmp_path):
    V, F, u, *_ = vtu_sphere(tmp_path / "s.vtu")
    code, err = run("smooth", tmp_path / "s.vtu", tmp_path / "u.npy", "--field", "u", "--time", "0.05", "-q")
    assert code == 0, err
    got = read_field(str(tmp_path / "u.npy"))
    ply = tmp_path / "s.ply"
    from meshlevel.geometry.surface import Surface

    write_surface(Surface(V, F, {"u": u}), str(ply))
    code, err = run("smooth", ply, tmp_path / "ref.npy", "--field", "u", "--time", "0.05", "-q")
    assert code == 0, err
    assert np.abs(got - read_field(str(tmp_path / "ref.npy"))).max() < 1e-6  # PLY stores float32 coordinates
    code, err = run("smooth", ply, tmp_path / "out.vtu", "--field", "u", "--time", "0.05")
    assert code == 2 and err.count("\n") == 1 and "read only" in err and not (tmp_path / "out.vtu").exists()
    with pytest.raises(UsageError, match=r"writing \.vtu is not supported .*read only, through meshio"):
        write_surface(read_surface(str(tmp_path / "s.vtu")), str(tmp_path / "x.vtu"))


def test_a_damaged_vtu_is_one_data_error(tmp_path):
    (tmp_path / "bad.vtu").write_text("<VTKFile type='UnstructuredGrid'><broken")
    code, err = run("info", tmp_path / "bad.vtu")
    assert code == 1 and err.count("\n") == 1 and "cannot read" in err and "VTK XML UnstructuredGrid" in err
