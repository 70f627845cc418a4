"""Voxel grids: affine arithmetic, grids around meshes, --like grids, memory refusal."""

import numpy as np
import pytest

from meshlevel.errors import DataError, UsageError
from meshlevel.geometry.grid import (
    Grid,
    check_memory,
    default_voxel_size,
    format_bytes,
    grid_for_mesh,
    grid_like,
    parse_memory_size,
)
from meshlevel.geometry.shapes import icosphere, torus


def oblique_affine():
    rot = np.linalg.qr(np.array([[1.0, 0.3, -0.2], [0.1, 1.0, 0.4], [-0.3, 0.2, 1.0]]))[0]
    a = np.eye(4)
    a[:3, :3] = rot @ np.diag([0.5, 0.8, 1.1])
    a[:3, 3] = [10.0, -3.0, 2.5]
    return a


def test_grid_arithmetic_oblique_anisotropic():
    a = oblique_affine()
    g = Grid((7, 5, 9), a)
    assert g.n_voxels == 7 * 5 * 9
    np.testing.assert_allclose(g.spacing, [0.5, 0.8, 1.1])
    assert g.h == pytest.approx(1.1)
    assert not g.axis_aligned
    ijk = np.array([[0, 0, 0], [6, 4, 8], [3, 1, 2]])
    xyz = g.index_to_world(ijk)
    np.testing.assert_allclose(xyz, (a @ np.c_[ijk, np.ones(3)].T).T[:, :3], atol=1e-12)
    np.testing.assert_allclose(g.world_to_index(xyz), ijk, atol=1e-12)
    flat = g.ijk_to_flat(ijk)
    np.testing.assert_array_equal(flat, np.ravel_multi_index(ijk.T, g.shape))
    np.testing.assert_array_equal(g.flat_to_ijk(flat), ijk)
    np.testing.assert_allclose(g.points(flat), xyz)


def test_grid_rejects_bad_affines():
    with pytest.raises(DataError, match="singular"):
        Grid((2, 2, 2), np.diag([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(DataError, match="NaN"):
        Grid((2, 2, 2), np.full((4, 4), np.nan))
    with pytest.raises(UsageError):
        Grid((2, 0, 2), np.eye(4))


def test_grid_for_mesh_resolution_and_margin():
    v, f = torus(1.0, 0.3, 24, 12)
    g = grid_for_mesh(v, f, resolution=64, band=3.0)
    assert max(g.shape) == 64
    assert g.axis_aligned and np.allclose(g.spacing, g.h)
    lo, hi = v.min(axis=0), v.max(axis=0)
    ilo, ihi = g.world_to_index(lo), g.world_to_index(hi)
    margin = 5  # ceil(band) + 2
    assert np.all(ilo >= margin - 1e-9) and np.all(ihi <= np.array(g.shape) - 1 - margin + 1e-9)
    # the bounding box is centred
    np.testing.assert_allclose(ilo, np.array(g.shape) - 1 - ihi, atol=1e-9)
    assert "64 voxels" in g.description


def test_grid_for_mesh_voxel_size_and_errors():
    v, f = icosphere(2)
    g = grid_for_mesh(v, f, voxel_size=0.1)
    assert g.h == pytest.approx(0.1)
    assert g.shape == (31, 31, 31)  # 2 / 0.1 = 20 steps + 1 + 2 * 5
    with pytest.raises(UsageError, match="not both"):
        grid_for_mesh(v, f, voxel_size=0.1, resolution=50)
    with pytest.raises(UsageError, match="margin"):
        grid_for_mesh(v, f, voxel_size=0.1, margin_voxels=3, band=3.0)
    with pytest.raises(UsageError, match="--voxel-size"):
        grid_for_mesh(v, f, voxel_size=-1.0)
    with pytest.raises(UsageError, match="--resolution"):
        grid_for_mesh(v, f, resolution=8)


def test_empty_and_nan_meshes_are_refused():
    v, f = icosphere(1)
    with pytest.raises(DataError, match="empty"):
        grid_for_mesh(v, np.zeros((0, 3), int), resolution=32)
    bad = v.copy()
    bad[3, 1] = np.nan
    with pytest.raises(DataError, match="NaN"):
        grid_for_mesh(bad, f, resolution=32)


def test_default_voxel_size_rules():
    # A sphere: no thin feature; the 1/64 rule wins over the median edge.
    v, f = icosphere(2)
    h, why = default_voxel_size(v, f, band=3.0)
    assert h == pytest.approx(2.0 / 64)
    assert "longest side" in why
    # Two parallel unit squares (a closed thin slab) 0.02 apart: the gap rule.
    sq_v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], dtype=float)
    sq_f = np.array([[0, 1, 2], [0, 2, 3]])
    t = 0.02
    v2 = np.concatenate([sq_v, sq_v + [0, 0, t]])
    f2 = np.concatenate([sq_f[:, ::-1], sq_f + 4])
    h2, why2 = default_voxel_size(v2, f2, band=3.0)
    assert h2 <= t / 6 + 1e-12
    assert "thin features" in why2 or "at most 512" in why2
    assert h2 >= 1.0 / 512 - 1e-12


def test_grid_like_is_exact():
    a = oblique_affine()
    g = grid_like(a, (4, 5, 6, 1))
    assert g.shape == (4, 5, 6)
    np.testing.assert_array_equal(g.affine, a)


def test_check_memory_message():
    g = Grid((2048, 2048, 2048), np.eye(4))
    with pytest.raises(DataError) as err:
        check_memory(g, 8, 8 * 2**30)
    assert str(err.value) == (
        "the grid 2048×2048×2048 would need 64.0 GiB (limit 8.0 GiB): "
        "use a larger --voxel-size or raise --max-memory"
    )
    assert "\n" not in str(err.value)
    assert check_memory(Grid((10, 10, 10), np.eye(4)), 4, 2**20) == 4000


def test_parse_memory_size():
    assert parse_memory_size("8G") == 8 * 2**30
    assert parse_memory_size("1.5 GiB") == int(1.5 * 2**30)
    assert parse_memory_size("500M") == 500 * 2**20
    assert parse_memory_size(1234) == 1234
    assert format_bytes(3 * 2**30) == "3.0 GiB"
    for bad in ("lots", "-1G", "0"):
        with pytest.raises(UsageError):
            parse_memory_size(bad)


def test_union_boundary_faces_of_overlapping_spheres():
    # two unit spheres centred at x = ±0.5: a face of one is on the union's boundary iff it lies outside the
    # other sphere; faces within an edge of the crossing circle are left out of the comparison
    from meshlevel.convert.sign import union_boundary_faces

    V, F = icosphere(3)
    VV = np.r_[V - [0.5, 0, 0], V + [0.5, 0, 0]]
    FF = np.r_[F, F + len(V)]
    centroid = VV[FF].mean(axis=1)
    other = np.where(np.arange(len(FF)) < len(F), 0.5, -0.5)[:, None] * [1.0, 0, 0]
    r = np.linalg.norm(centroid - other, axis=1)
    edge = 0.1  # icosphere(3)'s longest edge is below 0.1
    clear = np.abs(r - 1.0) > edge
    kept = np.zeros(len(FF), bool)
    B = union_boundary_faces(VV, FF)
    key = {tuple(f): i for i, f in enumerate(FF.tolist())}
    kept[[key[tuple(f)] for f in B.tolist()]] = True
    assert np.array_equal(kept[clear], (r > 1.0)[clear])
    assert 0.4 * len(FF) < kept.sum() < 0.9 * len(FF)


def test_default_voxel_size_of_a_part_through_itself_ignores_the_crossing():
    # a spindle torus (tube radius 1 about a centre circle of radius 0.6) crosses itself around its axis:
    # its sheets come arbitrarily close at the crossing, which is no thin feature of the solid it bounds
    from meshlevel.convert.sign import union_boundary_faces

    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, 32, endpoint=False), np.linspace(0, 2 * np.pi, 16, endpoint=False),
                       indexing="ij")
    V = np.c_[((0.6 + np.cos(w)) * np.cos(u)).ravel(), ((0.6 + np.cos(w)) * np.sin(u)).ravel(), np.sin(w).ravel()]
    i, j = np.meshgrid(np.arange(32), np.arange(16), indexing="ij")
    v0, v1 = i * 16 + j, ((i + 1) % 32) * 16 + j
    v2, v3 = i * 16 + (j + 1) % 16, ((i + 1) % 32) * 16 + (j + 1) % 16
    F = np.r_[np.c_[v0.ravel(), v1.ravel(), v3.ravel()], np.c_[v0.ravel(), v3.ravel(), v2.ravel()]]
    L = float(np.ptp(V, axis=0).max())
    h_all, why_all = default_voxel_size(V, F)
    h_union, why_union = default_voxel_size(V, F, sheet_faces=union_boundary_faces(V, F))
    assert "thin features" in why_all and h_all < L / 256  # the crossing taken for a thin feature
    assert h_union == pytest.approx(L / 64) and "longest side" in why_union
