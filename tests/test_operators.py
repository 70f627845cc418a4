"""D, M and the stiffness against closed formulas; the parametric operator against exact Laplacians."""

import numpy as np
import pytest
from helpers import random_mesh, random_sphere

from meshlevel.explicit.cotmatrix import cotmatrix
from meshlevel.explicit.discretization import mesh_discretization
from meshlevel.explicit.gradient import grad
from meshlevel.explicit.massmatrix import massmatrix
from meshlevel.explicit.parametric import parametric_laplacian
from meshlevel.geometry.shapes import grid, icosphere


def _cot_by_hand(V, F):
    """Reference stiffness from angles (arccos), an independent route to the cotangents."""
    n = len(V)
    L = np.zeros((n, n))
    for f in F:  # small meshes only
        for k in range(3):
            i, j, o = f[(k + 1) % 3], f[(k + 2) % 3], f[k]
            a, b = V[i] - V[o], V[j] - V[o]
            ang = np.arccos(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b))
            w = 0.5 / np.tan(ang)
            L[i, j] -= w
            L[j, i] -= w
            L[i, i] += w
            L[j, j] += w
    return L


@pytest.mark.parametrize("mesh", [random_mesh(0), random_mesh(1, 9), random_sphere(2)])
def test_stiffness_is_cotangent_formula(mesh):
    V, F = mesh
    D = grad(V, F)
    A = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    K = (D.T @ (np.repeat(A, 3)[:, None] * D.toarray()))
    Lref = _cot_by_hand(V, F)
    scale = np.abs(Lref).max()
    assert np.abs(K - Lref).max() < 1e-12 * scale
    assert abs(cotmatrix(V, F) - Lref).max() < 1e-12 * scale
    d = mesh_discretization(V, F)
    assert abs(d.stiffness().toarray() - Lref).max() < 1e-12 * scale
    assert abs(d.stiffness_operator().tocsr().toarray() - Lref).max() < 1e-12 * scale  # edge-pattern assembly


def test_gradient_exact_on_linear_functions():
    V, F = random_sphere(3)
    a = np.array([0.3, -1.2, 2.0])
    g = (grad(V, F) @ (V @ a)).reshape(-1, 3)
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    n /= np.linalg.norm(n, axis=1)[:, None]
    tangential = a - (n @ a)[:, None] * n  # the surface gradient of a·x on each face
    assert np.abs(g - tangential).max() < 1e-12


def test_single_triangle_by_hand():
    V = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0]])
    F = np.array([[0, 1, 2]])
    g = (grad(V, F) @ np.array([1.0, 3.0, -2.0])).reshape(3)
    assert np.allclose(g, [1.0, -3.0, 0.0], atol=1e-15)  # u = 1 + x - 3y
    assert np.allclose(massmatrix(V, F, "barycentric"), [1 / 3] * 3)
    # right angle at vertex 0: Voronoi gives A/2 there and A/4 at the others
    assert np.allclose(massmatrix(V, F, "voronoi"), [0.5, 0.25, 0.25])


@pytest.mark.parametrize("mesh", [random_mesh(4), random_sphere(5)])
def test_mass_totals_area(mesh):
    V, F = mesh
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1).sum()
    for kind in ("voronoi", "barycentric"):
        M = massmatrix(V, F, kind)
        assert abs(M.sum() - area) < 1e-12 * area
        assert (M > 0).all()


def test_voronoi_mass_closed_formula_acute():
    # acute triangle: each corner's share is (|e1|² cot + |e2|² cot) / 8, summing to the area
    V = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.4, 0.9, 0]])
    F = np.array([[0, 1, 2]])
    M = massmatrix(V, F, "voronoi")
    # circumcentre split, computed directly
    a, b, c = V
    d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
    ux = ((a @ a) * (b[1] - c[1]) + (b @ b) * (c[1] - a[1]) + (c @ c) * (a[1] - b[1])) / d
    uy = ((a @ a) * (c[0] - b[0]) + (b @ b) * (a[0] - c[0]) + (c @ c) * (b[0] - a[0])) / d
    o = np.array([ux, uy, 0])

    def tri(p, q, r):
        return 0.5 * abs(np.cross(q - p, r - p)[2])

    share_a = tri(a, (a + b) / 2, o) + tri(a, o, (a + c) / 2)
    assert abs(M[0] - share_a) < 1e-14


def test_flat_grid_cotan_is_five_point_laplacian():
    n, h = 9, 0.125
    rng = np.random.default_rng(0)
    u = rng.standard_normal((n, n))
    for tri in ("biased", "symmetric"):
        V, F = grid(n, n, spacing=h, triangulation=tri)
        K = cotmatrix(V, F)
        lap = -(K @ u.ravel()).reshape(n, n)
        five = (u[1:-1, 2:] + u[1:-1, :-2] + u[2:, 1:-1] + u[:-2, 1:-1] - 4 * u[1:-1, 1:-1])
        assert np.abs(lap[1:-1, 1:-1] - five).max() < 1e-12  # K carries the h² of the mass


def test_parametric_exact_on_quadratics_flat():
    V, F = random_mesh(7, 10)
    V[:, 2] = 0.0  # flat but irregular
    L = parametric_laplacian(V, F)
    x, y = V[:, 0], V[:, 1]
    u = 1 + 2 * x - y + x * x + 3 * y * y - 0.5 * x * y  # Δu = 2 + 6 = 8
    from meshlevel.explicit.parametric import _boundary_vertices

    inner = ~_boundary_vertices(F, len(V))  # boundary rows are cotangent rows (zero flux)
    assert inner.sum() > 50
    assert np.abs((L @ u)[inner] - 8.0).max() < 1e-9


def test_parametric_spherical_harmonics_second_order():
    errs = []
    for k in (3, 4, 5):
        V, F = icosphere(k)
        x, y, z = V.T
        L = parametric_laplacian(V, F)
        f = x * y * z  # l = 3: Δf = -12 f
        errs.append(np.linalg.norm(L @ f + 12 * f) / np.linalg.norm(12 * f))
    assert errs[-1] < 2e-3
    assert 2.5 < errs[0] / errs[1] < 5.0 and 2.5 < errs[1] / errs[2] < 5.0  # measured 3.1, 3.0


def test_lambda_bound_is_an_upper_bound():
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    V, F = icosphere(3)
    d = mesh_discretization(V, F)
    K = d.stiffness()
    s = sp.diags(1 / np.sqrt(d.mass))
    lam = spla.eigsh(s @ K @ s, k=1, which="LA")[0][0]
    bound = d.lambda_max_bound()
    assert lam <= bound <= 2.5 * lam


@pytest.mark.parametrize("tri", ["biased", "symmetric"])
def test_parametric_has_no_growing_modes_on_open_meshes(tri):
    # one-sided fits at the boundary grew modes (Re λ up to +180 on this grid) before the cotangent rows
    V, F = grid(17, 17, spacing=1 / 16, triangulation=tri)
    ev = np.linalg.eigvals(parametric_laplacian(V, F).toarray())
    assert ev.real.max() < 1e-9 * np.abs(ev).max()
