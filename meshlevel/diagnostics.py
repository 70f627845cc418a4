"""Mesh checks: topology, defects and edge statistics of a triangle mesh.

:func:`mesh_report` is what ``meshlevel info`` prints (through
:func:`format_report`) and what the transfer-error report compares before and
after a conversion.  The small building blocks (:func:`edges_unique`,
:func:`face_areas`, :func:`degenerate_face_mask`,
:func:`connected_components`) are shared with the operators and converters.

Everything is vectorized: the meshes people bring (cortical surfaces,
scans) have 10^5 - 10^6 faces, and ``meshlevel info`` must answer in well
under a second on them.  :func:`self_intersections` (faces passing through
other faces, within one part or between parts) costs more and is asked for
separately: what decides whether pseudonormal signs are exact.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._kernels import load
from .errors import DataError

_graph = load("meshlevel._graph")  # union-find in C (meshlevel/_graph.c): spares the scipy.sparse.csgraph import

__all__ = [
    "CRACK_REL_DIST",
    "DEGENERATE_REL_AREA",
    "DELAUNAY_TOL_RAD",
    "FOLD_COS",
    "GEOMETRY_KEYS",
    "NEEDLE_EDGE_RATIO",
    "NEEDLE_MIN_ANGLE_DEG",
    "connected_components",
    "degenerate_face_mask",
    "edges_unique",
    "face_areas",
    "format_report",
    "mesh_report",
    "describe_self_intersections",
    "intersecting_faces",
    "operator_diagnostics",
    "part_orientation",
    "self_intersections",
]

#: A face is degenerate when its area is at most this times the squared mean
#: edge length: relative, so that the test means the same in mm and in metres.
DEGENERATE_REL_AREA = 1e-12
#: A (non-degenerate) face is a needle when longest / shortest edge exceeds this ...
NEEDLE_EDGE_RATIO = 10.0
#: ... or when its smallest angle is below this many degrees.  The angle test
#: also catches "caps" (one angle near 180 degrees, edges of similar length),
#: which spoil cotangent weights as badly as needles do.
NEEDLE_MIN_ANGLE_DEG = 5.0
#: An edge is non-Delaunay when the angles opposite it sum to more than pi plus
#: this (radians; one angle above pi/2 on a boundary edge): its cotangent weight
#: (cot a + cot b) / 2 is negative.  The margin keeps the cyclic quads of
#: latitude-longitude grids (angle sum pi to rounding) out of the count.
DELAUNAY_TOL_RAD = 1e-6
#: Two faces across an edge are folded onto each other when their unit
#: normals' dot product is below this (dihedral angle under 60 degrees).
FOLD_COS = -0.5
#: A boundary vertex or edge midpoint lies on another boundary edge when it is
#: within this fraction of that edge's length from it (a T-junction or crack;
#: 5 % covers a hanging vertex pushed onto a curved surface, l / 8 of the chord).
CRACK_REL_DIST = 0.05

#: mesh_report's keys that need the per-face geometry (None with quality=False).
GEOMETRY_KEYS = ("degenerate_faces", "needle_faces", "obtuse_fraction", "obtuse_faces", "max_angle_deg",
                 "nondelaunay_edges", "nondelaunay_fraction", "t_junctions", "crack_edges",
                 "crack_loops", "edge_length", "area")


def _check_faces(faces: np.ndarray, n_vertices: int | None = None) -> np.ndarray:
    faces = np.asarray(faces)
    if faces.size == 0:
        return np.zeros((0, 3), dtype=np.int64)
    if faces.ndim != 2 or faces.shape[1] != 3:
        raise DataError(f"faces must be triangles (#F by 3), got shape {faces.shape}")
    if not np.issubdtype(faces.dtype, np.integer) and (
            not np.all(np.isfinite(faces)) or np.any(faces != np.round(faces))):
        raise DataError("face indices must be integers")
    faces = faces.astype(np.int64, copy=False)
    if faces.min() < 0:
        raise DataError(f"faces contain a negative vertex index ({int(faces.min())})")
    if n_vertices is not None and faces.max() >= n_vertices:
        raise DataError(
            f"faces refer to vertex {int(faces.max())} but the mesh has only {n_vertices} vertices"
        )
    return faces


def _edge_groups(faces: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unique edges, the edge of each half-edge, and half-edges grouped by edge.

    Half-edge ``3 f + k`` runs from ``faces[f, (k+1) % 3]`` to
    ``faces[f, (k+2) % 3]`` (opposite corner k).  ``order`` lists half-edge
    indices so that those of one edge are contiguous, edges in row order;
    returning it spares callers a second sort.
    """
    if _graph is not None and len(faces):
        # compiled: a counting sort by the smaller vertex instead of an argsort of 3#F keys
        H = 3 * len(faces)
        edges = np.empty((H, 2), dtype=np.int64)
        he_edge = np.empty(H, dtype=np.int64)
        order = np.empty(H, dtype=np.int64)
        n_edges = _graph.edge_groups(np.ascontiguousarray(faces, dtype=np.int64), int(n), edges, he_edge, order)
        return edges[:n_edges].copy(), he_edge, order
    start = faces[:, [1, 2, 0]].ravel()
    end = faces[:, [2, 0, 1]].ravel()
    # One int64 key per pair makes the sort 1-D (much faster than rows);
    # lo * n + hi is increasing in (lo, hi), so edges come out lexsorted.
    keys = np.minimum(start, end) * n + np.maximum(start, end)
    order = np.argsort(keys)
    sorted_keys = keys[order]
    new = np.empty(len(keys), dtype=bool)
    new[:1] = True
    np.not_equal(sorted_keys[1:], sorted_keys[:-1], out=new[1:])
    uniq = sorted_keys[new]
    he_edge = np.empty(len(keys), dtype=np.int64)
    he_edge[order] = np.cumsum(new) - 1
    return np.stack([uniq // n, uniq % n], axis=1), he_edge, order


def edges_unique(faces: np.ndarray, n_vertices: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The undirected edges of a triangle mesh and each face's three edges.

    Parameters
    ----------
    faces : (#F, 3) int
        Triangles as vertex indices.
    n_vertices : int, optional
        Number of vertices (default: largest index + 1); only used to encode
        edge pairs as single integers.

    Returns
    -------
    edges : (#E, 2) int64
        Each edge once, as ``(lo, hi)`` with ``lo <= hi``, rows sorted
        lexicographically.
    face_edges : (#F, 3) int64
        ``face_edges[f, k]`` is the row of ``edges`` holding the edge
        *opposite* corner k, i.e. between ``faces[f, (k + 1) % 3]`` and
        ``faces[f, (k + 2) % 3]`` -- the convention of the gradient and
        cotangent formulas, where edge e_k faces vertex k.
    """
    faces = _check_faces(faces)
    if len(faces) == 0:
        return np.zeros((0, 2), dtype=np.int64), np.zeros((0, 3), dtype=np.int64)
    n = int(faces.max()) + 1 if n_vertices is None else max(int(n_vertices), int(faces.max()) + 1)
    edges, he_edge, _ = _edge_groups(faces, n)
    return edges, he_edge.reshape(-1, 3)


def face_areas(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Triangle areas.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int

    Returns
    -------
    (#F,) float64
        Half the norm of the cross product of two edge vectors.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = _check_faces(faces, len(v))
    return 0.5 * _norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]))


def degenerate_face_mask(
    vertices: np.ndarray,
    faces: np.ndarray,
    rel_area: float = DEGENERATE_REL_AREA,
    mean_edge_length: float | None = None,
) -> np.ndarray:
    """Faces that cannot carry a gradient: a repeated vertex or (near) zero area.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    rel_area : float
        A face is degenerate when ``area <= rel_area * mean_edge_length**2``.
    mean_edge_length : float, optional
        The length scale; by default the mean over all face edges (interior
        edges counted twice, which changes nothing that matters here).

    Returns
    -------
    (#F,) bool
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = _check_faces(faces, len(v))
    if len(f) == 0:
        return np.zeros(0, dtype=bool)
    if mean_edge_length is None:
        mean_edge_length = float(
            np.mean([_norm(v[f[:, i]] - v[f[:, j]]).mean() for i, j in ((1, 2), (2, 0), (0, 1))])
        )
    return _repeated(f) | (face_areas(v, f) <= rel_area * mean_edge_length**2)


def connected_components(faces: np.ndarray, n_vertices: int) -> tuple[int, np.ndarray]:
    """Connected components of the mesh, two vertices being joined by a face.

    Parameters
    ----------
    faces : (#F, 3) int
    n_vertices : int

    Returns
    -------
    count : int
        Number of components among the vertices that some face uses.
    labels : (#V,) int64
        Component of each vertex, numbered 0 .. count-1 in order of their
        smallest vertex index; -1 for vertices no face refers to (they are
        not components: a stray point is a file defect, not a surface).
    """
    f = _check_faces(faces, n_vertices)
    labels = np.full(n_vertices, -1, dtype=np.int64)
    if len(f) == 0:
        return 0, labels
    # Two edges per face are enough to connect its three vertices.
    rows = np.concatenate([f[:, 0], f[:, 1]])
    cols = np.concatenate([f[:, 1], f[:, 2]])
    if _graph is not None:
        used8 = np.zeros(n_vertices, dtype=np.int8)
        used8[f.ravel()] = 1
        count = _graph.components(n_vertices, rows, cols, used8, labels)  # int64 already: no copies
        return int(count), labels
    import scipy.sparse as sp  # lazily: csgraph's import is start-up time that smoothing does not need
    from scipy.sparse.csgraph import connected_components as _cc

    graph = sp.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n_vertices, n_vertices))
    _, raw = _cc(graph.tocsr(), directed=False)
    used = np.zeros(n_vertices, dtype=bool)
    used[f.ravel()] = True
    idx = np.flatnonzero(used)
    uniq, first, inverse = np.unique(raw[idx], return_index=True, return_inverse=True)
    rank = np.empty(len(uniq), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(uniq))
    labels[idx] = rank[inverse.reshape(-1)]
    return len(uniq), labels


def _n_components(n: int, rows: np.ndarray, cols: np.ndarray) -> tuple[int, np.ndarray]:
    if _graph is not None:
        labels = np.empty(n, dtype=np.int64)
        count = _graph.components(n, np.ascontiguousarray(rows, dtype=np.int64),
                                  np.ascontiguousarray(cols, dtype=np.int64), np.ones(n, dtype=np.int8), labels)
        return int(count), labels
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as _cc

    graph = sp.coo_matrix((np.ones(len(rows), dtype=np.int8), (rows, cols)), shape=(n, n))
    count, labels = _cc(graph.tocsr(), directed=False)
    return int(count), labels


def _norm(x: np.ndarray) -> np.ndarray:
    # Rows of an (n, 3) array; faster than np.linalg.norm(axis=1).
    return np.sqrt(np.einsum("ij,ij->i", x, x))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _row_min(a: np.ndarray) -> np.ndarray:
    """a.min(axis=1) of an (n, 3) array, as two elementwise minima of its columns: the same values
    (NaN included), without numpy's slow per-row reduction over three elements."""
    return np.minimum(np.minimum(a[:, 0], a[:, 1]), a[:, 2])


def _row_max(a: np.ndarray) -> np.ndarray:
    """a.max(axis=1) of an (n, 3) array (see _row_min)."""
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])


def _repeated(f: np.ndarray) -> np.ndarray:
    return (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])


def _nondelaunay_edges(angles: np.ndarray, ok: np.ndarray, he_edge: np.ndarray, per_edge: np.ndarray) -> np.ndarray:
    """(#E,) bool: edges whose cotangent weight is negative (opposite angles sum above pi).

    ``angles[f, k]`` is the angle at corner k, opposite half-edge 3 f + k;
    degenerate faces add nothing.  A boundary edge has one opposite angle.
    """
    a = np.where(ok[:, None], angles, 0.0).ravel()
    total = np.bincount(he_edge, weights=a, minlength=len(per_edge))
    limit = np.where(per_edge == 1, 0.5 * np.pi, np.pi) + DELAUNAY_TOL_RAD
    return (per_edge <= 2) & (total > limit)


#: cot(NEEDLE_MIN_ANGLE_DEG): an angle is below that iff its cotangent is above this.
_COT_NEEDLE = 1.0 / np.tan(np.deg2rad(NEEDLE_MIN_ANGLE_DEG))
#: Relative margin of the cotangent prefilters (operator_diagnostics): rounding moves a cotangent by
#: ~1e-16 of its size, a counted angle lies at least DELAUNAY_TOL_RAD beyond its threshold.
_MARGIN = 1e-9


def _angles(area: np.ndarray, dots: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """(len(rows), 3) corner angles of the faces ``rows``, computed as mesh_report computes them."""
    return np.arctan2(2.0 * area[rows, None], dots[rows])


def _nondelaunay_count(area: np.ndarray, cot_ok: np.ndarray, dots: np.ndarray, h1: np.ndarray, h2: np.ndarray,
                       hb: np.ndarray) -> int:
    """The number of edges :func:`_nondelaunay_edges` marks, from the half-edge pairs of the two-face
    edges (h1, h2) and the half-edges hb of the boundary edges.

    cot_ok is the corner cotangent, NaN on degenerate faces (which add no angle: an edge with one
    never sums above pi). An angle sum above pi + DELAUNAY_TOL_RAD makes cot a + cot b =
    sin(a + b) / (sin a sin b) below -1e-6, so the sums that are not clearly positive are the
    candidates, and the angles decide among them.
    """
    c = cot_ok.ravel()
    d = dots.ravel()
    a1, a2 = c[h1], c[h2]
    total = a1 + a2
    with np.errstate(invalid="ignore"):
        # with both cotangents >= 0 the test below reads total < _MARGIN (1 + total): a cheap first cut
        pre = np.flatnonzero((total < 2 * _MARGIN) | (np.minimum(a1, a2) < 0))
        a1, a2 = a1[pre], a2[pre]
        cand = pre[total[pre] < _MARGIN * (1.0 + np.abs(a1) + np.abs(a2))]
    k1, k2 = h1[cand], h2[cand]
    total = np.arctan2(2.0 * area[k1 // 3], d[k1]) + np.arctan2(2.0 * area[k2 // 3], d[k2])
    count = int(np.count_nonzero(total > np.pi + DELAUNAY_TOL_RAD))
    if len(hb):
        cb = c[hb]
        with np.errstate(invalid="ignore"):
            kb = hb[cb < _MARGIN * (1.0 + np.abs(cb))]
        count += int(np.count_nonzero(np.arctan2(2.0 * area[kb // 3], d[kb]) > 0.5 * np.pi + DELAUNAY_TOL_RAD))
    return count


def _inverted_faces(v: np.ndarray, f: np.ndarray, ok: np.ndarray | None, g1: np.ndarray, g2: np.ndarray,
                    same_dir: np.ndarray, areas: np.ndarray | None) -> int:
    """Faces folded over against the rest of the surface (a vertex pulled across an edge).

    Faces are joined across consistently oriented two-face edges whose
    normals are not folded (dot > FOLD_COS); in each connected component
    of the mesh the patch with the largest area is the surface's side, and
    the faces of the other patches are inverted.  Known bug: both sheets of
    a genuinely thin, sharp-rimmed part (a blade folded at under 60 degrees
    all round) are told apart the same way, and the smaller counts as inverted.
    """
    m = len(f)
    if m == 0:
        return 0
    # 2 A n, unnormalized, coordinate by coordinate: gathers of contiguous 1-D columns and
    # elementwise products are several times cheaper than np.cross and einsum on (#F, 3) rows.
    # np.cross's products, and sums in the order (x + z) + y that numpy's einsum takes over three
    # terms: the values of the row-wise version to the last bit. Computed in place, because every
    # fresh (#F,) or (#E,) array is memory the process touches for the first time.
    x, y, z = (np.ascontiguousarray(v[:, i]) for i in range(3))
    f0, f1, f2 = (np.ascontiguousarray(f[:, i]) for i in range(3))
    x0, y0, z0 = x[f0], y[f0], z[f0]
    ax, ay, az = x[f1], y[f1], z[f1]
    bx, by, bz = x[f2], y[f2], z[f2]
    for p, q, o in ((ax, bx, x0), (ay, by, y0), (az, bz, z0)):
        np.subtract(p, o, out=p)
        np.subtract(q, o, out=q)
    nx, ny, nz = x0, y0, z0                       # reused: the corner positions are no longer needed
    tmp = np.empty_like(nx)
    for out, (p, q, r, s) in ((nx, (ay, bz, az, by)), (ny, (az, bx, ax, bz)), (nz, (ax, by, ay, bx))):
        np.multiply(p, q, out=out)
        np.multiply(r, s, out=tmp)
        np.subtract(out, tmp, out=out)
    del ax, ay, az, bx, by, bz, tmp
    # a fold needs normals more than 90 degrees apart: the sign of the raw dot product rules most
    # meshes out without any norm; d = (nx nx' + nz nz') + ny ny', in that order
    d = nx[g1]
    d *= nx[g2]
    t = nz[g1]
    t *= nz[g2]
    d += t
    np.take(ny, g1, out=t)
    t *= ny[g2]
    d += t
    del t
    if not np.any((d < 0) & ~same_dir):
        return 0
    dbl = np.sqrt((nx * nx + nz * nz) + ny * ny)
    if ok is None:  # without the per-face geometry: the same degenerate test as mesh_report's
        mean_len = float(np.mean([_norm(v[f[:, i]] - v[f[:, j]]).mean() for i, j in ((1, 2), (2, 0), (0, 1))]))
        ok = ~_repeated(f) & (0.5 * dbl > DEGENERATE_REL_AREA * mean_len**2)
    areas = 0.5 * dbl if areas is None else areas
    join = ~same_dir & ok[g1] & ok[g2]
    with np.errstate(invalid="ignore", divide="ignore"):
        join &= d > FOLD_COS * dbl[g1] * dbl[g2]
    if join.all():
        return 0
    _, patch = _n_components(m, g1[join], g2[join])
    _, comp = _n_components(m, g1, g2)          # the mesh's components, through any shared edge
    # the patch of largest area in each component
    patch_area = np.bincount(patch, weights=np.where(ok, areas, 0.0))
    patch_comp = np.zeros(len(patch_area), dtype=np.int64)
    patch_comp[patch] = comp
    order = np.lexsort((-patch_area, patch_comp))
    first = np.ones(len(order), dtype=bool)
    first[1:] = patch_comp[order[1:]] != patch_comp[order[:-1]]
    main = np.zeros(len(patch_area), dtype=bool)
    main[order[first]] = True
    return int(np.count_nonzero(ok & ~main[patch]))


def _segment_distance(x: np.ndarray, p: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance of points x (n, 3) to segments p q (n, 3), and the parameter t in [0, 1] of the nearest point."""
    d = q - p
    t = np.clip(_dot(x - p, d) / np.maximum(_dot(d, d), 1e-300), 0.0, 1.0)
    return _norm(x - (p + t[:, None] * d)), t


def _cracks(v: np.ndarray, b_edges: np.ndarray, b_edge_label: np.ndarray) -> dict[str, int]:
    """T-junctions and cracks: boundary that lies on other boundary (a seam that was never stitched).

    t_junctions
        Boundary vertices inside another boundary edge (a hanging vertex:
        one side of the seam was split, the other not).
    crack_edges
        Boundary edges whose midpoint lies on another boundary edge.
    crack_loops
        Connected pieces of the boundary all of whose edges are crack edges:
        holes that are not holes.
    Within CRACK_REL_DIST of the other edge's length.  Candidate pairs come
    from a k-d tree of edge midpoints within twice the longest boundary edge:
    a few per edge on ordinary boundaries.
    """
    zero = {"t_junctions": 0, "crack_edges": 0, "crack_loops": 0}
    nb = len(b_edges)
    if nb < 2:
        return zero
    # lazily: only meshes with a boundary pay for the import
    from scipy.spatial import cKDTree

    P, Q = v[b_edges[:, 0]], v[b_edges[:, 1]]
    mid = 0.5 * (P + Q)
    length = _norm(Q - P)
    pairs = cKDTree(mid).query_pairs(r=float(length.max()) * (1.0 + CRACK_REL_DIST), output_type="ndarray")
    if len(pairs) == 0:
        return zero
    i, j = np.concatenate([pairs[:, 0], pairs[:, 1]]), np.concatenate([pairs[:, 1], pairs[:, 0]])
    tol = CRACK_REL_DIST * length[j]
    dist, _ = _segment_distance(mid[i], P[j], Q[j])
    on = dist <= tol
    # Two boundary edges from one vertex lie on each other only if one's far end lies on the other
    # (a T-junction's halves along the long side); a thin fin's two sides come close but do not.
    ei, ej = b_edges[i], b_edges[j]
    share_0 = (ei[:, 0] == ej[:, 0]) | (ei[:, 0] == ej[:, 1])
    share_1 = (ei[:, 1] == ej[:, 0]) | (ei[:, 1] == ej[:, 1])
    shared = share_0 | share_1
    if shared.any():
        k = np.flatnonzero(shared & on)
        far_i = np.where(share_0[k], ei[k, 1], ei[k, 0])
        far_j = np.where((ej[k, 0] == ei[k, 0]) | (ej[k, 0] == ei[k, 1]), ej[k, 1], ej[k, 0])
        d_i, _ = _segment_distance(v[far_i], P[j[k]], Q[j[k]])
        d_j, _ = _segment_distance(v[far_j], P[i[k]], Q[i[k]])
        on[k] = (d_i <= tol[k]) | (d_j <= CRACK_REL_DIST * length[i[k]])
    covered = np.zeros(nb, dtype=bool)
    covered[i[on]] = True
    hanging = []
    for end in (0, 1):                           # an end of edge i inside edge j
        x = b_edges[i, end]
        dist, t = _segment_distance(v[x], P[j], Q[j])
        inside = (x != b_edges[j, 0]) & (x != b_edges[j, 1]) & (dist <= tol)
        inside &= (t * length[j] > tol) & ((1.0 - t) * length[j] > tol)
        hanging.append(x[inside])
    hanging = np.unique(np.concatenate(hanging))
    labels, inverse = np.unique(b_edge_label, return_inverse=True)
    all_covered = (np.bincount(inverse, weights=covered, minlength=len(labels))
                   == np.bincount(inverse, minlength=len(labels)))
    return {"t_junctions": len(hanging), "crack_edges": int(covered.sum()),
            "crack_loops": int(np.count_nonzero(all_covered))}


def _stats(x: np.ndarray) -> dict[str, float] | None:
    if x.size == 0:
        return None
    return {
        "min": float(x.min()),
        "mean": float(x.mean()),
        "median": float(np.median(x)),
        "max": float(x.max()),
        "std": float(x.std()),
    }


def mesh_report(vertices: np.ndarray, faces: np.ndarray, quality: bool = True,
                tables: dict | None = None) -> dict[str, Any]:
    """Topology, defects and edge statistics of a triangle mesh.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    quality : bool
        False skips the per-face geometry (degenerate, needle and obtuse
        faces, edge lengths, areas: those keys are None), which is 40 % of the
        time on large meshes and not needed to choose a sign method.
    tables : dict, optional
        If given, receives ``face_edges`` ((#F, 3) int64, as from
        :func:`edges_unique`) and ``n_edges``: the edge table built here,
        for callers that need it next (the pseudonormal signs).

    Returns
    -------
    dict
        JSON-serializable (plain ints, floats, bools, None, lists):

        n_vertices, n_faces, n_edges
            Counts; edges are undirected and unique.
        isolated_vertices
            Vertices no face refers to (left out of everything below).
        components
            Connected components through faces.
        euler_characteristic
            V - E + F over referenced vertices.
        closed
            No boundary edge (and at least one face).
        manifold
            No edge with more than two faces and no vertex whose faces form
            more than one fan (the pinch of two cones, a bow-tie).
        orientable
            Whether the faces can be oriented consistently (checked through
            the manifold edges); None when the mesh has non-manifold edges.
        genus
            Total genus from chi = 2 C - 2 g (sum over components) when the
            mesh is closed, manifold and orientable; else None.
        boundary_edges
            Edges with exactly one face.
        boundary_loops
            Independent cycles of the boundary-edge graph, E_b - V_b + C_b:
            the number of boundary loops, two loops meeting at a pinch vertex
            counting as two.
        nonmanifold_edges
            Edges with more than two faces.
        nonmanifold_vertices
            Vertices with more than one fan of faces, or on a non-manifold edge.
        inconsistent_edges
            Two-face edges that both faces traverse in the same direction
            (one of them is flipped).
        duplicate_faces
            Faces using the same three vertices as an earlier face, in any order.
        degenerate_faces
            Repeated vertex index, or area <= 1e-12 * (mean edge length)^2.
        needle_faces
            Non-degenerate faces with longest / shortest edge > 10 or smallest
            angle < 5 degrees (see the module constants).
        obtuse_fraction
            Fraction of non-degenerate faces with an angle above 90 degrees
            (where a cotangent turns negative); None without faces.
        obtuse_faces
            The number of those faces.
        max_angle_deg
            The largest angle of a non-degenerate face, in degrees (the
            maximum-angle condition: caps near 180 degrees spoil the
            cotangent operator, needles alone do not); None without faces.
        nondelaunay_edges, nondelaunay_fraction
            Edges whose opposite angles sum above pi (a boundary edge: its one
            angle above pi/2), i.e. whose cotangent weight is negative; and
            their share of all edges.  What the intrinsic-Delaunay operator repairs.
        inverted_faces
            Faces folded over against their surroundings (normals more than
            120 degrees from the neighbours', in a patch smaller than the
            rest of their component), as when a vertex is pulled across an edge.
            Counted with ``quality=False`` too: pseudonormal signs are wrong
            next to such faces, and the sign choice reads this.
        t_junctions
            Boundary vertices lying inside another boundary edge (hanging vertices).
        crack_edges
            Boundary edges whose midpoint lies on another boundary edge.
        crack_loops
            Boundary pieces made only of crack edges: seams that are not holes.
            The cotangent operator sees a crack as a cut; the level set does not.
        edge_length
            {min, mean, median, max, std} over unique edges, or None.
        area
            {total, min, max} of face areas, or None.
        bbox
            {min: [x, y, z], max: [x, y, z]} of the referenced vertices, or None.
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3:
        raise DataError(f"vertices must be #V by 3, got shape {v.shape}")
    n = len(v)
    f = _check_faces(faces, n)
    m = len(f)

    used = np.zeros(n, dtype=bool)
    used[f.ravel()] = True
    n_used = int(used.sum())
    if used.any() and not np.all(np.isfinite(v[used])):
        raise DataError("vertex coordinates contain NaN or infinity")

    if m:
        edges, he_edge, order = _edge_groups(f, n)
    else:
        edges, he_edge, order = (np.zeros((0, 2), np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    n_e = len(edges)
    if tables is not None:
        tables["face_edges"] = he_edge.reshape(-1, 3)
        tables["n_edges"] = n_e
    per_edge = np.bincount(he_edge, minlength=n_e)
    boundary = per_edge == 1
    nonmanifold_e = per_edge > 2

    # The two half-edges of each two-face edge, side by side: an edge's group in ``order`` ends at the
    # running sum of the multiplicities.  Each temporary is dropped once read, so that the peak is a
    # few (#E,) arrays beyond the edge table rather than all of them at once.
    at = np.cumsum(per_edge)
    at = at[per_edge == 2]
    at -= 2
    h1 = order[at]
    at += 1
    h2 = order[at]
    del at, order
    # half-edge 3f+k runs opposite corner k, from corner (k+1) % 3 to corner (k+2) % 3
    after, before_ = np.array([1, 2, 0]), np.array([2, 0, 1])   # the corners that start / end half-edge k
    g1, k1 = np.divmod(h1, 3)
    g2, k2 = np.divmod(h2, 3)
    del h1, h2
    fr = f.ravel()
    c1s = 3 * g1 + after[k1]
    c2s = 3 * g2 + after[k2]
    same_dir = fr[c1s] == fr[c2s]
    inconsistent = int(same_dir.sum())

    # Fans around vertices: corners 3f+k of the same vertex are joined across
    # each two-face edge they share; a manifold vertex has a single fan.
    nt = len(g1)
    rows = np.empty(2 * nt, dtype=np.int64)
    cols = np.empty(2 * nt, dtype=np.int64)
    rows[:nt] = c1s
    np.add(3 * g1, before_[k1], out=rows[nt:])
    del c1s, k1
    c2e = 3 * g2 + before_[k2]
    del k2
    np.copyto(cols[:nt], np.where(same_dir, c2s, c2e))
    np.copyto(cols[nt:], np.where(same_dir, c2e, c2s))
    del c2s, c2e
    if m:
        n_fans, corner_label = _n_components(3 * m, rows, cols)
        del rows, cols
        fan_vertex = np.empty(n_fans, dtype=np.int64)
        fan_vertex[corner_label] = fr
        del corner_label
        fans = np.bincount(fan_vertex, minlength=n)
        del fan_vertex
    else:
        fans = np.zeros(n, dtype=np.int64)
    bad_vertex = fans > 1
    bad_vertex[edges[nonmanifold_e].ravel()] = True
    nonmanifold_v = int(bad_vertex.sum())

    # Orientability: faces f (side 0) and f + m (side 1, flipped); an edge
    # ties same sides when its faces agree and opposite sides when they
    # don't.  A face reachable from its own flip means no consistent orientation.
    orientable: bool | None = None
    if m and not nonmanifold_e.any() and not inconsistent:
        orientable = True    # the faces as given are a consistent orientation
    elif m and not nonmanifold_e.any():
        rows = np.concatenate([g1, g1 + m])
        cols = np.concatenate([np.where(same_dir, g2 + m, g2), np.where(same_dir, g2, g2 + m)])
        _, side_label = _n_components(2 * m, rows, cols)
        orientable = bool(np.all(side_label[:m] != side_label[m:]))

    n_comp, _ = connected_components(f, n)
    chi = n_used - n_e + m

    b_edges = edges[boundary]
    if len(b_edges):
        b_vertices = np.unique(b_edges)
        _, b_label = _n_components(n, b_edges[:, 0], b_edges[:, 1])
        loops = len(b_edges) - len(b_vertices) + len(np.unique(b_label[b_vertices]))
    else:
        loops = 0

    closed = m > 0 and not boundary.any()
    manifold = not nonmanifold_e.any() and nonmanifold_v == 0
    genus = None
    if closed and manifold and orientable and (2 * n_comp - chi) >= 0 and (2 * n_comp - chi) % 2 == 0:
        genus = (2 * n_comp - chi) // 2

    # Duplicates: sort each face's indices, then sort the faces, then compare neighbours.
    if m and n < 1 << 21:   # the sorted triple as one int64 key: one sort instead of a lexsort
        # the triple sorted from its columns (min, middle, max) with elementwise min/max, not np.sort(axis=1)
        lo, hi = _row_min(f), _row_max(f)
        key = np.sort((lo << 42) | ((f[:, 0] + f[:, 1] + f[:, 2] - lo - hi) << 21) | hi)
        duplicates = int(np.count_nonzero(key[1:] == key[:-1]))
    elif m:
        s = np.sort(f, axis=1)
        s = s[np.lexsort((s[:, 2], s[:, 1], s[:, 0]))]
        duplicates = int(np.all(s[1:] == s[:-1], axis=1).sum())
    else:
        duplicates = 0

    geometry = None
    if quality:
        lengths = _norm(v[edges[:, 0]] - v[edges[:, 1]])
        mean_len = float(lengths.mean()) if n_e else 0.0

        # Edge vectors e_k opposite corner k; the angle at corner k is between
        # -e_{k+1} and e_{k+2}, and |cross| = 2A at every corner, so
        # atan2(2A, dot) gives all three angles stably.
        p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        e0, e1, e2 = p2 - p1, p0 - p2, p1 - p0
        areas = 0.5 * _norm(np.cross(e1, e2))
        lens = np.stack([_norm(e0), _norm(e1), _norm(e2)], axis=1)
        dots = -np.stack([_dot(e1, e2), _dot(e2, e0), _dot(e0, e1)], axis=1)
        degenerate = _repeated(f) | (areas <= DEGENERATE_REL_AREA * mean_len**2)
        ok = ~degenerate
        angles = np.arctan2(2.0 * areas[:, None], dots)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = _row_max(lens) / _row_min(lens)
        needle = ok & ((ratio > NEEDLE_EDGE_RATIO) | (_row_min(angles) < np.deg2rad(NEEDLE_MIN_ANGLE_DEG)))
        # Relative tolerance so that exact right angles (grids) are not obtuse;
        # the two sides at corner k are e_{k+1} and e_{k+2}.
        obtuse = ok & _row_max(dots < -1e-12 * lens[:, [1, 2, 0]] * lens[:, [2, 0, 1]])
        n_ok = int(ok.sum())
        nondelaunay = _nondelaunay_edges(angles, ok, he_edge, per_edge)
        b_edge_label = b_label[b_edges[:, 0]] if len(b_edges) else np.zeros(0, dtype=np.int64)
        cracks = _cracks(v, b_edges, b_edge_label)

        geometry = {
            "degenerate_faces": int(degenerate.sum()),
            "needle_faces": int(needle.sum()),
            "obtuse_fraction": float(obtuse.sum() / n_ok) if n_ok else None,
            "obtuse_faces": int(obtuse.sum()),
            "max_angle_deg": float(np.degrees(_row_max(angles)[ok].max())) if n_ok else None,
            "nondelaunay_edges": int(nondelaunay.sum()),
            "nondelaunay_fraction": float(nondelaunay.sum() / n_e) if n_e else None,
            **cracks,
            "edge_length": _stats(lengths),
            "area": None if m == 0 else {
                "total": float(areas.sum()),
                "min": float(areas.min()),
                "max": float(areas.max()),
            },
        }
    return {
        "n_vertices": n,
        "n_faces": m,
        "n_edges": n_e,
        "isolated_vertices": n - n_used,
        "components": n_comp,
        "euler_characteristic": int(chi),
        "closed": bool(closed),
        "manifold": bool(manifold),
        "orientable": orientable,
        "genus": None if genus is None else int(genus),
        "boundary_edges": int(boundary.sum()),
        "boundary_loops": int(loops),
        "nonmanifold_edges": int(nonmanifold_e.sum()),
        "nonmanifold_vertices": nonmanifold_v,
        "inconsistent_edges": inconsistent,
        "duplicate_faces": duplicates,
        "inverted_faces": _inverted_faces(v, f, None, g1, g2, same_dir, None),
        **(geometry or dict.fromkeys(GEOMETRY_KEYS)),
        "bbox": _bbox(v, used, n_used),
    }


def operator_diagnostics(vertices: np.ndarray, faces: np.ndarray, geometry=None,
                         tables: dict | None = None) -> dict[str, Any]:
    """The mesh defects that decide which surface operator is accurate: what ``--backend auto`` reads.

    A lean subset of :func:`mesh_report` (same definitions, same numbers):
    one edge table, the corner angles, a components pass only when some
    faces are folded, a k-d tree only when the mesh has a boundary.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int  (#F may be 0: a point cloud)
    geometry : tuple, optional
        ``explicit.massmatrix.corner_geometry(vertices, faces)`` if the caller has it
        (area (#F,), cot (#F, 3), squared opposite edge lengths (#F, 3), corner dots (#F, 3)).
    tables : dict, optional
        If given and the mesh has faces, receives "corners" (that geometry,
        computed here if not given) and "edges" ((edges (#E, 2), face_edges
        (#F, 3)) as :func:`edges_unique` returns them): for the operators next.

    Returns
    -------
    dict
        n_vertices, n_faces, boundary_edges, nonmanifold_edges, needle_faces,
        max_angle_deg, nondelaunay_edges, nondelaunay_fraction, inverted_faces,
        t_junctions, crack_edges, crack_loops (as in :func:`mesh_report`) and
        edge_length {mean, std} over face edges (interior edges counted twice).

    See also: mesh_report, meshlevel.backend_choice.choose_route.
    """
    v = np.asarray(vertices, dtype=np.float64)
    n = len(v)
    f = _check_faces(faces, n)
    m = len(f)
    out: dict[str, Any] = {"n_vertices": n, "n_faces": m}
    if m == 0:
        out.update(dict.fromkeys(("boundary_edges", "nonmanifold_edges", "needle_faces", "nondelaunay_edges",
                                  "inverted_faces", "t_junctions", "crack_edges", "crack_loops"), 0))
        out.update(max_angle_deg=None, nondelaunay_fraction=None, edge_length=None)
        return out
    if geometry is None:
        from .explicit.massmatrix import corner_geometry

        geometry = corner_geometry(v, f)
    area, cot, l2, dots = geometry
    lens = np.sqrt(l2)
    mean_len = float(lens.mean())
    ok = ~_repeated(f) & (area > DEGENERATE_REL_AREA * mean_len**2)
    # The angles are mesh_report's, atan2(2A, dot), but taken only where a test could be decided by
    # them: each test has an exact cotangent counterpart (cot = dot / 2A is decreasing in the angle),
    # which picks the candidates with a margin far above rounding; the angles then decide.
    cot_ok = np.where(ok[:, None], cot, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = _row_max(lens) / _row_min(lens)
        small = np.flatnonzero(_row_max(cot_ok) > _COT_NEEDLE * (1.0 - _MARGIN))   # an angle near or under 5°
    needle = ok & (ratio > NEEDLE_EDGE_RATIO)
    needle[small] |= _row_min(_angles(area, dots, small)) < np.deg2rad(NEEDLE_MIN_ANGLE_DEG)

    edges, he_edge, order = _edge_groups(f, n)
    if tables is not None:
        tables["corners"] = geometry
        tables["edges"] = (edges, he_edge.reshape(-1, 3))
    n_e = len(edges)
    per_edge = np.bincount(he_edge, minlength=n_e)
    boundary = per_edge == 1
    if len(he_edge) == 2 * n_e and per_edge.min() == 2:  # every edge has two faces (a closed manifold mesh)
        h1, h2, hb = order[0::2], order[1::2], order[:0]
    else:
        first = np.cumsum(per_edge) - per_edge
        two = np.flatnonzero(per_edge == 2)
        h1, h2, hb = order[first[two]], order[first[two] + 1], order[first[boundary]]
    # whether half-edge 3 f + k runs from its edge's larger vertex: two that agree traverse the edge
    # the same way (one byte per half-edge where the start vertices would take eight)
    down = np.empty(f.shape, dtype=bool)
    for k in range(3):
        np.greater(f[:, (k + 1) % 3], f[:, (k + 2) % 3], out=down[:, k])
    down = down.ravel()
    same_dir = down[h1] == down[h2]
    nondelaunay = _nondelaunay_count(area, cot_ok, dots, h1, h2, hb)
    b_edges = edges[boundary]
    if len(b_edges):
        _, b_label = _n_components(n, b_edges[:, 0], b_edges[:, 1])
        cracks = _cracks(v, b_edges, b_label[b_edges[:, 0]])
    else:
        cracks = {"t_junctions": 0, "crack_edges": 0, "crack_loops": 0}
    n_ok = int(ok.sum())
    if n_ok:  # the largest angle is at the corner of smallest cotangent
        low = _row_min(cot_ok)
        c_min = float(np.nanmin(low))
        near = np.flatnonzero(low <= c_min + _MARGIN * (1.0 + abs(c_min)))
        max_angle = float(np.degrees(_row_max(_angles(area, dots, near)).max()))
    out.update(
        boundary_edges=int(boundary.sum()),
        nonmanifold_edges=int(np.count_nonzero(per_edge > 2)),
        needle_faces=int(needle.sum()),
        max_angle_deg=max_angle if n_ok else None,
        nondelaunay_edges=nondelaunay,
        nondelaunay_fraction=float(nondelaunay / n_e),
        inverted_faces=_inverted_faces(v, f, ok, h1 // 3, h2 // 3, same_dir, area),
        edge_length={"mean": mean_len, "std": float(lens.std())},
        **cracks,
    )
    return out


def _bbox(v: np.ndarray, used: np.ndarray, n_used: int) -> dict | None:
    """{min, max} of the used vertices; each coordinate reduced as one contiguous row (a strided
    reduction over (#V, 3) costs several times more)."""
    if n_used == 0:
        return None
    rows = np.ascontiguousarray((v if n_used == len(v) else v[used]).T)
    return {"min": rows.min(axis=1).tolist(), "max": rows.max(axis=1).tolist()}


def _plural(k: int, word: str, plural: str | None = None) -> str:
    return f"{k} {word}" if k == 1 else f"{k} {plural or word + 's'}"


def format_report(report: dict[str, Any]) -> str:
    """A compact multi-line summary of :func:`mesh_report`'s dict (``meshlevel info``)."""
    r = report
    if r["n_faces"] == 0 and r["n_vertices"] > 0:
        return (f"point cloud: {r['n_vertices']} points, no faces (smoothed with the point-cloud Laplacian; "
                "the level-set backend needs triangles)")
    lines = [
        f"mesh: {r['n_vertices']} vertices, {r['n_faces']} faces, {r['n_edges']} edges"
        + (f" ({_plural(r['isolated_vertices'], 'isolated vertex', 'isolated vertices')})"
           if r["isolated_vertices"] else "")
    ]
    topo = [_plural(r["components"], "component"), f"Euler characteristic {r['euler_characteristic']}"]
    if r["genus"] is not None:
        topo.append(f"genus {r['genus']}")
    topo.append("closed" if r["closed"] else
                f"{_plural(r['boundary_loops'], 'boundary loop')} ({r['boundary_edges']} edges)")
    topo.append("manifold" if r["manifold"] else "NON-MANIFOLD")
    if r["orientable"] is not None:
        topo.append("orientable" if r["orientable"] else "NON-ORIENTABLE")
    lines.append("topology: " + ", ".join(topo))

    problems = []
    for key, word, plural in [
        ("nonmanifold_edges", "non-manifold edge", None),
        ("nonmanifold_vertices", "non-manifold vertex", "non-manifold vertices"),
        ("inconsistent_edges", "inconsistently oriented edge", None),
        ("duplicate_faces", "duplicate face", None),
        ("degenerate_faces", "degenerate face", None),
        ("needle_faces", "needle face", None),
        ("inverted_faces", "inverted (folded-over) face", None),
        ("t_junctions", "T-junction (hanging vertex)", "T-junctions (hanging vertices)"),
        ("crack_edges", "crack edge (boundary lying on boundary)", "crack edges (boundary lying on boundary)"),
        ("crack_loops", "boundary loop that is a crack", "boundary loops that are cracks"),
    ]:
        if r.get(key):
            problems.append(_plural(r[key], word, plural))
    lines.append("defects: " + (", ".join(problems) if problems else "none"))
    if "self_intersections" in r:  # when self_intersections() was asked for
        lines.append("self-intersections: " + describe_self_intersections(r))

    el = r["edge_length"]
    if el is not None:
        lines.append(
            f"edge length: min {el['min']:.4g}, median {el['median']:.4g}, mean {el['mean']:.4g}, "
            f"max {el['max']:.4g} (std {el['std']:.3g})"
        )
    if r["area"] is not None:
        obtuse = r["obtuse_fraction"]
        lines.append(
            f"faces: total area {r['area']['total']:.6g}, min area {r['area']['min']:.3g}"
            + ("" if obtuse is None else f", {100 * obtuse:.1f}% obtuse")
            + ("" if r.get("max_angle_deg") is None else f", largest angle {r['max_angle_deg']:.1f} deg")
        )
    if r.get("nondelaunay_fraction") is not None:
        lines.append(f"cotangent weights: {r['nondelaunay_edges']} negative "
                     f"({100 * r['nondelaunay_fraction']:.2f}% of edges non-Delaunay)")
    if r["bbox"] is not None:
        lo = ", ".join(f"{x:.4g}" for x in r["bbox"]["min"])
        hi = ", ".join(f"{x:.4g}" for x in r["bbox"]["max"])
        lines.append(f"bounding box: [{lo}] to [{hi}]")
    return "\n".join(lines)


# ---------------------------------------------------------------- self-intersections
def intersecting_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """Pairs of faces that intersect other than in the vertices or the edge they share.

    libigl's CGAL module (``igl.copyleft.cgal.remesh_self_intersections``
    with ``detect_only``): a box-intersection broad phase over the faces'
    bounding boxes and exact predicates (CGAL's exact kernel) on the pairs,
    so touching counts as intersecting and nothing is lost to rounding.
    Faces that share an edge intersect only when they overlap in their
    plane; faces that share a vertex, only away from it.  libigl compares
    vertices by position, so copies of a vertex at the same place count as
    shared.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int

    Returns
    -------
    (k, 2) int64 or None
        Rows (f, g) with f < g, sorted; None when libigl's CGAL module cannot
        be imported (the question is then not answered).
    """
    try:
        from igl.copyleft.cgal import remesh_self_intersections
    except ImportError:
        return None
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = _check_faces(faces, len(v))
    if len(f) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.asarray(remesh_self_intersections(v, np.ascontiguousarray(f), detect_only=True)[2],
                       dtype=np.int64).reshape(-1, 2)
    pairs = np.sort(pairs, axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else pairs


def part_orientation(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parts (connected components through vertices) of a mesh, which are closed, and their volume.

    Returns
    -------
    face_part : (#F,) int64
        The part of each face, numbered as :func:`connected_components` numbers them.
    closed : (#parts,) bool
        No boundary edge (an edge of one face).
    volume : (#parts,) float64
        Signed volume (divergence theorem; positive for outward-oriented closed parts).
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = _check_faces(faces, len(v))
    n_parts, labels = connected_components(f, len(v))
    if len(f) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool), np.zeros(0)
    face_part = labels[f[:, 0]]
    edges, he_edge, _ = _edge_groups(f, len(v))
    per_edge = np.bincount(he_edge, minlength=len(edges))
    closed = np.ones(n_parts, dtype=bool)
    closed[face_part[np.flatnonzero(per_edge[he_edge] == 1) // 3]] = False   # half-edge 3 f + k is face f's
    x = v[f]
    six = np.einsum("ij,ij->i", x[:, 0], np.cross(x[:, 1], x[:, 2]))
    return face_part, closed, np.bincount(face_part, weights=six, minlength=n_parts) / 6.0


def self_intersections(vertices: np.ndarray, faces: np.ndarray, pairs: np.ndarray | None = None) -> dict[str, Any]:
    """Where a mesh passes through itself, by part (connected component).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    pairs : (k, 2) int, optional
        :func:`intersecting_faces` of this mesh, if already computed.

    Returns
    -------
    dict
        self_intersections
            Intersecting face pairs (:func:`intersecting_faces`); None when
            not checked (libigl's CGAL module missing), and then the counts
            below that depend on it are None too.
        parts, closed_parts
            Connected components (through vertices), and those without a
            boundary edge.
        intersecting_part_pairs
            Pairs of distinct parts that intersect each other.
        self_intersecting_parts
            Parts with an intersecting face pair of their own.
        negative_volume_parts
            Closed parts of negative signed volume: their faces are oriented
            inward, either inside out (the winding number inside is -1) or as
            the wall of a cavity in another part (0 inside: outside).

    Several closed parts that overlap bound their union: a point inside two
    of them has winding number 2.  Pseudonormal signs are wrong there (the
    closest sheet may be the inner one of the other part), ray parity too
    (an even count), the winding number is not.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = _check_faces(faces, len(v))
    face_part, closed, volume = part_orientation(v, f)
    n_parts = len(closed)
    out: dict[str, Any] = {"parts": int(n_parts), "closed_parts": int(np.count_nonzero(closed)),
                           "negative_volume_parts": int(np.count_nonzero(closed & (volume < 0)))}
    if pairs is None:
        pairs = intersecting_faces(v, f)
    if pairs is None:
        out.update(self_intersections=None, intersecting_part_pairs=None, self_intersecting_parts=None)
        return out
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    pa, pb = face_part[pairs[:, 0]], face_part[pairs[:, 1]]
    between = pa != pb
    lo, hi = np.minimum(pa[between], pb[between]), np.maximum(pa[between], pb[between])
    out.update(
        self_intersections=int(len(pairs)),
        intersecting_part_pairs=int(len(np.unique(lo * max(n_parts, 1) + hi))),
        self_intersecting_parts=int(len(np.unique(pa[~between]))),
    )
    return out


def describe_self_intersections(report: dict[str, Any]) -> str:
    """One phrase for :func:`self_intersections`' dict, e.g. "2 closed parts, 1 intersecting pair"."""
    r = report
    if r.get("self_intersections") is None:
        return "self-intersections not checked (libigl's CGAL module is missing)"
    if "parts" not in r:  # a count without the parts' summary
        return _plural(r["self_intersections"], "self-intersection")
    parts = (_plural(r["parts"], "closed part") if r["closed_parts"] == r["parts"]
             else f"{_plural(r['parts'], 'part')} ({r['closed_parts']} closed)")
    if not r["self_intersections"]:
        return f"{parts}, no self-intersections"
    what = []
    if r["intersecting_part_pairs"]:
        what.append(_plural(r["intersecting_part_pairs"], "intersecting pair"))
    k = r["self_intersecting_parts"]
    if k:
        what.append("intersecting itself" if r["parts"] == 1 else
                    "1 part intersecting itself" if k == 1 else f"{k} parts intersecting themselves")
    return f"{parts}, " + ", ".join(what) + f" ({_plural(r['self_intersections'], 'face pair')})"


def topology(vertices: np.ndarray, faces: np.ndarray) -> dict[str, int]:
    """Components and Euler characteristic only: what a transfer-error check compares.

    A fraction of mesh_report's cost (which also classifies every edge, face
    and vertex): one edge table and one connected-components pass.
    """
    f = _check_faces(faces, len(vertices))
    n = len(vertices)
    if _graph is not None and len(f) > TOPOLOGY_LEAN_FACES:
        return _topology_lean(f, n)
    if _graph is not None:  # compiled: no sort of the 3#F edge keys
        count, n_edges, used = _graph.mesh_topology(np.ascontiguousarray(f, dtype=np.int64), n)
        return {"components": int(count), "euler_characteristic": int(used - n_edges + len(f))}
    start, end = f[:, [1, 2, 0]].ravel(), f[:, [2, 0, 1]].ravel()
    # only the number of distinct edges is needed: one sort of int64 keys and a count of changes
    # (np.unique would also build the unique array; see benchmarks/README.md for the choice)
    keys = np.sort(np.minimum(start, end) * n + np.maximum(start, end))
    n_edges = int(1 + np.count_nonzero(keys[1:] != keys[:-1])) if len(f) else 0
    count, _ = connected_components(f, n)
    used = int(np.count_nonzero(np.bincount(f.ravel(), minlength=n)))
    return {"components": int(count), "euler_characteristic": used - n_edges + len(f)}


#: Above this many faces, topology counts with memory in proportion to a bucket of edge keys
#: (below) instead of the compiled single pass's 72 B per face of half-edge tables: a marching-cubes
#: mesh of a 1024³ grid has ~10 M faces.
TOPOLOGY_LEAN_FACES = 1 << 21

#: Faces read per step of _topology_lean (edge keys, and pairs joined per components call).
TOPOLOGY_SLICE_FACES = 1 << 20

#: Edge keys sorted at once by _topology_lean: the half-edges are split into buckets by their
#: smaller vertex (an edge's two half-edges fall in the same bucket), about this many keys each.
TOPOLOGY_BUCKET_KEYS = 1 << 22


def _edge_keys(f: np.ndarray, n: int, v0: int, v1: int) -> np.ndarray:
    """Sorted keys lo * n + hi of the half-edges of ``f`` whose smaller vertex lo is in [v0, v1)."""
    parts = []
    step = TOPOLOGY_SLICE_FACES
    for start in range(0, len(f), step):
        fs = f[start:start + step]
        for a, b in ((1, 2), (2, 0), (0, 1)):
            lo = np.minimum(fs[:, a], fs[:, b])
            keep = (lo >= v0) & (lo < v1)
            lo = lo[keep]
            hi = np.maximum(fs[keep, a], fs[keep, b])
            lo *= n
            lo += hi
            parts.append(lo)
    keys = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
    del parts
    keys.sort()
    return keys


def _topology_lean(f: np.ndarray, n: int) -> dict[str, int]:
    """topology's numbers (the same definitions) without half-edge tables.

    Edges: the half-edges split into buckets by their smaller vertex, each bucket's keys
    lo * n + hi sorted in place; the distinct keys are the edges.  Components: union-find over a
    slice of faces at a time, each slice's pairs read through the labels of the slices before
    (labels compose: a vertex's final label is its component's).
    """
    m = len(f)
    n_buckets = max(1, -(-3 * m // TOPOLOGY_BUCKET_KEYS))
    width = -(-n // n_buckets)
    n_edges = 0
    for v0 in range(0, n, width):
        keys = _edge_keys(f, n, v0, v0 + width)
        if len(keys):
            n_edges += 1 + int(np.count_nonzero(keys[1:] != keys[:-1]))
        del keys
    used = np.bincount(f.ravel(), minlength=n) > 0
    n_used = int(np.count_nonzero(used))
    labels = np.arange(n, dtype=np.int64)
    every = np.ones(n, dtype=np.int8)
    step = TOPOLOGY_SLICE_FACES
    for start in range(0, m, step):
        fs = f[start:start + step]
        rows = labels[np.concatenate([fs[:, 0], fs[:, 1]])]
        cols = labels[np.concatenate([fs[:, 1], fs[:, 2]])]
        joined = np.empty(n, dtype=np.int64)
        _graph.components(n, rows, cols, every, joined)
        del rows, cols
        labels = joined[labels]
    count = len(np.unique(labels[used])) if m else 0
    return {"components": int(count), "euler_characteristic": n_used - n_edges + m}
