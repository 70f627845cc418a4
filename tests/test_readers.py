"""Readers of files that were misread: each test builds the file that was misread and checks the exact answer.

The reference readers (plyfile, nibabel, trimesh) are used where they define the answer; the
format corpus (tests/test_corpus.py) compares many more variants value for value.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tracemalloc

import numpy as np
import pytest

from meshlevel.errors import DataError, UsageError
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_field, read_surface, write_field, write_surface

ENCODINGS = ["ascii", "binary_little_endian", "binary_big_endian"]

# Six points in the plane z = 0 and polygons whose first one is the largest.
POINTS = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 1.5, 0), (2, 0, 0)], dtype=np.float64)
# Enough triangles after the first polygon that #F records of its size overrun the file (the old
# reader's "the file is truncated").
TRIANGLES = [[1, 5, 2], [3, 2, 4], [0, 5, 1], [2, 5, 4], [0, 3, 4], [1, 2, 4], [0, 2, 5], [3, 4, 5]]
QUAD_FIRST = [[0, 1, 2, 3], *TRIANGLES]
PENTAGON_FIRST = [[0, 1, 2, 4, 3], *TRIANGLES, [0, 1, 2, 3]]


def fan(polygons) -> np.ndarray:
    """The fan triangulation (p0, p_j, p_j+1) of each polygon, by hand."""
    return np.array([(p[0], p[j], p[j + 1]) for p in polygons for j in range(1, len(p) - 1)])


def write_plyfile(path, polygons, encoding: str, comments=(), colours=None) -> None:
    """A PLY written by plyfile (the reference writer): float x y z [uchar rgb], list uchar int faces."""
    import plyfile

    names = [("x", "f4"), ("y", "f4"), ("z", "f4")]
    if colours is not None:
        names += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
    v = np.empty(len(POINTS), dtype=names)
    for i, c in enumerate("xyz"):
        v[c] = POINTS[:, i]
    if colours is not None:
        for i, c in enumerate(("red", "green", "blue")):
            v[c] = colours[:, i]
    f = np.empty(len(polygons), dtype=[("vertex_indices", "O")])
    f["vertex_indices"] = [np.asarray(p, dtype=np.int32) for p in polygons]
    elements = [plyfile.PlyElement.describe(v, "vertex"), plyfile.PlyElement.describe(f, "face")]
    plyfile.PlyData(elements, text=encoding == "ascii", byte_order=">" if "big" in encoding else "<",
                    comments=list(comments)).write(str(path))


@pytest.mark.parametrize("encoding", ENCODINGS)
@pytest.mark.parametrize("polygons", [QUAD_FIRST, PENTAGON_FIRST], ids=["quad-first", "pentagon-first"])
def test_ply_mixed_polygons_largest_first(tmp_path, encoding, polygons):
    """Was "the file is truncated": the first record's size times the count overran the file."""
    path = tmp_path / "m.ply"
    write_plyfile(path, polygons, encoding)
    s = read_surface(str(path))
    np.testing.assert_array_equal(s.faces, fan(polygons))
    np.testing.assert_array_equal(s.vertices, POINTS.astype(np.float32).astype(np.float64))


@pytest.mark.parametrize("encoding", ENCODINGS)
def test_ply_end_header_inside_a_comment(tmp_path, encoding):
    """Was a garbled body: the header was cut at the first 'end_header' bytes, inside the comment."""
    path = tmp_path / "c.ply"
    colours = np.arange(18, dtype=np.uint8).reshape(6, 3) * 10
    write_plyfile(path, QUAD_FIRST, encoding, comments=["the end_header line ends the header"], colours=colours)
    s = read_surface(str(path))
    np.testing.assert_array_equal(s.faces, fan(QUAD_FIRST))
    np.testing.assert_array_equal(s.fields["rgb"], colours / 255.0)


def _mixed_ply_bytes(n_faces: int, seed: int = 0) -> tuple[bytes, np.ndarray]:
    """A binary PLY of 100k float vertices and n_faces random triangles/quads (a quad first)."""
    rng = np.random.default_rng(seed)
    nv = 100_000
    counts = rng.choice([3, 4], size=n_faces)
    counts[0] = 4
    idx = rng.integers(0, nv, size=int(counts.sum())).astype("<i4")
    rec = 1 + 4 * counts
    off = np.r_[0, np.cumsum(rec)[:-1]]
    body = np.zeros(int(rec.sum()), np.uint8)
    body[off] = counts
    first = np.r_[0, np.cumsum(counts)[:-1]]
    owner = np.repeat(np.arange(n_faces), counts)
    pos = off[owner] + 1 + 4 * (np.arange(idx.size) - first[owner])
    b = idx.view(np.uint8).reshape(-1, 4)
    for k in range(4):
        body[pos + k] = b[:, k]
    head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {nv}\nproperty float x\nproperty float y\n"
            f"property float z\nelement face {n_faces}\nproperty list uchar int vertex_indices\nend_header\n")
    v = rng.random((nv, 3)).astype("<f4")
    # the expected fan: (p0, p1, p2) for every polygon, then (p0, p2, p3) for the quads
    quads = counts == 4
    tri_first = np.r_[0, np.cumsum(counts - 2)[:-1]]
    faces = np.empty((int((counts - 2).sum()), 3), np.int64)
    faces[tri_first] = np.stack([idx[first], idx[first + 1], idx[first + 2]], 1)
    fq = first[quads]
    faces[tri_first[quads] + 1] = np.stack([idx[fq], idx[fq + 2], idx[fq + 3]], 1)
    return head.encode() + v.tobytes() + body.tobytes(), faces


def test_ply_mixed_polygon_memory_is_proportional_to_the_output(tmp_path):
    """A ~6 MB mixed-polygon PLY used ~40 bytes of memory per file byte (the pointer-doubling walk ran
    over every byte of the file at once: 244 MB peak); now the peak stays within 3x file + output."""
    data, faces = _mixed_ply_bytes(330_000)
    path = str(tmp_path / "big.ply")
    with open(path, "wb") as f:
        f.write(data)
    tracemalloc.start()
    try:
        s = read_surface(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    np.testing.assert_array_equal(s.faces, faces)
    output = s.faces.nbytes + s.vertices.nbytes
    print(f"\nmixed PLY {len(data) / 1e6:.1f} MB -> output {output / 1e6:.1f} MB, tracemalloc peak {peak / 1e6:.1f} MB "
          f"({peak / (len(data) + output):.2f} x (file + output))")
    assert peak < 3.0 * (len(data) + output)


def test_ply_names_are_ascii_that_plyfile_reads(tmp_path):
    """Non-ASCII and spaced field names were written raw into the header (plyfile refused the file);
    now they are %-encoded printable ASCII, plyfile reads them, and our reader restores the names."""
    import plyfile

    v = POINTS
    s = Surface(v, fan(QUAD_FIRST))
    s.add_field("Dicke (µm)", np.arange(6.0))
    s.add_field("ω vector", np.arange(18.0).reshape(6, 3), "vector")
    s.add_field("100%", np.ones(6))
    s.add_field("farbe", np.full((6, 3), 0.2), "rgb")
    path = str(tmp_path / "n.ply")
    write_surface(s, path)
    with open(path, "rb") as fh:
        header = fh.read().split(b"end_header\n")[0]
    assert all(32 <= c < 127 or c == 10 for c in header)
    ref = plyfile.PlyData.read(path)["vertex"].data
    assert ref.dtype.names == ("x", "y", "z", "Dicke%20(%C2%B5m)", "%CF%89%20vector_0", "%CF%89%20vector_1",
                               "%CF%89%20vector_2", "100%25", "red", "green", "blue")
    np.testing.assert_array_equal(ref["Dicke%20(%C2%B5m)"], np.arange(6.0))
    r = read_surface(path)
    assert list(r.fields) == ["Dicke (µm)", "ω vector", "100%", "farbe"]
    assert r.kind("ω vector") == "vector" and r.kind("farbe") == "rgb"
    np.testing.assert_array_equal(r.fields["ω vector"], np.arange(18.0).reshape(6, 3))


def _ascii_stl(tris: np.ndarray, upper: bool) -> str:
    lines = ["solid t"]
    for t in tris:
        lines += ["  facet normal 0 0 1", "    outer loop"]
        lines += [f"      vertex {p[0]:.6e} {p[1]:.6e} {p[2]:.6e}" for p in t]
        lines += ["    endloop", "  endfacet"]
    lines.append("endsolid t")
    text = "\n".join(lines) + "\n"
    return text.upper() if upper else text


def test_stl_upper_case_and_truncated_at_a_facet(tmp_path):
    """SOLID/FACET NORMAL/VERTEX was "neither a binary STL nor ASCII"; a file cut between two facets
    was read as a smaller mesh."""
    tris = POINTS[fan(QUAD_FIRST)]
    up = tmp_path / "up.stl"
    up.write_text(_ascii_stl(tris, upper=True))
    s = read_surface(str(up))
    np.testing.assert_array_equal(s.vertices[s.faces], tris.astype(np.float32).astype(np.float64))
    text = _ascii_stl(tris, upper=False)
    cut = text[: text.index("  facet normal", text.index("endfacet"))]  # the first facet only
    short = tmp_path / "short.stl"
    short.write_text(cut)
    with pytest.raises(DataError, match="truncated.*endsolid"):
        read_surface(str(short))


def test_off_without_edge_count_and_obj_continuation(tmp_path):
    off = tmp_path / "a.off"
    off.write_text(f"OFF\n# no edge count\n6 {len(QUAD_FIRST)}\n" + "".join(f"{p[0]} {p[1]} {p[2]}\n" for p in POINTS)
                   + "".join(f"{len(p)} " + " ".join(map(str, p)) + "\n" for p in QUAD_FIRST))
    s = read_surface(str(off))
    np.testing.assert_array_equal(s.faces, fan(QUAD_FIRST))
    np.testing.assert_array_equal(s.vertices, POINTS)
    obj = tmp_path / "a.obj"
    lines = ["f " + " ".join(str(i + 1) for i in p) for p in QUAD_FIRST]
    lines[0] = lines[0].replace(" 3 ", " 3 \\\n ")  # f 1 2 3 \ <newline> 4
    lines[1] = lines[1][:-2] + "\\\r\n" + lines[1][-1]  # a continuation in a CRLF file
    obj.write_text("".join(f"v {p[0]} {p[1]} \\\n  {p[2]}\n" for p in POINTS) + "\n".join(lines) + "\n")
    s = read_surface(str(obj))
    np.testing.assert_array_equal(s.vertices, POINTS)
    np.testing.assert_array_equal(s.faces, fan(QUAD_FIRST))


def test_truncated_curv_is_named_as_such(tmp_path):
    path = str(tmp_path / "lh.thickness")
    write_field(np.arange(100.0), path)
    with open(path, "rb") as fh:
        data = fh.read()
    with open(path, "wb") as f:
        f.write(data[:200])
    with pytest.raises(DataError, match=r"curv file is truncated: its header announces 100 vertices"):
        read_field(path)


def test_annot_is_read_as_label_indices(tmp_path):
    import nibabel.freesurfer as fs

    labels = np.array([0, 1, 2, -1, 1, 2, 0])
    ctab = np.array([[25, 5, 25, 0, 0], [25, 100, 40, 0, 0], [220, 20, 100, 0, 0]])
    path = str(tmp_path / "lh.aparc.annot")
    fs.write_annot(path, labels, ctab, [b"unknown", b"bankssts", b"cuneus"], fill_ctab=True)
    values = read_field(path, n_vertices=7)
    np.testing.assert_array_equal(values, fs.read_annot(path)[0].astype(np.float64))
    np.testing.assert_array_equal(values, labels)
    with pytest.raises(UsageError, match=r"writing \.annot is not supported"):
        write_field(values, str(tmp_path / "out.annot"))


def test_folder_and_unreadable_inputs_are_one_line_errors(tmp_path, monkeypatch):
    from meshlevel.io.levelset import read_levelset

    folder = tmp_path / "mesh.ply"
    folder.mkdir()
    for read in (read_surface, read_field, read_levelset):
        with pytest.raises(UsageError, match=r"mesh\.ply is a folder, not a file$"):
            read(str(folder))
    path = tmp_path / "locked.ply"
    write_plyfile(path, QUAD_FIRST, "ascii")
    os.chmod(path, 0)
    if os.geteuid() == 0:
        # root reads any file, so the permission check is shown by the answer access() would give others
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode: False if os.fspath(p) == str(path) else real(p, mode))
    with pytest.raises(UsageError, match=r"^cannot read .*locked\.ply: permission denied$"):
        read_surface(str(path))


def test_scene_formats_are_read_through_trimesh(tmp_path):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=2)
    rng = np.random.default_rng(3)
    colours = rng.integers(0, 256, (len(m.vertices), 4)).astype(np.uint8)
    colours[:, 3] = 255
    t = trimesh.Trimesh(m.vertices, m.faces, vertex_colors=colours, process=False)
    t.vertex_attributes["_temperature"] = rng.random(len(m.vertices)).astype(np.float32)
    for ext in ("glb", "3mf"):
        path = str(tmp_path / f"scan.{ext}")
        t.export(path)
        s = read_surface(path)
        np.testing.assert_allclose(s.vertices, m.vertices, rtol=0, atol=1e-6)  # float32 on disk
        np.testing.assert_array_equal(s.faces, m.faces)
        if ext == "glb":
            np.testing.assert_array_equal(s.fields["rgb"], colours[:, :3] / 255.0)
            assert s.kind("rgb") == "rgb" and "alpha" not in s.fields
            np.testing.assert_array_equal(s.fields["_temperature"], t.vertex_attributes["_temperature"])
    with pytest.raises(UsageError, match=r"writing \.glb is not supported .*read only.*\.ply"):
        write_surface(s, str(tmp_path / "out.glb"))
    from meshlevel.io import is_mesh_path, is_writable_mesh_path

    assert is_mesh_path("a.glb") and not is_writable_mesh_path("a.glb") and is_writable_mesh_path("lh.pial")
    # two meshes, one without colours: no invented colours for it (trimesh would fill in grey)
    box = trimesh.creation.box()
    two = str(tmp_path / "two.glb")
    trimesh.Scene([t, box]).export(two)
    s = read_surface(two)
    assert s.n_vertices == len(m.vertices) + len(box.vertices) and "rgb" not in s.fields
    np.testing.assert_allclose(s.vertices[: len(m.vertices)], m.vertices, atol=1e-6)
    points_only = str(tmp_path / "points.glb")
    trimesh.Scene([trimesh.PointCloud(m.vertices)]).export(points_only)
    with pytest.raises(DataError, match="holds no triangle mesh"):
        read_surface(points_only)


def test_glb_with_vertex_colours_through_the_cli(tmp_path):
    """`meshlevel info scan.glb` prints the mesh and its rgb field, and
    `meshlevel smooth scan.glb out.ply --field rgb --fwhm 0.1` writes smoothed colours."""
    import plyfile
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=3)
    rng = np.random.default_rng(4)
    colours = np.full((len(m.vertices), 4), 255, np.uint8)
    colours[:, :3] = rng.integers(0, 256, (len(m.vertices), 3))
    glb = str(tmp_path / "scan.glb")
    trimesh.Trimesh(m.vertices, m.faces, vertex_colors=colours, process=False).export(glb)
    exe = os.path.join(os.path.dirname(sys.executable), "meshlevel")
    info = subprocess.run([exe, "info", glb], check=False, capture_output=True, text=True, timeout=120)
    print("\n$ meshlevel info scan.glb\n" + info.stdout)
    assert info.returncode == 0, info.stderr
    assert f"mesh: {len(m.vertices)} vertices, {len(m.faces)} faces" in info.stdout
    assert "rgb: rgb, 3 channel(s)" in info.stdout
    out = str(tmp_path / "out.ply")
    run = subprocess.run([exe, "smooth", glb, out, "--field", "rgb", "--fwhm", "0.1"],
                         check=False, capture_output=True, text=True, timeout=300)
    print("$ meshlevel smooth scan.glb out.ply --field rgb --fwhm 0.1\n" + run.stdout + run.stderr)
    assert run.returncode == 0, run.stderr
    ref = plyfile.PlyData.read(out)["vertex"].data
    smoothed = np.stack([ref[c] for c in ("red", "green", "blue")], 1) / 255.0
    before = colours[:, :3] / 255.0
    np.testing.assert_allclose(np.stack([ref[c] for c in "xyz"], 1), m.vertices, atol=1e-6)
    # the same mesh and colours given as a PLY smooth to the same 8-bit colours: the GLB path adds nothing
    ply_in, ply_out = str(tmp_path / "scan.ply"), str(tmp_path / "out_from_ply.ply")
    same = Surface(m.vertices, m.faces)
    same.add_field("rgb", before, "rgb")
    write_surface(same, ply_in)
    again = subprocess.run([exe, "smooth", ply_in, ply_out, "--field", "rgb", "--fwhm", "0.1"],
                           check=False, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    ref2 = plyfile.PlyData.read(ply_out)["vertex"].data
    np.testing.assert_array_equal(np.stack([ref2[c] for c in ("red", "green", "blue")], 1) / 255.0, smoothed)
    # smoothing white noise: the spread drops, the mean colour stays (8-bit rounding aside)
    print(f"rgb std {before.std(axis=0).round(4)} -> {smoothed.std(axis=0).round(4)}")
    assert np.all(smoothed.std(axis=0) < 0.95 * before.std(axis=0))
    np.testing.assert_allclose(smoothed.mean(axis=0), before.mean(axis=0), atol=0.01)
