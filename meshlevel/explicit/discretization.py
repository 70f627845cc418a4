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

from ..discretization import CooOperator, Discretization
from ..geometry.corners import corner_geometry
from ..geometry.edges import edges_unique
from .gradient import local_gradients
from .massmatrix import mass_from_geometry


def mesh_discretization(vertices: np.ndarray, faces: np.ndarray, mass: str = "voronoi", edges=None,
                        geometry=None) -> Discretization:
    """Build the mesh (explicit) backend's pieces (see module header).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int, no zero-area faces
    mass : {"voronoi", "barycentric"}
    edges : optional (edges (#E, 2), face_edges (#F, 3)) from geometry.edges.edges_unique,
        if the caller has them: the heat stiffness is assembled per edge from
        the cotangents (no sort of 9#F keys, no gradients).
    geometry : optional geometry.corners.corner_geometry(vertices, faces), if the caller has it.
    """
    n, m = vertices.shape[0], faces.shape[0]
    areas, cot, l2, dots = corner_geometry(vertices, faces) if geometry is None else geometry
    M = mass_from_geometry(faces, n, areas, cot, l2, dots, mass)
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
    # the heat stiffness straight from the cotangents: −½ Σ cot per edge, rows summing to zero; the
    # gradients (three cross products per face) are then built only if a nonlinear flow asks for them
    w = -0.5 * np.bincount(fe.ravel(), weights=cot.ravel(), minlength=len(e))
    diag = -(np.bincount(e[:, 0], weights=w, minlength=n) + np.bincount(e[:, 1], weights=w, minlength=n))
    heat = CooOperator(np.concatenate([np.arange(n), e[:, 0], e[:, 1]]),
                       np.concatenate([np.arange(n), e[:, 1], e[:, 0]]), np.concatenate([diag, w, w]), n)

    def grad():
        return local_gradients(vertices, faces)[0]

    return Discretization(cols=faces, grad=grad, weights=areas, mass=M, avg=avg, neighbors=neighbors, heat=heat)
