"""Mesh quality: defects and edge statistics of a triangle mesh, and what the operators are sensitive to.

mesh_report(V, F, quality, tables) -> dict
    What ``meshlevel info`` prints and what the transfer-error report compares before and after a
    conversion: the topology (meshlevel.geometry.topology), duplicate, degenerate, needle, obtuse
    and inverted faces, non-Delaunay edges, T-junctions and cracks, edge lengths, areas, the box.
operator_diagnostics(V, F, geometry, tables) -> dict
    The lean subset the route reads to choose a surface operator (meshlevel.route).

Everything is vectorized: the meshes people bring (cortical surfaces, scans) have 10^5 - 10^6
faces, and ``meshlevel info`` must answer in well under a second on them. Self-intersections
(faces passing through other faces) cost more and are asked for separately
(meshlevel.geometry.self_intersection).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import DataError
from .areas import DEGENERATE_REL_AREA, repeated_vertex, row_norms
from .check import check_faces, check_vertices
from .corners import corner_geometry
from .edges import edge_groups
from .pairs import close_pairs
from .topology import graph_components, surface_topology

__all__ = [
    "CRACK_REL_DIST",
    "DEGENERATE_REL_AREA",
    "DELAUNAY_TOL_RAD",
    "FOLD_COS",
    "GEOMETRY_KEYS",
    "NEEDLE_EDGE_RATIO",
    "NEEDLE_MIN_ANGLE_DEG",
    "mesh_report",
    "operator_diagnostics",
]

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


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _row_min(a: np.ndarray) -> np.ndarray:
    """a.min(axis=1) of an (n, 3) array, as two elementwise minima of its columns: the same values
    (NaN included), without numpy's slow per-row reduction over three elements."""
    return np.minimum(np.minimum(a[:, 0], a[:, 1]), a[:, 2])


def _row_max(a: np.ndarray) -> np.ndarray:
    """a.max(axis=1) of an (n, 3) array (see _row_min)."""
    return np.maximum(np.maximum(a[:, 0], a[:, 1]), a[:, 2])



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
        mean_len = float(np.mean([row_norms(v[f[:, i]] - v[f[:, j]]).mean() for i, j in ((1, 2), (2, 0), (0, 1))]))
        ok = ~repeated_vertex(f) & (0.5 * dbl > DEGENERATE_REL_AREA * mean_len**2)
    areas = 0.5 * dbl if areas is None else areas
    join = ~same_dir & ok[g1] & ok[g2]
    with np.errstate(invalid="ignore", divide="ignore"):
        join &= d > FOLD_COS * dbl[g1] * dbl[g2]
    if join.all():
        return 0
    _, patch = graph_components(m, g1[join], g2[join])
    _, comp = graph_components(m, g1, g2)          # the mesh's components, through any shared edge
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
    return row_norms(x - (p + t[:, None] * d)), t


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
    Within CRACK_REL_DIST of the other edge's length.  Candidate pairs are
    the edge midpoints within twice the longest boundary edge (pairs.close_pairs):
    a few per edge on ordinary boundaries.
    """
    zero = {"t_junctions": 0, "crack_edges": 0, "crack_loops": 0}
    nb = len(b_edges)
    if nb < 2:
        return zero
    P, Q = v[b_edges[:, 0]], v[b_edges[:, 1]]
    mid = 0.5 * (P + Q)
    length = row_norms(Q - P)
    pairs = close_pairs(mid, float(length.max()) * (1.0 + CRACK_REL_DIST))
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
        faces, edge lengths, areas: those keys are None): the sign method's
        choice does not read them.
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
    v = check_vertices(vertices)
    n = len(v)
    f = check_faces(faces, n)
    m = len(f)

    used = np.zeros(n, dtype=bool)
    used[f.ravel()] = True
    n_used = int(used.sum())
    if used.any() and not np.all(np.isfinite(v[used])):
        raise DataError("vertex coordinates contain NaN or infinity")

    topo = surface_topology(f, n, n_used)
    counts = topo.counts
    if tables is not None:
        tables["face_edges"] = topo.he_edge.reshape(-1, 3)
        tables["n_edges"] = counts["n_edges"]
    geometry = _face_quality(v, f, topo) if quality else None
    return {
        "n_vertices": n,
        "n_faces": m,
        "n_edges": counts["n_edges"],
        "isolated_vertices": n - n_used,
        **{k: counts[k] for k in ("components", "euler_characteristic", "closed", "manifold", "orientable", "genus",
                                  "boundary_edges", "boundary_loops", "nonmanifold_edges", "nonmanifold_vertices",
                                  "inconsistent_edges")},
        "duplicate_faces": _duplicate_faces(f, n),
        "inverted_faces": _inverted_faces(v, f, None, topo.g1, topo.g2, topo.same_dir, None),
        **(geometry or dict.fromkeys(GEOMETRY_KEYS)),
        "bbox": _bbox(v, used, n_used),
    }


def _duplicate_faces(f: np.ndarray, n: int) -> int:
    """Faces using the same three vertices as an earlier face, in any order: sort each face's indices,
    then the faces, then compare neighbours."""
    m = len(f)
    if m and n < 1 << 21:   # the sorted triple as one int64 key: one sort instead of a lexsort
        # the triple sorted from its columns (min, middle, max) with elementwise min/max, not np.sort(axis=1)
        lo, hi = _row_min(f), _row_max(f)
        key = np.sort((lo << 42) | ((f[:, 0] + f[:, 1] + f[:, 2] - lo - hi) << 21) | hi)
        return int(np.count_nonzero(key[1:] == key[:-1]))
    if m:
        s = np.sort(f, axis=1)
        s = s[np.lexsort((s[:, 2], s[:, 1], s[:, 0]))]
        return int(np.all(s[1:] == s[:-1], axis=1).sum())
    return 0


def _face_quality(v: np.ndarray, f: np.ndarray, topo) -> dict[str, Any]:
    """mesh_report's keys of GEOMETRY_KEYS (the per-face geometry) for a checked mesh and its topology."""
    m = len(f)
    edges, he_edge, per_edge, b_edges, b_label = topo.edges, topo.he_edge, topo.per_edge, topo.b_edges, topo.b_label
    n_e = len(edges)
    lengths = row_norms(v[edges[:, 0]] - v[edges[:, 1]])
    mean_len = float(lengths.mean()) if n_e else 0.0

    # Edge vectors e_k opposite corner k; the angle at corner k is between
    # -e_{k+1} and e_{k+2}, and |cross| = 2A at every corner, so
    # atan2(2A, dot) gives all three angles stably.
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    e0, e1, e2 = p2 - p1, p0 - p2, p1 - p0
    areas = 0.5 * row_norms(np.cross(e1, e2))
    lens = np.stack([row_norms(e0), row_norms(e1), row_norms(e2)], axis=1)
    dots = -np.stack([_dot(e1, e2), _dot(e2, e0), _dot(e0, e1)], axis=1)
    degenerate = repeated_vertex(f) | (areas <= DEGENERATE_REL_AREA * mean_len**2)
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
    return {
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
        ``meshlevel.geometry.corners.corner_geometry(vertices, faces)`` if the caller has it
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

    See also: mesh_report, meshlevel.route.choose_route.
    """
    v = np.asarray(vertices, dtype=np.float64)
    n = len(v)
    f = check_faces(faces, n)
    m = len(f)
    out: dict[str, Any] = {"n_vertices": n, "n_faces": m}
    if m == 0:
        out.update(dict.fromkeys(("boundary_edges", "nonmanifold_edges", "needle_faces", "nondelaunay_edges",
                                  "inverted_faces", "t_junctions", "crack_edges", "crack_loops"), 0))
        out.update(max_angle_deg=None, nondelaunay_fraction=None, edge_length=None)
        return out
    if geometry is None:
        geometry = corner_geometry(v, f)
    area, cot, l2, dots = geometry
    lens = np.sqrt(l2)
    mean_len = float(lens.mean())
    ok = ~repeated_vertex(f) & (area > DEGENERATE_REL_AREA * mean_len**2)
    # The angles are mesh_report's, atan2(2A, dot), but taken only where a test could be decided by
    # them: each test has an exact cotangent counterpart (cot = dot / 2A is decreasing in the angle),
    # which picks the candidates with a margin far above rounding; the angles then decide.
    cot_ok = np.where(ok[:, None], cot, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = _row_max(lens) / _row_min(lens)
        small = np.flatnonzero(_row_max(cot_ok) > _COT_NEEDLE * (1.0 - _MARGIN))   # an angle near or under 5°
    needle = ok & (ratio > NEEDLE_EDGE_RATIO)
    needle[small] |= _row_min(_angles(area, dots, small)) < np.deg2rad(NEEDLE_MIN_ANGLE_DEG)

    edges, he_edge, order = edge_groups(f, n)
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
        _, b_label = graph_components(n, b_edges[:, 0], b_edges[:, 1])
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
