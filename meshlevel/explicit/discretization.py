"""Mesh faces as the quadrature points of the shared integrator.

mesh_discretization(V, F, mass) -> Discretization
    cols = F (#F by 3), grad = ∇λ per face (#F by 3 by 3), weights = face
    areas, mass = lumped (voronoi or barycentric), avg = area-weighted
    one-ring mean (#V by #F), neighbors = one-ring adjacency (#V by #V).

With conductance ≡ 1, Dᵀ diag(A) D is exactly the cotangent matrix.

See also: gradient.grad, massmatrix.massmatrix, cotmatrix.cotmatrix.
"""

from __future__ import annotations

import numpy as np

from ..discretization import Discretization
from .gradient import local_gradients
from .massmatrix import massmatrix


def mesh_discretization(vertices: np.ndarray, faces: np.ndarray, mass: str = "voronoi", edges=None) -> Discretization:
    """Build the explicit backend's pieces (see module header).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int, no zero-area faces
    mass : {"voronoi", "barycentric"}
    edges : optional (edges (#E, 2), face_edges (#F, 3)) from diagnostics.edges_unique,
        if the caller has them: they give the stiffness its sparsity pattern
        (diagonal + both directions of every edge) without sorting 9#F keys.
    """
    from ..diagnostics import edges_unique
    n, m = vertices.shape[0], faces.shape[0]
    G, areas = local_gradients(vertices, faces)
    M = massmatrix(vertices, faces, mass)
    M[M == 0] = 1.0  # unreferenced vertices: no stiffness row, they keep their value

    def avg():
        import scipy.sparse as sp

        ring = sp.csr_matrix((np.repeat(areas, 3), (faces.ravel(), np.repeat(np.arange(m), 3))), shape=(n, m))
        total = np.asarray(ring.sum(axis=1)).ravel()
        total[total == 0] = 1.0  # isolated vertices: no faces to average
        return (sp.diags(1.0 / total) @ ring).tocsr()

    def neighbors():
        import scipy.sparse as sp

        i = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2], np.arange(n)])
        j = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0], np.arange(n)])
        nb = sp.csr_matrix((np.ones(i.size), (i, j)), shape=(n, n))
        return ((nb + nb.T) > 0).astype(np.float64).tocsr()

    if edges is None:
        edges = edges_unique(faces, n)
    e, fe = edges
    # entry of local pair (k, l): the vertex for k = l, else the directed edge
    # between corners k and l, which is the edge opposite the third corner
    entry = np.empty((m, 3, 3), dtype=np.int64)
    for k in range(3):  # the nine corner pairs
        entry[:, k, k] = faces[:, k]
        for l in range(3):
            if l != k:
                eid = fe[:, 3 - k - l]
                entry[:, k, l] = n + 2 * eid + (faces[:, k] > faces[:, l])
    rows = np.concatenate([np.arange(n), np.stack([e[:, 0], e[:, 1]], 1).ravel()])
    cols = np.concatenate([np.arange(n), np.stack([e[:, 1], e[:, 0]], 1).ravel()])
    d = Discretization(cols=faces.astype(np.int64), grad=G, weights=areas, mass=M, avg=avg, neighbors=neighbors)
    d._pattern["entries"] = (entry, rows.astype(np.int64), cols.astype(np.int64))
    return d
