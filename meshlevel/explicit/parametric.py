"""The thesis's "parametric" Laplace–Beltrami estimate (local quadratic fit).

parametric_laplacian(V, F) -> L
    L : #V by #V sparse with (L u)_p ≈ Δ_S u(p) (a Laplacian, negative
    semi-definite in spirit; it is not symmetric).

At each vertex p, in a frame (t1, t2, n) with n the area-weighted normal,
the neighbours' offsets y = (y1, y2, y3) are fitted by least squares with a
height function z(y1, y2) = b1 y1 + b2 y2 + b3 y1² + b4 y1 y2 + b5 y2², and
the data by the same quadratic form: u − u_p = c · (y1, y2, y1², y1y2, y2²).
On the graph (y, z(y)) the metric is g = I + ∇z∇zᵀ and the Christoffel
symbols are Γ^k_ij = z_k z_ij / (1 + |∇z|²), so at p

    Δ_S u = g^{ij} u_ij − (g^{ij} z_ij)(∇z·∇u) / (1 + |∇z|²),

linear in the neighbour values through the fit. This re-derives the
thesis's §2.3.1 (Chung et al.) without a separate conformal change of
coordinates, which only serves to make g the identity.

Neighbourhood: the one-ring, or the two-ring where the valence is below 6
(five unknowns need more than five points to be a fit, not an interpolation).

See also: cotmatrix (the default operator), gradient.grad.

Boundary vertices: a one-sided fit has no boundary condition and its
operator has growing modes (eigenvalues with real part up to +180 on a flat
17×17 grid), so on open meshes the rows of boundary vertices are the
cotangent rows −K_i/M_i (natural zero-flux condition, Voronoi mass).

Known bugs: first-order accurate on irregular meshes like every local fit;
not symmetric, so only the heat flow accepts it.

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006, §2.3.1 (after Chung et al.).
"""

from __future__ import annotations

import numpy as np

from ..geometry.edges import edges_unique
from ..geometry.normals import vertex_normals
from .cotmatrix import cotmatrix
from .massmatrix import massmatrix


def parametric_laplacian(vertices: np.ndarray, faces: np.ndarray):
    """Parametric Laplace–Beltrami matrix (see module header).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int

    Returns
    -------
    L : scipy.sparse.csr_matrix (#V, #V), (L u)_p ≈ Δ_S u(p)
    """
    import scipy.sparse as sp

    V = np.asarray(vertices, dtype=np.float64)
    n = V.shape[0]
    i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    A = sp.csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
    A = ((A + A.T) > 0).astype(np.float64).tocsr()
    A.setdiag(0)
    A.eliminate_zeros()
    valence = np.diff(A.indptr)
    two = ((A @ A + A) > 0).astype(np.float64).tocsr()
    two.setdiag(0)
    two.eliminate_zeros()
    small = valence < 6
    # neighbourhood pattern per vertex: one-ring, or two-ring where small
    R = sp.vstack([A[np.flatnonzero(~small)], two[np.flatnonzero(small)]]).tocsr()
    order = np.concatenate([np.flatnonzero(~small), np.flatnonzero(small)])
    R = R[np.argsort(order)]
    counts = np.diff(R.indptr)
    K = int(counts.max()) if n else 0
    # padded neighbour table with a validity mask
    pos = np.arange(R.indices.size) - np.repeat(R.indptr[:-1], counts)
    rows = np.repeat(np.arange(n), counts)
    nbr = np.zeros((n, K), dtype=np.int64)
    mask = np.zeros((n, K))
    nbr[rows, pos] = R.indices
    mask[rows, pos] = 1.0

    N = vertex_normals(V, faces)
    helper = np.where((np.abs(N[:, 0]) < 0.9)[:, None], [[1.0, 0, 0]], [[0, 1.0, 0]])
    t1 = np.cross(N, helper)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    t2 = np.cross(N, t1)
    d = V[nbr] - V[:, None, :]  # (n, K, 3)
    y1 = np.einsum("nkd,nd->nk", d, t1)
    y2 = np.einsum("nkd,nd->nk", d, t2)
    y3 = np.einsum("nkd,nd->nk", d, N)
    # scale-free fit: work in units of the neighbourhood's size
    s = np.sqrt((mask * (y1**2 + y2**2)).sum(1) / np.maximum(mask.sum(1), 1))
    s[s == 0] = 1.0
    y1s, y2s, y3s = y1 / s[:, None], y2 / s[:, None], y3 / s[:, None]
    X = np.stack([y1s, y2s, y1s**2, y1s * y2s, y2s**2], axis=2) * mask[:, :, None]  # (n, K, 5)
    XtX = np.einsum("nki,nkj->nij", X, X) + 1e-12 * np.eye(5)
    P = np.linalg.solve(XtX, np.transpose(X, (0, 2, 1)))  # (n, 5, K): coefficients = P @ values
    b = np.einsum("nik,nk->ni", P, y3s)  # height fit, scaled units
    z1, z2 = b[:, 0], b[:, 1]
    z11, z12, z22 = 2 * b[:, 2], b[:, 3], 2 * b[:, 4]
    q = 1.0 + z1**2 + z2**2
    g11, g12, g22 = 1.0 - z1**2 / q, -z1 * z2 / q, 1.0 - z2**2 / q
    H = (g11 * z11 + 2 * g12 * z12 + g22 * z22) / q
    w = np.stack([-H * z1, -H * z2, 2 * g11, 2 * g12, 2 * g22], axis=1)  # Δu = w · c (scaled units)
    a = np.einsum("ni,nik->nk", w, P) * mask / (s**2)[:, None]
    diag = -a.sum(axis=1)
    rr = np.concatenate([np.repeat(np.arange(n), K), np.arange(n)])
    cc = np.concatenate([nbr.ravel(), np.arange(n)])
    vv = np.concatenate([a.ravel(), diag])
    L = sp.csr_matrix((vv, (rr, cc)), shape=(n, n))
    boundary = _boundary_vertices(faces, n)
    if boundary.any():
        M = massmatrix(V, faces, "voronoi")
        cot = -(sp.diags(1.0 / np.where(M > 0, M, 1.0)) @ cotmatrix(V, faces))
        keep = sp.diags((~boundary).astype(np.float64))
        L = (keep @ L + sp.diags(boundary.astype(np.float64)) @ cot).tocsr()
        L.eliminate_zeros()
    return L


def _boundary_vertices(faces: np.ndarray, n: int) -> np.ndarray:
    """(#V,) bool: vertices on an edge that only one face uses."""
    edges, face_edges = edges_unique(faces, n)
    b = edges[np.bincount(face_edges.ravel(), minlength=len(edges)) == 1]
    out = np.zeros(n, dtype=bool)
    out[b.ravel()] = True
    return out
