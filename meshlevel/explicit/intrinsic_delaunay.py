"""The Laplacian of the intrinsic Delaunay triangulation, for heat on bad meshes.

intrinsic_delaunay_laplacian(V, F) -> (L, mass)
    L : (#V, #V) sparse, symmetric positive semi-definite weak Laplacian
        (the cotangent matrix of the intrinsic Delaunay triangulation of the
        mesh's edge lengths, its tufted cover when the mesh is non-manifold),
        rows summing to zero; mass : (#V,) lumped areas, Σ mass = total area.
intrinsic_delaunay_weights(V, F) -> (rows, cols, weights, mass) or None
    The same Laplacian as numpy arrays, by edge flips in numpy, for closed,
    consistently oriented, edge-manifold meshes (None for any other mesh).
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

Two implementations of the same operator. robust-laplacian (the reference,
Sharp & Crane's tufted cover in C++) takes any triangle soup, but its import
brings scipy.sparse into the process. On a closed, oriented, edge-manifold
mesh the tufted cover is two copies of the surface, so its intrinsic
Delaunay Laplacian (halved, as robust-laplacian halves it) is that of the
surface itself: ``intrinsic_delaunay_weights`` computes it directly with
the same mollification, the same flip test (edge cotangent weight below
−FLIP_EPS) and the same Euclidean flip, flipping in rounds of edges that
share no face (an order of flips like any other: the Delaunay Laplacian
does not depend on it, except at near ties: a flipped triangle left with an
edge weight under TIE_WEIGHT sends the mesh to robust-laplacian).
``robust_problem`` takes that path when it applies and robust-laplacian
otherwise; tests/test_operators_quality.py compares both value for value.

Heat only. The nonlinear flows (TV, Perona–Malik, Beltrami) need a
gradient per face of the *intrinsic* triangulation, which neither path
returns; they are refused with this operator.

Known bugs: the numpy path is checked against robust-laplacian on the meshes of
benchmarks/bench_operators.py and fsaverage5 pial, not proven to pick the same
diagonal at every tie outside TIE_WEIGHT. The report does not say how many
edges were flipped, nor which of the two paths ran.

References
----------
Sharp, N. & Crane, K. (2020). A Laplacian for nonmanifold triangle meshes.
Computer Graphics Forum 39(5), 69–80. https://doi.org/10.1111/cgf.14069
Bobenko, A. I. & Springborn, B. A. (2007). A discrete Laplace–Beltrami
operator for simplicial surfaces. Discrete Comput. Geom. 38, 740–756.
Fisher, M., Springborn, B., Schröder, P. & Bobenko, A. I. (2007). An algorithm
for the construction of intrinsic Delaunay triangulations with applications to
digital geometry processing. Computing 81, 199–213.

See also: meshlevel.explicit.cotmatrix, meshlevel.explicit.point_cloud,
meshlevel.backend_choice.
"""

from __future__ import annotations

import numpy as np

from ..discretization import CooOperator
from ..errors import DataError, UsageError
from ..flows import Flow
from ..geometry.edges import edges_unique
from ..geometry.surface import Surface
from ..reuse import by_content
from ..vocabulary import ROUTE_OPERATORS
from .point_cloud import point_cloud_laplacian

__all__ = ["FLIP_EPS", "MOLLIFY_FACTOR", "TIE_WEIGHT", "HeatOperator", "heat_operator", "intrinsic_delaunay_laplacian",
           "intrinsic_delaunay_weights", "robust_problem"]

#: robust-laplacian's default mollification, in mean edge lengths.
MOLLIFY_FACTOR = 1e-5
#: An edge is flipped while its cotangent weight ½ (cot α + cot β) is below −FLIP_EPS (robust-laplacian's test).
FLIP_EPS = 1e-6
#: A flipped triangle with an edge of weight below this is a near tie (its quad almost cyclic): there the
#: order of the flips can decide which diagonal stays, which moves the lumped mass (the Laplacian barely),
#: so intrinsic_delaunay_weights leaves such meshes to robust-laplacian.
TIE_WEIGHT = 1e-5


@by_content()  # a batch worker reuses the operator of a mesh it has seen (meshlevel.reuse)
def intrinsic_delaunay_laplacian(vertices: np.ndarray, faces: np.ndarray,
                                 mollify_factor: float = MOLLIFY_FACTOR):
    """Weak Laplacian and lumped mass of the intrinsic Delaunay triangulation, through robust-laplacian.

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
    >>> from meshlevel.geometry.shapes import icosphere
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


def _closed_manifold_edges(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(face_edges (#F, 3), edge_halfedges (#E, 2)) when every edge has exactly two faces that
    traverse it in opposite directions and no face repeats a vertex; None otherwise.

    Half-edge ``3 f + k`` is the side of face f opposite its corner k.
    """
    if len(faces) == 0:
        return None
    if np.any((faces[:, 0] == faces[:, 1]) | (faces[:, 1] == faces[:, 2]) | (faces[:, 2] == faces[:, 0])):
        return None
    edges, fe = edges_unique(faces, n)
    flat = fe.ravel()
    if len(flat) != 2 * len(edges) or np.any(np.bincount(flat, minlength=len(edges)) != 2):
        return None
    eh = np.argsort(flat, kind="stable").reshape(-1, 2)
    start = faces[:, [1, 2, 0]].ravel()
    if np.any(start[eh[:, 0]] == start[eh[:, 1]]):
        return None  # two faces traverse the edge the same way: not consistently oriented
    return fe, eh


def _corner_cotangents(fe: np.ndarray, le: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(cot (#F, 3), area (#F,)) of triangles given by edge lengths; corner k faces edge fe[:, k].

    Area by Heron's formula (clamped at 0), cot α_k = (b² + c² − a_k²) / (4 area).
    """
    a, b, c = le[fe[:, 0]], le[fe[:, 1]], le[fe[:, 2]]
    s = 0.5 * (a + b + c)
    area = np.sqrt(np.maximum(s * (s - a) * (s - b) * (s - c), 0.0))
    a2, b2, c2 = a * a, b * b, c * c
    q = 0.25 / area
    cot = np.stack([(b2 + c2 - a2) * q, (c2 + a2 - b2) * q, (a2 + b2 - c2) * q], axis=1)
    return cot, area


def intrinsic_delaunay_weights(vertices: np.ndarray, faces: np.ndarray, mollify_factor: float = MOLLIFY_FACTOR,
                               max_rounds: int = 10000):
    """The intrinsic Delaunay Laplacian of a closed oriented manifold mesh, in numpy (see module header).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    mollify_factor : float
        As in :func:`intrinsic_delaunay_laplacian`.
    max_rounds : int
        Rounds of independent flips before giving up (None is returned).

    Raises
    ------
    DataError
        A face refers to a vertex that does not exist.

    Returns
    -------
    None when the mesh is not closed, consistently oriented and edge-manifold, when some
    non-Delaunay edge cannot be flipped here (a face glued to itself), or when a flipped
    triangle ends with an edge weight below TIE_WEIGHT (a near tie, see there); otherwise

    rows, cols : (2 #E,) int64
        Both directions of every edge of the intrinsic triangulation (an edge may join a vertex
        pair twice, or a vertex to itself: the entries then add up).
    weights : (2 #E,) float64
        ½ (cot α + cot β) of that edge, ≥ −FLIP_EPS: L = diag(Σ weights per row) − W.
    mass : (#V,) float64
        A third of each intrinsic triangle's area per corner; Σ mass = total area.

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> rows, cols, w, m = intrinsic_delaunay_weights(*icosphere(2))
    >>> bool(w.min() > 0), bool(abs(m.sum() / (4 * np.pi) - 1) < 0.02)
    (True, True)
    """
    v = np.asarray(vertices, dtype=np.float64)
    fv = np.array(faces, dtype=np.int64).reshape(-1, 3)
    n = len(v)
    if fv.size and (fv.min() < 0 or fv.max() >= n):
        raise DataError(f"faces refer to vertices outside 0..{n - 1}")
    tables = _closed_manifold_edges(fv, n)
    if tables is None:
        return None
    fe, eh = tables
    fe = fe.copy()
    # edge lengths, one per edge, read off the half-edge of each edge's first face
    h = eh[:, 0]
    f0, k0 = h // 3, h % 3
    le = np.sqrt(np.sum((v[fv[f0, (k0 + 1) % 3]] - v[fv[f0, (k0 + 2) % 3]]) ** 2, axis=1))
    # mollification: every triangle inequality holds with a margin of delta
    delta = float(le.mean()) * float(mollify_factor)
    L3 = le[fe]
    slack = np.max(L3 - (np.roll(L3, 1, axis=1) + np.roll(L3, 2, axis=1)) + delta)
    if mollify_factor > 0 and slack > 0:
        le = le + slack
    touched = np.zeros(len(fv), dtype=bool)
    for _ in range(max_rounds):
        cot, area = _corner_cotangents(fe, le)
        cf = cot.ravel()
        w = 0.5 * (cf[eh[:, 0]] + cf[eh[:, 1]])
        cand = np.flatnonzero(w < -FLIP_EPS)
        if len(cand) == 0:
            break
        if not _flip_round(cand, w, fv, fe, eh, le, touched):
            return None
    else:
        return None
    near_tie = (w < TIE_WEIGHT) & (touched[eh[:, 0] // 3] | touched[eh[:, 1] // 3])
    if near_tie.any():
        return None
    e_from = fv[eh[:, 0] // 3, (eh[:, 0] % 3 + 1) % 3]
    e_to = fv[eh[:, 0] // 3, (eh[:, 0] % 3 + 2) % 3]
    mass = np.bincount(fv.ravel(), weights=np.repeat(area / 3.0, 3), minlength=n)
    return np.concatenate([e_from, e_to]), np.concatenate([e_to, e_from]), np.concatenate([w, w]), mass


def _flip_round(cand: np.ndarray, w: np.ndarray, fv: np.ndarray, fe: np.ndarray, eh: np.ndarray,
                le: np.ndarray, touched: np.ndarray) -> bool:
    """Flip, in place, the candidate edges that carry the most negative weight of both their faces.

    Those share no face, so their flips are independent; the most negative one of all is always
    among them, so every round flips at least one edge. False when no candidate can be flipped
    (its two sides in one face, or its quad's sides not four distinct edges).

    Edge e between faces f1 = (a, p, q) and f2 = (b, q, p) (corner a of f1 and b of f2 face e)
    becomes the diagonal a b of the quad a p b q: f1 := (a, p, b), f2 := (b, q, a).
    """
    h1, h2 = eh[cand, 0], eh[cand, 1]
    f1, c1, f2, c2 = h1 // 3, h1 % 3, h2 // 3, h2 % 3
    e_qa, e_ap = fe[f1, (c1 + 1) % 3], fe[f1, (c1 + 2) % 3]
    e_pb, e_bq = fe[f2, (c2 + 1) % 3], fe[f2, (c2 + 2) % 3]
    ok = ((f1 != f2) & (e_qa != e_pb) & (e_qa != e_bq) & (e_ap != e_pb) & (e_ap != e_bq)
          & (e_qa != e_ap) & (e_pb != e_bq))
    if not ok.any():
        return False
    cand, h1, h2, f1, c1, f2, c2 = (x[ok] for x in (cand, h1, h2, f1, c1, f2, c2))
    e_qa, e_ap, e_pb, e_bq = (x[ok] for x in (e_qa, e_ap, e_pb, e_bq))
    # rank the candidates, most negative weight highest; keep each face's best
    rank = np.empty(len(cand), dtype=np.int64)
    rank[np.argsort(-w[cand], kind="stable")] = np.arange(len(cand))
    best = np.full(len(fv), -1, dtype=np.int64)
    np.maximum.at(best, f1, rank)
    np.maximum.at(best, f2, rank)
    sel = (best[f1] == rank) & (best[f2] == rank)
    e, f1, c1, f2, c2 = cand[sel], f1[sel], c1[sel], f2[sel], c2[sel]
    e_qa, e_ap, e_pb, e_bq = e_qa[sel], e_ap[sel], e_pb[sel], e_bq[sel]
    a, p, q, b = fv[f1, c1], fv[f1, (c1 + 1) % 3], fv[f1, (c1 + 2) % 3], fv[f2, c2]
    # the new diagonal's length: the quad laid out in the plane, p at 0, q on the +x axis, a above, b below
    l_pq = le[e]
    l_ap, l_qa, l_pb, l_bq = le[e_ap], le[e_qa], le[e_pb], le[e_bq]
    ax = (l_pq * l_pq + l_ap * l_ap - l_qa * l_qa) / (2.0 * l_pq)
    bx = (l_pq * l_pq + l_pb * l_pb - l_bq * l_bq) / (2.0 * l_pq)
    ay = np.sqrt(np.maximum(l_ap * l_ap - ax * ax, 0.0))
    by = -np.sqrt(np.maximum(l_pb * l_pb - bx * bx, 0.0))
    le[e] = np.hypot(ax - bx, ay - by)
    # the sides' half-edges move: (edge, old half-edge, new half-edge)
    moved = np.concatenate([e_pb, e_ap, e_qa, e_bq])
    old = np.concatenate([3 * f2 + (c2 + 1) % 3, 3 * f1 + (c1 + 2) % 3, 3 * f1 + (c1 + 1) % 3, 3 * f2 + (c2 + 2) % 3])
    new = np.concatenate([3 * f1, 3 * f1 + 2, 3 * f2, 3 * f2 + 2])
    col = (eh[moved, 0] != old).astype(np.int64)
    eh[moved, col] = new
    eh[e, 0], eh[e, 1] = 3 * f1 + 1, 3 * f2 + 1
    touched[f1] = touched[f2] = True
    fv[f1] = np.stack([a, p, b], axis=1)
    fv[f2] = np.stack([b, q, a], axis=1)
    fe[f1] = np.stack([e_pb, e, e_ap], axis=1)
    fe[f2] = np.stack([e_qa, e, e_bq], axis=1)
    return True


class HeatOperator(CooOperator):
    """A = −M⁻¹ L in COO form: numpy-only products, plus what ``integrate.Problem(linear=A)`` asks of
    a linear operator (``abs(A)`` for its Gershgorin bound, ``-A`` as scipy CSR for implicit steps)."""

    def __abs__(self) -> CooOperator:
        return CooOperator(self.rows, self.cols, np.abs(self.vals), self.n)

    def __neg__(self):
        return -self.tocsr()


def heat_operator(L, mass: np.ndarray):
    """A = −diag(mass)⁻¹ L (#V by #V): heat u_t = A u, for ``integrate.Problem(linear=A)``.

    ``L`` is a scipy sparse matrix (the result is CSR), or the ``(rows, cols, weights)`` of
    :func:`intrinsic_delaunay_weights` (the result is a :class:`HeatOperator`, and scipy is
    not imported). Vertices no face (or no neighbour) reaches have zero mass; their rows
    of L are zero too, so they are kept still (row of zeros) instead of dividing by zero.
    """
    inv = np.divide(1.0, mass, out=np.zeros_like(mass), where=mass > 0)
    if isinstance(L, tuple):
        rows, cols, w = L
        n = len(mass)
        diag = np.bincount(rows, weights=w, minlength=n)
        # −M⁻¹ (diag(Σ w) − W): off-diagonal +w / m_i, diagonal −Σ w / m_i; rows sorted once here,
        # so that neither A nor abs(A) sorts them again for the compiled product
        r = np.concatenate([np.arange(n), rows])
        order = np.argsort(r, kind="stable")
        return HeatOperator(r[order], np.concatenate([np.arange(n), cols])[order],
                            np.concatenate([-diag * inv, w * inv[rows]])[order], n)
    import scipy.sparse as sp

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
    diagnostics : dict (n_vertices, n_faces, operator; "_mass": the (#V,) lumped mass M of A = −M⁻¹ L,
        which heat conserves Σ M u of; the caller pops it before reporting)
    A : (#V, #V) operator (HeatOperator or scipy CSR), u_t = A u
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
        if operator not in ROUTE_OPERATORS or operator == "parametric":
            raise UsageError(f"--operator {operator} needs triangles: the input is a point cloud")
        L, mass = point_cloud_laplacian(surface.vertices)
    else:
        direct = intrinsic_delaunay_weights(surface.vertices, surface.faces)
        if direct is not None:
            L, mass = direct[:3], direct[3]
        else:
            L, mass = intrinsic_delaunay_laplacian(surface.vertices, surface.faces)
    warnings = []
    isolated = int(np.count_nonzero(mass <= 0))
    if isolated:
        warnings.append(f"{isolated} vertices have no area under the {kind} Laplacian: left unchanged")
    diag = {"n_vertices": surface.n_vertices, "n_faces": surface.n_faces, "operator": kind, "_mass": mass}
    return surface, warnings, diag, heat_operator(L, mass)


def _mass(M) -> np.ndarray:
    """The diagonal of robust-laplacian's (diagonal, sparse) mass matrix as a (#V,) array."""
    return np.asarray(M.diagonal(), dtype=np.float64).ravel()
