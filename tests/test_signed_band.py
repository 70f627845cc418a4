"""The band signed in the distance pass, and the self-intersection filter: the same answers as the
two-step path (band distances, then pseudonormal signs) and as libigl's exact test alone."""

import sys

import numpy as np
import pytest

import meshlevel.convert.distance as distance_mod
import meshlevel.convert.pipeline as pipeline_mod
from meshlevel.convert.distance import band_distances, signed_band
from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.convert.sign import _pseudonormal_signs, intersecting_pairs, pseudonormal_band
from meshlevel.geometry.edges import edges_unique
from meshlevel.geometry.grid import Grid, grid_for_mesh
from meshlevel.geometry.self_intersection import intersecting_faces
from meshlevel.geometry.shapes import icosphere, torus
from meshlevel.geometry.surface import Surface
from meshlevel.options import GridSpec

needs_kernel = pytest.mark.needs_kernels  # the compiled fused pass and filter against the two-step path and libigl


def _bits(x):
    """The float64 array's bit patterns (−0.0 differs from 0.0)."""
    return np.ascontiguousarray(x, dtype=np.float64).view(np.int64)


def _meshes():
    """Closed and open meshes whose closest points fall on faces, edges and vertices, with grids: a coarse
    sphere on an oblique anisotropic grid, a torus, a hemisphere (open), a cube (sharp edges and corners),
    and a sphere with degenerate (collinear) triangles added."""
    out = []
    v, f = icosphere(1)
    rot = np.linalg.qr(np.random.default_rng(3).normal(size=(3, 3)))[0]
    lin = rot @ np.diag([0.07, 0.09, 0.08])
    out.append(("oblique sphere", v, f, Grid((40, 40, 40), np.block([[lin, (-lin @ np.full(3, 19.5))[:, None]],
                                                                      [np.zeros((1, 3)), np.ones((1, 1))]]))))
    v, f = torus(1.0, 0.35, 24, 12)
    out.append(("torus", v, f, grid_for_mesh(v, f, resolution=40, band=3)))
    v, f = icosphere(2)
    keep = np.all(v[f][:, :, 2] > -0.05, axis=1)
    out.append(("hemisphere", v, f[keep], grid_for_mesh(v, f[keep], resolution=32, band=3)))
    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    cf = np.array([t for a, b, cc, d in quads for t in ((a, b, cc), (a, cc, d))])
    out.append(("cube", c, cf, grid_for_mesh(c, cf, resolution=30, band=3)))
    v, f = icosphere(2)
    vd = np.vstack([v, (v[0] + v[1]) / 2])
    fd = np.vstack([f, [[0, 1, len(v)], [1, 1, 2]]])
    out.append(("degenerate", vd, fd, grid_for_mesh(vd, fd, resolution=32, band=3)))
    return out


@needs_kernel
@pytest.mark.parametrize("case", range(5), ids=[m[0] for m in _meshes()])
@pytest.mark.parametrize("threads", [1, 2])
def test_signed_band_is_the_distances_then_the_signs(case, threads, monkeypatch):
    name, v, f, g = _meshes()[case]
    band = 3.0
    edges, face_edges = edges_unique(f, len(v))
    monkeypatch.setattr(distance_mod, "SLAB_PLANES", 3)  # slabs of another depth than the reference's
    sb = signed_band(v, f, g, band, face_edges, len(edges), with_u=True, threads=threads)
    monkeypatch.undo()
    bd = band_distances(v, f, g, band=band)
    s, counts = _pseudonormal_signs(v, f, g.points(bd.index), bd.closest, bd.face, bd.bary, 0.0, face_edges,
                                    len(edges))
    assert sb.n == bd.n > 100
    assert np.array_equal(sb.index, bd.index)
    assert sb.face.dtype == np.int32 and np.array_equal(sb.face, bd.face)
    assert np.array_equal(_bits(sb.psi), _bits(s * bd.distance))
    assert np.array_equal(_bits(sb.vw), _bits(bd.bary[:, 1:])) and np.array_equal(_bits(sb.u), _bits(bd.bary[:, 0]))
    assert sb.sign_counts == counts
    assert counts["at_edges"] > 0 and counts["at_vertices"] > 0 and np.any(sb.psi < 0) and np.any(sb.psi > 0)
    without_u = signed_band(v, f, g, band, face_edges, len(edges))
    assert without_u.u is None and np.array_equal(_bits(without_u.psi), _bits(sb.psi))


@needs_kernel
def test_signed_band_gives_way_when_it_cannot_run(monkeypatch):
    v, f = icosphere(2)
    g = grid_for_mesh(v, f, resolution=24)
    edges, face_edges = edges_unique(f, len(v))
    assert signed_band(v, f, g, 3.0, face_edges, len(edges), engine="igl") is None
    monkeypatch.setattr(distance_mod, "_kernel_bytes", lambda *args: 1 << 60)
    assert signed_band(v, f, g, 3.0, face_edges, len(edges)) is None
    assert pseudonormal_band(v, f, g, 3.0) is None


@needs_kernel
@pytest.mark.parametrize("case", ["sphere with a field", "open hemisphere", "seam copies"])
def test_level_sets_equal_with_and_without_the_signed_pass(case, monkeypatch):
    """mesh_to_levelset through the signed pass and through band_distances + sign_band: the same level set
    (ψ bit for bit, band, closest triangles, weights, fields) and the same sign report."""
    v, f = icosphere(3)
    if case == "open hemisphere":
        f = f[np.all(v[f][:, :, 2] > -0.05, axis=1)]
    if case == "seam copies":  # a vertex stored twice: merged before the distances, faces mapped back
        v = np.vstack([v, v[:1]])
        f = np.where(f == 0, len(v) - 1, f)
        f[: len(f) // 2] = np.where(f[: len(f) // 2] == len(v) - 1, 0, f[: len(f) // 2])
    surface = Surface(v, f, {"x": v[:, 0] * 2.0 + v[:, 1] ** 2})
    spec = GridSpec(resolution=36, sign="pseudonormal" if case == "open hemisphere" else "auto")
    ls, rep = mesh_to_levelset(surface, ["x"], spec)
    monkeypatch.setattr(pipeline_mod, "pseudonormal_band", lambda *a, **k: None)
    ref, rep_ref = mesh_to_levelset(surface, ["x"], spec)
    assert rep["sign"]["method"] == rep_ref["sign"]["method"] == "pseudonormal"
    assert rep["distance_stats"]["implementation"].endswith("signed by pseudonormals in the same pass")
    assert np.array_equal(ls.band_index, ref.band_index)
    assert np.array_equal(_bits(ls.psi_band), _bits(ref.psi_band))
    assert np.array_equal(ls.closest_face, ref.closest_face) and ls.closest_face.dtype == ref.closest_face.dtype
    assert np.array_equal(_bits(ls.closest_vw), _bits(ref.closest_vw))
    assert np.array_equal(_bits(ls.fields["x"]), _bits(ref.fields["x"]))
    for k in ("at_faces", "at_edges", "at_vertices", "inside", "outside", "warning"):
        assert rep["sign"].get(k) == rep_ref["sign"].get(k), k
    if case == "open hemisphere":
        assert "boundary edges" in rep["sign"]["warning"]


def two_spheres(offset):
    v, f = icosphere(3)
    return np.vstack([v, v + np.asarray(offset, dtype=float)]), np.vstack([f, f + len(v)])


def _intersection_cases():
    """Clean and intersecting meshes, and the configurations the filter must leave to libigl: coplanar
    neighbours (a torus's planar quads, a subdivided cube), touching parts, duplicate faces, a vertex
    stored twice, degenerate and collinear faces."""
    rng = np.random.default_rng(0)
    v4, f4 = icosphere(4)
    c = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    cube = np.array([t for a, b, cc, d in quads for t in ((a, b, cc), (a, cc, d))])
    v2, f2 = icosphere(2)
    dup_v = np.vstack([v2, v2[:1]])
    dup_f = f2.copy()
    dup_f[f2 == 0] = len(v2)
    dup_f[:3] = f2[:3]
    return {
        "sphere": icosphere(3),
        "torus": torus(1.0, 0.35, 48, 24),
        "two spheres": two_spheres((1.1, 0.13, 0.07)),
        "two spheres touching": two_spheres((2.0, 0.0, 0.0)),
        "crumpled sphere": (v4 + rng.normal(scale=0.03, size=v4.shape), f4),
        "cube": (c, cube),
        "duplicate faces": (v2, np.vstack([f2, f2[:10], f2[10:20, ::-1]])),
        "vertex stored twice": (dup_v, dup_f),
        "degenerate faces": (np.vstack([v2, (v2[0] + v2[1]) / 2]),
                             np.vstack([f2, [[0, 0, 1], [0, 1, len(v2)]]])),
    }


@needs_kernel
@pytest.mark.parametrize("name", list(_intersection_cases()))
def test_intersecting_pairs_are_libigls(name):
    pytest.importorskip("igl.copyleft.cgal")
    v, f = _intersection_cases()[name]
    ours, theirs = intersecting_pairs(v, f), intersecting_faces(v, f)
    assert ours.dtype == np.int64 and ours.shape == theirs.shape and np.array_equal(ours, theirs)
    if name in ("two spheres", "crumpled sphere"):
        assert len(ours) > 100


@needs_kernel
def test_clean_mesh_checked_without_libigl(monkeypatch):
    """The filter proves a clean mesh free of self-intersections on its own; an intersecting one still
    needs libigl's CGAL module, and without it stays unchecked (None)."""
    monkeypatch.setitem(sys.modules, "igl.copyleft.cgal", None)     # its import now raises ImportError
    v, f = icosphere(3)
    assert intersecting_faces(v, f) is None
    assert intersecting_pairs(v, f).shape == (0, 2)
    assert intersecting_pairs(*two_spheres((1.1, 0.13, 0.07))) is None
