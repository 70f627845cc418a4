"""The right operator for every mesh: diagnostics that are exact on meshes built to have
the defect, the intrinsic-Delaunay and point-cloud Laplacians against the exact heat solution on the
unit sphere, and the --backend auto choice on each kind of bad mesh.

Errors are plain relative L2 over the vertices, ‖u − u*‖ / ‖u*‖, for heat to t = 0.05 from
f = z + (x² − y²) + 3xyz (tests/helpers.py). The numbers print with
``pytest -s tests/test_operators_quality.py | grep must-show``.
"""

import os
import sys

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import sphere_exact, sphere_field

from meshlevel.backend_choice import (
    NONDELAUNAY_FRACTION,
    check_backend,
    choose_route,
    mesh_quality,
)
from meshlevel.errors import DataError, UsageError
from meshlevel.flows import Flow
from meshlevel.geometry.quality import mesh_report
from meshlevel.geometry.shapes import icosphere, torus
from meshlevel.geometry.surface import Surface
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.smooth import smooth_surface
from meshlevel_cli.info import format_report

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "benchmarks"))
import bench_operators as B

T = 0.05


def rel_error(u, V):
    ex = sphere_exact(V, T)
    return float(np.linalg.norm(u - ex) / np.linalg.norm(ex))


def heat(V, F, **kw):
    out, rep = smooth_surface(Surface(V, F, {"f": sphere_field(V)}), ["f"], Flow("heat"), TimeSpec(time=T), **kw)
    return out.fields["f"], rep


def inverted_truth(V, F):
    """Faces whose normal points into the unit sphere: the exact count of folded-over faces there."""
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return int(np.count_nonzero(np.einsum("ij,ij->i", n, V[F].mean(axis=1)) < 0))


# -- diagnostics, exact on meshes with a known answer ---------------------------------------------------------

def test_nondelaunay_edge_of_a_kite_and_its_flip():
    """Two triangles on the x axis with apexes at (1, ±0.3): the angles opposite the shared edge are
    2 atan(1/0.3) = 146.6° each, so that edge (and only it) is non-Delaunay; the flipped diagonal is Delaunay."""
    V = np.array([[0, 0, 0], [2, 0, 0], [1, 0.3, 0], [1, -0.3, 0]], dtype=float)
    r = mesh_report(V, np.array([[0, 1, 2], [1, 0, 3]]))
    assert r["nondelaunay_edges"] == 1 and r["nondelaunay_fraction"] == pytest.approx(1 / 5)
    assert r["max_angle_deg"] == pytest.approx(np.degrees(2 * np.arctan(1 / 0.3)), abs=1e-9)
    assert r["obtuse_faces"] == 2
    flipped = mesh_report(V, np.array([[0, 3, 2], [1, 2, 3]]))
    assert flipped["nondelaunay_edges"] == 0


def test_t_junction_in_a_square():
    """A unit square: one triangle below the diagonal, two above it meeting at the diagonal's midpoint,
    which hangs on the lower triangle's edge: one T-junction, three crack edges (the diagonal and its halves)."""
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0]], dtype=float)
    F = np.array([[0, 1, 3], [1, 2, 4], [2, 3, 4]])
    r = mesh_report(V, F)
    assert (r["t_junctions"], r["crack_edges"]) == (1, 3)
    assert "1 T-junction" in format_report(r)
    # stitched (the lower triangle split at the midpoint too): no crack left
    r2 = mesh_report(V, np.array([[0, 1, 4], [0, 4, 3], [1, 2, 4], [2, 3, 4]]))
    assert (r2["t_junctions"], r2["crack_edges"], r2["boundary_edges"]) == (0, 0, 4)


def test_holes_are_not_cracks_and_healthy_meshes_have_no_defects():
    V, F = icosphere(3)
    r = mesh_report(V, F[10:])                         # ten faces removed: a real hole
    assert r["boundary_edges"] > 0 and (r["t_junctions"], r["crack_edges"], r["crack_loops"]) == (0, 0, 0)
    for V, F in (icosphere(4), torus(1.0, 0.35, 40, 16)):
        r = mesh_report(V, F)
        assert (r["inverted_faces"], r["nondelaunay_edges"], r["t_junctions"], r["crack_edges"]) == (0, 0, 0, 0)


def test_bad_spheres_diagnosed_exactly():
    # caps: the 1280 shared edges have a cap (173°) on each side, so all of them are non-Delaunay
    V, F = B.split_near_edge()
    r = mesh_report(V, F)
    assert r["nondelaunay_edges"] >= 1280 and r["max_angle_deg"] > 170 and r["inverted_faces"] == 0
    assert r["t_junctions"] == 0 and r["closed"]
    # T-junctions: one hanging vertex per split pair; every boundary edge lies on another one
    V, F = B.split_near_edge(hanging=True)
    r = mesh_report(V, F)
    assert r["t_junctions"] == 1280 and r["crack_edges"] == r["boundary_edges"] == 3 * 1280
    assert r["crack_loops"] >= 1
    # pulled vertices: exactly the faces whose normal points into the sphere
    V, F = B.pulled()
    r = mesh_report(V, F)
    assert r["inverted_faces"] == inverted_truth(V, F) > 100
    assert mesh_report(V, F, quality=False)["inverted_faces"] == r["inverted_faces"]
    # lat-long: needles but no non-Delaunay edge (isosceles trapezoids are cyclic)
    r = mesh_report(*B.latlong())
    assert r["needle_faces"] > 1000 and r["nondelaunay_edges"] == 0


def test_operator_diagnostics_agree_with_mesh_report():
    from meshlevel.geometry.quality import operator_diagnostics

    for V, F in (B.split_near_edge(), B.split_near_edge(hanging=True), B.pulled(), B.latlong()):
        q, r = operator_diagnostics(V, F), mesh_report(V, F)
        for k in ("needle_faces", "max_angle_deg", "nondelaunay_edges", "nondelaunay_fraction", "inverted_faces",
                  "t_junctions", "crack_edges", "crack_loops", "boundary_edges", "nonmanifold_edges"):
            assert q[k] == r[k], k


@pytest.mark.parametrize("name, words", [
    ("caps", ["non-Delaunay", "largest angle 173"]),
    ("tjunctions", ["T-junctions (hanging vertices)", "crack edges", "boundary loops that are cracks"]),
    ("pulled", ["inverted (folded-over) faces"]),
    ("latlong", ["needle faces", "0 negative"]),
])
def test_info_names_what_is_wrong(tmp_path, name, words):
    """must-show 4: ``meshlevel info`` on each bad mesh names its defect."""
    from meshlevel.io import write_surface
    from meshlevel_cli.main import main

    V, F = {"caps": B.split_near_edge, "tjunctions": lambda: B.split_near_edge(hanging=True),
            "pulled": B.pulled, "latlong": B.latlong}[name]()
    path = tmp_path / f"{name}.ply"
    write_surface(Surface(V, F), str(path))
    res = CliRunner().invoke(main, ["info", str(path)])
    assert res.exit_code == 0, res.output
    print(f"must-show 4 ({name}):", [ln for ln in res.output.splitlines() if ln.startswith(("defects", "cotangent"))])
    for w in words:
        assert w in res.output


# -- the operators against the exact solution ----------------------------------------------------------------

def test_intrinsic_delaunay_laplacian_properties():
    from meshlevel.explicit.intrinsic_delaunay import (
        heat_operator,
        intrinsic_delaunay_laplacian,
    )

    V, F = B.split_near_edge()
    L, m = intrinsic_delaunay_laplacian(V, F)
    assert abs(L - L.T).max() < 1e-12
    assert abs(L @ np.ones(len(V))).max() < 1e-10
    off = L.copy()
    off.setdiag(0)
    assert off.max() <= 0.0                              # every weight of the intrinsic Delaunay mesh is ≥ 0
    assert m.sum() == pytest.approx(4 * np.pi, rel=2e-3)
    # the cotangent matrix of the same mesh has positive off-diagonals (negative weights)
    from meshlevel.explicit.cotmatrix import cotmatrix

    K = cotmatrix(V, F)
    K = K if abs(K.diagonal()).sum() > 0 and K.diagonal().min() >= 0 else -K
    offk = K.copy()
    offk.setdiag(0)
    assert offk.max() > 0
    A = heat_operator(L, m)
    assert abs(A @ np.ones(len(V))).max() < 1e-9


#: The meshes of bench_operators.py the numpy flips take; the others (a boundary, folds with near ties)
#: go to robust-laplacian. Listed so that a path that always declines cannot pass.
NUMPY_FLIP_MESHES = {"icosphere(5)", "lat-long 40x400", "icosphere(4) caps", "icosphere(5) noisy 0.2",
                     "decimated icosphere(6)"}


def test_intrinsic_delaunay_numpy_flips_equal_robust_laplacian():
    """The numpy edge flips give robust-laplacian's mesh_laplacian value for value (L and mass), and
    robust_problem's operator (built without scipy) equals heat_operator of the reference."""
    import scipy.sparse as sp

    from meshlevel.explicit.intrinsic_delaunay import (
        HeatOperator,
        heat_operator,
        intrinsic_delaunay_laplacian,
        intrinsic_delaunay_weights,
        robust_problem,
    )

    taken = set()
    rng = np.random.default_rng(0)
    for name, (_what, build) in B.meshes().items():
        V, F = build()
        L_ref, m_ref = intrinsic_delaunay_laplacian(V, F)
        direct = intrinsic_delaunay_weights(V, F)
        if direct is None:
            continue
        taken.add(name)
        rows, cols, w, mass = direct
        n = len(V)
        W = sp.coo_matrix((w, (rows, cols)), shape=(n, n)).tocsr()
        L = sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W
        dL = abs(L - L_ref).max() / abs(L_ref).max()
        dm = np.abs(mass - m_ref).max() / m_ref.max()
        _, _, _, A = robust_problem(Surface(V, F, {"f": V[:, 0].copy()}), Flow("heat"), "intrinsic-delaunay")
        assert isinstance(A, HeatOperator)
        X = rng.standard_normal((n, 2))
        ref = heat_operator(L_ref, m_ref) @ X
        dA = np.abs(A @ X - ref).max() / np.abs(ref).max()
        print(f"numpy flips vs robust-laplacian, {name}: L {dL:.1e}, mass {dm:.1e}, A @ X {dA:.1e} (relative max)")
        assert dL < 1e-10 and dm < 1e-10 and dA < 1e-10, name
        assert w.min() >= -1e-6
    assert taken == NUMPY_FLIP_MESHES


def test_intrinsic_delaunay_numpy_flips_decline():
    """A mesh with a boundary, or with inconsistently oriented faces, goes to robust-laplacian (None here)."""
    from meshlevel.explicit.intrinsic_delaunay import intrinsic_delaunay_weights

    V, F = icosphere(2)
    assert intrinsic_delaunay_weights(V, F) is not None
    assert intrinsic_delaunay_weights(V, F[1:]) is None                  # a hole
    flipped = F.copy()
    flipped[0] = flipped[0, ::-1]
    assert intrinsic_delaunay_weights(V, flipped) is None                # one face turned over
    V2, F2 = B.split_near_edge(hanging=True)
    assert intrinsic_delaunay_weights(V2, F2) is None                    # T-junctions: boundary edges
    with pytest.raises(DataError, match="outside"):
        intrinsic_delaunay_weights(V, F + 1)


def test_kite_flip_in_numpy():
    """A closed pillow: a flat rhombus split along its long diagonal 0-1 (front, whose opposite angles
    are 2 atan(1/0.3) = 146.6° each: non-Delaunay) glued to a back split along the short one 2-3. One
    flip: the front gets 2-3 too, with the exact cotangent weight and a third of each area per corner."""
    from meshlevel.explicit.intrinsic_delaunay import intrinsic_delaunay_weights

    V = np.array([[0, 0, 0], [2, 0, 0], [1, 0.3, 0], [1, -0.3, 0]], dtype=float)
    F = np.array([[0, 1, 2], [1, 0, 3], [0, 2, 3], [1, 3, 2]])          # front (ccw from +z), back (cw)
    out = intrinsic_delaunay_weights(V, F)
    assert out is not None
    rows, cols, w, mass = out
    pairs = {tuple(sorted(p)) for p in zip(rows.tolist(), cols.tolist())}
    assert (0, 1) not in pairs and (2, 3) in pairs                       # the short diagonal replaced the long one
    # each side: triangles (0, 3, 2) and (1, 2, 3) of area 0.3: a third of it per corner, two sides
    np.testing.assert_allclose(mass, [0.2, 0.2, 0.4, 0.4], rtol=1e-12)
    # the diagonal 2-3 twice (front and back), each ½ (cot α + cot β) with α = β = 2 atan 0.3 at 0 and 1:
    # cot(2 atan 0.3) = (1 − 0.09) / 0.6, listed in both directions
    w23 = w[(np.minimum(rows, cols) == 2) & (np.maximum(rows, cols) == 3)]
    np.testing.assert_allclose(w23, np.full(4, 0.91 / 0.6), rtol=1e-12)


def test_caps_get_intrinsic_delaunay_within_0_08_percent():
    """must-show 2a: the conforming mesh with caps goes to the intrinsic-Delaunay operator, ≤ 0.08 %."""
    V, F = B.split_near_edge()
    backend, operator, why = choose_route(mesh_quality(V, F))
    assert (backend, operator) == ("explicit", "intrinsic-delaunay"), why
    u, rep = heat(V, F, operator=operator)
    e, e_cot = rel_error(u, V), rel_error(heat(V, F)[0], V)
    print(f"must-show 2a: caps -> {operator} ({why}); error {100 * e:.4f}% (cotan {100 * e_cot:.4f}%)")
    assert rep["operator"] == "intrinsic-delaunay"
    assert e <= 0.0008 and e < 0.8 * e_cot


def test_cracked_mesh_gets_implicit():
    """must-show 2b: the T-junction mesh goes to the level set, which is 5x better than either mesh operator."""
    V, F = B.split_near_edge(hanging=True)
    backend, _operator, why = choose_route(mesh_quality(V, F))
    assert backend == "implicit", why
    e_imp = B.run_route("implicit", V, F)
    e_cot = B.run_route("cotan", V, F)
    print(f"must-show 2b: T-junctions -> implicit ({why}); error {100 * e_imp:.4f}% (cotan {100 * e_cot:.4f}%)")
    assert e_imp < 0.0025 and e_imp < 0.2 * e_cot


def test_needle_mesh_stays_explicit_cotan():
    """must-show 2c: needles without obtuse pairs keep the cotangent operator (its error is the smallest)."""
    V, F = B.latlong()
    backend, operator, why = choose_route(mesh_quality(V, F))
    assert (backend, operator) == ("explicit", "cotan"), why
    e = rel_error(heat(V, F)[0], V)
    e_id = rel_error(heat(V, F, operator="intrinsic-delaunay")[0], V)
    print(f"must-show 2c: lat-long -> cotan ({why}); error {100 * e:.4f}% (intrinsic Delaunay {100 * e_id:.4f}%)")
    assert e < 0.0004 and e < e_id


def test_folded_mesh_runs_implicit():
    """must-show 2d: a mesh with slivers and 0.8 % inverted faces goes to the level set, which runs (winding-
    number signs) with the healthy icosphere's implicit error (0.066 %) within 1.2x, as good as cotan."""
    from meshlevel.chain import smooth_surface_implicit

    V, F = B.pulled()
    backend, _, why = choose_route(mesh_quality(V, F))
    assert backend == "implicit", why
    s = Surface(V, F, {"f": sphere_field(V)})
    out, rep = smooth_surface_implicit(s, ["f"], Flow("heat"), TimeSpec(time=T), GridSpec())
    e = rel_error(out.fields["f"], V)
    sign = rep["conversion"]["sign"]
    e_cot = rel_error(heat(V, F)[0], V)
    print(f"must-show 2d: pulled ({inverted_truth(V, F)} inverted faces) -> implicit ({why}); error {100 * e:.4f}% "
          f"(cotan {100 * e_cot:.4f}%), sign {sign['method']}: {sign.get('why', '')}")
    assert sign["method"] == "winding"
    assert e < 0.0008 and e <= 1.05 * e_cot


def test_point_cloud_heat_within_1_percent():
    """must-show 3: 5000 points on the unit sphere (Fibonacci spiral), no faces: the point-cloud Laplacian."""
    n = 5000
    i = np.arange(n) + 0.5
    z = 1 - 2 * i / n
    r = np.sqrt(1 - z * z)
    ph = np.pi * (1 + 5**0.5) * i
    P = np.c_[r * np.cos(ph), r * np.sin(ph), z]
    assert choose_route(mesh_quality(P, np.zeros((0, 3), dtype=np.int64)))[1] == "point-cloud"
    u, rep = heat(P, np.zeros((0, 3), dtype=np.int64))
    e = rel_error(u, P)
    print(f"must-show 3: point cloud of {n} points, heat to t={T}: error {100 * e:.4f}%")
    assert rep["operator"] == "point-cloud" and e < 0.01


def test_point_cloud_randomly_sampled_and_through_the_cli(tmp_path):
    """Uniformly random points (no blue-noise spacing) are 1.3 % off at 5000 points (the point-cloud Laplacian
    is consistent only weakly: its error does not fall with more random points); a PLY with no faces goes
    through ``meshlevel smooth`` as a point cloud with no option."""
    from meshlevel.io import read_surface, write_surface
    from meshlevel_cli.main import main

    P = B.on_sphere(np.random.default_rng(0).normal(size=(5000, 3)))
    u, rep = heat(P, np.zeros((0, 3), dtype=np.int64))
    e = rel_error(u, P)
    print(f"point cloud of 5000 random points: error {100 * e:.4f}%")
    assert rep["operator"] == "point-cloud"
    assert 0.005 < e < 0.015
    src, dst = tmp_path / "cloud.ply", tmp_path / "out.ply"
    write_surface(Surface(P, np.zeros((0, 3), dtype=np.int64), {"f": sphere_field(P)}), str(src))
    res = CliRunner().invoke(main, ["smooth", str(src), str(dst), "--field", "f", "--time", str(T)])
    assert res.exit_code == 0, res.output
    assert "point cloud" in res.output
    assert rel_error(read_surface(str(dst)).fields["f"], P) == pytest.approx(e, rel=0.05)


def test_point_cloud_refuses_implicit_and_nonlinear_flows():
    with pytest.raises(UsageError, match="point cloud"):
        check_backend("implicit", 0)
    check_backend("implicit", 10)
    P = B.on_sphere(np.random.default_rng(0).normal(size=(200, 3)))
    with pytest.raises(UsageError, match="flow heat"):
        smooth_surface(Surface(P, np.zeros((0, 3), dtype=np.int64), {"f": P[:, 0].copy()}), ["f"], Flow("tv"),
                       TimeSpec(time=0.01))
    V, F = icosphere(2)
    with pytest.raises(UsageError, match="flow heat"):
        smooth_surface(Surface(V, F, {"f": V[:, 0].copy()}), ["f"], Flow("tv"), TimeSpec(time=0.01),
                       operator="intrinsic-delaunay")


def test_intrinsic_delaunay_accepts_nonmanifold_meshes():
    """A fin on one edge of icosphere(4) (a non-manifold edge): refused by cotan without --allow-nonmanifold,
    smoothed by the intrinsic-Delaunay operator with the sphere's vertices still within 0.1 % (the fin
    adds area next to one edge: a local change the exact solution does not know of)."""
    from meshlevel.errors import DataError

    V, F = icosphere(4)
    a, b = F[0, 0], F[0, 1]
    V2 = np.vstack([V, 1.05 * B.on_sphere((V[a] + V[b])[None])])     # a small fin: 0.05 high, edges 0.08 long
    F2 = np.vstack([F, [[a, b, len(V)]]])
    with pytest.raises(DataError, match="non-manifold"):
        heat(V2, F2)
    f = sphere_field(B.on_sphere(V2))                   # the fin carries the value at its radial projection
    out, _ = smooth_surface(Surface(V2, F2, {"f": f}), ["f"], Flow("heat"), TimeSpec(time=T),
                            operator="intrinsic-delaunay")
    ex = sphere_exact(V, T)
    e = np.linalg.norm(out.fields["f"][:len(V)] - ex) / np.linalg.norm(ex)
    print(f"non-manifold fin, intrinsic Delaunay: error on the sphere's vertices {100 * e:.4f}%")
    assert e < 0.001


def test_auto_threshold_separates_the_table():
    """The non-Delaunay threshold lies between the meshes the cotangent operator handles (<= 1.1 %) and caps."""
    assert mesh_quality(*B.pulled())["nondelaunay_fraction"] < NONDELAUNAY_FRACTION
    assert mesh_quality(*B.split_near_edge())["nondelaunay_fraction"] > NONDELAUNAY_FRACTION


def test_thin_fin_is_not_a_crack_and_auto_takes_a_route_that_accepts_nonmanifold_meshes():
    """A long fin on one edge: its two boundary sides meet at a 6 degree apex (close, but not on each other).
    Auto never refuses it: heat takes the intrinsic-Delaunay operator, the nonlinear flows the level set,
    or the cotangent operator when non-manifold meshes are allowed."""
    V, F = icosphere(1)
    V2 = np.vstack([V, [[3.0, 3.0, 3.0]]])
    F2 = np.vstack([F, [[F[0, 0], F[0, 1], len(V)]]])
    r = mesh_report(V2, F2)
    assert (r["t_junctions"], r["crack_edges"], r["nonmanifold_edges"]) == (0, 0, 1)
    for allow in (False, True):
        assert choose_route(r, allow_nonmanifold=allow)[:2] == ("explicit", "intrinsic-delaunay")
    assert choose_route(r, linear=False)[:2] == ("implicit", None)
    assert choose_route(r, allow_nonmanifold=True, linear=False)[:2] == ("explicit", "cotan")
