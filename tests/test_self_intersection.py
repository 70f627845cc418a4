"""Self-intersections: found between parts and within one part, and the signs they call for (the union)."""

import sys

import numpy as np
import pytest

from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.convert.sign import choose_sign_method, with_intersection_check
from meshlevel.geometry.grid import Grid
from meshlevel.geometry.quality import mesh_report
from meshlevel.geometry.self_intersection import intersecting_faces, self_intersections
from meshlevel.geometry.shapes import icosphere, torus
from meshlevel.geometry.surface import Surface
from meshlevel.options import GridSpec

igl = pytest.importorskip("igl")
pytest.importorskip("igl.copyleft.cgal")


def two_spheres(k=3, offset=(1.1, 0.13, 0.07)):
    """Two unit spheres, the second shifted by ``offset`` (|d| < 2): they overlap in a lens and meet on the circle
    of radius √(1 − |d|²/4) around d/2 in the plane normal to d."""
    V, F = icosphere(k)
    return np.vstack([V, V + np.asarray(offset, dtype=float)]), np.vstack([F, F + len(V)])


def figure_eight_tube(r=0.25, n_major=96, n_minor=16):
    """One closed tube along the lemniscate 2 (sin u, sin u cos u, 0): it passes through itself at the origin.

    Closed, manifold, consistently oriented, no folded faces: nothing but the crossing is wrong with it.
    """
    _, F = torus(2.0, 1.0, n_major, n_minor)             # the torus's faces: the same (u, v) grid
    u = 2 * np.pi * np.arange(n_major) / n_major
    v = 2 * np.pi * np.arange(n_minor) / n_minor
    c = 2.0 * np.stack([np.sin(u), np.sin(u) * np.cos(u), 0 * u], axis=1)
    t = np.stack([np.cos(u), np.cos(2 * u), 0 * u], axis=1)
    t /= np.linalg.norm(t, axis=1)[:, None]
    n = np.cross(t, [0.0, 0.0, 1.0])                      # in-plane, outward like the torus's radial direction
    P = c[:, None] + r * (np.cos(v)[None, :, None] * n[:, None] + np.sin(v)[None, :, None] * np.array([0, 0, 1.0]))
    return P.reshape(-1, 3), F


def wrong_signs(V, F, ls):
    """Band voxels whose sign disagrees with libigl's winding number (|w| > 1/2 inside), off the surface."""
    p = Grid(ls.shape, ls.affine).points(ls.band_index)
    w = igl.winding_number(V, F, p)
    far = np.abs(ls.psi_band) > 1e-9 * ls.h
    assert np.abs(w - np.round(w))[far].max() < 0.01     # closed meshes: integers off the surface
    return int(np.count_nonzero(((np.abs(w) > 0.5) != np.signbit(ls.psi_band)) & far)), w, far


def test_overlapping_parts_are_found_by_part():
    V, F = two_spheres()
    r = self_intersections(V, F)
    assert r["parts"] == r["closed_parts"] == 2
    assert r["intersecting_part_pairs"] == 1 and r["self_intersecting_parts"] == 0
    pairs = intersecting_faces(V, F)
    assert len(pairs) == r["self_intersections"] > 0
    assert np.all(pairs[:, 0] < len(F) // 2) and np.all(pairs[:, 1] >= len(F) // 2)   # one face of each sphere
    # every pair meets near the circle where the spheres cross
    d = np.array([1.1, 0.13, 0.07])
    x = V[F[pairs]].mean(axis=2) - d / 2                  # (k, 2, 3) centroids, from the circle's centre
    along = x @ (d / np.linalg.norm(d))
    across = np.linalg.norm(x - along[..., None] * d / np.linalg.norm(d), axis=-1)
    edge = np.linalg.norm(V[F[0, 0]] - V[F[0, 1]])
    assert np.hypot(along, across - np.sqrt(1 - d @ d / 4)).max() < 1.5 * edge
    for a, b in pairs:                                    # and they intersect (libigl's floating-point triangle test)
        ta, tb = V[F[a]], V[F[b]]
        assert igl.tri_tri_overlap_test_3d(*[ta[i][None] for i in range(3)], *[tb[i][None] for i in range(3)])
    # a third sphere apart from both adds a part, not a pair
    V3, F3 = np.vstack([V, V[: len(V) // 2] + [5.0, 0, 0]]), np.vstack([F, F[: len(F) // 2] + len(V)])
    r3 = self_intersections(V3, F3)
    assert (r3["parts"], r3["intersecting_part_pairs"], r3["self_intersections"]) == (3, 1, r["self_intersections"])


def test_a_part_through_itself_is_found():
    V, F = figure_eight_tube()
    rep = mesh_report(V, F)
    assert rep["closed"] and rep["manifold"] and rep["inconsistent_edges"] == 0 and rep["inverted_faces"] == 0
    r = self_intersections(V, F)
    assert r["parts"] == 1 and r["self_intersecting_parts"] == 1 and r["intersecting_part_pairs"] == 0
    c = V[F[intersecting_faces(V, F)]].mean(axis=2)
    assert np.linalg.norm(c, axis=2).max() < 0.7           # only at the crossing (tube radius 0.25 there)


def test_clean_meshes_have_none():
    for V, F in (icosphere(3), torus(1.0, 0.35, 48, 24), two_spheres(offset=(2.5, 0, 0))):
        r = self_intersections(V, F)
        assert r["self_intersections"] == 0 and r["intersecting_part_pairs"] == 0


@pytest.mark.parametrize("case", ["spheres", "figure_eight"])
def test_intersecting_meshes_signed_by_winding_number_as_a_union(case):
    """0 wrong signs against libigl's winding number where pseudonormals get many wrong; voxels inside both
    overlapping pieces (w = 2) are inside."""
    V, F = two_spheres(4, (1.0, 0.0, 0.0)) if case == "spheres" else figure_eight_tube()
    surface = Surface(V, F)
    ls, rep = mesh_to_levelset(surface, [], GridSpec(resolution=48))
    wrong, w, far = wrong_signs(V, F, ls)
    ls_pn, rep_pn = mesh_to_levelset(surface, [], GridSpec(resolution=48, sign="pseudonormal"))
    wrong_pn, _, _ = wrong_signs(V, F, ls_pn)
    why = rep["sign"]["why"]
    print(f"\n{case} at 48³: {rep['sign']['method']} ({why}): {wrong} wrong of {ls.n_band}; "
          f"pseudonormal {wrong_pn} wrong; {rep['timings'].get('self_intersections', 0):.3f} s for the check")
    assert wrong == 0 and rep["sign"]["method"] == "winding"
    assert wrong_pn > 0.001 * ls.n_band                   # what auto picked before the check
    assert "warning" in rep_pn["sign"] and "pass through itself" in rep_pn["sign"]["warning"]
    assert "union" in why and "exact" not in why
    if case == "spheres":
        assert why.startswith("2 closed parts, 1 intersecting pair")
        assert rep["mesh_topology"]["intersecting_part_pairs"] == 1
    else:
        assert why.startswith("1 closed part, intersecting itself")
    both = far & (np.round(w) == 2)
    assert both.sum() > 10 and np.all(np.signbit(ls.psi_band[both]))


def test_clean_sphere_keeps_exact_pseudonormal_signs():
    V, F = icosphere(3)
    ls, rep = mesh_to_levelset(Surface(V, F), [], GridSpec(resolution=40))
    assert rep["sign"]["method"] == "pseudonormal"
    assert rep["sign"]["why"].endswith("without self-intersections: pseudonormal signs are exact")
    assert rep["mesh_topology"]["self_intersections"] == 0
    assert wrong_signs(V, F, ls)[0] == 0


def test_inside_out_part_and_cavity():
    """A sphere oriented inside out is a part whose inside has w = -1: winding (|w| > 1/2) signs it as the
    bounded region; the inward wall of a cavity (w = 0 inside it) is not inside out, and pseudonormals stay."""
    V, F = icosphere(2)
    rep = with_intersection_check(V, F[:, ::-1], None)
    assert rep["inside_out_parts"] == 1
    assert choose_sign_method(rep) == ("winding", "mesh with 1 closed part oriented inside out: generalized "
                                                  "winding number")
    ls, _ = mesh_to_levelset(Surface(V, F[:, ::-1]), [], GridSpec(resolution=32))
    p = Grid(ls.shape, ls.affine).points(ls.band_index)
    r = np.linalg.norm(p, axis=1)
    clear = np.abs(r - 1) > 0.1
    assert np.array_equal(np.signbit(ls.psi_band)[clear], r[clear] < 1)
    hollow = np.vstack([V, 0.5 * V]), np.vstack([F, F[:, ::-1] + len(V)])
    rep = with_intersection_check(*hollow, None)
    assert rep["negative_volume_parts"] == 1 and rep["inside_out_parts"] == 0
    assert choose_sign_method(rep)[0] == "pseudonormal"


def test_without_libigls_cgal_module_nothing_is_called_exact(monkeypatch):
    monkeypatch.setitem(sys.modules, "igl.copyleft.cgal", None)     # its import now raises ImportError
    V, F = two_spheres()
    assert intersecting_faces(V, F) is None
    r = self_intersections(V, F)
    assert r["self_intersections"] is None and r["parts"] == 2
    method, why = choose_sign_method({**mesh_report(V, F), **r})
    assert method == "pseudonormal" and "exact" not in why and "CGAL" in why
