"""The convert stage end to end: round trips, --like grids, real cortex, bad input."""

import json
import os
import re

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import sphere_field

from meshlevel.convert.pipeline import levelset_to_mesh, mesh_to_levelset
from meshlevel.convert.transfer import transfer_error
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_surface, write_surface
from meshlevel.io.levelset import read_levelset
from meshlevel.options import GridSpec
from meshlevel_cli.main import main


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def ico5():
    V, F = icosphere(5)
    return Surface(V, F, {"u": sphere_field(V)})


def test_round_trip_icosphere_default_grid(ico5):
    ls, rep = mesh_to_levelset(ico5, ["u"])
    out = levelset_to_mesh(ls, fields=[])
    t = transfer_error(ico5, ls, out, ["u"])
    h = ls.h
    g = t["geometry"]
    print(f"\nmust-show 4: icosphere(5), default grid {'×'.join(map(str, ls.shape))} ({ls.n_band} band voxels): "
          f"data {100 * t['data']['u']['relative_rms']:.3f} % relative RMS, input vertices → ψ=0 RMS "
          f"{g['input_to_levelset']['rms'] / h:.4f} h, "
          f"new vertices → mesh RMS {g['extracted_to_input']['rms'] / h:.4f} h "
          f"(max {g['extracted_to_input']['max'] / h:.4f} h), topology {t['topology']}")
    assert t["data"]["u"]["relative_rms"] <= 0.005  # measured 0.10 %
    assert t["geometry"]["input_to_levelset"]["rms"] <= 0.05 * h  # measured 0.011 h
    assert t["geometry"]["extracted_to_input"]["rms"] <= 0.05 * h  # measured 0.0021 h
    assert t["topology"]["before"] == t["topology"]["after"] == {"components": 1, "euler_characteristic": 2}
    assert t["folds"]["fold_voxels"] == 0
    assert rep["sign"]["method"] == "pseudonormal"
    # ψ is a signed distance: inside negative, the band exact against the sphere to mesh accuracy
    P = ls.band_points()
    psi = ls.psi.reshape(-1)[ls.band_index]
    assert np.abs(psi - (np.linalg.norm(P, axis=1) - 1)).max() < 2e-3
    far = ls.psi.reshape(-1)
    assert far.min() == pytest.approx(-(ls.band + 1) * h) and far.max() == pytest.approx((ls.band + 1) * h)


def test_like_reproduces_an_oblique_grid_exactly(tmp_path, ico5):
    nib = pytest.importorskip("nibabel")
    rng = np.random.default_rng(4)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    A = np.eye(4)
    A[:3, :3] = Q @ np.diag([0.05, 0.06, 0.055])  # oblique and anisotropic, like a tilted EPI
    A[:3, 3] = -A[:3, :3] @ np.array([25.0, 22.0, 24.0])
    ref = tmp_path / "bold.nii.gz"
    img = nib.Nifti1Image(np.zeros((50, 44, 48), np.float32), A)
    nib.save(img, str(ref))
    mesh = tmp_path / "s.ply"
    write_surface(ico5, str(mesh))
    out = tmp_path / "ls.nii.gz"
    r = run("convert", mesh, out, "--like", ref, "--band", "3")
    assert r.exit_code == 0, r.output
    back = nib.load(str(out))
    print(f"\nmust-show 3: --like an oblique grid: shape {back.shape} (reference (50, 44, 48)), affine identical: "
          f"{np.array_equal(back.affine, nib.load(str(ref)).affine)}")
    assert back.shape == (50, 44, 48)
    assert np.array_equal(back.affine, nib.load(str(ref)).affine)
    assert (tmp_path / "ls.u.nii.gz").exists()
    ls = read_levelset(str(out))
    P = ls.band_points()
    psi = ls.psi.reshape(-1)[ls.band_index]
    assert np.abs(psi - (np.linalg.norm(P, axis=1) - 1)).max() < 2e-3


def test_cli_round_trip_with_report(tmp_path, ico5):
    mesh, npz, rep = tmp_path / "s.ply", tmp_path / "s.npz", tmp_path / "r.json"
    write_surface(ico5, str(mesh))
    r = run("convert", mesh, npz, "--resolution", "64", "--report", rep)
    assert r.exit_code == 0, r.output
    assert "transfer" in r.stderr and "round-trip relative RMS" in r.stderr
    d = json.load(open(rep))
    assert d["conversion"]["grid"]["shape"][0] <= 64 and max(d["conversion"]["grid"]["shape"]) == 64
    assert d["transfer"]["data"]["u"]["relative_rms"] < 0.01
    assert d["conversion"]["sign"]["method"] == "pseudonormal"
    back = tmp_path / "back.vtk"
    assert run("convert", npz, back, "--interp", "cubic").exit_code == 0
    s = read_surface(str(back))
    assert "u" in s.fields and s.n_vertices > 1000
    onto = tmp_path / "onto.ply"
    assert run("convert", npz, onto, "--onto", mesh).exit_code == 0
    u = read_surface(str(onto)).fields["u"]
    assert np.abs(u - ico5.fields["u"]).max() < 0.02


@pytest.mark.parametrize("name", ["white_left", "pial_left"])
def test_fsaverage5_topology_kept_and_folds_reported(name):
    nilearn = pytest.importorskip("nilearn")
    d = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
    s = read_surface(os.path.join(d, name + ".gii.gz"))
    ls, rep = mesh_to_levelset(s, [])
    out = levelset_to_mesh(ls, fields=[])
    t = transfer_error(s, ls, out, [])
    fo = t["folds"]
    print(f"\nmust-show 4: fsaverage5 {name}, grid {'×'.join(map(str, ls.shape))}, h {ls.h:.3f}, sign "
          f"{rep['sign']['method']}: topology {t['topology']}, folds {fo['fold_voxels']} "
          f"({100 * fo['fold_fraction']:.1f} %) band voxels see two sheets, narrowest gap "
          f"{fo['narrowest_gap'] / ls.h:.2f} h")
    assert t["topology"]["before"]["euler_characteristic"] == 2
    assert t["topology"]["after"] == t["topology"]["before"], (t["topology"], rep["grid"]["shape"])
    # the default grid keeps touching bands to a few per cent of the band (grid.default_voxel_size: 95 % of
    # the surface's sheet separations); measured 3.8 % (white) and 2.8 % (pial)
    assert fo["band_voxels"] == ls.n_band and fo["fold_voxels"] == round(fo["fold_fraction"] * ls.n_band)
    assert 0.01 < fo["fold_fraction"] < 0.06, fo
    # a fold pair's closest points are more than a voxel apart, and two sheets whose bands overlap are
    # closer than the band's width (2W + 1) h: the narrowest gap lies in between, and the voxel size
    # that would separate the bands there is below the one used
    assert ls.h < fo["narrowest_gap"] < (2 * ls.band + 1) * ls.h, fo
    assert fo["voxel_size_to_avoid"] < ls.h


@pytest.mark.parametrize("case,code", [("empty", 1), ("nan", 1), ("memory", 1), ("volume", 2), ("like", 2),
                                       ("likebad", 1), ("both", 2)])
def test_bad_input(tmp_path, case, code, ico5):
    mesh = tmp_path / "s.ply"
    write_surface(ico5, str(mesh))
    out = tmp_path / "o.npz"
    args = ["convert", mesh, out]
    if case == "empty":
        (tmp_path / "e.off").write_text("OFF\n0 0 0\n")
        args[1] = tmp_path / "e.off"
    elif case == "nan":
        V = ico5.vertices.copy()
        V[3] = np.nan
        (tmp_path / "n.off").write_text(f"OFF\n{len(V)} {len(ico5.faces)} 0\n"
                                        + "\n".join(" ".join(map(str, v)) for v in V) + "\n"
                                        + "\n".join("3 " + " ".join(map(str, f)) for f in ico5.faces) + "\n")
        args[1] = tmp_path / "n.off"
    elif case == "memory":
        args += ["--resolution", "2048"]
    elif case == "volume":
        args[2] = tmp_path / "o.xyz"
    elif case == "like":
        args += ["--like", tmp_path / "missing.nii.gz"]
    elif case == "likebad":
        (tmp_path / "bad.nii.gz").write_bytes(b"not a nifti")
        args += ["--like", tmp_path / "bad.nii.gz"]
    elif case == "both":
        args = ["convert", tmp_path / "a.npz", tmp_path / "b.npz"]
        np.savez(tmp_path / "a.npz", x=1)
    before = sorted(os.listdir(tmp_path))
    r = run(*args)
    print(f"\nmust-show 5: {case}: exit {r.exit_code}, {r.stderr.strip()!r}")
    assert r.exit_code == code, (case, r.output)
    assert "Traceback" not in r.output
    assert "error" in r.stderr
    if case == "memory":
        assert "GiB" in r.stderr and "--max-memory" in r.stderr
    assert sorted(os.listdir(tmp_path)) == before


def test_trilinear_equals_map_coordinates_nearest():
    """transfer.trilinear (ψ at the input vertices) is scipy's order-1, mode='nearest' interpolation,
    inside the grid and beyond its edges."""
    from scipy import ndimage

    from meshlevel.convert.transfer import trilinear

    rng = np.random.default_rng(0)
    vol = rng.standard_normal((7, 9, 11))
    pts = rng.uniform(-1.5, 12, (5000, 3))
    ref = ndimage.map_coordinates(vol, pts.T, order=1, mode="nearest")
    assert np.abs(trilinear(vol, pts) - ref).max() < 1e-13


def test_engine_embree_is_igl_distances_with_ray_signs(tmp_path):
    """--engine embree: closest points from libigl's tree, signs by Embree ray votes (the report says
    so), and the same ψ as the default engine, bit for bit in the band's magnitudes."""
    pytest.importorskip("embreex")
    pytest.importorskip("igl")
    from meshlevel.geometry.grid import grid_for_mesh

    V, F = icosphere(3)
    s = Surface(V, F, {"u": sphere_field(V)})
    g = grid_for_mesh(V, F, resolution=40, band=3)
    ls_e, rep_e = mesh_to_levelset(s, ["u"], GridSpec(like=g, band=3, engine="embree"))
    ls_o, rep_o = mesh_to_levelset(s, ["u"], GridSpec(like=g, band=3, engine="octree"))
    assert rep_e["distance_engine"] == "igl" and rep_e["sign"]["method"] == "rays"
    assert "embree" in rep_e["sign"]["why"]
    assert np.array_equal(ls_e.band_index, ls_o.band_index)
    b = ls_o.band_index
    assert np.abs(ls_e.psi.ravel()[b] - ls_o.psi.ravel()[b]).max() < 1e-12  # same distances, same signs
    # an explicit sign method still wins
    _, rep_w = mesh_to_levelset(s, [], GridSpec(like=g, band=3, engine="embree", sign="winding"))
    assert rep_w["sign"]["method"] == "winding"
    write_surface(s, str(tmp_path / "in.ply"))
    r = run("convert", tmp_path / "in.ply", tmp_path / "x.npz", "--engine", "embree", "--resolution", 40)
    assert r.exit_code == 0, r.output
    assert "distances igl" in r.output and "sign rays" in r.output


@pytest.mark.needs_kernels
@pytest.mark.parametrize("crop", [0, 9])
def test_fold_count_kernel_equals_numpy(monkeypatch, crop):
    """The compiled fold scan gives the numpy scan's fold voxels and narrowest gap, on a mesh of two
    close sheets (two concentric spheres 1.5 voxels apart, the inner one inverted); with the grid
    cropped the band reaches the box's faces, where the next flat index is not a neighbour."""
    import meshlevel.convert.folds as FO
    from meshlevel.geometry.grid import Grid, grid_for_mesh

    V, F = icosphere(3)
    h = 2.4 / 40
    V2 = np.concatenate([V, V * (1 - 1.5 * h)])
    F2 = np.concatenate([F, F[:, ::-1] + len(V)])
    s = Surface(V2, F2)
    g = grid_for_mesh(V2, F2, voxel_size=h, band=3)
    if crop:
        A = g.affine.copy()
        A[:3, 3] += crop * A[:3, :3].sum(axis=1)
        g = Grid(shape=tuple(n - 2 * crop for n in g.shape), affine=A)
    ls, _ = mesh_to_levelset(s, [], GridSpec(like=g, band=3, sign="winding"))
    if crop:
        ijk = g.flat_to_ijk(ls.band_index)
        assert np.any(ijk == np.array(g.shape) - 1) and np.any(ijk == 0)
    got = FO.count_folds(ls, V2, F2)
    with monkeypatch.context() as m:
        m.setattr(FO, "_folds", None)
        ref = FO.count_folds(ls, V2, F2)
    assert got["fold_voxels"] == ref["fold_voxels"] > 100
    assert got["narrowest_gap"] == pytest.approx(ref["narrowest_gap"], rel=1e-12)
    assert got["voxel_size_to_avoid"] == pytest.approx(ref["voxel_size_to_avoid"], rel=1e-12)


def globe(n_lat=18, n_lon=36):
    """A latitude-longitude unit sphere as exporters write it: the date line's column of vertices twice and
    each pole as n_lon + 1 copies (36 duplicates), the polar quads split into a triangle and a sliver of zero
    area between two copies of the pole."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    lon = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    V = np.stack([np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)], axis=-1)
    V[:, -1] = V[:, 0]                                    # the seam: exact copies
    V[0], V[-1] = V[0, 0], V[-1, 0]                        # the poles: exact copies
    idx = np.arange((n_lat + 1) * (n_lon + 1)).reshape(n_lat + 1, n_lon + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return V.reshape(-1, 3), np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def test_globe_with_duplicated_poles_and_seam_converts_as_the_closed_sphere(tmp_path):
    """Merged before conversion: exact (pseudonormal) signs that agree with the winding number, and the topology
    before is the sphere's (χ = 2), as after, with no warning."""
    igl = pytest.importorskip("igl")
    from meshlevel.geometry.grid import Grid
    from meshlevel.geometry.quality import mesh_report

    V, F = globe()
    stored = mesh_report(V, F)
    assert not stored["closed"] and stored["euler_characteristic"] == 1      # as the file has it
    surface = Surface(V, F, {"u": V[:, 2] * 1e9})
    ls, rep = mesh_to_levelset(surface, ["u"], GridSpec(resolution=40))
    p = Grid(ls.shape, ls.affine).points(ls.band_index)
    w = igl.winding_number(V, F, p)
    far = np.abs(ls.psi_band) > 1e-9 * ls.h
    assert np.array_equal((w > 0.5)[far], np.signbit(ls.psi_band)[far])
    assert rep["mesh_topology"]["components"] == 1 and rep["mesh_topology"]["euler_characteristic"] == 2
    t = transfer_error(surface, ls, None, ["u"], before=rep["mesh_topology"], extract=True)
    assert t["warnings"] == []
    assert rep["sign"]["method"] == "pseudonormal" and rep["sign"]["why"].endswith("signs are exact")
    assert rep["merged_vertices"]["vertices"] == 17 + 2 * 36
    assert t["topology"]["after"] == {"components": 1, "euler_characteristic": 2}
    assert t["data"]["u"]["relative_rms"] < 0.01
    # the faces of the closest triangles are the input's own (the slivers dropped for the distances)
    assert ls.closest_face.max() < len(F) and np.all(np.isin(ls.closest_face, np.flatnonzero(
        np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1) > 0)))
    mesh = tmp_path / "globe.ply"
    write_surface(surface, str(mesh))
    r = run("convert", mesh, tmp_path / "g.npz", "--resolution", "40")
    assert r.exit_code == 0 and "warning" not in r.stderr, r.stderr
    assert "89 coincident vertices merged" in r.stderr and "χ = 2 -> 1, χ = 2" in r.stderr


def plate(nx=10.0, ny=10.0, nz=0.3):
    import trimesh

    m = trimesh.creation.box(extents=[nx, ny, nz])
    return np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=np.int64)


def test_thin_plate_vanishes_on_a_coarse_grid_and_auto_thin_keeps_it(tmp_path):
    V, F = plate()
    mesh = tmp_path / "plate.ply"
    write_surface(Surface(V, F), str(mesh))
    out = tmp_path / "p.npz"
    r = run("convert", mesh, out, "--resolution", "48")      # voxel 0.303 for a plate 0.3 thick
    assert r.exit_code == 1 and not out.exists()
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("meshlevel: error: the surface vanished on this grid")
    assert "0.3 thick" in lines[0] and "--voxel-size 0.1 (or auto-thin)" in lines[0]
    r = run("convert", mesh, out, "--voxel-size", "auto-thin", "--report", tmp_path / "r.json")
    assert r.exit_code == 0, r.output
    assert "voxel size 0.1 from auto-thin: 3 voxels across the thinnest part" in r.stderr
    assert "memory: dense volumes" in r.stderr and "topology changed" not in r.stderr
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["conversion"]["grid"]["voxel_size"] == pytest.approx([0.1] * 3, rel=1e-6)
    assert rep["transfer"]["topology"]["after"] == {"components": 1, "euler_characteristic": 2}
    assert rep["conversion"]["grid_spec"]["voxel_size"] == "auto-thin"
    os.remove(out)
    r = run("convert", mesh, out, "--voxel-size", "auto-thin", "--max-memory", "1M")
    assert r.exit_code == 1 and not out.exists()
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert re.search(r"--voxel-size auto-thin \(voxel 0\.1, 3 across the thinnest part\): the grid \d+×\d+×\d+ "
                     r"\(~\d+ voxels\) would need ~[\d.]+ GiB \(limit 1\.0 MiB\)", r.stderr)
    assert "--max-memory" in r.stderr
    r = run("convert", mesh, out, "--voxel-size", "thin")
    assert r.exit_code == 2 and "auto-thin" in r.output


def test_thinnest_part_sets_auto_thin_where_the_default_misses_it():
    """A fin of few faces beside a finely meshed body: the default voxel (a percentile over all faces) is
    coarser than the fin; auto-thin's per-part thickness finds it; splitting topology names the voxel size."""
    import trimesh

    from meshlevel.geometry.grid import default_voxel_size, grid_for_mesh, part_thickness, thin_voxel_size

    body = trimesh.creation.box(extents=[10.0, 3.0, 3.0]).subdivide().subdivide().subdivide()
    fin = trimesh.creation.box(extents=[2.0, 0.12, 1.5])
    fin.apply_translation([2.0, 0.0, 3.0])                                   # above the body, apart from it
    V = np.vstack([body.vertices, fin.vertices])
    F = np.vstack([body.faces, fin.faces + len(body.vertices)]).astype(np.int64)
    th = part_thickness(V, F)
    assert th.thickness == pytest.approx([3.0, 0.12], rel=1e-5)
    h_default, _ = default_voxel_size(V, F)
    h_thin, why = thin_voxel_size(V, F)
    assert h_default > 0.12 and h_thin == pytest.approx(0.04, rel=1e-5)
    assert "part 2 of 2" in why
    # the fin's slab midway between two planes of voxel centres (the body fixes the grid): it vanishes
    g = grid_for_mesh(V, F, resolution=40, band=5.0)
    k = np.floor((0.0 - g.origin[1]) / g.h)
    V[len(body.vertices):, 1] += g.origin[1] + (k + 0.5) * g.h
    s = Surface(V, F)
    ls, rep = mesh_to_levelset(s, [], GridSpec(resolution=40))
    assert ls.h == pytest.approx(g.h) and ls.h > 2 * 0.12
    t = transfer_error(s, ls, None, [], before=rep["mesh_topology"], extract=True)
    assert t["topology"]["after"]["components"] == 1
    assert any("the thinnest part (part 2 of 2) is 0.12 thick" in w and "--voxel-size 0.04 (or auto-thin)" in w
               for w in t["warnings"]), t["warnings"]


def test_overlapping_parts_convert_as_their_union(tmp_path):
    V, F = icosphere(3)
    V2, F2 = np.vstack([V, V + [1.1, 0.13, 0.07]]), np.vstack([F, F + len(V)])
    mesh = tmp_path / "two.ply"
    write_surface(Surface(V2, F2), str(mesh))
    r = run("convert", mesh, tmp_path / "two.npz", "--resolution", "40")
    assert r.exit_code == 0, r.output
    assert "sign winding (2 closed parts, 1 intersecting pair (" in r.stderr
    assert "signs by winding number, the inside is the union)" in r.stderr
    assert "the level set bounds their union" in r.stderr                   # 2 parts, χ = 4 -> 1, χ = 2
    assert "exact" not in r.stderr
