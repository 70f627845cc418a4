"""Exact band distances against the test's own brute-force point-mesh distance."""

import numpy as np
import pytest

import meshlevel.convert.distance as distance_mod
from meshlevel.convert.distance import band_distances, closest_points_on_triangles
from meshlevel.errors import DataError, UsageError
from meshlevel.geometry.grid import Grid, grid_for_mesh, grid_like
from meshlevel.geometry.shapes import icosphere, torus
from meshlevel.options import GridSpec

igl = pytest.importorskip("igl")

needs_kernel = pytest.mark.needs_kernels  # compares the compiled kernel _pointtri with the numpy octree

#: "octree" is the compiled kernel when it is built; "numpy" forces the numpy octree.
ENGINES = ["octree", "numpy", "igl"]


@pytest.fixture
def run(monkeypatch):
    """band_distances(v, f, g, engine=...) where engine "numpy" is the octree without the kernel."""

    def _run(v, f, g, engine="auto", **kw):
        if engine == "numpy":
            monkeypatch.setattr(distance_mod, "KERNELS", False)
            try:
                bd = band_distances(v, f, g, engine="octree", **kw)
            finally:
                monkeypatch.undo()
            assert bd.stats["implementation"] == "numpy"
            return bd
        return band_distances(v, f, g, engine=engine, **kw)

    return _run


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
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("k,res", [(1, 24), (2, 28), (3, 40)])
def test_sphere_band_matches_brute_force(run, engine, k, res):
    v, f = icosphere(k)
    g = grid_for_mesh(v, f, resolution=res)
    bd = run(v, f, g, band=3.0, engine=engine)
    assert bd.engine == ("octree" if engine == "numpy" else engine)
    err = check_band(bd, v, f, brute_full=k == 1)
    print(f"\nmust-show 1: icosphere({k}) at {res}³, {engine}: {bd.n} band voxels, "
          f"max |ψ − brute force| = {err / g.h:.2g} h")


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("n_major,n_minor,res", [(12, 6, 24), (24, 12, 32), (48, 24, 40)])
def test_torus_band_matches_brute_force(run, engine, n_major, n_minor, res):
    v, f = torus(1.0, 0.35, n_major, n_minor)
    g = grid_for_mesh(v, f, resolution=res)
    bd = run(v, f, g, band=3.0, engine=engine)
    err = check_band(bd, v, f, brute_full=n_major == 12)
    print(f"\nmust-show 1: torus {n_major}×{n_minor} at {res}³, {engine}: {bd.n} band voxels, "
          f"max |ψ − brute force| = {err / g.h:.2g} h")


def _oblique_grid():
    rot = np.linalg.qr(np.array([[1.0, 0.3, -0.2], [0.1, 1.0, 0.4], [-0.3, 0.2, 1.0]]))[0]
    a = np.eye(4)
    a[:3, :3] = rot @ np.diag([0.08, 0.11, 0.095])
    a[:3, 3] = -a[:3, :3] @ np.array([15.0, 11.0, 13.0])
    return grid_like(a, (30, 22, 27))


def test_oblique_anisotropic_grid_and_engines_agree(run):
    v, f = torus(1.0, 0.4, 16, 8)
    g = _oblique_grid()
    bo = run(v, f, g, band=2.5, engine="octree")
    bn = run(v, f, g, band=2.5, engine="numpy")
    bi = run(v, f, g, band=2.5, engine="igl")
    check_band(bo, v, f)
    check_band(bn, v, f)
    np.testing.assert_array_equal(bo.index, bi.index)
    np.testing.assert_allclose(bo.distance, bi.distance, rtol=0, atol=1e-12)
    assert_same_band(bo, bn, v, f)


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
    print("\nmust-show 1: sphere max |ψ − analytic| by refinement:", ", ".join(f"{e:.3g}" for e in errs))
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
    print("\nmust-show 1: torus max |ψ − analytic| by refinement:", ", ".join(f"{e:.3g}" for e in errs))


def _cube_affine(n, half):
    h = 2 * half / (n - 1)
    a = np.eye(4)
    a[:3, :3] *= h
    a[:3, 3] = -half
    return a


def test_degenerate_triangles_in_a_mesh(run):
    v, f = icosphere(2)
    # add slivers and a repeated-corner face on top of the sphere
    extra_v = np.array([[0.0, 0.0, 1.2], [0.3, 0.0, 1.2], [0.6, 0.0, 1.2]])
    v2 = np.concatenate([v, extra_v])
    n = len(v)
    f2 = np.concatenate([f, [[n, n + 1, n + 2], [n, n + 2, n + 2]]])
    g = grid_for_mesh(v2, f2, resolution=28)
    for engine in ENGINES:
        check_band(run(v2, f2, g, engine=engine), v2, f2)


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


def test_band_voxels_outside_the_mesh_box_and_clipping(run):
    # a grid that cuts through the mesh: only voxels inside the grid, still exact
    v, f = icosphere(2)
    g = Grid((20, 20, 12), _cube_affine(20, 1.2))
    for engine in ENGINES:
        bd = run(v, f, g, engine=engine)
        assert bd.index.max() < g.n_voxels
        check_band(bd, v, f)


# ---------------------------------------------------------------- compiled kernel vs numpy
def assert_same_band(a, b, v, f):
    """Same band voxels, distances to 1e-12, same closest points except on exact ties."""
    np.testing.assert_array_equal(a.index, b.index)
    h = a.grid.h
    np.testing.assert_allclose(a.distance, b.distance, rtol=1e-12, atol=1e-14 * h)
    same = a.face == b.face
    np.testing.assert_allclose(a.bary[same], b.bary[same], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.closest[same], b.closest[same], rtol=0, atol=1e-12 * h)
    # a different face is a tie: both are at the voxel's distance (checked above)
    # and their barycentric coordinates give their own closest points
    for bd in (a, b):
        np.testing.assert_allclose(np.einsum("ij,ijk->ik", bd.bary, v[f[bd.face]]), bd.closest, rtol=0, atol=1e-12)


def _sliver_sphere():
    v, f = icosphere(2)
    extra_v = np.array([[0.0, 0.0, 1.2], [0.3, 0.0, 1.2], [0.6, 0.0, 1.2], [0.2, 0.1, 1.25]])
    n = len(v)
    f2 = np.concatenate([f, [[n, n + 1, n + 2], [n, n + 2, n + 2], [n + 3, n + 3, n + 3], [n, n + 1, n + 3]]])
    return np.concatenate([v, extra_v]), f2


def _flipped_oblique_grid():
    g = _oblique_grid()
    a = g.affine.copy()
    a[:3, 1] *= -1.0                       # a flipped axis
    a[:3, 3] = -a[:3, :3] @ np.array([15.0, 11.0, 13.0])
    return grid_like(a, g.shape)


MESHES = {
    "ico1": (lambda: icosphere(1), lambda v, f: grid_for_mesh(v, f, resolution=24)),
    "ico3": (lambda: icosphere(3), lambda v, f: grid_for_mesh(v, f, resolution=40)),
    "ico4-coarse-grid": (lambda: icosphere(4), lambda v, f: grid_for_mesh(v, f, resolution=20)),
    "torus": (lambda: torus(1.0, 0.35, 48, 24), lambda v, f: grid_for_mesh(v, f, resolution=40)),
    "torus-oblique": (lambda: torus(1.0, 0.4, 16, 8), lambda v, f: _oblique_grid()),
    "torus-flipped-oblique": (lambda: torus(1.0, 0.4, 24, 12), lambda v, f: _flipped_oblique_grid()),
    "slivers": (_sliver_sphere, lambda v, f: grid_for_mesh(v, f, resolution=28)),
    "clipped": (lambda: icosphere(2), lambda v, f: Grid((20, 20, 12), _cube_affine(20, 1.2))),
    # far from the origin at a fine scale: the rounding the scatter's skip test must allow for
    "far-fine": (lambda: (lambda v, f: (v * 0.1 + np.array([800.0, -650.0, 1200.0]), f))(*icosphere(3)),
                 lambda v, f: grid_for_mesh(v, f, resolution=40)),
}


@needs_kernel
@pytest.mark.parametrize("band", [1.5, 3.0, 5.0])
@pytest.mark.parametrize("name", sorted(MESHES))
def test_kernel_matches_numpy_octree(run, name, band):
    make_mesh, make_grid = MESHES[name]
    v, f = make_mesh()
    g = make_grid(v, f)
    bk = run(v, f, g, band=band, engine="octree")
    assert bk.stats["implementation"].startswith("C kernel")
    bn = run(v, f, g, band=band, engine="numpy")
    assert bk.n > 0
    assert_same_band(bk, bn, v, f)
    if name != "far-fine":  # there |p - closest| rounds at 1e-13 (coordinates 1e3), above check_band's 1e-12 h
        check_band(bk, v, f, full=band == 3.0, brute_full=name in ("ico1", "slivers"))


@needs_kernel
def test_kernel_is_deterministic_across_threads_and_slabs(run, monkeypatch):
    v, f = torus(1.0, 0.35, 32, 16)
    g = _flipped_oblique_grid()
    ref = run(v, f, g, band=3.0, engine="octree", threads=1)
    for planes, threads in ((1, 2), (3, 3), (16, 2), (64, 1)):
        monkeypatch.setattr(distance_mod, "SLAB_PLANES", planes)
        bd = run(v, f, g, band=3.0, engine="octree", threads=threads)
        for name in ("index", "distance", "face", "bary", "closest"):
            np.testing.assert_array_equal(getattr(bd, name), getattr(ref, name), err_msg=f"{name}, {planes} planes")


@needs_kernel
def test_kernel_ties_go_to_the_smallest_face(run):
    # every face three times (the second copy with its corners rotated, which
    # rounds differently), and a square split along a diagonal lying in a grid
    # plane: exact ties everywhere, resolved the same way by both paths
    v, f = icosphere(2)
    m = len(f)
    f2 = np.concatenate([f, f[:, [1, 2, 0]], f])
    g = grid_for_mesh(v, f2, resolution=24)
    bk = run(v, f2, g, engine="octree")
    bn = run(v, f2, g, engine="numpy")
    assert bk.face.max() < 2 * m and bn.face.max() < 2 * m      # the exact copy never wins
    assert np.any(bk.face < m) and np.any(bk.face >= m)
    np.testing.assert_array_equal(bk.face, bn.face)
    assert_same_band(bk, bn, v, f2)
    sq = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    fs = np.array([[0, 1, 2], [0, 2, 3]])
    a = np.eye(4)
    a[:3, :3] *= 0.125
    a[:3, 3] = -0.5
    g = Grid((17, 17, 9), a)
    bk = run(sq, fs, g, band=2.0, engine="octree")
    bn = run(sq, fs, g, band=2.0, engine="numpy")
    np.testing.assert_array_equal(bk.face, bn.face)
    assert_same_band(bk, bn, sq, fs)


@needs_kernel
def test_kernel_empty_band_and_auto(run):
    v, f = icosphere(2)
    a = _cube_affine(10, 1.0)
    a[:3, 3] += 10.0                               # the grid is far from the sphere
    g = Grid((10, 10, 10), a)
    for engine in ("octree", "numpy"):
        bd = run(v, f, g, engine=engine)
        assert bd.n == 0 and bd.bary.shape == (0, 3) and bd.closest.shape == (0, 3)
    g = grid_for_mesh(v, f, resolution=24)
    bd = run(v, f, g)
    assert bd.engine == "octree" and bd.stats["implementation"].startswith("C kernel")
    assert bd.stats["pairs_within_band"] >= bd.n


@needs_kernel
def test_numpy_path_when_the_kernel_does_not_fit(run, monkeypatch):
    v, f = icosphere(2)
    g = grid_for_mesh(v, f, resolution=24)
    bk = run(v, f, g, engine="octree")
    monkeypatch.setattr(distance_mod, "_kernel_bytes", lambda *args: 1 << 60)
    bn = band_distances(v, f, g, engine="octree")
    assert bn.stats["implementation"].startswith("numpy (the compiled kernel would need")
    for name in ("index", "distance", "face", "bary", "closest"):
        np.testing.assert_array_equal(getattr(bn, name), getattr(bk, name))


@needs_kernel
@pytest.mark.parametrize("shape", ["sphere", "torus"])
def test_near_distance_equals_brute_force(shape):
    """The transfer error's compiled near-point search: exact distances (brute force over every
    triangle) for marching-cubes vertices and for random points in the band, with the radius the band
    gives; a point whose nearest voxel is outside the band sends the caller to the tree (None)."""
    from meshlevel.convert.pipeline import levelset_to_mesh, mesh_to_levelset
    from meshlevel.convert.transfer import _near_distance
    from meshlevel.geometry.grid import grid_for_mesh
    from meshlevel.geometry.surface import Surface

    V, F = icosphere(2) if shape == "sphere" else torus(1.0, 0.35, 24, 12)
    s = Surface(V, F)
    ls, _ = mesh_to_levelset(s, [], GridSpec(like=grid_for_mesh(V, F, resolution=40, band=3), band=3))
    rng = np.random.default_rng(6)
    band_pts = ls.band_points()
    P = np.concatenate([levelset_to_mesh(ls, fields=[]).vertices,
                        band_pts[rng.integers(0, len(band_pts), 300)] + rng.uniform(-0.4, 0.4, (300, 3)) * ls.h])
    got = _near_distance(ls, V, F, P)
    assert got is not None
    ref = brute_distance(P, V, F)[0]
    assert np.abs(got - ref).max() <= 1e-12
    far = np.concatenate([P[:5], [[5.0, 5.0, 5.0]]])  # outside the grid: no band bound
    assert _near_distance(ls, V, F, far) is None
