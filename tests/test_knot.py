"""A knotted tube: heat on the level set stays on the surface; a grid too coarse for the gap is caught.

The trefoil tube (shapes.trefoil_tube, radius 0.35) has strands 0.514 apart at
its three crossings but ≈ 11 apart along the surface. A narrow bump on
strand A, right at a crossing, diffused by heat on the level set must leave
the strand B across the gap untouched (< 1e-6 of the peak), whereas 3-D
Gaussian smoothing of the same band volume reaches it. At a grid where the
two strands' bands touch, count_folds finds the contact and names a voxel
size that would avoid it, and the leak is real (the closest-point scheme
then carries 1e-6 to 1e-3 of the peak across, explicit or semi-implicit).

Measured (2 busy cores, ~15 s in all; ``pytest -s`` prints the numbers):
fine grid h = 0.045 (gap 11.4 voxels, 153×144×75, 311 743 band voxels,
0 fold voxels), T = 0.02 (σ = 0.2, strand B ≥ 30 σ away along the
surface): peak 0.193, strand B 1.4e-136 (7e-136 of the peak; 4e-98 with
semi-implicit steps) on the level set, 0.0149 (0.105 of the peak) with the
3-D Gaussian; coarse grid h = 0.06 (gap 8.6 voxels < 2 band widths): 676
fold voxels, all of them at the three crossings, narrowest gap 0.520,
voxel size to avoid 0.0472; through the band uncut strand B gets ~1e-6 of the
peak (explicit steps); cut between sheets (implicit.sheets, what
smooth_levelset does when it has the mesh) nothing measurable crosses.
"""

import math

import numpy as np
import pytest

from meshlevel.convert.folds import count_folds
from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.convert.transfer import transfer_error
from meshlevel.errors import UsageError
from meshlevel.flows import Flow
from meshlevel.geometry.grid import grid_for_mesh
from meshlevel.geometry.shapes import trefoil_tube
from meshlevel.geometry.surface import Surface
from meshlevel.implicit.closest_point import closest_points, cpm_problem, interpolation_matrix
from meshlevel.implicit.sheets import vertex_interpolation_matrix
from meshlevel.integrate import integrate
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.smooth_levelset import smooth_levelset

N_AROUND, N_TUBE, RADIUS = 300, 24, 0.35
CLOSEST = 1.21431            # closest approach of far-apart points of the core curve (scale 1)
GAP = CLOSEST - 2 * RADIUS   # 0.514 between the tube surfaces of two strands
T_A, T_B = 0.1665, 4.0228    # curve parameters of a crossing: strand A (source) and strand B
CROSSINGS = (np.array([T_A, T_B])[:, None] + 2 * np.pi / 3 * np.arange(3)).ravel()  # all three, both strands
BAND = 5
H_FINE = 0.045               # gap = 11.4 voxels > 2 W + 1: bands 1.4 voxels apart
H_COARSE = 0.06              # gap = 8.6 voxels < 2 W: bands overlap
T_HEAT = 0.02                # σ = √(2T) = 0.2
SOURCE_SIGMA = 0.1           # the bump, cut at 3σ = 0.3 < gap


def curve(t):
    t = np.asarray(t, dtype=np.float64)
    return np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], axis=-1)


def param_dist(a, b):
    d = np.abs(np.asarray(a) - np.asarray(b)) % (2 * np.pi)
    return np.minimum(d, 2 * np.pi - d)


def vertex_param():
    return np.repeat(2 * np.pi * np.arange(N_AROUND) / N_AROUND, N_TUBE)


def face_param():
    # faces [0, n) and [n, 2n) both run over quads i * n_tube + j, between rings i and i + 1
    t = 2 * np.pi * (np.arange(N_AROUND) + 0.5) / N_AROUND
    return np.tile(np.repeat(t, N_TUBE), 2)


def arc_length(t0, t1, n=4001):
    t = np.linspace(t0, t1, n)
    return float(np.linalg.norm(np.diff(curve(t), axis=0), axis=1).sum())


@pytest.fixture(scope="module")
def knot():
    V, F = trefoil_tube(N_AROUND, N_TUBE, RADIUS)
    tv = vertex_param()
    A = param_dist(tv, T_A) < 0.6
    B = param_dist(tv, T_B) < 0.6
    # the source: the vertex of strand A nearest strand B (the crossing's inner side)
    dB = np.min(np.linalg.norm(V[A][:, None] - V[B][None], axis=2), axis=1)
    src = np.flatnonzero(A)[np.argmin(dB)]
    d = np.linalg.norm(V - V[src], axis=1)
    u = np.where(d < 3 * SOURCE_SIGMA, np.exp(-d**2 / (2 * SOURCE_SIGMA**2)), 0.0)
    return {"V": V, "F": F, "t": tv, "A": A, "B": B, "src": src, "u": u, "surface": Surface(V, F, {"u": u})}


def build(knot, h):
    V, F = knot["V"], knot["F"]
    g = grid_for_mesh(V, F, voxel_size=h, band=BAND)
    ls, _ = mesh_to_levelset(knot["surface"], ["u"], GridSpec(like=g, band=BAND))
    return ls


# --------------------------------------------------------------------------- the shape


def test_trefoil_tube_is_a_closed_outward_torus():
    from meshlevel.geometry.quality import mesh_report

    V, F = trefoil_tube(N_AROUND, N_TUBE, RADIUS)
    assert V.shape == (N_AROUND * N_TUBE, 3) and F.shape == (2 * N_AROUND * N_TUBE, 3)
    assert V.dtype == np.float64 and F.dtype == np.int64
    r = mesh_report(V, F)
    assert r["components"] == 1 and r["euler_characteristic"] == 0 and r["closed"] and r["manifold"]
    # ring i is a circle of radius r around c(t_i), in the normal plane
    P = V.reshape(N_AROUND, N_TUBE, 3)
    t = 2 * np.pi * np.arange(N_AROUND) / N_AROUND
    c = curve(t)
    np.testing.assert_allclose(P.mean(axis=1), c, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(P - c[:, None], axis=2), RADIUS, rtol=1e-12)
    d = np.stack([np.cos(t) + 4 * np.cos(2 * t), -np.sin(t) + 4 * np.sin(2 * t), -3 * np.cos(3 * t)], axis=1)
    assert np.abs(np.einsum("ijk,ik->ij", P - c[:, None], d)).max() < 1e-12
    # outward: positive volume ≈ π r² L (inscribed polygons: a bit less), every face away from its core
    vol = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6
    exact = np.pi * RADIUS**2 * 28.826
    assert 0.97 * exact < vol < exact
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    core = curve(face_param())
    assert np.all(np.einsum("ij,ij->i", n, V[F].mean(axis=1) - core) > 0)
    # rotation-minimizing: the frame turns about the tangent at one constant rate,
    # the total torsion (127.5°) spread over the loop
    # (measured between consecutive rings in the plane normal to the chord joining their centres)
    T = np.roll(c, -1, axis=0) - c
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    e, en = P[:, 0] - c, np.roll(P[:, 0] - c, -1, axis=0)
    e, en = (x - np.einsum("ij,ij->i", x, T)[:, None] * T for x in (e, en))
    tw = np.arctan2(np.einsum("ij,ij->i", np.cross(e, en), T), np.einsum("ij,ij->i", e, en))
    assert np.degrees(tw.sum()) == pytest.approx(127.5, abs=0.2)
    assert np.ptp(tw) < 0.005 * np.abs(tw).mean()


def test_trefoil_tube_gap_between_strands():
    """Strands far apart along the curve come 1.21431 − 2r close: the gap is positive and as documented."""
    # the core curve: closest approach of points ≥ 1 rad apart in parameter
    t = 2 * np.pi * np.arange(1500) / 1500
    c = curve(t)
    D = np.linalg.norm(c[:, None] - c[None], axis=2)
    D[param_dist(t[:, None], t[None]) < 1.0] = np.inf
    i, j = np.unravel_index(np.argmin(D), D.shape)
    assert D[i, j] == pytest.approx(CLOSEST, abs=2e-4)
    assert param_dist(t[[i, j]][:, None], CROSSINGS[None]).min(axis=1).max() < 0.01
    # the mesh: no two vertices of different strands closer than the smooth tubes' gap
    V, _ = trefoil_tube(N_AROUND, N_TUBE, RADIUS)
    tv = vertex_param()
    from scipy.spatial import cKDTree

    pairs = cKDTree(V).query_pairs(2 * GAP, output_type="ndarray")
    far = pairs[param_dist(tv[pairs[:, 0]], tv[pairs[:, 1]]) > 1.0]
    gap_mesh = np.linalg.norm(V[far[:, 0]] - V[far[:, 1]], axis=1).min()
    print(f"\ntrefoil tube r = {RADIUS}: core closest approach {D[i, j]:.5f} at t = {t[i]:.4f}, {t[j]:.4f}; "
          f"gap 1.21431 − 2r = {GAP:.4f}; closest vertices of different strands {gap_mesh:.4f}")
    assert GAP <= gap_mesh < GAP + 2 * RADIUS * (1 - math.cos(math.pi / N_TUBE)) + 0.02
    # and nothing closer anywhere else: the tube does not touch itself
    assert gap_mesh > 0.5


def test_trefoil_tube_rejects_bad_arguments():
    with pytest.raises(UsageError):
        trefoil_tube(4, 8, 0.3)
    with pytest.raises(UsageError):
        trefoil_tube(100, 2, 0.3)
    with pytest.raises(UsageError):
        trefoil_tube(100, 8, 0.61)          # the strands would intersect
    with pytest.raises(UsageError):
        trefoil_tube(100, 8, 0.3, scale=0)
    V, _ = trefoil_tube(100, 8, 1.2, scale=2.0)  # the radius is not scaled, the curve is
    P = V.reshape(100, 8, 3)
    np.testing.assert_allclose(np.linalg.norm(P - P.mean(axis=1, keepdims=True), axis=2), 1.2)


# --------------------------------------------------------------------------- the physics


def test_heat_on_the_level_set_does_not_cross_the_gap(knot):
    from scipy import ndimage

    V, F, B = knot["V"], knot["F"], knot["B"]
    ls = build(knot, H_FINE)
    folds = count_folds(ls, V, F)
    assert folds["fold_voxels"] == 0
    out, rep = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(time=T_HEAT), scheme="closest-point")
    E = interpolation_matrix(ls, V, order=3)
    u_ls = E @ out.fields["u"]
    peak = u_ls.max()
    b_ls = np.abs(u_ls[B]).max()
    # 3-D Gaussian smoothing of the same band volume (zero outside the band), same σ = √(2T)
    sigma = math.sqrt(2 * T_HEAT)
    g = ndimage.gaussian_filter(ls.dense_field("u", fill=0.0), sigma / ls.h)
    u_g = E @ g.reshape(-1)[ls.band_index]
    peak_g = u_g.max()
    b_g = u_g[B].max()
    # along the surface, strand B is many σ away: geodesics on the tube are at least
    # (1 − r κ_max) times the core's arc length (projection onto the core)
    tv = knot["t"]
    t_src = tv[knot["src"]]
    near_edge = T_B + 0.6 - 2 * np.pi  # the end of strand B's window nearest the source, going back
    surf_dist = (1 - RADIUS / 1.2873) * arc_length(near_edge, t_src)
    spread = np.ptp(tv[u_ls > 0.01 * peak]), np.ptp(tv[knot["u"] > 0.01])
    print(f"\nfine grid h = {ls.h:.4g} (gap {GAP / ls.h:.1f} voxels), {'×'.join(map(str, ls.shape))}, "
          f"{ls.n_band} band voxels, fold voxels {folds['fold_voxels']}; heat T = {T_HEAT} (σ = {sigma:.3g}), "
          f"{rep['fields']['u']['integrator'].get('steps')} steps\n"
          f"  level set: peak {peak:.4g}, strand B max {b_ls:.3g} ({b_ls / peak:.3g} of the peak)\n"
          f"  3-D Gaussian: peak {peak_g:.4g}, strand B max {b_g:.3g} ({b_g / peak_g:.3g} of the peak)\n"
          f"  strand B ≥ {surf_dist:.3g} = {surf_dist / sigma:.0f} σ along the surface, {GAP:.3g} in 3-D; "
          f"bump ≥ 1 % over {spread[1]:.3f} rad of the curve before, {spread[0]:.3f} after")
    assert surf_dist > 20 * sigma
    assert peak < 0.5 and spread[0] > 1.5 * spread[1]     # the bump did spread along the tube
    assert b_ls < 1e-6 * peak
    assert b_g > 1e-3 * peak_g


def test_a_grid_too_coarse_for_the_gap_is_reported(knot):
    V, F, B = knot["V"], knot["F"], knot["B"]
    ls = build(knot, H_COARSE)
    assert GAP < 2 * BAND * ls.h
    folds = count_folds(ls, V, F)
    tr = transfer_error(knot["surface"], ls)
    # independently: 6-neighbour band pairs whose closest triangles sit on different strands
    tf = face_param()[ls.closest_face]
    ijk = ls.band_ijk()
    stride = np.array([ls.shape[1] * ls.shape[2], ls.shape[2], 1])
    touch = np.zeros(ls.n_band, dtype=bool)
    for axis in range(3):
        nb = ls.band_index + stride[axis]
        pos = np.minimum(np.searchsorted(ls.band_index, nb), ls.n_band - 1)
        has = (ijk[:, axis] + 1 < ls.shape[axis]) & (ls.band_index[pos] == nb)
        b, o = np.flatnonzero(has), pos[has]
        other = param_dist(tf[b], tf[o]) > 1.0
        touch[b[other]] = touch[o[other]] = True
    cross = np.flatnonzero(touch)
    at = param_dist(tf[cross][:, None], CROSSINGS[None]).min(axis=1)
    # and the leak is real: heat on this level set carries data across. Exact closest points: at the
    # medial voxels between the strands ∇ψ nearly vanishes and x − ψ∇ψ/|∇ψ|² lands off the grid.
    # Explicit steps reach 2 voxels per re-extension, so only the contact's edge leaks; each
    # semi-implicit flat step couples the whole band, and leaks ~1000× more.
    # Read back on each vertex's own sheet (implicit.sheets), so what is measured is what the band carries.
    # Through the uncut band (cpm_problem with no sheets) the leak is real; with the
    # mesh, smooth_levelset cuts the band between the strands and nothing crosses, whatever the integrator.
    E = vertex_interpolation_matrix(ls, V, F)
    cp = closest_points(ls, V, F)
    prob, ext = cpm_problem(ls, Flow("heat"), cp=cp, strict_reach=False)
    u_uncut, _ = integrate(prob, ext(ls.fields["u"][:, None]), TimeSpec(time=T_HEAT, integrator="explicit"),
                           project=ext)
    u = E @ u_uncut[:, 0]
    uncut = np.abs(u[B]).max() / u.max()
    leak = {}
    for integrator in ("explicit", "semi-implicit"):
        out, _ = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(time=T_HEAT, integrator=integrator),
                                 vertices=V, faces=F, exact_closest_points=True)
        u = E @ out.fields["u"]
        leak[integrator] = np.abs(u[B]).max() / u.max()
    print(f"\ncoarse grid h = {ls.h:.4g} (gap {GAP / ls.h:.1f} voxels < 2 band widths = {2 * BAND}), "
          f"{ls.n_band} band voxels: fold voxels {folds['fold_voxels']}, narrowest gap "
          f"{folds['narrowest_gap']:.4g}, voxel size to avoid {folds['voxel_size_to_avoid']:.4g}; "
          f"{cross.size} voxels touch the other strand, all within {at.max():.3f} rad of a crossing; "
          f"strand B gets {uncut:.3g} of the peak with the band uncut (explicit steps); cut between sheets "
          f"{leak['explicit']:.3g} (explicit steps), {leak['semi-implicit']:.3g} (semi-implicit)"
          f"\n  warning: {tr['warnings'][-1]}")
    assert folds["fold_voxels"] > 0
    assert folds["voxel_size_to_avoid"] < ls.h
    assert H_FINE <= folds["voxel_size_to_avoid"]          # the fine grid is what it asks for
    assert folds["narrowest_gap"] == pytest.approx(GAP, rel=0.05)
    assert any("leak" in w for w in tr["warnings"])
    assert cross.size > 0 and at.max() < 0.3                # the contact is at the crossings, nowhere else
    assert cross.size == folds["fold_voxels"]               # and every fold voxel is on it (none inside the tube)
    assert uncut > 1e-9                                     # the contact leaks through an uncut band
    assert leak["explicit"] < 1e-12 and leak["semi-implicit"] < 1e-12   # and not through the cut one


def test_must_show_1_ring_source_at_the_default_grid(knot):
    """A ring of strand A at the crossing set to 1, heat to t = 0.5 on the default
    grid (no voxel size: h ≈ 0.096, the gap 5.3 voxels, the bands of the strands overlap), what
    ``--backend implicit`` runs: strand B gets ≤ 1e-9 of the peak (measured 2.6e-20; 2.9e-4 through
    the uncut band)."""
    from meshlevel.chain import smooth_surface_implicit
    from meshlevel.smooth import smooth_surface

    V, F, B, tv = knot["V"], knot["F"], knot["B"], knot["t"]
    ring = np.flatnonzero(np.abs(tv - tv[knot["src"]]) < 1e-12)
    u = np.zeros(len(V))
    u[ring] = 1.0
    s = Surface(V, F, {"u": u})
    imp, rep = smooth_surface_implicit(s, ["u"], Flow("heat"), TimeSpec(time=0.5), GridSpec())
    exp, _ = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.5))
    wi, we = imp.fields["u"], exp.fields["u"]
    li, le = np.abs(wi[B]).max() / wi.max(), np.abs(we[B]).max() / we.max()
    sm = rep["smoothing"]
    print(f"\nmust-show 1: trefoil tube, default grid h = {sm['voxel_size']:.3g} (gap {GAP / sm['voxel_size']:.1f} "
          f"voxels), {sm['band_voxels']} band voxels, {sm['stencil_edges_cut_between_sheets']} edges cut between "
          f"sheets; ring source, heat t = 0.5: strand B {li:.3g} of the peak (explicit backend {le:.3g}); "
          f"peaks {wi.max():.4g} / {we.max():.4g}")
    assert GAP < 2 * 5 * sm["voxel_size"]                   # the bands do overlap at this grid
    assert li <= 1e-9
    assert abs(wi.max() - we.max()) < 0.05 * we.max()
