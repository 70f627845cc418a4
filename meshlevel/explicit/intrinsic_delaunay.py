"""The Laplacian of the intrinsic Delaunay triangulation (robust-laplacian), for heat on bad meshes.

intrinsic_delaunay_laplacian(V, F) -> (L, mass)
    L : (#V, #V) sparse, symmetric positive semi-definite weak Laplacian
        (the cotangent matrix of the intrinsic Delaunay triangulation of the
        mesh's edge lengths, its tufted cover when the mesh is non-manifold),
        rows summing to zero; mass : (#V,) lumped areas, Σ mass = total area.
heat_operator(L, mass) -> A
    The #V by #V matrix of u_t = A u = −M⁻¹ L u: what
    ``integrate.Problem(linear=A)`` advances.
robust_problem(surface, flow, operator) -> (surface, warnings, diagnostics, A)
    What ``smooth_surface`` needs for ``operator="intrinsic-delaunay"`` or
    a point cloud (no faces; meshlevel.explicit.point_cloud).

Why: the cotangent weight of an edge is negative when the two angles
opposite it sum to more than π (caps, obtuse pairs, folded-over faces), and
then heat is no longer monotone and its error grows. Flipping edges
intrinsically (the geometry is unchanged, only which geodesic triangles
tile it) until every edge is Delaunay makes every weight ≥ 0 (Bobenko &
Springborn 2007); Sharp & Crane 2020 extend it to non-manifold meshes and
point clouds through the tufted cover, with a mollification of near-
degenerate triangles (mollify_factor: edge lengths are raised so that every
triangle inequality holds with a margin of that many mean edge lengths).

Heat only. The nonlinear flows (TV, Perona–Malik, Beltrami) need a
gradient per face of the *intrinsic* triangulation, which robust-laplacian
does not return; they are refused with this operator.

Known bugs: none known. The intrinsic triangulation is not returned, so the
report cannot say how many edges were flipped.

References
----------
Sharp, N. & Crane, K. (2020). A Laplacian for nonmanifold triangle meshes.
Computer Graphics Forum 39(5), 69–80. https://doi.org/10.1111/cgf.14069
Bobenko, A. I. & Springborn, B. A. (2007). A discrete Laplace–Beltrami
operator for simplicial surfaces. Discrete Comput. Geom. 38, 740–756.

See also: meshlevel.explicit.cotmatrix, meshlevel.explicit.point_cloud,
meshlevel.backend_choice.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError, UsageError
from ..flows import Flow
from ..reuse import by_content
from ..surface import Surface

__all__ = ["MOLLIFY_FACTOR", "heat_operator", "intrinsic_delaunay_laplacian", "robust_problem"]

#: robust-laplacian's default mollification, in mean edge lengths.
MOLLIFY_FACTOR = 1e-5


@by_content()  # a batch worker reuses the operator of a mesh it has seen (meshlevel.reuse)
def intrinsic_delaunay_laplacian(vertices: np.ndarray, faces: np.ndarray,
                                 mollify_factor: float = MOLLIFY_FACTOR):
    """Weak Laplacian and lumped mass of the intrinsic Delaunay triangulation.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
        Any triangle soup: non-manifold edges and vertices are accepted.
    mollify_factor : float
        Intrinsic mollification of near-degenerate triangles, in mean edge lengths.

    Returns
    -------
    L : (#V, #V) scipy.sparse.csr_matrix
        Symmetric, positive semi-definite, rows summing to 0, off-diagonals ≤ 0.
    mass : (#V,) float64
        Lumped area per vertex (a third of each intrinsic triangle's area); Σ mass = total area.

    Examples
    --------
    >>> from meshlevel.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> L, m = intrinsic_delaunay_laplacian(V, F)
    >>> bool(abs(m.sum() / (4 * np.pi) - 1) < 0.01), bool(abs(L @ np.ones(len(V))).max() < 1e-9)
    (True, True)
    """
    import robust_laplacian

    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    L, M = robust_laplacian.mesh_laplacian(v, f, mollify_factor=float(mollify_factor))
    return L.tocsr(), _mass(M)


def heat_operator(L, mass: np.ndarray):
    """A = −diag(mass)⁻¹ L (#V by #V, CSR): heat u_t = A u, for ``integrate.Problem(linear=A)``.

    Vertices no face (or no neighbour) reaches have zero mass; their rows
    of L are zero too, so they are kept still (row of zeros) instead of
    dividing by zero.
    """
    import scipy.sparse as sp

    inv = np.divide(1.0, mass, out=np.zeros_like(mass), where=mass > 0)
    return (-(sp.diags(inv) @ L)).tocsr()


def robust_problem(surface: Surface, flow: Flow, operator: str):
    """The heat operator of ``operator="intrinsic-delaunay"`` (or of a point cloud) for ``smooth_surface``.

    Parameters
    ----------
    surface : Surface with #V vertices and #F faces (#F = 0: a point cloud)
    flow : Flow; heat only (refused otherwise, UsageError)
    operator : the operator asked for ("intrinsic-delaunay"; anything with a point cloud)

    Returns
    -------
    surface : the input (nothing is removed: the mollification handles degenerate faces)
    warnings : list of str
    diagnostics : dict (n_vertices, n_faces, operator)
    A : (#V, #V) CSR, u_t = A u
    """
    kind = "point-cloud" if surface.n_faces == 0 else "intrinsic-delaunay"
    if surface.n_vertices == 0:
        raise DataError("the input has no vertices")
    if not np.all(np.isfinite(surface.vertices)):
        raise DataError("the input has non-finite (NaN or inf) vertex coordinates")
    if not flow.linear:
        what = "a point cloud" if kind == "point-cloud" else "--operator intrinsic-delaunay"
        raise UsageError(f"{what} has a Laplacian but no face gradients: use it with --flow heat")
    if kind == "point-cloud":
        from .point_cloud import point_cloud_laplacian

        if operator not in ("cotan", "intrinsic-delaunay", "point-cloud"):
            raise UsageError(f"--operator {operator} needs triangles: the input is a point cloud")
        L, mass = point_cloud_laplacian(surface.vertices)
    else:
        L, mass = intrinsic_delaunay_laplacian(surface.vertices, surface.faces)
    warnings = []
    isolated = int(np.count_nonzero(mass <= 0))
    if isolated:
        warnings.append(f"{isolated} vertices have no area under the {kind} Laplacian: left unchanged")
    diag = {"n_vertices": surface.n_vertices, "n_faces": surface.n_faces, "operator": kind}
    return surface, warnings, diag, heat_operator(L, mass)


def _mass(M) -> np.ndarray:
    """The diagonal of robust-laplacian's (diagonal, sparse) mass matrix as a (#V,) array."""
    return np.asarray(M.diagonal(), dtype=np.float64).ravel()
