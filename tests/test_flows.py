"""Flows: kernels, limits (β → 0), coupled metric identities, flat-grid FD equivalence, edges."""

import numpy as np
import pytest
from helpers import random_sphere

from meshlevel.explicit.discretization import mesh_discretization
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import grid, icosphere
from meshlevel.integrate import Problem, integrate
from meshlevel.options import TimeSpec

FLOWS = [Flow("heat"), Flow("tv", epsilon=0.1), Flow("perona-malik", kappa=0.5),
         Flow("perona-malik", kappa=0.5, pm_kind="rational"), Flow("beltrami", beta=3.0)]


@pytest.mark.parametrize("flow", FLOWS, ids=lambda f: f.name + f.pm_kind)
@pytest.mark.parametrize("channels", [1, 3])
def test_constants_are_in_the_kernel(flow, channels):
    V, F = random_sphere(1)
    d = mesh_discretization(V, F)
    U = np.tile(np.linspace(-1, 2, channels), (len(V), 1))
    r = Problem(d, flow).rhs(U)
    assert np.abs(r).max() < 1e-12
    for scheme in ("explicit", "semi-implicit"):
        out, _ = integrate(Problem(d, flow), U, TimeSpec(time=0.01, integrator=scheme))
        assert np.abs(out - U).max() < 1e-10


def test_beltrami_small_beta_is_heat():
    V, F = icosphere(3)
    d = mesh_discretization(V, F)
    u0 = V[:, 2] + V[:, 0] * V[:, 1]
    h, _ = integrate(Problem(d, Flow("heat")), u0, TimeSpec(time=0.05, integrator="explicit"))
    b, _ = integrate(Problem(d, Flow("beltrami", beta=1e-4)), u0, TimeSpec(time=0.05, integrator="explicit"))
    assert np.abs(b - h).max() < 1e-6


def test_coupled_beltrami_identical_channels_is_scalar_with_scaled_beta():
    # U^a = u for all C channels: G = I + C β² ∇u∇uᵀ, i.e. scalar Beltrami with β√C
    V, F = random_sphere(2)
    d = mesh_discretization(V, F)
    u = np.sin(3 * V[:, 0]) + V[:, 1] ** 2
    beta = 2.0
    U = np.stack([u, u, u], axis=1)
    coupled = Problem(d, Flow("beltrami", beta=beta)).rhs(U)
    scalar = Problem(d, Flow("beltrami", beta=beta * np.sqrt(3))).rhs(u[:, None])
    assert np.abs(coupled - scalar).max() < 1e-10 * np.abs(scalar).max()


def test_coupled_metric_determinant_formula():
    # √det G = √(1 + β² Σ|∇U^a|² + β⁴ Σ_{a<b} |∇U^a × ∇U^b|²) (DESIGN.md)
    rng = np.random.default_rng(0)
    J = rng.standard_normal((50, 3, 2))
    J[:, 2, :] = 0  # tangent to the xy-plane
    beta = 1.7
    _, det = Flow("beltrami", beta=beta).coefficients(J)
    cross = np.cross(J[:, :, 0], J[:, :, 1])
    ref = 1 + beta**2 * (J**2).sum(axis=(1, 2)) + beta**4 * (cross**2).sum(axis=1)
    assert np.allclose(det, ref, rtol=1e-12)


@pytest.mark.parametrize("flow", [Flow("beltrami", beta=2.0), Flow("tv", epsilon=0.2), Flow("perona-malik", kappa=1.0)],
                         ids=lambda f: f.name)
def test_semi_implicit_converges_to_explicit(flow):
    V, F = icosphere(3)
    d = mesh_discretization(V, F)
    U = np.stack([V[:, 2], V[:, 0] ** 2], axis=1)
    ref, _ = integrate(Problem(d, flow), U, TimeSpec(time=0.02, integrator="explicit"))
    e = []
    for steps in (8, 16):
        u, _ = integrate(Problem(d, flow), U, TimeSpec(time=0.02, steps=steps, integrator="semi-implicit"))
        e.append(np.abs(u - ref).max())
    assert e[1] < 0.45 * e[0] or e[1] < 1e-6  # second order: ≈ 4× per halving


def _fd_explicit_rhs_biased(u, beta=None, eps=None):
    """Planar finite differences on the grid, written on the 2-D array (no mesh).

    The biased meshing cuts each pixel square (i, j) along its a–c diagonal into
    T1 = (i,j),(i+1,j),(i+1,j+1) and T2 = (i,j),(i+1,j+1),(i,j+1); on each the
    gradient is a pair of one-sided differences. The flow is the gradient flow
    of Σ_T |T| F(|g_T|²) divided by the nodal area, so its divergence is the
    adjoint of those differences.
    """
    ny, nx = u.shape
    g1x = u[:-1, 1:] - u[:-1, :-1]
    g1y = u[1:, 1:] - u[:-1, 1:]
    g2x = u[1:, 1:] - u[1:, :-1]
    g2y = u[1:, :-1] - u[:-1, :-1]
    s1, s2 = g1x**2 + g1y**2, g2x**2 + g2y**2
    if beta is not None:
        p1, p2 = 1 / np.sqrt(1 + beta**2 * s1), 1 / np.sqrt(1 + beta**2 * s2)
    else:
        p1, p2 = 1 / np.sqrt(eps**2 + s1), 1 / np.sqrt(eps**2 + s2)
    f1x, f1y, f2x, f2y = p1 * g1x, p1 * g1y, p2 * g2x, p2 * g2y
    div = np.zeros_like(u)  # ∂E/∂u; the triangles have area 1/2
    div[:-1, 1:] += 0.5 * f1x
    div[:-1, :-1] -= 0.5 * f1x
    div[1:, 1:] += 0.5 * f1y
    div[:-1, 1:] -= 0.5 * f1y
    div[1:, 1:] += 0.5 * f2x
    div[1:, :-1] -= 0.5 * f2x
    div[1:, :-1] += 0.5 * f2y
    div[:-1, :-1] -= 0.5 * f2y
    count = np.zeros_like(u)  # triangles per node: nodal (barycentric) area = count/6
    for sl in ((slice(None, -1), slice(None, -1)), (slice(None, -1), slice(1, None)), (slice(1, None), slice(1, None))):
        count[sl] += 1
    for sl in ((slice(None, -1), slice(None, -1)), (slice(1, None), slice(1, None)), (slice(1, None), slice(None, -1))):
        count[sl] += 1
    out = -div / (count / 6.0)
    if beta is not None:
        g = np.zeros_like(u)
        lo, hi = slice(None, -1), slice(1, None)
        for arr, sls in ((1 + beta**2 * s1, ((lo, lo), (lo, hi), (hi, hi))),
                         (1 + beta**2 * s2, ((lo, lo), (hi, hi), (hi, lo)))):
            for sl in sls:
                g[sl] += arr
        out = out / np.sqrt(g / count)
    return out


@pytest.mark.parametrize("kw", [{"beta": 3.0}, {"eps": 0.3}], ids=["beltrami", "tv"])
def test_flat_grid_equals_planar_finite_differences(kw):
    n = 17
    V, F = grid(n, n, spacing=1.0, triangulation="biased")
    rng = np.random.default_rng(3)
    u = (V[:, 0] > 7.5).astype(float) + 0.2 * rng.standard_normal(len(V))
    d = mesh_discretization(V, F, mass="barycentric")
    flow = Flow("beltrami", beta=kw["beta"]) if "beta" in kw else Flow("tv", epsilon=kw["eps"])
    mesh_rhs = Problem(d, flow).rhs(u[:, None])[:, 0].reshape(n, n)
    fd = _fd_explicit_rhs_biased(u.reshape(n, n), **kw)
    assert np.abs(mesh_rhs - fd).max() < 1e-12 * np.abs(fd).max()


def test_step_edge_survives_beltrami_better_than_heat():
    from meshlevel.geometry.surface import Surface
    from meshlevel.smooth import smooth_surface

    n = 48
    V, F = grid(n, n, spacing=1.0 / (n - 1), triangulation="symmetric")
    x = V[:, 0]
    clean = (x > 0.5).astype(float)
    rng = np.random.default_rng(0)
    noisy = clean + 0.1 * rng.standard_normal(len(V))
    flat = np.flatnonzero((np.abs(x - 0.5) > 0.15) & (x < 0.5))
    target = 0.3 * noisy[flat].std()  # equal noise reduction: std on a flat part to 30 %
    s = Surface(V, F, {"u": noisy})
    res = {}
    for name, flow in (("heat", Flow("heat")), ("beltrami", Flow("beltrami", beta=10.0))):
        out, rep = smooth_surface(s, ["u"], flow, TimeSpec(until_std=target, region=flat))
        u = out.fields["u"]
        near_l = (x > 0.5 - 0.03) & (x < 0.5)  # the column next to the edge
        near_r = (x > 0.5) & (x < 0.5 + 0.03)
        res[name] = u[near_r].mean() - u[near_l].mean()
    # measured: heat keeps 0.37 of the unit step next to the edge, Beltrami β=10 0.99
    assert res["beltrami"] > 0.9
    assert res["heat"] < 0.5


@pytest.mark.parametrize("C", [2, 3, 4])
def test_small_det_inv_matches_lapack(C):
    from meshlevel.flows import _det_inv

    rng = np.random.default_rng(C)
    A = rng.standard_normal((40, C, C))
    K = np.eye(C) + np.einsum("qab,qcb->qac", A, A)
    det, inv = _det_inv(np.moveaxis(K, 0, 2))
    assert np.allclose(det, np.linalg.det(K), rtol=1e-12)
    assert np.allclose(np.moveaxis(inv, 2, 0), np.linalg.inv(K), rtol=1e-10, atol=1e-12)


def test_colour_modes():
    from meshlevel.geometry.surface import Surface
    from meshlevel.smooth import smooth_surface

    V, F = icosphere(3)
    rng = np.random.default_rng(5)
    chroma = np.array([0.6, 0.3, 0.1]) / np.linalg.norm([0.6, 0.3, 0.1])
    bright = 0.5 + 0.3 * V[:, 2] + 0.05 * rng.standard_normal(len(V))
    rgb = np.clip(bright[:, None] * chroma[None, :], 0, 1)
    s = Surface(V, F, {"rgb": rgb}, {"rgb": "rgb"})
    out, _ = smooth_surface(s, ["rgb"], Flow("beltrami", beta=2.0), TimeSpec(time=0.01), color_mode="chromaticity")
    R = out.fields["rgb"]
    # one chromaticity everywhere: only the brightness may change
    assert np.abs(R / np.linalg.norm(R, axis=1)[:, None] - chroma).max() < 1e-9
    assert R.min() >= 0 and R.max() <= 1
    assert np.linalg.norm(R, axis=1).std() < bright.std()
    # uncoupled Beltrami = each channel its own scalar flow
    U = np.stack([V[:, 0], V[:, 1] ** 2, np.sin(3 * V[:, 2])], axis=1)
    s2 = Surface(V, F, {"w": U}, {"w": "vector"})
    out2, _ = smooth_surface(s2, ["w"], Flow("beltrami", beta=2.0, coupled=False), TimeSpec(time=0.01))
    for c in range(3):
        one, _ = smooth_surface(Surface(V, F, {"c": U[:, c].copy()}), ["c"], Flow("beltrami", beta=2.0),
                                TimeSpec(time=0.01))
        assert np.abs(out2.fields["w"][:, c] - one.fields["c"]).max() < 1e-12
