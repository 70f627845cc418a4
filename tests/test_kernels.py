"""Compiled D and Dᵀ W (meshlevel/_gradient.c) against the CSR products they replace."""

import types

import numpy as np
import pytest
from test_implicit import sphere_levelset

import meshlevel.discretization as DM
from meshlevel.explicit.discretization import mesh_discretization
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.implicit.projection import projection_discretization
from meshlevel.integrate import Problem


def _spy(m, name: str) -> list:
    """Replace the kernel module by a copy whose ``name`` records its calls (inside ``m``, a monkeypatch)."""
    real = DM._gradient
    spy = types.ModuleType("spy")
    for attr in dir(real):
        if not attr.startswith("__"):
            setattr(spy, attr, getattr(real, attr))
    calls: list = []

    def wrapped(*args):
        calls.append(name)
        return getattr(real, name)(*args)

    setattr(spy, name, wrapped)
    m.setattr(DM, "_gradient", spy)
    return calls


def _both(disc, U, monkeypatch):
    J = disc.gradient(U)
    div = disc.divergence(J)
    with monkeypatch.context() as m:
        m.setattr(DM, "_gradient", None)
        J_ref = disc.gradient(U)
        div_ref = disc.divergence(J_ref)
    return J, J_ref, div, div_ref


@pytest.mark.needs_kernels
@pytest.mark.parametrize("channels", [1, 3])
def test_kernels_equal_csr_on_mesh_and_band(channels, monkeypatch):
    rng = np.random.default_rng(3)
    V, F = icosphere(3)
    discs = [mesh_discretization(V, F), projection_discretization(sphere_levelset(24))]
    for disc in discs:
        U = rng.standard_normal((disc.n_nodes, channels))
        J, J_ref, div, div_ref = _both(disc, U, monkeypatch)
        assert J.shape == J_ref.shape and div.shape == div_ref.shape
        assert np.abs(J - J_ref).max() <= 1e-13 * np.abs(J_ref).max()
        assert np.abs(div - div_ref).max() <= 1e-12 * np.abs(div_ref).max()
        # Dᵀ W D annihilates constants: the divergence of the gradient of a constant is zero
        c = disc.divergence(disc.gradient(np.ones((disc.n_nodes, 1))))
        assert np.abs(c).max() < 1e-10 * np.abs(div_ref).max()


@pytest.mark.needs_kernels
@pytest.mark.parametrize("flow", [Flow("tv", epsilon=0.05), Flow("perona-malik", kappa=0.7),
                                  Flow("perona-malik", kappa=0.7, pm_kind="rational"), Flow("beltrami", beta=0.3)])
def test_fused_flow_rhs_equals_numpy_composition(flow, monkeypatch):
    """The one-pass scalar rhs against gradient → Flow.flux → divergence → mass → prefactor in numpy
    (meshes: prefactor through the face average; band: at the voxels)."""
    rng = np.random.default_rng(11)
    V, F = icosphere(3)
    for disc in (mesh_discretization(V, F), projection_discretization(sphere_levelset(24))):
        P = Problem(disc, flow)
        U = rng.standard_normal((disc.n_nodes, 1))
        with monkeypatch.context() as m:
            calls = _spy(m, "flow_rhs")
            got = P.rhs(U)
        assert calls == ["flow_rhs"]  # the kernel ran, once
        with monkeypatch.context() as m:
            m.setattr(DM, "_gradient", None)
            ref = Problem(disc, flow).rhs(U)
        assert got.shape == ref.shape == (disc.n_nodes, 1)
        assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()
        # a second call reuses the scratch buffers and gives the same numbers
        assert np.array_equal(P.rhs(U), got)


@pytest.mark.needs_kernels
def test_gershgorin_kernel_equals_numpy_bound(monkeypatch):
    """The compiled Gershgorin row sums give the numpy bound (from the local stiffnesses) to rounding,
    and the bound is above the true largest eigenvalue of M⁻¹K."""
    import scipy.sparse.linalg as spla

    V, F = icosphere(3)
    for make in (lambda: mesh_discretization(V, F), lambda: projection_discretization(sphere_levelset(24))):
        disc = make()
        with monkeypatch.context() as m:
            calls = _spy(m, "gershgorin_rows")
            got = disc.lambda_max_bound()
        assert calls == ["gershgorin_rows"] and "local_stiffness" not in vars(disc)  # no local stiffnesses built
        with monkeypatch.context() as m:
            m.setattr(DM, "_gradient", None)
            ref = make().lambda_max_bound()
        assert got == pytest.approx(ref, rel=1e-12)
        K = disc.stiffness()
        s = 1.0 / np.sqrt(disc.mass)
        lam = spla.eigsh(K.multiply(s[:, None]).multiply(s[None, :]).tocsr(), k=1, which="LA")[0][0]
        assert lam <= got * (1 + 1e-12)


@pytest.mark.needs_kernels
def test_union_find_components_equal_scipy(monkeypatch):
    import meshlevel.geometry.topology as diag

    rng = np.random.default_rng(5)
    V, F = icosphere(2)
    # three copies (one shifted by an unused vertex range), plus stray vertices no face uses
    faces = np.concatenate([F, F + V.shape[0] + 7, F + 2 * V.shape[0] + 20])
    n = 3 * V.shape[0] + 30
    faces = faces[rng.permutation(len(faces))]
    got = diag.connected_components(faces, n)
    with monkeypatch.context() as m:
        m.setattr(diag, "_graph", None)
        ref = diag.connected_components(faces, n)
    assert got[0] == ref[0] == 3
    assert np.array_equal(got[1], ref[1])
    rows, cols = rng.integers(0, 500, 300), rng.integers(0, 500, 300)
    c1, l1 = diag.graph_components(500, rows, cols)
    with monkeypatch.context() as m:
        m.setattr(diag, "_graph", None)
        c2, l2 = diag.graph_components(500, rows, cols)
    assert c1 == c2
    # the same partition (labels may be numbered differently)
    assert len(set(zip(l1.tolist(), l2.tolist()))) == c1


@pytest.mark.needs_kernels
def test_region_sign_fill_equals_ndimage(monkeypatch):
    """Compiled fill of the regions the band separates against the scipy.ndimage.label path: a shell
    band (inside, outside, and a pocket of outside voxels enclosed in the band) and random bands."""
    import meshlevel.convert.pipeline as PL
    from meshlevel.geometry.grid import Grid

    rng = np.random.default_rng(2)
    n = 24
    x = np.arange(n) - (n - 1) / 2
    r = np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + x[None, None, :] ** 2)
    cases = [np.abs(r - 7) <= 1.5, (np.abs(r - 7) <= 1.5) | (np.abs(r - 3) <= 1.0), rng.random((n, n, n)) < 0.4]
    for inband in cases:
        band_index = np.flatnonzero(inband.ravel())
        band_sign = np.where(r.ravel()[band_index] < 7, -1, 1).astype(np.int8)
        band_sign[rng.random(band_sign.size) < 0.05] *= -1  # some dissent: votes, not unanimity
        grid = Grid(shape=(n, n, n), affine=np.eye(4))
        got = PL._fill_signs(grid, band_index, band_sign)
        with monkeypatch.context() as m:
            m.setattr(PL, "_graph", None)
            ref = PL._fill_signs(grid, band_index, band_sign)
        assert got.dtype == ref.dtype and np.array_equal(got, ref)
        assert set(np.unique(got)) <= {-1, 1}
        psi = PL._fill_signs(grid, band_index, band_sign, value=0.25)   # the clamped ψ, in one pass
        assert psi.dtype == np.float64 and np.array_equal(psi, 0.25 * ref)
    # a box that is not a cube, runs of every length along z, many small regions
    shape = (7, 11, 29)
    inband = rng.random(shape) < 0.3
    band_index = np.flatnonzero(inband.ravel())
    band_sign = np.where(rng.random(band_index.size) < 0.5, -1, 1).astype(np.int8)
    grid = Grid(shape=shape, affine=np.eye(4))
    got = PL._fill_signs(grid, band_index, band_sign)
    with monkeypatch.context() as m:
        m.setattr(PL, "_graph", None)
        ref = PL._fill_signs(grid, band_index, band_sign)
    assert np.array_equal(got, ref) and (ref[~inband] == -1).any() and (ref[~inband] == 1).any()


@pytest.mark.needs_kernels
@pytest.mark.parametrize("channels", [0, 1, 3])
def test_coo_operator_products_equal_bincount(channels, monkeypatch):
    """The compiled CSR product of the numpy-only stiffness against its np.bincount form, for the
    assembled (sorted rows) and the per-edge cotangent (unsorted rows) operators."""
    rng = np.random.default_rng(4)
    V, F = icosphere(3)
    mesh = mesh_discretization(V, F)
    band = projection_discretization(sphere_levelset(16))
    assert mesh.heat is not None and band.heat is None  # the mesh's cotangent operator, the band's assembly
    for disc in (mesh, band):
        K = disc.stiffness_operator()
        x = rng.standard_normal(disc.n_nodes if channels == 0 else (disc.n_nodes, channels))
        got = K @ x
        with monkeypatch.context() as m:
            m.setattr(DM, "_gradient", None)
            ref = K @ x
        assert got.shape == ref.shape
        assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.needs_kernels
def test_compiled_topology_equals_numpy(monkeypatch):
    """Components and Euler characteristic by the compiled counting (meshlevel/_graph.c mesh_topology)
    against the sort-based numpy count: a sphere, a torus, a disk with a hole's worth of faces removed,
    two components with stray vertices, a non-manifold fan and an empty mesh."""
    import meshlevel.geometry.topology as D
    from meshlevel.geometry.shapes import torus

    v1, f1 = icosphere(3)
    v2, f2 = torus(1.0, 0.3, 24, 12)
    cut = f1[np.linalg.norm(v1[f1].mean(axis=1) - v1[0], axis=1) > 0.5]          # a sphere with a hole
    two = np.concatenate([f1, f2 + len(v1) + 5])                                  # 5 unused vertices between
    fan = np.array([[0, 1, 2], [0, 2, 3], [0, 1, 3], [0, 1, 4], [5, 6, 7]])       # an edge with 3 faces
    cases = [(len(v1), f1), (len(v2), f2), (len(v1), cut), (len(v1) + 5 + len(v2), two), (9, fan),
             (4, np.zeros((0, 3), dtype=np.int64))]
    expected = [(1, 2), (1, 0), (1, 1), (2, 2), (2, None), (0, 0)]
    for (n, f), (comp, chi) in zip(cases, expected):
        got = D.topology(np.zeros((n, 3)), f)
        with monkeypatch.context() as m:
            m.setattr(D, "_graph", None)
            ref = D.topology(np.zeros((n, 3)), f)
        assert got == ref
        assert got["components"] == comp and (chi is None or got["euler_characteristic"] == chi)


@pytest.mark.needs_kernels
def test_compiled_edge_groups_equal_numpy(monkeypatch):
    """Unique edges and half-edge grouping by the compiled counting sort against the argsort of edge
    keys: the same edges in the same order, the same edge per half-edge, groups holding the same
    half-edges; and mesh_report unchanged, on closed, open, non-manifold and duplicated meshes."""
    import meshlevel.geometry.edges as E
    import meshlevel.geometry.quality as D
    import meshlevel.geometry.topology as T
    from meshlevel.geometry.shapes import torus

    v1, f1 = icosphere(3)
    v2, f2 = torus(1.0, 0.3, 24, 12)
    rng = np.random.default_rng(3)
    cases = [(len(v1), f1), (len(v2), f2), (len(v1), f1[rng.random(len(f1)) < 0.7]),
             (len(v1), np.concatenate([f1, f1[:7], f1[:3, ::-1]])),
             (9, np.array([[0, 1, 2], [0, 2, 3], [0, 1, 3], [0, 1, 4]]))]
    for n, f in cases:
        verts = rng.random((n, 3))
        e, he, order = E.edge_groups(f, n)
        with monkeypatch.context() as m:
            m.setattr(E, "_graph", None)
            m.setattr(T, "_graph", None)
            e_ref, he_ref, order_ref = E.edge_groups(f, n)
            rep_ref = D.mesh_report(verts, f)
        assert np.array_equal(e, e_ref) and np.array_equal(he, he_ref)
        assert np.array_equal(np.sort(order), np.arange(3 * len(f)))     # a permutation of the half-edges
        assert np.array_equal(he[order], he_ref[order_ref])              # grouped by edge, in edge order
        assert D.mesh_report(verts, f) == rep_ref


@pytest.mark.skipif(DM._gradient is None, reason="C kernels not built")
def test_conductance_kinds_come_from_the_kernel():
    """The kinds are numbered once (meshlevel/_conductance.h), exported by the kernel module, and
    Flow.kernel_code hands the kernels exactly those numbers."""
    import meshlevel.flows as FM

    kinds = FM.CONDUCTANCE_KINDS
    assert kinds == {"tv": DM._gradient.CONDUCTANCE_TV, "perona-malik/exp": DM._gradient.CONDUCTANCE_PM_EXP,
                     "perona-malik/rational": DM._gradient.CONDUCTANCE_PM_RATIONAL,
                     "beltrami": DM._gradient.CONDUCTANCE_BELTRAMI}
    assert len(set(kinds.values())) == 4
    got = {f.name + "/" + f.pm_kind: f.kernel_code()[0] for f in
           (Flow("tv"), Flow("perona-malik"), Flow("perona-malik", pm_kind="rational"), Flow("beltrami", beta=0.5))}
    assert got == {"tv/exp": kinds["tv"], "perona-malik/exp": kinds["perona-malik/exp"],
                   "perona-malik/rational": kinds["perona-malik/rational"], "beltrami/exp": kinds["beltrami"]}
    assert Flow("heat").kernel_code() is None and Flow("beltrami", beta=0.0).kernel_code() is None
    assert FM._gradient is DM._gradient  # one compiled module, loaded once


@pytest.mark.needs_kernels
@pytest.mark.parametrize("operator", ["cotan", "intrinsic-delaunay"])
@pytest.mark.parametrize("channels", [1, 5])
def test_fused_chebyshev_term_equals_the_numpy_series(operator, channels, monkeypatch):
    # heat by the Chebyshev series on a non-Delaunay sphere, with the compiled term (K/m for the cotangent
    # operator, −A for the intrinsic-Delaunay one) and with numpy's expressions: the same numbers
    import meshlevel.integrate as I
    from meshlevel.geometry.surface import Surface
    from meshlevel.options import TimeSpec
    from meshlevel.smooth import smooth_surface

    V, F = icosphere(3)
    V = V * [2.0, 1.0, 0.5] + np.random.default_rng(0).normal(0, 0.02, V.shape)
    u = np.random.default_rng(1).normal(size=(len(V), channels))
    s = Surface(V, F, {"u": u[:, 0] if channels == 1 else u})
    calls = []
    kernel = I._gradient
    monkeypatch.setattr(I, "_gradient", types.SimpleNamespace(
        csr_chebyshev_step=lambda *a: calls.append(1) or kernel.csr_chebyshev_step(*a)))
    fused, rep = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.05), operator=operator)
    info = rep["fields"]["u"]["integrator"]
    assert info["integrator"] == "chebyshev" and len(calls) == info["chebyshev_terms"] - 1
    monkeypatch.setattr(I, "_gradient", None)
    plain, _ = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.05), operator=operator)
    a, b = fused.fields["u"], plain.fields["u"]
    assert np.abs(a - b).max() <= 1e-13 * np.abs(b).max()
    assert np.abs(a - s.fields["u"]).max() > 0.1  # smoothed


@pytest.mark.needs_kernels
@pytest.mark.parametrize("given", [None, "ACTIVE"])
def test_openmp_threads_wait_passively_unless_told_otherwise(given):
    """Loading a kernel makes the OpenMP runtime's waiting threads sleep (OMP_WAIT_POLICY=PASSIVE) before the
    runtime is loaded, and leaves a policy the environment already gives alone."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    if given is not None:
        env["OMP_WAIT_POLICY"] = given
    code = ("import os, numpy\nbefore = any('libgomp' in l for l in open('/proc/self/maps'))\n"
            "import meshlevel.integrate as I\nassert I._gradient is not None\n"
            "print(before, any('libgomp' in l for l in open('/proc/self/maps')), os.environ['OMP_WAIT_POLICY'])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "True", given or "PASSIVE"]
