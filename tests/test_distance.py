"""Exact band distances against the test's own brute-force point-mesh distance."""

import numpy as np
import pytest

from meshlevel.convert.distance import band_distances, closest_points_on_triangles
from meshlevel.convert.grid import Grid, grid_for_mesh, grid_like
from meshlevel.errors import DataError, UsageError
from meshlevel.shapes import icosphere, torus

igl = pytest.importorskip("igl")


# ---------------------------------------------------------------- the reference
def _seg_d2(x, p0, p1):
    e = p1 - p0
    ee = np.sum(e * e, axis=-1)
    t = np.clip(np.sum((x - p0) * e, axis=-1) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    d = x - p0 - t[..., None] * e
    return np.sum(d * d, axis=-1)


def brute_distance(points, v, f, chunk=1500):
    """min over all triangles of: the plane distance when the foot falls inside
    (same-side tests against the three edges), else the distances to the three
    edges as segments.  Independent of the region method under test."""
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    n = np.cross(b - a, c - a)
    nn = np.linalg.norm(n, axis=1)
    nu = n / np.where(nn > 0, nn, 1.0)[:, None]
    out = np.empty(len(points))
    arg = np.empty(len(points), dtype=np.int64)
    for s in range(0, len(points), chunk):
        x = points[s:s + chunk, None, :]
        hgt = np.sum((x - a) * nu, axis=-1)
        foot = x - hgt[..., None] * nu
        inside = (nn > 0)
        for p, q in ((a, b), (b, c), (c, a)):
            inside = inside & (np.sum(np.cross(q - p, foot - p) * nu, axis=-1) >= 0)
        d2 = np.where(inside, hgt * hgt, np.inf)
        for p, q in ((a, b), (b, c), (c, a)):
            d2 = np.minimum(d2, _seg_d2(x, p, q))
        k = np.argmin(d2, axis=1)
        out[s:s + chunk] = np.sqrt(d2[np.arange(len(k)), k])
        arg[s:s + chunk] = k
    return out, arg


def all_voxel_distances(grid, v, f, brute=False):
    """Distance of every voxel: the brute force, or libigl's (an independent compiled code)."""
    idx = np.arange(grid.n_voxels)
    p = grid.points(idx)
    if brute:
        return idx, brute_distance(p, v, f)[0]
    return idx, np.sqrt(igl.point_mesh_squared_distance(p, v, f)[0])


def check_band(bd, v, f, tol=1e-9, full=True, sample=None, seed=0, brute_full=False):
    g, r = bd.grid, bd.band * bd.grid.h
    p = bd.points()
    # sorted unique indices, consistent fields
    assert np.all(np.diff(bd.index) > 0)
    assert bd.index.dtype == np.int64 and bd.face.dtype == np.int64
    np.testing.assert_allclose(np.linalg.norm(p - bd.closest, axis=1), bd.distance, rtol=0, atol=1e-12 * g.h)
    corners = v[f[bd.face]]
    np.testing.assert_allclose(np.einsum("ij,ijk->ik", bd.bary, corners), bd.closest, rtol=0, atol=1e-12)
    assert np.all(bd.bary >= -1e-12) and np.allclose(bd.bary.sum(axis=1), 1.0)
    rows = np.arange(bd.n)
    if sample is None:
        sample = max(300, 1_000_000 // len(f))     # bounds the brute force's cost
    if bd.n > sample:
        rows = np.sort(np.random.default_rng(seed).choice(bd.n, sample, replace=False))
    d_ref, _ = brute_distance(p[rows], v, f)
    err = np.max(np.abs(d_ref - bd.distance[rows]))
    assert err <= tol * g.h, f"max |d - d_ref| = {err / g.h:.3g} h"
    if full:
        idx, d_all = all_voxel_distances(g, v, f, brute_full)
        clear = np.abs(d_all - r) > 1e-9 * g.h          # not on the band's edge
        expect = set(idx[(d_all <= r) & clear])
        got = set(bd.index) - set(idx[~clear])
        assert got == expect
    return err


# ---------------------------------------------------------------- closest points
def test_closest_points_all_regions_and_degenerate():
    rng = np.random.default_rng(1)
    n = 4000
    a, b, c = rng.normal(size=(3, n, 3))
    # a share of degenerate triangles: collinear, repeated corner, a point
    k = n // 10
    c[:k] = a[:k] + 0.37 * (b[:k] - a[:k])
    c[k:2 * k] = b[k:2 * k]
    b[2 * k:3 * k] = a[2 * k:3 * k]
    c[2 * k:3 * k] = a[2 * k:3 * k]
    p = rng.normal(size=(n, 3)) * 2
    d2, bary, q = closest_points_on_triangles(p, a, b, c)
    v = np.concatenate([a, b, c])
    f = np.arange(3 * n).reshape(3, n).T
    ref = np.array([brute_distance(p[i:i + 1], v, f[i:i + 1])[0][0] for i in range(0, n, 7)])
    np.testing.assert_allclose(np.sqrt(d2[::7]), ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ijk->ik", bary, np.stack([a, b, c], axis=1)), q, atol=1e-12)
    np.testing.assert_allclose(np.sum((p - q) ** 2, axis=1), d2, rtol=1e-12, atol=1e-14)
    # points at a vertex / on an edge get exact zeros
    d2, bary, _ = closest_points_on_triangles(
        np.array([[2.0, -1.0, 0.3], [0.5, -2.0, 0.0], [-1.0, 0.5, 1.0]]),
        np.zeros((3, 3)), np.tile([1.0, 0, 0], (3, 1)), np.tile([0, 1.0, 0], (3, 1)),
    )
    np.testing.assert_array_equal(bary[0], [0.0, 1.0, 0.0])
    np.testing.assert_array_equal(bary[1], [0.5, 0.5, 0.0])
    assert bary[2, 1] == 0.0


# ---------------------------------------------------------------- band distances
@pytest.mark.parametrize("engine", ["octree", "igl"])
@pytest.mark.parametrize("k,res", [(1, 24), (2, 28), (3, 40)])
def test_sphere_band_matches_brute_force(engine, k, res):
    v, f = icosphere(k)
    g = grid_for_mesh(v, f, resolution=res)
    bd = band_distances(v, f, g, band=3.0, engine=engine)
    assert bd.engine == engine
    check_band(bd, v, f, brute_full=k == 1)


@pytest.mark.parametrize("engine", ["octree", "igl"])
@pytest.mark.parametrize("n_major,n_minor,res", [(12, 6, 24), (24, 12, 32), (48, 24, 40)])
def test_torus_band_matches_brute_force(engine, n_major, n_minor, res):
    v, f = torus(1.0, 0.35, n_major, n_minor)
    g = grid_for_mesh(v, f, resolution=res)
    bd = band_distances(v, f, g, band=3.0, engine=engine)
    check_band(bd, v, f, brute_full=n_major == 12)


def test_oblique_anisotropic_grid_and_engines_agree():
    v, f = torus(1.0, 0.4, 16, 8)
    rot = np.linalg.qr(np.array([[1.0, 0.3, -0.2], [0.1, 1.0, 0.4], [-0.3, 0.2, 1.0]]))[0]
    a = np.eye(4)
    a[:3, :3] = rot @ np.diag([0.08, 0.11, 0.095])
    a[:3, 3] = -a[:3, :3] @ np.array([15.0, 11.0, 13.0])
    g = grid_like(a, (30, 22, 27))
    bo = band_distances(v, f, g, band=2.5, engine="octree")
    bi = band_distances(v, f, g, band=2.5, engine="igl")
    check_band(bo, v, f)
    np.testing.assert_array_equal(bo.index, bi.index)
    np.testing.assert_allclose(bo.distance, bi.distance, rtol=0, atol=1e-12)


def test_band_converges_to_the_analytic_distance():
    # sphere: |d_mesh - | |x| - 1 | | is bounded by the mesh's deviation from
    # the sphere and shrinks ~4x per refinement
    g = Grid((36, 36, 36), _cube_affine(36, 1.3))
    errs = []
    for k in (2, 3, 4):
        v, f = icosphere(k)
        bd = band_distances(v, f, g, band=2.0)
        rho = np.linalg.norm(bd.points(), axis=1)
        errs.append(np.max(np.abs(bd.distance - np.abs(rho - 1.0))))
        sag = 1.0 - np.min(np.linalg.norm(v[f].mean(axis=1), axis=1))
        assert errs[-1] <= sag * 1.05
    assert errs[1] < errs[0] / 3 and errs[2] < errs[1] / 3
    # torus: the distance to the tube circle minus the tube radius
    errs = []
    for m in (1, 2, 4):
        v, f = torus(1.0, 0.35, 24 * m, 12 * m)
        gg = grid_for_mesh(v, f, resolution=48)
        bd = band_distances(v, f, gg, band=2.0)
        p = bd.points()
        exact = np.abs(np.hypot(np.hypot(p[:, 0], p[:, 1]) - 1.0, p[:, 2]) - 0.35)
        errs.append(np.max(np.abs(bd.distance - exact)))
    assert errs[1] < errs[0] / 3 and errs[2] < errs[1] / 3


def _cube_affine(n, half):
    h = 2 * half / (n - 1)
    a = np.eye(4)
    a[:3, :3] *= h
    a[:3, 3] = -half
    return a


def test_degenerate_triangles_in_a_mesh():
    v, f = icosphere(2)
    # add slivers and a repeated-corner face on top of the sphere
    extra_v = np.array([[0.0, 0.0, 1.2], [0.3, 0.0, 1.2], [0.6, 0.0, 1.2]])
    v2 = np.concatenate([v, extra_v])
    n = len(v)
    f2 = np.concatenate([f, [[n, n + 1, n + 2], [n, n + 2, n + 2]]])
    g = grid_for_mesh(v2, f2, resolution=28)
    for engine in ("octree", "igl"):
        check_band(band_distances(v2, f2, g, engine=engine), v2, f2)


def test_bad_input():
    v, f = icosphere(1)
    g = grid_for_mesh(v, f, resolution=20)
    with pytest.raises(DataError, match="empty"):
        band_distances(v, np.zeros((0, 3), int), g)
    bad = v.copy()
    bad[0] = np.nan
    with pytest.raises(DataError, match="NaN"):
        band_distances(bad, f, g)
    with pytest.raises(UsageError):
        band_distances(v, f, g, engine="fast")
    with pytest.raises(UsageError):
        band_distances(v, f, g, band=0)
    big = Grid((4096, 4096, 4096), _cube_affine(4096, 1.2))
    with pytest.raises(DataError, match="--max-memory") as err:
        band_distances(v, f, big, max_memory_bytes=2**30)
    assert "GiB" in str(err.value) and "\n" not in str(err.value)


def test_band_voxels_outside_the_mesh_box_and_clipping():
    # a grid that cuts through the mesh: only voxels inside the grid, still exact
    v, f = icosphere(2)
    g = Grid((20, 20, 12), _cube_affine(20, 1.2))
    for engine in ("octree", "igl"):
        bd = band_distances(v, f, g, engine=engine)
        assert bd.index.max() < g.n_voxels
        check_band(bd, v, f)
