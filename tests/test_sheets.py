"""The sheet-aware narrow band (meshlevel.implicit.sheets): no stencil connects two sheets of a surface.

Sheet separation on real folds (``pytest -s`` prints the ``must-show N:`` lines; the trefoil tube's
is in test_knot.py):
2. fsaverage5 pial, a 3-vertex source on one bank of a sulcus whose walls are 3.25 mm apart (vertices
   3430 and 4963, > 60 mm apart along the mesh), heat at FWHM 6 mm, default grid: the opposite bank
   gets ≤ 1e-8 of the peak (measured 1.3e-81; explicit backend 4e-32); chained heat of sulc at
   FWHM 9.4 agrees with the explicit backend (r = 0.99984).
3. Unit sphere (icosphere(5), default 79³ grid): nothing is cut, so the chained heat error (0.0657 %)
   and the Beltrami / TV agreement with the explicit backend are those of the uncut operators
   (0.073 %, 0.280 %, as test_chain.test_implicit_agrees_with_explicit measures them).
4. Volume mode: two slabs one voxel apart on an oblique grid keep the contrast across the gap; the
   leak share on fsaverage5 white at 2 mm, before and after.
"""

import os

import numpy as np
import pytest
from helpers import sphere_exact, sphere_field

from meshlevel.chain import smooth_surface_implicit
from meshlevel.convert.folds import count_folds
from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.implicit import sheets as S
from meshlevel.implicit.closest_point import closest_points, cpm_problem, interpolation_matrix
from meshlevel.implicit.stencil import Laplacian7, TricubicExtension
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.smooth import smooth_surface

BANK_A, BANK_B = 3430, 4963  # fsaverage5 left pial: facing vertices across a sulcus, 3.25 mm apart


def _slab_mesh(gap):
    import trimesh

    A = trimesh.creation.box(extents=(6, 6, 2))
    A.apply_translation((0, 0, -1 - gap / 2))
    B = trimesh.creation.box(extents=(6, 6, 2))
    B.apply_translation((0, 0, 1 + gap / 2))
    return Surface(np.vstack([A.vertices, B.vertices]), np.vstack([A.faces, B.faces + len(A.vertices)]))


# --------------------------------------------------------------------------- the decision


def test_sheet_decision_on_two_slabs():
    """Two boxes 0.3 apart: triangles of one box are one sheet within the radius, the facing
    triangles of the two boxes never are (no path along the mesh at all), whatever their 3-D distance."""
    surf = _slab_mesh(0.3)
    V, F = surf.vertices, surf.faces
    sh = S.Sheets(V, F, h=2.0)
    nA = len(F) // 2
    c = V[F].mean(axis=1)
    top_a = np.flatnonzero((np.abs(c[:, 2] + 0.15) < 1e-9) & (np.arange(len(F)) < nA))
    bot_b = np.flatnonzero((np.abs(c[:, 2] - 0.15) < 1e-9) & (np.arange(len(F)) >= nA))
    assert top_a.size and bot_b.size
    f, g = np.repeat(top_a, bot_b.size), np.tile(bot_b, top_a.size)
    assert not sh.same(f, g).any()                          # 0.3 apart in 3-D, two sheets
    assert sh.same(top_a, top_a[::-1]).all()                 # one face of a box: aligned normals
    # a box's top and its bottom (opposed normals, 2 apart) are 2 rings apart on a 12-triangle box
    bot_a = np.flatnonzero((np.abs(c[:, 2] + 2.15) < 1e-9) & (np.arange(len(F)) < nA))
    assert sh.rings == 2 and sh.same(np.repeat(top_a, bot_a.size), np.tile(bot_a, top_a.size)).all()
    tight = S.Sheets(V, F, h=1e-3)                           # a ring: only faces sharing a vertex
    assert tight.rings == 1


def test_no_cut_on_a_sphere_is_bit_identical():
    """A sphere has one sheet: nothing is cut and the extension and Laplacian are the plain ones."""
    V, F = icosphere(4)
    ls, _ = mesh_to_levelset(Surface(V, F, {"u": sphere_field(V)}), ["u"], GridSpec(resolution=32, band=5))
    sh = S.Sheets(V, F, ls.h)
    pos, axis = S.sheet_cuts(ls, sh)
    assert pos.size == 0
    cp = closest_points(ls)
    p1, e1 = cpm_problem(ls, Flow("heat"), cp=cp, sheets=sh)
    p0, e0 = cpm_problem(ls, Flow("heat"), cp=cp)
    u = ls.fields["u"]
    assert type(p1.extension) is TricubicExtension and np.array_equal(e1(u), e0(u))
    assert np.array_equal(p1.laplacian @ u, p0.laplacian @ u)


@pytest.mark.needs_kernels  # it also compares the compiled flow_rhs on the cut table with Problem.rhs
def test_cut_operators_on_two_slabs():
    """Two boxes 1.5 voxels apart. The cut operators: no Laplacian edge and no extension weight joins
    voxels of the two slabs; the patched rows still sum to one (constants are kept); the nonlinear
    kernel on the cut table equals the cut flat discretization; the read-back reads one sheet only."""
    from meshlevel.implicit.closest_point import flat_discretization
    from meshlevel.integrate import Problem

    surf = _slab_mesh(0.15)
    V, F = surf.vertices, surf.faces
    ls, _ = mesh_to_levelset(surf, [], GridSpec(voxel_size=0.1, band=5))
    sh = S.Sheets(V, F, ls.h)
    pos, axis = S.sheet_cuts(ls, sh)
    side = np.where(np.asarray(ls.closest_face) < len(F) // 2, 0, 1)  # box A or box B
    assert pos.size > 0
    cp = closest_points(ls, V, F)
    prob, ext = cpm_problem(ls, Flow("heat"), cp=cp, sheets=sh, strict_reach=False)
    E = prob.extension
    assert isinstance(E, S.SheetExtension) and E.patch_rows.size > 0
    M = E.tocsr().tocoo()
    big = np.abs(M.data) > 0
    assert np.all(side[M.row[big]] == side[M.col[big]])     # E never reads the other slab
    np.testing.assert_allclose(E @ np.ones(ls.n_band), 1.0, atol=1e-12)
    nb = prob.laplacian.neighbors
    b = np.repeat(np.arange(ls.n_band), 6)
    k = nb.ravel()
    assert np.all(side[b[k >= 0]] == side[k[k >= 0]])       # nor does L
    # the uncut operators do join them (the test would catch a no-op)
    L0 = Laplacian7.of(ls).neighbors.ravel()
    assert np.any(side[b[L0 >= 0]] != side[L0[L0 >= 0]])
    # nonlinear flows: the C kernel on the cut table = Problem.rhs on the cut flat discretization
    rng = np.random.default_rng(1)
    U = rng.standard_normal((ls.n_band, 1))
    fl = Flow("tv", epsilon=0.1)
    pn, _ = cpm_problem(ls, fl, cp=cp, sheets=sh, strict_reach=False)
    ref = Problem(S.cut_discretization(flat_discretization(ls), pos, axis), fl).rhs(U)
    got = pn.laplacian.flow_rhs(fl.kernel_code(), U)
    assert got is not None
    np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * np.abs(ref).max())
    # the read-back: the vertices (corners, far from the gap) and points on box A's top, next to box B
    W = S.vertex_interpolation_matrix(ls, V, F).tocoo()
    vside = np.repeat([0, 1], len(V) // 2)
    nz = np.abs(W.data) > 0
    assert np.all(vside[W.row[nz]] == side[W.col[nz]])
    c = V[F].mean(axis=1)
    top_a = np.flatnonzero((np.abs(c[:, 2] + 0.075) < 1e-9) & (np.arange(len(F)) < len(F) // 2))[0]
    xy = np.stack(np.meshgrid(np.linspace(-2, 2, 9), np.linspace(-2, 2, 9)), -1).reshape(-1, 2)
    P = np.column_stack([xy, np.full(len(xy), -0.075)])
    Ws = S.sheet_interpolation_matrix(ls, P, np.full(len(P), top_a), sh).tocoo()
    W0 = interpolation_matrix(ls, P).tocoo()
    assert np.all(side[Ws.col[np.abs(Ws.data) > 0]] == 0)
    assert np.any(side[W0.col[np.abs(W0.data) > 0]] == 1)   # the plain one reads box B
    np.testing.assert_allclose(Ws @ np.ones(ls.n_band), 1.0, atol=1e-12)


# --------------------------------------------------------------------------- must-show 2: the cortex


@pytest.mark.needs_kernels
@pytest.mark.parametrize("h", [0.56, 2.0, 5.0])
def test_within_rings_kernel_equals_sparse_growth(pial_lh, h):
    """The compiled breadth-first search (meshlevel/_graph.c within_rings) answers every pair as the
    sparse-product growth does, on fsaverage5 pial (a folded mesh) at 2, 4 and 10 rings: pairs a
    random walk of 1-11 steps apart, every seventh pair random, sorted and unsorted by source."""
    V, F = pial_lh.vertices, pial_lh.faces
    sh = S.Sheets(V, F, h)
    rng = np.random.default_rng(int(h * 10))
    f = rng.integers(0, len(F), 60000)
    A = sh.adjacency()
    g = f.copy()
    for _ in range(int(rng.integers(1, 12))):
        g = A.indices[A.indptr[g] + (rng.random(g.size) * np.diff(A.indptr)[g]).astype(np.int64)]
    g[::7] = rng.integers(0, len(F), g[::7].size)
    want = sh.within_rings_sparse(f, g)
    assert 0.05 < want.mean() < 0.99                      # both answers occur
    assert np.array_equal(sh.within_rings(f, g), want)
    order = np.argsort(f, kind="stable")
    assert np.array_equal(sh.within_rings(f[order], g[order]), want[order])


@pytest.mark.needs_kernels
@pytest.mark.parametrize("channels", [1, 3])
def test_patched_rows_kernel_equals_csr(channels):
    """SheetExtension's patched rows by the compiled rows_apply equal the CSR product bit for bit (the
    same sums in the same order), on the two slabs 0.3 apart at h 0.25."""
    surf = _slab_mesh(0.3)
    ls, _ = mesh_to_levelset(surf, [], GridSpec(voxel_size=0.25).with_band(5.0))
    sh = S.Sheets(surf.vertices, surf.faces, ls.h)
    cuts = S.sheet_cuts(ls, sh)
    E = S.SheetExtension(ls, closest_points(ls, surf.vertices, surf.faces), sh, S.interface_mask(ls, *cuts))
    assert E.patch_rows.size > 100
    U = np.random.default_rng(channels).random((ls.n_band, channels))
    out = np.zeros_like(U)
    E.apply_patch(U, out)
    want = np.zeros_like(U)
    want[E.patch_rows] = E.patch @ U
    assert np.array_equal(out, want)


@pytest.fixture(scope="module")
def pial_lh():
    nilearn = pytest.importorskip("nilearn")
    from meshlevel.io import read_field, read_surface

    d = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
    s = read_surface(os.path.join(d, "pial_left.gii.gz"))
    s.add_field("sulc", read_field(os.path.join(d, "sulc_left.gii.gz"), n_vertices=s.n_vertices))
    return s


def _edge_graph(V, F):
    import scipy.sparse as sp

    E = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    w = np.linalg.norm(V[E[:, 0]] - V[E[:, 1]], axis=1)
    G = sp.csr_matrix((w, (E[:, 0], E[:, 1])), shape=(len(V),) * 2)
    return G.maximum(G.T)


def test_pial_sulcal_banks_do_not_exchange_heat(pial_lh):
    from scipy.sparse.csgraph import dijkstra

    V, F = pial_lh.vertices, pial_lh.faces
    src = F[np.flatnonzero((F == BANK_A).any(axis=1))[0]]  # BANK_A and two neighbours: one triangle
    g = dijkstra(_edge_graph(V, F), indices=src, limit=80.0).min(axis=0)
    d3 = np.linalg.norm(V - V[BANK_A], axis=1)
    bank = (g > 30.0) & (d3 < 8.0)            # near in 3-D, > 30 mm away along the cortex
    gap = float(np.linalg.norm(V[BANK_B] - V[BANK_A]))
    assert bank[BANK_B] and 3.0 < gap < 3.5 and bank.sum() >= 5
    u = np.zeros(len(V))
    u[src] = 1.0
    s = Surface(V, F, {"u": u})
    imp, rep = smooth_surface_implicit(s, ["u"], Flow("heat"), TimeSpec(fwhm=6.0), GridSpec())
    exp, _ = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(fwhm=6.0))
    wi, we = imp.fields["u"], exp.fields["u"]
    leak_i = np.abs(wi[bank]).max() / wi.max()
    leak_e = np.abs(we[bank]).max() / we.max()
    sm = rep["smoothing"]
    print(f"\nmust-show 2: pial h = {sm['voxel_size']:.3g} mm, {sm['band_voxels']} band voxels, "
          f"{sm['stencil_edges_cut_between_sheets']} stencil edges cut between sheets ({sm['sheets']['rings']} rings); "
          f"source {src.tolist()}, {int(bank.sum())} opposite-bank vertices {gap:.2f} mm away in 3-D: "
          f"implicit {leak_i:.3g} of the peak (explicit {leak_e:.3g}); peaks {wi.max():.4g} / {we.max():.4g}")
    near = g < 20.0
    r = float(np.corrcoef(wi[near], we[near])[0, 1])
    print(f"  within 20 mm of the source along the cortex: implicit vs explicit r = {r:.4f}")
    assert leak_i <= 1e-8
    assert r > 0.98                                         # the heat did spread alike on both backends


def test_pial_chained_sulc_agrees_with_explicit(pial_lh):
    import time

    t = time.perf_counter()
    imp, rep = smooth_surface_implicit(pial_lh, ["sulc"], Flow("heat"), TimeSpec(fwhm=9.4), GridSpec())
    seconds = time.perf_counter() - t
    exp, _ = smooth_surface(pial_lh, ["sulc"], Flow("heat"), TimeSpec(fwhm=9.4))
    r = float(np.corrcoef(imp.fields["sulc"], exp.fields["sulc"])[0, 1])
    print(f"\nmust-show 2: chained sulc FWHM 9.4, implicit vs explicit r = {r:.6f} "
          f"({rep['smoothing']['stencil_edges_cut_between_sheets']} edges cut; {seconds:.1f} s on a shared machine)")
    assert r >= 0.9998


# --------------------------------------------------------------------------- must-show 3: the sphere


@pytest.fixture(scope="module")
def ico5():
    V, F = icosphere(5)
    return Surface(V, F, {"u": sphere_field(V)})


def test_sphere_chained_heat_and_flows_unchanged(ico5):
    V = ico5.vertices
    out, rep = smooth_surface_implicit(ico5, ["u"], Flow("heat"), TimeSpec(time=0.05), GridSpec())
    ref = sphere_exact(V, 0.05)
    err = float(np.linalg.norm(out.fields["u"] - ref) / np.linalg.norm(ref))
    assert rep["smoothing"]["stencil_edges_cut_between_sheets"] == 0
    rows = [f"heat {100 * err:.4f}% (≤ 0.1 %)"]
    # the uncut operators' agreement: Beltrami 0.073 %, TV 0.280 % (test_chain.test_implicit_agrees_with_explicit)
    for flow, before in ((Flow("beltrami", beta=0.1), 0.00073), (Flow("tv", epsilon=0.1), 0.00280)):
        imp, r2 = smooth_surface_implicit(ico5, ["u"], flow, TimeSpec(time=0.05), GridSpec())
        exp, _ = smooth_surface(ico5, ["u"], flow, TimeSpec(time=0.05))
        d = float(np.linalg.norm(exp.fields["u"] - imp.fields["u"]) / np.linalg.norm(exp.fields["u"]))
        rows.append(f"{flow.name} {100 * d:.3f}% (uncut operators {100 * before:.3f}%)")
        assert r2["smoothing"]["stencil_edges_cut_between_sheets"] == 0
        assert d <= before + 5e-6  # the printed figures are rounded to 1e-5
    print("\nmust-show 3: unit sphere, default grid: " + "; ".join(rows))
    assert err <= 0.001


# --------------------------------------------------------------------------- must-show 4: volume data


def _oblique_grid(h, n, seed=0):
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))  # an oblique acquisition
    A = np.eye(4)
    A[:3, :3] = Q * h
    A[:3, 3] = -A[:3, :3] @ np.full(3, (n - 1) / 2)
    ijk = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    return A, ijk @ A[:3, :3].T + A[:3, 3]


def test_volume_two_sheets_one_voxel_apart_keep_their_contrast(tmp_path):
    """Two slabs one voxel apart (gap = h) on an oblique grid, 1 on the lower slab's side, 0 on the upper's:
    smoothed along the surface the contrast between the banks stays ≥ 0.95; a 3-D Gaussian of the same σ
    gives ≈ 0.5. The voxels between the banks carry one copy per bank (SheetBand)."""
    nib = pytest.importorskip("nibabel")
    from scipy import ndimage

    from meshlevel.volume_smooth import smooth_nifti_along_surface

    h, n, t = 0.15, 56, 0.2
    gap = h
    surf = _slab_mesh(gap)
    A, X = _oblique_grid(h, n)
    data = np.where(X[:, 2] < 0, 1.0, 0.0).reshape(n, n, n)
    bold, out = tmp_path / "bold.nii.gz", tmp_path / "bold_s.nii.gz"
    nib.save(nib.Nifti1Image(data, A), str(bold))
    rep = smooth_nifti_along_surface(str(bold), str(out), surf, Flow("heat"), TimeSpec(time=t), GridSpec(band=3))
    res = np.asarray(nib.load(str(out)).dataobj, dtype=np.float64).reshape(-1)
    inner = (np.abs(X[:, 0]) < 2) & (np.abs(X[:, 1]) < 2)
    lo = inner & (X[:, 2] < -gap / 2) & (X[:, 2] > -gap / 2 - 0.3)
    hi = inner & (X[:, 2] > gap / 2) & (X[:, 2] < gap / 2 + 0.3)
    c_along = res[lo].mean() - res[hi].mean()
    g3 = ndimage.gaussian_filter(data, np.sqrt(2 * t) / h).reshape(-1)
    c_3d = g3[lo].mean() - g3[hi].mean()
    # the same scheme with one value per voxel and no cut (the band without sheets)
    from meshlevel.geometry.grid import grid_like
    from meshlevel.implicit.projection import projection_discretization
    from meshlevel.integrate import Problem, integrate

    ls, _ = mesh_to_levelset(surf, [], GridSpec(like=grid_like(nib.load(str(bold)).affine, (n, n, n)), band=3))
    u0 = data.reshape(-1)[ls.band_index]
    u1, _ = integrate(Problem(projection_discretization(ls), Flow("heat")), u0, TimeSpec(time=t))
    plain = data.reshape(-1).copy()
    plain[ls.band_index] = u1
    c_plain = plain[lo].mean() - plain[hi].mean()
    sh = rep["sheets"]
    print(f"\nmust-show 4: two slabs {gap / h:.0f} voxel apart (oblique grid, h = {h}), heat t = {t}: contrast "
          f"along the surface {c_along:.4f} (one value per voxel, uncut: {c_plain:.4f}), 3-D Gaussian "
          f"{c_3d:.4f}; {sh['copies']} voxels carry a second "
          f"copy ({100 * sh['copy_share']:.2f}% of the band), {sh['edges_cut_between_sheets']} edges cut; fold voxels "
          f"{rep['folds']['fold_voxels']}")
    assert sh["copies"] > 0 and rep["folds"]["fold_voxels"] > 0
    assert c_along >= 0.95 and c_along > c_plain
    assert c_3d < 0.7


def test_volume_leak_share_on_fsaverage5_white_at_2mm(fsaverage5):
    """fsaverage5 white in a 2 mm fMRI grid (band 3): the share of band voxels between two sheets, and the
    heat that crosses from a patch on one bank of a sulcus to band voxels > 30 mm away along the cortex,
    with one value per voxel and no cut (before) and on the SheetBand (after)."""
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree

    from meshlevel.geometry.grid import grid_like
    from meshlevel.implicit.band import band_normals
    from meshlevel.implicit.projection import projection_discretization
    from meshlevel.integrate import Problem, integrate
    from meshlevel.io import read_surface

    s = read_surface(os.path.join(fsaverage5, "white_left.gii.gz"))
    V, F = s.vertices, s.faces
    G = _edge_graph(V, F)
    # a patch on one bank: 10 mm around a vertex facing another 3–6 mm away in 3-D, > 40 mm along the mesh
    fn = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    vn = np.zeros_like(V)
    for k in range(3):
        np.add.at(vn, F[:, k], fn)
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    pairs = cKDTree(V).query_pairs(6.0, output_type="ndarray")
    d = np.linalg.norm(V[pairs[:, 0]] - V[pairs[:, 1]], axis=1)
    facing = ((np.einsum("ij,ij->i", vn[pairs[:, 0]], vn[pairs[:, 1]]) < -0.8) & (d > 3.0)
              & (np.einsum("ij,ij->i", vn[pairs[:, 0]], V[pairs[:, 1]] - V[pairs[:, 0]]) > 0))  # across a sulcus
    cand = pairs[facing]
    cand = cand[:: max(1, len(cand) // 100)]
    geo = dijkstra(G, indices=cand[:, 0], limit=60.0)[np.arange(len(cand)), cand[:, 1]]
    v0 = int(cand[np.argmax(geo), 0])
    assert geo.max() > 40.0
    g0 = dijkstra(G, indices=v0, limit=80.0)
    patch_f = (g0[F] < 10.0).all(axis=1)
    far_f = (g0[F] > 30.0).all(axis=1)
    lo, hi = V.min(axis=0) - 8.0, V.max(axis=0) + 8.0
    h = 2.0
    shape = tuple(int(x) for x in np.ceil((hi - lo) / h) + 1)
    A = np.eye(4)
    A[:3, :3] *= h
    A[:3, 3] = lo
    ls, _ = mesh_to_levelset(s, [], GridSpec(like=grid_like(A, shape), band=3))
    folds = count_folds(ls, V, F)
    face = np.asarray(ls.closest_face)
    u0 = patch_f[face].astype(np.float64)
    t = (6.0 / (2 * np.sqrt(2 * np.log(2)))) ** 2 / 2          # FWHM 6 mm
    before, _ = integrate(Problem(projection_discretization(ls), Flow("heat")), u0, TimeSpec(time=t))
    band = S.SheetBand(ls, S.Sheets(V, F, ls.h, radius=S.NEIGHBOUR_RADIUS), band_normals(ls))
    # data on the surface (1 on the nodes of the patch's sheet, primaries and copies alike), so that what
    # reaches far nodes crossed through the operator (volume data spread to both copies would start there)
    U, _ = integrate(Problem(band.discretization(ls.affine), Flow("heat")),
                     patch_f[band.node_faces()].astype(np.float64), TimeSpec(time=t))
    far_nodes = far_f[band.node_faces()]
    cross_before = np.abs(before[far_f[face]]).sum() / np.abs(before).sum()
    cross_after = np.abs(U[far_nodes]).sum() / np.abs(U).sum()
    # stencil edges of the scheme joining two sheets: uncut (the 6-neighbour pairs of sheet_cuts), and on SheetBand
    nb = band.forward_nodes()
    nf = band.node_faces()
    i, a = np.nonzero(nb >= 0)
    joined_after = int((~band.sheets.same(nf[i], nf[nb[i, a]])).sum())
    print(f"\nmust-show 4: fsaverage5 white, 2 mm grid {'×'.join(map(str, ls.shape))}, band 3, {ls.n_band} band "
          f"voxels: fold voxels {folds['fold_voxels']} ({100 * folds['fold_fraction']:.1f}% of the band), voxels "
          f"with a neighbour on another sheet {band.copy_pos.size} ({100 * band.copy_pos.size / ls.n_band:.1f}%); "
          f"stencil edges joining two sheets before {band.cuts[0].size}, after {joined_after}; heat (FWHM 6 mm) from a "
          f"10 mm patch reaching voxels > 30 mm away along the cortex: before {100 * cross_before:.3g}% of it, "
          f"after {100 * cross_after:.3g}%")
    assert folds["fold_fraction"] > 0.05 and band.cuts[0].size > 0
    assert joined_after == 0
    # what still arrives went along the mesh in hops of up to 2 rings (≈ 6 mm on this mesh; rings are as
    # coarse as its edges): measured 2.2e-7 against 0.17
    assert cross_before > 0.05 and cross_after < 1e-5


def test_projection_scheme_on_a_levelset_keeps_the_slabs_apart():
    """smooth_levelset(scheme="projection") given the mesh: 1 on box A's voxels, 0 on box B's, 1.5 voxels
    apart; box B's voxels off the interface stay exactly 0 (its copies start from B's own values), where
    the uncut scheme (no mesh) carries data across."""
    from meshlevel.geometry.levelset import LevelSet
    from meshlevel.smooth_levelset import smooth_levelset

    surf = _slab_mesh(0.15)
    V, F = surf.vertices, surf.faces
    ls, _ = mesh_to_levelset(surf, [], GridSpec(voxel_size=0.1, band=5))
    side = np.asarray(ls.closest_face) >= len(F) // 2
    ls = LevelSet(ls.psi, ls.affine, ls.band, ls.band_index, {"u": np.where(side, 0.0, 1.0)}, {},
                  ls.closest_face, ls.closest_bary)
    cut, rep = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(time=0.02), scheme="projection", vertices=V, faces=F)
    plain, _ = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(time=0.02), scheme="projection")
    band = S.SheetBand(ls, S.Sheets(V, F, ls.h, radius=S.NEIGHBOUR_RADIUS), np.zeros((ls.n_band, 3)))
    off = side.copy()
    off[band.copy_pos] = False
    b_cut, b_plain = np.abs(cut.fields["u"][off]).max(), np.abs(plain.fields["u"][off]).max()
    print(f"\nprojection scheme, two slabs 1.5 voxels apart: box B off the interface gets {b_cut:.3g} "
          f"({rep['stencil_edges_cut_between_sheets']} edges cut), uncut {b_plain:.3g}")
    assert b_cut == 0.0 and b_plain > 1e-3


@pytest.mark.needs_kernels
def test_rows_touching_kernel_equals_numpy(monkeypatch):
    """Rows whose tricubic stencil holds a flagged voxel: the compiled runs_touch and the numpy runs
    give the same rows (two slabs 0.3 apart, h 0.25, the interface voxels of the cut edges)."""
    surf = _slab_mesh(0.3)
    ls, _ = mesh_to_levelset(surf, [], GridSpec(voxel_size=0.25).with_band(5.0))
    sh = S.Sheets(surf.vertices, surf.faces, ls.h)
    inter = S.interface_mask(ls, *S.sheet_cuts(ls, sh))
    E = TricubicExtension(ls, closest_points(ls, surf.vertices, surf.faces))
    got = S.rows_touching(E.starts, inter)
    monkeypatch.setattr(S, "_stencil", None)
    want = S.rows_touching(E.starts, inter)
    assert 0 < want.sum() < want.size
    assert np.array_equal(got, want)
