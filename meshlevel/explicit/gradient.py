"""Face gradient of piecewise-linear vertex data on a triangle mesh.

grad(V, F) -> D
    D : 3#F by #V sparse (CSR); row 3f+k is the k-th ambient component of the
    (constant) gradient on face f of the linear interpolant of u.

On face f with vertices (i0, i1, i2) counter-clockwise, unit normal n and
doubled area 2A, the barycentric coordinate λ_i has gradient
n × e_i / (2A), e_i the edge opposite vertex i oriented counter-clockwise
(e_0 = x_2 − x_1, ...). So ∇u_f = Σ_i u_i n × e_i / (2A).

See also: massmatrix, cotmatrix (Dᵀ diag(A) D equals it), discretization.

Known bugs: zero-area faces have no gradient; callers remove them first
(meshlevel.smooth does, with a warning).
"""

from __future__ import annotations

import numpy as np


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (#F, 3) arrays, one vector operation per component (np.cross's general
    broadcasting costs more on such rows)."""
    out = np.empty_like(a)
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def local_gradients(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gradients of the three barycentric coordinates of every face.

    Returns
    -------
    G : (#F, 3, 3) float64
        ``G[f, :, i]`` is ∇λ_i on face f (ambient coordinates).
    areas : (#F,) float64
    """
    x0, x1, x2 = (vertices[faces[:, i]] for i in range(3))
    edges = [x2 - x1, x0 - x2, x1 - x0]
    n = _cross(edges[2], -edges[1])
    dbl = np.sqrt(np.einsum("ij,ij->i", n, n))
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = 1.0 / (dbl * dbl)  # n̂ × e / (2A) = n × e / |n|², |n| = 2A
    G = np.stack([_cross(n, e) * scale[:, None] for e in edges], axis=2)
    return G, 0.5 * dbl


def grad(vertices: np.ndarray, faces: np.ndarray):
    """Sparse face-gradient operator D (3#F by #V), see the module header.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int, counter-clockwise

    Returns
    -------
    D : scipy.sparse.csr_matrix, shape (3 #F, #V)

    Examples
    --------
    >>> import numpy as np
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]); F = np.array([[0, 1, 2]])
    >>> (grad(V, F) @ np.array([0., 1, 0])).round(12).tolist()   # u = x
    [1.0, 0.0, 0.0]
    """
    import scipy.sparse as sp

    G, _ = local_gradients(vertices, faces)
    m = faces.shape[0]
    rows = np.repeat(np.arange(3 * m), 3)
    cols = np.repeat(faces, 3, axis=0).ravel()  # face f's 3 rows share its columns
    return sp.csr_matrix((G.reshape(-1), (rows, cols)), shape=(3 * m, vertices.shape[0]))
