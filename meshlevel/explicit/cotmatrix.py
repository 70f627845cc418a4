"""The cotangent stiffness matrix by its closed formula.

cotmatrix(V, F) -> L
    L : #V by #V sparse, symmetric positive semi-definite, with
    L_ij = −½ (cot α_ij + cot β_ij) for an edge ij (α, β the angles opposite
    it), L_ii = −Σ_j L_ij.  Sign convention: the *stiffness* (−Δ weak form),
    so that M u_t = −L u is the heat flow.

It is the reference that the general assembly Dᵀ diag(A) D (grad,
discretization.Discretization.stiffness) must reproduce; tests compare them.

See also: grad, massmatrix.

References
----------
U. Pinkall and K. Polthier, "Computing discrete minimal surfaces and their
conjugates", Experimental Mathematics 2(1), 1993.
M. Meyer, M. Desbrun, P. Schröder and A. H. Barr, "Discrete
differential-geometry operators for triangulated 2-manifolds",
Visualization and Mathematics III, Springer, 2003.
"""

from __future__ import annotations

import numpy as np


def cotangents(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(#F, 3) cotangent of the angle at each corner."""
    x = [vertices[faces[:, i]] for i in range(3)]
    cot = np.empty(faces.shape, dtype=np.float64)
    for i in range(3):  # three corners
        a = x[(i + 1) % 3] - x[i]
        b = x[(i + 2) % 3] - x[i]
        cot[:, i] = np.einsum("ij,ij->i", a, b) / np.linalg.norm(np.cross(a, b), axis=1)
    return cot


def cotmatrix(vertices: np.ndarray, faces: np.ndarray):
    """Cotangent stiffness (see module header).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int

    Returns
    -------
    L : scipy.sparse.csr_matrix (#V, #V)
    """
    import scipy.sparse as sp

    n = vertices.shape[0]
    cot = cotangents(vertices, faces)
    # corner k is opposite the edge (k+1, k+2)
    i = np.concatenate([faces[:, (k + 1) % 3] for k in range(3)])
    j = np.concatenate([faces[:, (k + 2) % 3] for k in range(3)])
    w = -0.5 * np.concatenate([cot[:, k] for k in range(3)])
    off = sp.coo_matrix((np.concatenate([w, w]), (np.concatenate([i, j]), np.concatenate([j, i]))),
                        shape=(n, n)).tocsr()
    diag = -np.asarray(off.sum(axis=1)).ravel()
    return (off + sp.diags(diag)).tocsr()
