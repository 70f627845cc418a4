"""The transfer error's compiled band readers (trilinear ψ and the distance bounds from the band
values alone, no dense ψ) against their numpy paths, value for value, on a small sphere level set."""

import numpy as np
import pytest

import meshlevel.convert.transfer as transfer_mod
from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.geometry.grid import grid_for_mesh
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.options import GridSpec

pytestmark = pytest.mark.needs_kernels  # compiled against numpy: nothing to compare without the kernels


@pytest.fixture(scope="module")
def sphere():
    V, F = icosphere(3)
    ls, _ = mesh_to_levelset(Surface(V, F), [], GridSpec(like=grid_for_mesh(V, F, resolution=36, band=3), band=3))
    ls.release_dense()
    return V, F, ls


def _bits(x):
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


def _band_only(ls):
    assert not ls.has_dense  # the band path, not the dense one


def test_band_trilinear_is_the_numpy_path(sphere, monkeypatch):
    """Input vertices and random points near them (index coordinates): the same bits as the numpy
    gather, and those are the dense trilinear interpolation's."""
    V, _, ls = sphere
    rng = np.random.default_rng(11)
    jitter = rng.uniform(-0.6, 0.6, (500, 3)) * ls.h
    ijk = ls.world_to_index(np.concatenate([V, V[rng.integers(0, len(V), 500)] + jitter]))
    _band_only(ls)
    got = transfer_mod.trilinear_band(ls, ijk)
    _band_only(ls)  # answered from the band: no dense ψ expanded
    monkeypatch.setattr(transfer_mod, "_pointtri", None)
    ref = transfer_mod.trilinear_band(ls, ijk)
    np.testing.assert_array_equal(_bits(got), _bits(ref))
    dense = transfer_mod.trilinear(ls.psi, ijk)
    ls.release_dense()
    np.testing.assert_array_equal(_bits(got), _bits(dense))
    assert np.abs(got).max() < ls.h  # points within ~1.6 voxels of the surface: |ψ| well inside the band


def test_band_trilinear_counts_corners_outside_the_band(sphere):
    """A point whose corners leave the band (the box centre, far inside the sphere) is counted and gets
    NaN from the kernel; the caller then answers from the dense ψ, the numpy path's number."""
    V, _, ls = sphere
    centre = (np.array(ls.shape, dtype=float) - 1) / 2
    ijk = np.ascontiguousarray(np.vstack([ls.world_to_index(V[:3]), centre]))
    out = np.empty(len(ijk))
    missing = transfer_mod._pointtri.band_trilinear(ls.band_index, ls.psi_band, np.asarray(ls.shape, dtype=np.int64),
                                                    ijk, out, 2)
    assert missing == 1 and np.isnan(out[3]) and np.isfinite(out[:3]).all()
    got = transfer_mod.trilinear_band(ls, ijk)
    np.testing.assert_array_equal(_bits(got), _bits(transfer_mod.trilinear(ls.psi, ijk)))
    ls.release_dense()
    assert got[3] < -ls.band * ls.h  # inside, beyond the band


@pytest.mark.parametrize("threads", [1, 2])
def test_band_bounds_sparse_is_the_numpy_and_dense_numbers(sphere, threads):
    """Compiled bounds from the band's rows: status, top and every bound equal to the numpy
    ``band_bounds`` and to the compiled dense bounds, for points on the surface, points in the band, a point
    whose voxel is outside the band (status −2, bound +inf) and points outside the grid (−1, +inf)."""
    V, _, ls = sphere
    pt = transfer_mod._pointtri
    rng = np.random.default_rng(5)
    limit = float(ls.band * ls.h * (1 + 1e-9))
    scale = float(np.abs(V).max())
    inv, aff = np.ascontiguousarray(np.linalg.inv(ls.affine)[:3]), np.ascontiguousarray(ls.affine[:3])
    shape = np.asarray(ls.shape, dtype=np.int64)
    near = np.concatenate([V, V[rng.integers(0, len(V), 400)] * rng.uniform(0.9, 1.1, (400, 1))])
    cases = {"near": near, "outside the grid": np.vstack([near[:50], [[9.0, 9.0, 9.0]]]),
             "outside the band": np.vstack([near[:50], [[0.0, 0.0, 0.0]], [[9.0, 9.0, 9.0]]])}
    expect = {"near": 0, "outside the grid": -1, "outside the band": -2}
    for name, P in cases.items():
        P = np.ascontiguousarray(P, dtype=np.float64)
        ub = np.empty(len(P))
        status, top = pt.band_bounds(P, ls.psi_band, shape, inv, aff, limit, scale, ub, threads, ls.band_index)
        ref_status, ref_top, ref_ub = transfer_mod.band_bounds(ls, P, limit, scale)
        assert (status, top) == (ref_status, ref_top) and status == expect[name], name
        np.testing.assert_array_equal(_bits(ub), _bits(ref_ub))
        ub_dense = np.empty(len(P))
        d_status, d_top = pt.band_bounds(P, np.ascontiguousarray(ls.psi), shape, inv, aff, limit, scale, ub_dense,
                                         threads)
        ls.release_dense()
        if status == 0:  # every nearest voxel a band voxel: the dense ψ there is the band's value
            assert (d_status, d_top) == (status, top)
            np.testing.assert_array_equal(_bits(ub_dense), _bits(ub))
        assert np.isinf(ub[len(near[:50]):]).all() if name != "near" else np.isfinite(ub).all()
    # each bound bounds the exact distance to the sphere's mesh from above, by little
    from meshlevel.convert.transfer import distance_to_input

    ub = np.empty(len(near))
    pt.band_bounds(np.ascontiguousarray(near), ls.psi_band, shape, inv, aff, limit, scale, ub, threads, ls.band_index)
    d = distance_to_input(ls, Surface(*sphere[:2]), near)
    assert (ub >= d).all() and (ub - d).max() <= 1.5 * ls.h



@pytest.mark.parametrize("threads", [1, 2])
def test_near_distance_at_the_edge_of_its_reach(threads):
    """Points at the largest bound R from the mesh, just past a cell boundary: a meshed square at
    z = 500 (far from the origin) and points at z = 500 + δ over it, each bound its exact distance plus
    band_bounds' slack, with one point below the square placing the cells' origin so that the others
    sit 1e-7 cell above a boundary along z while their closest triangles' reach ends 1e-7 cell
    further: the search's cells must include that boundary's. Every point found (none sent to the
    tree), its exact distance to 1e-12."""
    n = 20
    x, y = np.meshgrid(np.linspace(1000.0, 1001.0, n), np.linspace(-2000.0, -1999.0, n), indexing="ij")
    V = np.stack([x.ravel(), y.ravel(), np.full(n * n, 500.0)], axis=1)
    k = (np.arange(n - 1)[:, None] * n + np.arange(n - 1)[None, :]).ravel()
    F = np.concatenate([np.stack([k, k + n, k + 1], 1), np.stack([k + 1, k + n, k + n + 1], 1)]).astype(np.int64)
    rng = np.random.default_rng(4)
    delta, slack = 0.0123, 1e-12 * np.abs(V).max()
    R = delta * (1 + 1e-9) + slack
    P = np.stack([rng.uniform(1000.05, 1000.95, 2000), rng.uniform(-1999.95, -1999.05, 2000),
                  np.full(2000, 500.0 + delta)], axis=1)
    P = np.vstack([P, [[1000.5, -1999.5, 500.0 + delta - R * (1 + 1e-7)]]])
    exact = np.abs(P[:, 2] - 500.0)
    ub = exact * (1 + 1e-9) + slack
    d2 = np.empty(len(P))
    n_far = transfer_mod._pointtri.near_distance(V, F, P, ub, float(ub.max()), 1e-8, d2, threads)
    assert n_far == 0
    assert np.abs(np.sqrt(d2) - exact).max() <= 1e-12


@pytest.mark.parametrize("threads", [1, 2])
def test_near_distance_with_tight_bounds_far_from_the_origin(threads):
    """The near-point search finds every point's closest triangle when each bound is the exact distance
    itself (plus the slack band_bounds adds), so that the closest triangle sits at the very edge of the
    cells the search visits, on a mesh 10⁴ radii from the origin (coordinates large against the cells):
    libigl's point–mesh distances to 1e-12 (of radii 0.01 at 200 from the origin), no point sent to the tree."""
    import igl

    V, F = icosphere(3)
    V = V * 0.01 + np.array([100.0, -200.0, 50.0])
    rng = np.random.default_rng(8)
    P = V[rng.integers(0, len(V), 3000)] + rng.normal(scale=0.004, size=(3000, 3))
    ref, _, _ = igl.point_mesh_squared_distance(P, V, F.astype(np.int64))
    ub = np.sqrt(ref) * (1 + 1e-9) + 1e-12 * np.abs(V).max()  # band_bounds' slack for the rounding
    d2 = np.empty(len(P))
    n_far = transfer_mod._pointtri.near_distance(V, F.astype(np.int64), P, ub, float(ub.max()), 1e-12, d2, threads)
    assert n_far == 0
    assert np.abs(np.sqrt(d2) - np.sqrt(ref)).max() <= 1e-12  # the distances, as the transfer error uses them
