"""Exact topology and defect counts of mesh_report on meshes whose answers are known."""

import json

import numpy as np
import pytest

from meshlevel.errors import DataError
from meshlevel.geometry.areas import degenerate_face_mask, face_areas
from meshlevel.geometry.edges import edges_unique
from meshlevel.geometry.quality import mesh_report
from meshlevel.geometry.shapes import grid, icosphere, torus
from meshlevel.geometry.topology import connected_components
from meshlevel_cli.info import format_report


def annulus(n_r: int = 4, n_t: int = 24, r0: float = 1.0, r1: float = 2.0):
    r = np.linspace(r0, r1, n_r)
    t = 2 * np.pi * np.arange(n_t) / n_t
    rr, tt = np.meshgrid(r, t, indexing="ij")
    v = np.stack([rr * np.cos(tt), rr * np.sin(tt), 0 * rr], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_r - 1), np.arange(n_t), indexing="ij")
    i, j = i.ravel(), j.ravel()
    a, b = i * n_t + j, i * n_t + (j + 1) % n_t
    c, d = b + n_t, a + n_t
    return v, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def mobius(n: int = 30, w: float = 0.3):
    t = 2 * np.pi * np.arange(n) / n
    s = np.array([-w, w])
    tt, ss = np.meshgrid(t, s, indexing="ij")
    x = (1 + ss * np.cos(tt / 2)) * np.cos(tt)
    y = (1 + ss * np.cos(tt / 2)) * np.sin(tt)
    z = ss * np.sin(tt / 2)
    v = np.stack([x, y, z], -1).reshape(-1, 3)          # vertex 2k + side
    k = np.arange(n)
    a, b = 2 * k, 2 * k + 1
    # After a full turn the strip comes back with its sides swapped.
    c = np.where(k < n - 1, 2 * (k + 1) + 1, 0)
    d = np.where(k < n - 1, 2 * (k + 1), 1)
    return v, np.concatenate([np.stack([a, d, c], 1), np.stack([a, c, b], 1)])


def test_icosphere_sphere_topology():
    r = mesh_report(*icosphere(3))
    assert (r["n_vertices"], r["n_faces"], r["n_edges"]) == (642, 1280, 1920)
    assert r["euler_characteristic"] == 2 and r["genus"] == 0
    assert r["components"] == 1 and r["closed"] and r["manifold"] and r["orientable"]
    assert r["boundary_edges"] == r["boundary_loops"] == 0
    for key in ["nonmanifold_edges", "nonmanifold_vertices", "inconsistent_edges",
                "duplicate_faces", "degenerate_faces", "needle_faces", "isolated_vertices"]:
        assert r[key] == 0, key
    assert r["obtuse_fraction"] == 0.0


def test_torus_topology():
    r = mesh_report(*torus(1.0, 0.35, 40, 16))
    assert r["euler_characteristic"] == 0 and r["genus"] == 1 and r["closed"]
    assert r["n_edges"] == 3 * 40 * 16


def test_double_torus_genus_from_two_tori():
    # Two disjoint tori: chi = 0, C = 2, total genus 2.
    v1, f1 = torus(1.0, 0.3, 20, 8)
    v2, f2 = torus(1.0, 0.3, 20, 8)
    r = mesh_report(np.concatenate([v1, v2 + 5]), np.concatenate([f1, f2 + len(v1)]))
    assert r["components"] == 2 and r["euler_characteristic"] == 0 and r["genus"] == 2


@pytest.mark.parametrize("tri", ["biased", "symmetric"])
def test_flat_grid(tri):
    nx, ny = 9, 6
    r = mesh_report(*grid(nx, ny, 0.5, tri))
    assert r["euler_characteristic"] == 1
    assert r["boundary_loops"] == 1 and r["boundary_edges"] == 2 * (nx - 1 + ny - 1)
    assert not r["closed"] and r["genus"] is None and r["manifold"] and r["orientable"]
    assert r["obtuse_fraction"] == 0.0                   # right angles are not obtuse
    el = r["edge_length"]
    assert el["min"] == pytest.approx(0.5) and el["max"] == pytest.approx(0.5 * np.sqrt(2))
    assert r["area"]["total"] == pytest.approx((nx - 1) * (ny - 1) * 0.25)
    assert r["bbox"] == {"min": [0.0, 0.0, 0.0], "max": [4.0, 2.5, 0.0]}


def test_annulus_two_loops():
    r = mesh_report(*annulus())
    assert r["euler_characteristic"] == 0 and r["boundary_loops"] == 2 and r["components"] == 1


def test_grid_with_hole_two_loops():
    v, f = grid(6, 6)
    hole = 2 * (2 * 5 + 2)                               # both triangles of quad (2, 2)
    f = np.delete(f, [hole, hole + 1], axis=0)
    r = mesh_report(v, f)
    assert r["boundary_loops"] == 2 and r["euler_characteristic"] == 0 and r["boundary_edges"] == 24


def test_two_disjoint_spheres():
    v, f = icosphere(2)
    r = mesh_report(np.concatenate([v, v + [3.0, 0, 0]]), np.concatenate([f, f + len(v)]))
    assert r["components"] == 2 and r["euler_characteristic"] == 4 and r["genus"] == 0


def test_nonmanifold_edge_three_triangles():
    v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1, 0], [0.5, -1, 0], [0.5, 0, 1]], float)
    f = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    r = mesh_report(v, f)
    assert r["nonmanifold_edges"] == 1
    assert r["nonmanifold_vertices"] == 2
    assert not r["manifold"] and r["orientable"] is None and r["genus"] is None


def test_nonmanifold_edge_on_closed_sphere():
    v, f = icosphere(1)
    a, b = f[0, 0], f[0, 1]
    v2 = np.concatenate([v, [[0.0, 0.0, 3.0]]])
    r = mesh_report(v2, np.concatenate([f, [[a, b, len(v)]]]))    # a fin on one edge
    assert r["nonmanifold_edges"] == 1 and r["genus"] is None


def test_bowtie_vertex_is_nonmanifold():
    v = np.array([[0, 0, 0], [1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0]], float)
    f = np.array([[0, 1, 2], [0, 4, 3]])
    r = mesh_report(v, f)
    assert r["nonmanifold_edges"] == 0 and r["nonmanifold_vertices"] == 1 and not r["manifold"]
    assert r["boundary_loops"] == 2 and r["components"] == 1


def test_two_spheres_touching_at_a_vertex():
    v, f = icosphere(1)
    top = int(np.argmax(v[:, 2]))
    v2 = v.copy()
    v2[:, 2] += 2 * v[top, 2]                            # second sphere's bottom == first's top
    bottom = int(np.argmin(v2[:, 2]))
    f2 = f + len(v)
    f2[f2 == bottom + len(v)] = top                      # glue the two vertices
    r = mesh_report(np.concatenate([v, v2]), np.concatenate([f, f2]))
    assert r["closed"] and r["nonmanifold_vertices"] == 1 and r["genus"] is None
    assert r["isolated_vertices"] == 1 and r["components"] == 1


def test_zero_area_triangle_is_degenerate():
    v, f = grid(4, 4)
    f2 = np.concatenate([f, [[0, 1, 2]]])                # three collinear vertices
    r = mesh_report(v, f2)
    assert r["degenerate_faces"] == 1 and r["needle_faces"] == 0
    assert degenerate_face_mask(v, f2).tolist() == [False] * len(f) + [True]


def test_repeated_index_is_degenerate():
    v, f = grid(3, 3)
    r = mesh_report(v, np.concatenate([f, [[4, 4, 5]]]))
    assert r["degenerate_faces"] == 1


def test_flipped_triangle_is_inconsistent():
    v, f = icosphere(2)
    f = f.copy()
    f[7] = f[7, ::-1]
    r = mesh_report(v, f)
    assert r["inconsistent_edges"] == 3
    assert r["orientable"] is True and r["genus"] == 0   # fixable by flipping it back


def test_mobius_strip_is_not_orientable():
    r = mesh_report(*mobius())
    assert r["orientable"] is False and r["boundary_loops"] == 1 and r["euler_characteristic"] == 0
    assert r["inconsistent_edges"] >= 1 and r["manifold"]


def test_duplicate_faces():
    v, f = grid(4, 3)
    r = mesh_report(v, np.concatenate([f, f[[2]], f[[5], ::-1]]))
    assert r["duplicate_faces"] == 2


def test_needles_and_obtuse():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 0.05, 0],        # edge ratio 20: needle
                  [2, 0, 0], [4, 0, 0], [3, 0.05, 0],        # 175-degree cap: needle by angle
                  [5, 0, 0], [6, 0, 0], [5.5, 0.8, 0]],      # fine, acute
                 float)
    r = mesh_report(v, np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]]))
    assert r["needle_faces"] == 2
    assert r["obtuse_fraction"] == pytest.approx(1 / 3)


def test_isolated_vertices_are_counted_separately():
    v, f = icosphere(1)
    v2 = np.concatenate([v, [[5.0, 5, 5], [6.0, 6, 6]]])
    r = mesh_report(v2, f)
    assert r["isolated_vertices"] == 2 and r["components"] == 1
    assert r["euler_characteristic"] == 2 and r["genus"] == 0
    count, labels = connected_components(f, len(v2))
    assert count == 1 and labels[-2:].tolist() == [-1, -1] and np.all(labels[:-2] == 0)


def test_connected_components_labels_in_vertex_order():
    v, f = icosphere(1)
    n = len(v)
    # The second copy's vertices come first in the index space.
    faces = np.concatenate([f + n, f])
    count, labels = connected_components(faces, 2 * n)
    assert count == 2
    assert np.all(labels[:n] == 0) and np.all(labels[n:] == 1)


def test_edges_unique_face_edge_map():
    _, f = torus(1.0, 0.3, 8, 5)
    edges, fe = edges_unique(f)
    assert edges.dtype == np.int64 and fe.dtype == np.int64 and fe.shape == f.shape
    assert len(edges) == 3 * 8 * 5 and np.all(edges[:, 0] < edges[:, 1])
    assert np.all(np.diff(edges[:, 0] * 1000 + edges[:, 1]) > 0)       # sorted, unique
    for k in range(3):
        expect = np.sort(f[:, [(k + 1) % 3, (k + 2) % 3]], axis=1)
        np.testing.assert_array_equal(edges[fe[:, k]], expect)
    assert np.all(np.bincount(fe.ravel()) == 2)


def test_face_areas():
    v, f = grid(3, 3, 2.0)
    np.testing.assert_allclose(face_areas(v, f), 2.0)
    v, f = icosphere(5)
    assert face_areas(v, f).sum() == pytest.approx(4 * np.pi, rel=2e-3)


def test_empty_mesh():
    r = mesh_report(np.zeros((3, 3)), np.zeros((0, 3), dtype=int))
    assert r["n_faces"] == 0 and r["components"] == 0 and r["isolated_vertices"] == 3
    assert r["edge_length"] is None and r["genus"] is None
    format_report(r)


def test_bad_input():
    v, f = icosphere(0)
    with pytest.raises(DataError):
        mesh_report(v, np.concatenate([f, [[0, 1, 12]]]))
    with pytest.raises(DataError):
        mesh_report(v, f[:, :2])
    with pytest.raises(DataError):
        mesh_report(v, -f)


def test_report_is_json_and_formats():
    v, f = grid(5, 5)
    f = np.concatenate([f, [[0, 1, 2]]])
    r = mesh_report(v, f)
    assert json.loads(json.dumps(r)) == r
    text = format_report(r)
    assert "25 vertices" in text and "1 degenerate face" in text and "1 boundary loop" in text
    assert len(text.splitlines()) <= 8
    assert "genus 0" in format_report(mesh_report(*icosphere(1)))


def test_topology_matches_mesh_report():
    from meshlevel.geometry.quality import mesh_report
    from meshlevel.geometry.shapes import icosphere, torus
    from meshlevel.geometry.topology import topology

    V1, F1 = icosphere(2)
    V2, F2 = torus(1.0, 0.3, 24, 12)
    V = np.vstack([V1, V2 + 5.0])
    F = np.vstack([F1, F2 + len(V1)])
    r = mesh_report(V, F)
    assert topology(V, F) == {"components": r["components"], "euler_characteristic": r["euler_characteristic"]} \
        == {"components": 2, "euler_characteristic": 2}


@pytest.mark.parametrize("slice_faces,bucket_keys", [(1, 1), (7, 50), (1 << 20, 1 << 22)])
def test_topology_lean_path_gives_the_exact_counts(monkeypatch, slice_faces, bucket_keys):
    """The large-mesh path (edge keys sorted by buckets of vertices, components a slice of faces at a time) against
    the known answers: a sphere, a torus (χ = 0), an open annulus, a stray vertex, the torus's faces
    shuffled (slices then join pieces in any order)."""
    import meshlevel.geometry.topology as D

    if D._graph is None:
        pytest.skip("the lean path needs the compiled components kernel (meshlevel._graph)")
    monkeypatch.setattr(D, "TOPOLOGY_LEAN_FACES", 0)
    monkeypatch.setattr(D, "TOPOLOGY_SLICE_FACES", slice_faces)
    monkeypatch.setattr(D, "TOPOLOGY_BUCKET_KEYS", bucket_keys)
    V1, F1 = icosphere(2)
    V2, F2 = torus(1.0, 0.3, 24, 12)
    V3, F3 = annulus()
    F2 = F2[np.random.default_rng(0).permutation(len(F2))]
    V = np.vstack([V1, V2 + 5.0, V3 + 10.0, [[20.0, 0.0, 0.0]]])
    F = np.vstack([F1, F2 + len(V1), F3 + len(V1) + len(V2)])
    assert D.topology(V, F) == {"components": 3, "euler_characteristic": 2 + 0 + 0}
    assert D.topology(V2, F2) == {"components": 1, "euler_characteristic": 0}
    monkeypatch.setattr(D, "TOPOLOGY_LEAN_FACES", 1 << 40)
    assert D.topology(V, F) == {"components": 3, "euler_characteristic": 2}


def test_mesh_report_without_quality_keeps_topology_and_defects():
    """quality=False (the sign choice of convert) gives the same topology and defect counts, and None
    for the per-face geometry."""
    from meshlevel.geometry.quality import mesh_report
    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(3)
    F = np.concatenate([F, F[:3], F[10:12, ::-1]])  # duplicates and flipped copies: defects to count
    full, lean = mesh_report(V, F), mesh_report(V, F, quality=False)
    from meshlevel.geometry.quality import GEOMETRY_KEYS as geometry

    assert set(full) == set(lean)
    for k in full:
        if k in geometry:
            assert lean[k] is None and full[k] is not None
        else:
            assert lean[k] == full[k], k
    assert full["duplicate_faces"] >= 3


def test_mesh_quality_tables_feed_smooth_surface_unchanged():
    """The edge table and corner geometry mesh_quality hands on are edges_unique's and
    corner_geometry's, and smooth_surface given them returns exactly what it computes alone."""
    from meshlevel.backend_choice import mesh_quality
    from meshlevel.flows import Flow
    from meshlevel.geometry.corners import corner_geometry
    from meshlevel.geometry.surface import Surface
    from meshlevel.options import TimeSpec
    from meshlevel.smooth import smooth_surface

    V, F = icosphere(3)
    V = V * (1.0 + 0.1 * V[:, [0]])          # not a sphere: unequal cotangent weights
    tables: dict = {}
    q = mesh_quality(V, F, None, tables)
    assert q["n_faces"] == 1280 and q["inverted_faces"] == 0
    edges, face_edges = edges_unique(F, len(V))
    assert np.array_equal(tables["edges"][0], edges) and np.array_equal(tables["edges"][1], face_edges)
    assert all(np.array_equal(a, b) for a, b in zip(tables["corners"], corner_geometry(V, F)))
    s = Surface(V, F, {"z": V[:, 2].copy()})
    alone, _ = smooth_surface(s, ["z"], Flow("heat"), TimeSpec(time=0.1))
    shared, _ = smooth_surface(s, ["z"], Flow("heat"), TimeSpec(time=0.1), geometry=tables)
    assert np.array_equal(alone.fields["z"], shared.fields["z"])


def _angle_reference(V, F):
    """needle_faces, max_angle_deg and nondelaunay_edges from every corner angle (atan2(2A, dot)), the
    definitions of mesh_report written out in full: what operator_diagnostics' cotangent prefilters
    must reproduce exactly."""
    from meshlevel.geometry.corners import corner_geometry
    from meshlevel.geometry.quality import (
        DEGENERATE_REL_AREA,
        DELAUNAY_TOL_RAD,
        NEEDLE_EDGE_RATIO,
        NEEDLE_MIN_ANGLE_DEG,
    )

    area, _, l2, dots = corner_geometry(V, F)
    lens = np.sqrt(l2)
    rep = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 2] == F[:, 0])
    ok = ~rep & (area > DEGENERATE_REL_AREA * lens.mean() ** 2)
    ang = np.arctan2(2.0 * area[:, None], dots)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = lens.max(axis=1) / lens.min(axis=1)
    needle = ok & ((ratio > NEEDLE_EDGE_RATIO) | (ang.min(axis=1) < np.deg2rad(NEEDLE_MIN_ANGLE_DEG)))
    _, fe = edges_unique(F, len(V))
    per = np.bincount(fe.ravel())
    total = np.bincount(fe.ravel(), weights=np.where(ok[:, None], ang, 0.0).ravel(), minlength=len(per))
    limit = np.where(per == 1, 0.5 * np.pi, np.pi) + DELAUNAY_TOL_RAD
    return {"needle_faces": int(needle.sum()), "max_angle_deg": float(np.degrees(ang.max(axis=1)[ok].max())),
            "nondelaunay_edges": int(np.count_nonzero((per <= 2) & (total > limit)))}


def test_operator_diagnostics_prefilters_equal_the_angles():
    """The cotangent prefilters of operator_diagnostics give the counts of all the angles, exactly, on
    meshes with obtuse pairs, right angles (grids: cyclic quads, angle sums pi to rounding), boundaries,
    needles below 5 degrees, a zero-area and a repeated-vertex face, and non-manifold edges."""
    import os
    import sys

    from meshlevel.geometry.quality import operator_diagnostics

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
    import bench_operators as B

    rng = np.random.default_rng(3)
    V, F = icosphere(4)
    noisy = V + 0.01 * rng.standard_normal(V.shape)
    Vd = np.vstack([V, V[F[0]].mean(axis=0)])                          # a zero-area face on an edge's midpoint
    Fd = np.vstack([F, [[F[0, 0], F[0, 1], len(V)], [F[1, 0], F[1, 0], F[1, 1]]]])
    gv, gf = grid(12, 9)
    cases = {
        "noisy icosphere": (noisy, F),
        "noisy icosphere with a hole": (noisy, F[40:]),
        "degenerate and repeated faces": (Vd, Fd),
        "grid (right angles)": (gv, gf),
        "grid, jittered": (gv + 0.02 * rng.standard_normal(gv.shape) * [1, 1, 0], gf),
        "needles": (gv * [30.0, 1.0, 1.0], gf),
        "annulus": annulus(),
        "caps": B.split_near_edge(),
        "T-junctions": B.split_near_edge(hanging=True),
        "pulled": B.pulled(),
        "lat-long": B.latlong(),
    }
    for name, (V_, F_) in cases.items():
        got, ref = operator_diagnostics(V_, F_), _angle_reference(V_, F_)
        assert {k: got[k] for k in ref} == ref, name
    assert _angle_reference(*cases["caps"])["nondelaunay_edges"] > 0
    assert _angle_reference(*cases["needles"])["needle_faces"] > 0
