"""The Laplacian of a point cloud (robust-laplacian), for heat on scans that come without faces.

point_cloud_laplacian(P, n_neighbors) -> (L, mass)
    L : (#P, #P) sparse, symmetric positive semi-definite weak Laplacian;
    mass : (#P,) lumped area per point, Σ mass ≈ the sampled surface's area.

How: each point's n_neighbors nearest neighbours are projected to its
tangent plane (PCA normal) and Delaunay-triangulated there; the local
triangles of all points, taken together as a non-manifold mesh, are the
tufted cover whose intrinsic Delaunay Laplacian this is (Sharp & Crane
2020). Heat then runs as on a mesh: u_t = −M⁻¹ L u
(meshlevel.explicit.intrinsic_delaunay.heat_operator).

Known bugs: with fewer points than n_neighbors + 1 the library cannot
build its neighbourhoods; this is refused (DataError). Two sheets closer
than the neighbour spacing (a thin shell) are joined.

References
----------
Sharp, N. & Crane, K. (2020). A Laplacian for nonmanifold triangle meshes.
Computer Graphics Forum 39(5), 69–80. https://doi.org/10.1111/cgf.14069

See also: meshlevel.explicit.intrinsic_delaunay, meshlevel.backend_choice.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError

__all__ = ["N_NEIGHBORS", "point_cloud_laplacian"]

#: robust-laplacian's default neighbourhood size.
N_NEIGHBORS = 30


def point_cloud_laplacian(points: np.ndarray, n_neighbors: int = N_NEIGHBORS, mollify_factor: float = 1e-5):
    """Weak Laplacian and lumped mass of a point cloud.

    Parameters
    ----------
    points : (#P, 3) float
    n_neighbors : int
        Points in each local tangent-plane triangulation.
    mollify_factor : float
        Intrinsic mollification of near-degenerate triangles, in mean edge lengths.

    Returns
    -------
    L : (#P, #P) scipy.sparse.csr_matrix
        Symmetric, positive semi-definite, rows summing to 0.
    mass : (#P,) float64

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> P = rng.normal(size=(2000, 3)); P /= np.linalg.norm(P, axis=1, keepdims=True)
    >>> L, m = point_cloud_laplacian(P)
    >>> bool(abs(m.sum() - 4 * np.pi) < 0.2)
    True
    """
    import robust_laplacian

    P = np.ascontiguousarray(points, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3:
        raise DataError(f"points must be #P by 3, got shape {P.shape}")
    if len(P) < n_neighbors + 1:
        raise DataError(f"a point cloud needs more than {n_neighbors} points for its Laplacian, got {len(P)}")
    L, M = robust_laplacian.point_cloud_laplacian(P, mollify_factor=float(mollify_factor), n_neighbors=int(n_neighbors))
    return L.tocsr(), np.asarray(M.diagonal(), dtype=np.float64).ravel()
