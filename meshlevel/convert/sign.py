"""Inside/outside signs of points near a triangle mesh (negative inside).

signs(V, F, P, C, face, method, bary=None, ...) -> (s, info)
    V : #V by 3, F : #F by 3, P : n by 3 query points, C : n by 3 their
    closest points on the mesh, face : (n,) closest triangles.
    s : (n,) int8, -1 inside and +1 outside; info : dict (method, reason,
    counts, and 'warning' when the method's assumptions fail).
sign_band(V, F, bd, method="auto", report=None) -> (s, info)
    The same for a :class:`~meshlevel.convert.distance.BandDistance`.
choose_sign_method(report) -> (method, reason)
    What ``--sign auto`` uses, from ``meshlevel.geometry.quality.mesh_report``.

Methods
-------
``pseudonormal``
    Sign of ``(p - c) . N`` with N the angle-weighted pseudonormal of the
    feature holding the closest point c (face normal, sum of the two face
    normals of an edge, angle-weighted vertex normal), chosen from the exact
    zeros of the barycentric coordinates.  Exact for a closed, consistently
    oriented, non-self-intersecting mesh (Baerentzen & Aanaes 2005).  On a
    mesh with boundary edges, non-manifold edges or inconsistently oriented
    faces it still answers but sets ``info['warning']`` (the CLI prints it):
    its signs are wrong near those defects (wherever the closest point is on
    a flipped face, or at a hole's rim).
``winding``
    Generalized winding number w (Jacobson et al. 2013): |w| > 1/2 means
    inside (:func:`inside_by_winding`), so that parts passing through each
    other give their union (w = 2 where two overlap) and a part oriented
    inside out (w = -1) its bounded region;
    libigl's ``fast_winding_number`` (Barnes-Hut, exact near the surface),
    or a direct sum of solid angles when libigl is missing.  Degrades
    gracefully: near a hole w drifts towards 1/2, near a flipped patch it
    is off by that patch's solid angle.
``rays``
    Parity of the crossings of rays cast through Embree (embreex) in fixed
    directions, majority vote over 7 (stopping at 4 equal votes).
    Orientation-blind, so flipped faces do not matter; rays escaping
    through a hole are outvoted unless most directions see the hole.
``floodfill``
    Needs the grid and the band.  The voxels *outside* the band are split
    into connected components (scipy.ndimage.label, 6-connectivity); those
    touching the grid's boundary are outside.  The others are *not* simply
    inside: on folded cortex the band closes the mouths of sulci and leaves
    enclosed pockets of outside (fsaverage5 pial at 256³: 127 enclosed
    regions, and "enclosed = inside" got 2.1 % of the band wrong), so each
    is decided by the winding number of up to 5 of its voxels (majority).
    A band voxel takes the sign of the nearest region through a chain of
    neighbours p, q (26-neighbourhood) with ``d(p) + d(q) > |p - q| + 1e-6 h``,
    which certifies that the segment pq does not meet the surface (the two
    distance balls cover it; the margin keeps tangent balls, i.e. a
    crossing, out); band voxels no chain reaches (close to the surface where
    it is oblique to the grid, or inside a sheet thinner than the band) fall
    back to the pseudonormal sign, and ``info['fallback']`` counts them.
    Exact for any mesh the band seals, holes smaller than the band included.

The pseudonormal signs of a band (with barycentric coordinates and a grid)
run compiled (convert/_pointtri.c ``pseudonormal_signs``: the pseudonormals
and the voxel centres computed inside the kernel, the edge table taken from
``mesh_report`` when it ran); the numpy path stays as the fallback and the
tests' reference. :func:`pseudonormal_band` signs the band inside the
distance pass itself (distance.signed_band: no closest points kept), the
same signs.  On a closed, consistently oriented mesh all four methods
give the same sign on every band voxel (tests/test_sign.py, fsaverage5 pial);
their costs are in benchmarks/README.md.

See also: distance.band_distances (closest points, barycentric coordinates),
rays.RayScene, meshlevel.geometry.quality.mesh_report, pipeline.mesh_to_levelset.

Self-intersections (between parts or within one: libigl's exact CGAL test,
:func:`meshlevel.geometry.self_intersection.self_intersections`) make pseudonormals and
ray parity wrong where the mesh overlaps itself; ``auto`` checks closed
manifold meshes for them (:func:`with_intersection_check`) and takes the
winding number, whose inside is then the union, when there are any; the
word "exact" in the reason is said only of a mesh checked free of them.
libigl is asked only about the face pairs a certified floating-point filter
cannot prove apart (:func:`intersecting_pairs`, convert/_intersect.h): on a
mesh whose faces are clearly apart, none.

Known bugs: ray casting is float32 (Embree): points within ~1e-6 of the
mesh's size from the surface may get either sign (their distance is ~0
anyway).  An open mesh is not checked for self-intersections (its signs are
by winding number already).

References
----------
.. [1] J. A. Bærentzen and H. Aanæs, "Signed distance computation using the
   angle weighted pseudonormal", IEEE Trans. Vis. Comput. Graph. 11(3),
   243-253, 2005.
.. [2] A. Jacobson, L. Kavan and O. Sorkine-Hornung, "Robust inside-outside
   segmentation using generalized winding numbers", ACM Trans. Graph. 32(4),
   33, 2013.
.. [3] A. van Oosterom and J. Strackee, "The solid angle of a plane
   triangle", IEEE Trans. Biomed. Eng. 30(2), 125-126, 1983.
.. [4] G. Barill, N. Dickson, R. Schmidt, D. I. W. Levin and A. Jacobson,
   "Fast winding numbers for soups and clouds", ACM Trans. Graph. 37(4), 43,
   2018 (libigl's fast_winding_number).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from .._kernels import load
from ..errors import DataError, UsageError
from ..geometry.check import check_mesh
from ..geometry.edges import edges_unique
from ..geometry.grid import check_memory
from ..geometry.quality import mesh_report
from ..geometry.rays import RayScene
from ..geometry.self_intersection import describe_self_intersections, intersecting_faces, self_intersections
from ..geometry.topology import part_orientation
from .distance import SignedBand, signed_band

#: the compiled pseudonormal signs and self-intersection filter, or None
_pointtri = load("meshlevel.convert._pointtri")

__all__ = [
    "METHODS",
    "signs",
    "sign_band",
    "pseudonormal_band",
    "choose_sign_method",
    "inside_by_winding",
    "needs_intersection_check",
    "with_intersection_check",
    "intersecting_pairs",
    "pseudonormals",
    "winding_numbers",
    "ray_votes",
    "RAY_DIRECTIONS",
]

METHODS = ("pseudonormal", "winding", "rays", "floodfill", "auto")


def _directions(n: int) -> np.ndarray:
    # A Fibonacci spiral on the sphere, turned by an irrational angle so that
    # no direction lines up with the grid axes or with simple mesh symmetries.
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = k * math.pi * (3.0 - math.sqrt(5.0)) + 0.3183
    rho = np.sqrt(1.0 - z * z)
    d = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    c, s = math.cos(0.4142), math.sin(0.4142)
    rot = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return d @ rot.T


#: The fixed ray directions of the ``rays`` method (7 unit vectors).
RAY_DIRECTIONS = _directions(7)


# ---------------------------------------------------------------- helpers
def _unit_rows(x: np.ndarray) -> np.ndarray:
    n = np.sqrt(np.einsum("ij,ij->i", x, x))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n[:, None] > 0, x / n[:, None], 0.0)


def _orientation_defects(faces: np.ndarray, n_vertices: int) -> dict[str, int]:
    """Boundary, non-manifold and inconsistently oriented edges, by counting half-edges."""
    start = faces[:, [1, 2, 0]].ravel()
    end = faces[:, [2, 0, 1]].ravel()
    n = int(n_vertices)
    und = np.minimum(start, end) * n + np.maximum(start, end)
    _, per_edge = np.unique(und, return_counts=True)
    directed = start * n + end
    _, per_dir = np.unique(directed, return_counts=True)
    return {
        "boundary_edges": int(np.sum(per_edge == 1)),
        "nonmanifold_edges": int(np.sum(per_edge > 2)),
        # A directed half-edge used twice: two faces traverse their shared
        # edge the same way (one of them is flipped), or a non-manifold fan.
        "inconsistent_edges": int(np.sum(per_dir > 1)),
    }


# ---------------------------------------------------------------- pseudonormals
def _edge_table(f: np.ndarray, n_vertices: int, face_edges: np.ndarray | None,
                n_edges: int | None) -> tuple[np.ndarray, int]:
    """(face_edges, n_edges): the table given (mesh_report's), or edges_unique's."""
    if face_edges is None or n_edges is None:
        edges, face_edges = edges_unique(f, n_vertices)
        n_edges = len(edges)
    return face_edges, int(n_edges)


def pseudonormals(vertices: np.ndarray, faces: np.ndarray, face_edges: np.ndarray | None = None,
                  n_edges: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Angle-weighted pseudonormals of faces, edges and vertices.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    face_edges, n_edges : optional
        The edge table of :func:`meshlevel.geometry.edges.edges_unique` (rebuilt if missing).

    Returns
    -------
    face_normals : (#F, 3) float64
        Unit normals (zero for degenerate faces).
    edge_normals : (#E, 3) float64
        Sum of the unit normals of the faces sharing the edge (each weighted
        by its angle pi), not normalized (only signs of dot products are used).
    vertex_normals : (#V, 3) float64
        Sum over incident faces of the corner angle times the unit normal.
    face_edges : (#F, 3) int64
        Edge (row of edge_normals) opposite each corner.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    x = v[f]
    fn = _unit_rows(np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]))
    face_edges, n_edges = _edge_table(f, len(v), face_edges, n_edges)
    ang = np.empty((len(f), 3))
    for k in range(3):  # the corner angles
        e1 = _unit_rows(x[:, (k + 1) % 3] - x[:, k])
        e2 = _unit_rows(x[:, (k + 2) % 3] - x[:, k])
        ang[:, k] = np.arccos(np.clip(np.einsum("ij,ij->i", e1, e2), -1.0, 1.0))
    # one bincount per coordinate over all three corners / edges of every face
    fe, fv = face_edges.ravel(), f.ravel()
    en = np.stack([np.bincount(fe, weights=np.repeat(fn[:, c], 3), minlength=n_edges) for c in range(3)], axis=1)
    vn = np.stack([np.bincount(fv, weights=(ang * fn[:, c : c + 1]).ravel(), minlength=len(v)) for c in range(3)],
                  axis=1)
    return fn, en, vn, face_edges


def _bary_from_closest(v: np.ndarray, f: np.ndarray, face: np.ndarray, closest: np.ndarray) -> np.ndarray:
    x = v[f[face]]
    ab, ac, ap = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], closest - x[:, 0]
    aa, bc, cc = (np.einsum("ij,ij->i", p, q) for p, q in ((ab, ab), (ab, ac), (ac, ac)))
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    den = aa * cc - bc * bc
    with np.errstate(invalid="ignore", divide="ignore"):
        bv = np.where(den > 0, (cc * d1 - bc * d2) / den, 0.0)
        bw = np.where(den > 0, (aa * d2 - bc * d1) / den, 0.0)
    return np.stack([1.0 - bv - bw, bv, bw], axis=1)


def _pseudonormal_signs(
    v: np.ndarray, f: np.ndarray, points: np.ndarray, closest: np.ndarray, face: np.ndarray,
    bary: np.ndarray | None, tol: float, face_edges: np.ndarray | None = None, n_edges: int | None = None,
) -> tuple[np.ndarray, dict[str, int]]:
    fn, en, vn, face_edges = pseudonormals(v, f, face_edges, n_edges)
    if bary is None:
        bary = _bary_from_closest(v, f, face, closest)
        tol = max(tol, 1e-9)
    zero = np.abs(bary) <= tol
    nz = 3 - zero.sum(axis=1)
    normal = fn[face].copy()
    on_edge = nz == 2
    if on_edge.any():
        k = np.argmax(zero[on_edge], axis=1)              # the corner whose weight vanishes
        normal[on_edge] = en[face_edges[face[on_edge], k]]
    at_vertex = nz <= 1
    if at_vertex.any():
        k = np.argmax(~zero[at_vertex], axis=1)           # the corner that carries the point
        normal[at_vertex] = vn[f[face[at_vertex], k]]
    dot = np.einsum("ij,ij->i", points - closest, normal)
    s = np.where(dot < 0, -1, 1).astype(np.int8)
    return s, {"at_faces": int(np.sum(nz == 3)), "at_edges": int(on_edge.sum()), "at_vertices": int(at_vertex.sum())}


def _pseudonormal_kernel(
    v: np.ndarray, f: np.ndarray, grid, index: np.ndarray, face: np.ndarray, bary: np.ndarray, closest: np.ndarray,
    face_edges: np.ndarray | None, n_edges: int | None,
) -> tuple[np.ndarray, dict[str, int]]:
    """_pseudonormal_signs (with exact zeros in ``bary``) for band voxels, compiled: the pseudonormals
    and the voxel centres are computed inside the kernel (convert/_pointtri.c pseudonormal_signs)."""
    face_edges, n_edges = _edge_table(f, len(v), face_edges, n_edges)
    out = np.empty(len(index), dtype=np.int8)
    c = np.ascontiguousarray
    n_face, n_edge, n_vert = _pointtri.pseudonormal_signs(
        c(v, dtype=np.float64), c(f, dtype=np.int64), c(face_edges, dtype=np.int64), int(n_edges),
        c(index, dtype=np.int64), c(face, dtype=np.int64), c(bary, dtype=np.float64), c(closest, dtype=np.float64),
        c(grid.linear, dtype=np.float64), c(grid.origin, dtype=np.float64), np.asarray(grid.shape, dtype=np.int64),
        out, int(min(8, os.cpu_count() or 1)))
    return out, {"at_faces": n_face, "at_edges": n_edge, "at_vertices": n_vert}


# ---------------------------------------------------------------- winding numbers
def _winding_direct(v: np.ndarray, f: np.ndarray, q: np.ndarray, budget: int = 1 << 22) -> np.ndarray:
    """Exact generalized winding number by summing solid angles (van Oosterom & Strackee)."""
    x = v[f]
    out = np.zeros(len(q))
    step = max(1, budget // max(1, len(f)))
    for s0 in range(0, len(q), step):
        p = q[s0:s0 + step, None, :]
        a, b, c = x[None, :, 0] - p, x[None, :, 1] - p, x[None, :, 2] - p
        la, lb, lc = (np.sqrt(np.sum(y * y, axis=-1)) for y in (a, b, c))
        det = np.einsum("...i,...i->...", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("...i,...i->...", a, b) * lc
               + np.einsum("...i,...i->...", b, c) * la + np.einsum("...i,...i->...", c, a) * lb)
        out[s0:s0 + step] = np.arctan2(det, den).sum(axis=1) / (2.0 * math.pi)
    return out


def winding_numbers(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray, exact: bool | None = None
) -> np.ndarray:
    """Generalized winding numbers of points with respect to a triangle mesh.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    points : (n, 3) float
    exact : bool, optional
        True: direct O(n #F) sum of solid angles (small meshes, references);
        False: libigl's fast winding number; default: fast when libigl is
        available, else direct.

    Returns
    -------
    (n,) float64
        ~1 inside, ~0 outside a closed outward-oriented mesh.
    """
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = np.ascontiguousarray(faces, dtype=np.int64)
    q = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    if not exact:
        try:
            import igl
        except ImportError:
            if exact is False:
                raise
        else:
            return np.asarray(igl.fast_winding_number(v, f, q), dtype=np.float64)
    return _winding_direct(v, f, q)


# ---------------------------------------------------------------- rays
def ray_votes(
    vertices: np.ndarray, faces: np.ndarray, points: np.ndarray,
    directions: np.ndarray | None = None, stop_at: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Inside votes by ray parity: for each point, how many rays cross the mesh an odd number of times.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    points : (n, 3) float
    directions : (k, 3) float, optional
        Default :data:`RAY_DIRECTIONS` (7).
    stop_at : int, optional
        Stop casting for a point once one answer has this many votes
        (default: a majority, k // 2 + 1).

    Returns
    -------
    inside : (n,) int
        Rays with odd parity.
    cast : (n,) int
        Rays cast (<= k).
    """
    dirs = RAY_DIRECTIONS if directions is None else np.asarray(directions, dtype=np.float64)
    k = len(dirs)
    stop = k // 2 + 1 if stop_at is None else int(stop_at)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    scene = RayScene(vertices, faces)
    inside = np.zeros(len(p), dtype=np.int64)
    cast = np.zeros(len(p), dtype=np.int64)
    todo = np.arange(len(p))
    for d in dirs:
        if len(todo) == 0:
            break
        odd = scene.crossings(p[todo], d / np.linalg.norm(d)) % 2 == 1
        inside[todo] += odd
        cast[todo] += 1
        done = (inside[todo] >= stop) | (cast[todo] - inside[todo] >= stop)
        todo = todo[~done]
    return inside, cast


# ---------------------------------------------------------------- flood fill
_OFFSETS = np.array([[a, b, c] for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1) if (a, b, c) != (0, 0, 0)])
#: Half of them: one per undirected neighbour pair.
_HALF = np.array([o for o in _OFFSETS if tuple(o) > (0, 0, 0)])


def _floodfill(v, f, query: _SignQuery, max_memory_bytes: int | None) -> tuple[np.ndarray, dict[str, Any]]:
    import scipy.ndimage as ndi
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    grid, index = query.grid, None if query.index is None else np.asarray(query.index)
    distance = None if query.distance is None else np.asarray(query.distance, dtype=np.float64)
    band = 3.0 if query.band is None else float(query.band)
    if grid is None or index is None or distance is None:
        raise UsageError("the floodfill sign needs the grid, the band's voxel indices and distances "
                         "(sign_band signs a band's voxels)")
    check_memory(grid, 1 + 4, max_memory_bytes)   # the non-band mask and its labels
    nb = len(index)
    free = np.ones(grid.shape, dtype=bool)
    free.ravel()[index] = False
    labels, n_regions = ndi.label(free)            # 6-connectivity
    del free
    faces_of_box = [labels[0], labels[-1], labels[:, 0], labels[:, -1], labels[:, :, 0], labels[:, :, -1]]
    outside = np.unique(np.concatenate([x.ravel() for x in faces_of_box]))
    region_sign = np.zeros(n_regions + 1, dtype=np.int8)   # label 0 is the band itself
    region_sign[outside] = 1
    region_sign[0] = 0
    # An enclosed region is not necessarily inside: on folded surfaces the
    # band closes the mouths of narrow gaps (sulci) and leaves pockets of
    # outside behind.  Each enclosed region is decided by the winding number
    # of a few of its voxels (majority), a handful of queries in all.
    enclosed = np.flatnonzero(region_sign[1:] == 0) + 1
    reps, owner = [], []
    boxes = ndi.find_objects(labels)
    for lab in enclosed:                            # one small box per region
        sl = boxes[lab - 1]
        sub = np.argwhere(labels[sl] == lab)
        pick = sub[np.linspace(0, len(sub) - 1, min(5, len(sub))).astype(np.int64)]
        reps.append(pick + np.array([x.start for x in sl]))
        owner.append(np.full(len(pick), lab))
    if reps:
        reps_w = winding_numbers(v, f, grid.index_to_world(np.concatenate(reps)))
        owner_a = np.concatenate(owner)
        votes = np.bincount(owner_a, weights=np.where(inside_by_winding(reps_w), -1.0, 1.0),
                            minlength=n_regions + 1)
        region_sign[enclosed] = np.where(votes[enclosed] < 0, -1, 1)
    flat_labels = labels.ravel()

    ijk = grid.flat_to_ijk(index)
    shape = np.array(grid.shape)
    lin = grid.linear
    rows, cols = [], []
    out_node, in_node = nb, nb + 1
    for off in _OFFSETS:                           # the 26 neighbours
        q = ijk + off
        ok = np.all((q >= 0) & (q < shape), axis=1)
        src = np.flatnonzero(ok)
        qf = grid.ijk_to_flat(q[ok])
        pos = np.searchsorted(index, qf)
        pos = np.minimum(pos, nb - 1)
        in_band = index[pos] == qf
        # A margin well above rounding: equality means the two distance balls
        # touch at a surface point on the segment, i.e. the segment crosses it.
        step = float(np.linalg.norm(lin @ off)) + 1e-6 * grid.h
        # Band neighbour: linked when the distance balls cover the segment.
        if tuple(off) > (0, 0, 0):               # each undirected pair once
            b = in_band & (distance[src] + distance[pos] > step)
            rows.append(src[b].astype(np.int32))
            cols.append(pos[b].astype(np.int32))
        # Non-band neighbour (distance > r >= step is not needed: d(p) + d(q) > d(q) > r).
        reg = region_sign[flat_labels[qf[~in_band]]]
        r = distance[src[~in_band]] + band * grid.h > step
        rows.append(src[~in_band][r].astype(np.int32))
        cols.append(np.where(reg[r] > 0, out_node, in_node).astype(np.int32))
    del labels, flat_labels
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    g = sp.csr_matrix((np.ones(len(rows), dtype=np.float32), (rows, cols)), shape=(nb + 2, nb + 2))
    _, _, src = dijkstra(g, directed=False, indices=[out_node, in_node], unweighted=True,
                         min_only=True, return_predecessors=True)
    src = src[:nb]
    s = np.where(src == out_node, 1, -1).astype(np.int8)
    unresolved = (src != out_node) & (src != in_node)
    n_in = int(np.sum(region_sign[1:] < 0))
    info: dict[str, Any] = {
        "regions": int(n_regions), "outside_regions": int(n_regions - n_in),
        "inside_regions": n_in, "enclosed_outside_regions": int(np.sum(region_sign[enclosed] > 0)),
        "fallback": int(unresolved.sum()),
    }
    if unresolved.any():
        s2, _ = _pseudonormal_signs(v, f, query.query_points()[unresolved], query.closest[unresolved],
                                    query.face[unresolved], None if query.bary is None else query.bary[unresolved], 0.0)
        s[unresolved] = s2
    if info["inside_regions"] == 0:
        info["note"] = ("no region outside the band is enclosed by it (the mesh is open wider than the band, "
                        "or too thin for it): only the fallback signs distinguish inside")
    return s, info


# ---------------------------------------------------------------- dispatch
def needs_intersection_check(report: dict[str, Any], method: str = "auto") -> bool:
    """Whether :func:`meshlevel.geometry.self_intersection.self_intersections` can change the signs of ``method``
    on a mesh with this ``mesh_report``: a closed manifold mesh (the one kind pseudonormals and ray
    parity are exact on, if nothing passes through anything) not yet checked."""
    return (method in ("auto", "pseudonormal", "rays") and "self_intersections" not in report
            and bool(report.get("closed")) and bool(report.get("manifold")))


def union_phrase(report: dict[str, Any]) -> str:
    """What an intersecting mesh's signs mean, for the report (see :func:`choose_sign_method`)."""
    return describe_self_intersections(report) + ": signs by winding number, the inside is the union"


def choose_sign_method(report: dict[str, Any]) -> tuple[str, str]:
    """The ``--sign auto`` choice from a :func:`meshlevel.geometry.quality.mesh_report` dict, with the keys of
    :func:`meshlevel.geometry.self_intersection.self_intersections` when that check ran.

    * closed, manifold, consistently oriented, no duplicate faces, no
      folded-over faces and checked free of self-intersections ->
      ``pseudonormal`` (exact there, and free: it only needs the closest
      points already computed); the same mesh not checked for
      self-intersections -> ``pseudonormal``, with a reason that says so;
    * closed and manifold but with flipped faces (inconsistent orientation)
      -> ``rays`` (parity ignores orientation);
    * anything else (holes, non-manifold edges, duplicates, self-intersections,
      folded-over faces) -> ``winding`` (degrades smoothly near the defects).
      Parts that pass through each other (or a part through itself) bound
      their union: the winding number there is 2 or more, and counts as
      inside (|w| > 1/2).

    Returns
    -------
    method : str
    reason : str
        One line for the report.
    """
    r = report
    problems = []
    if not r.get("closed", False):
        problems.append(f"{r.get('boundary_edges', '?')} boundary edges")
    if not r.get("manifold", False):
        problems.append("non-manifold")
    if r.get("inconsistent_edges", 0):
        problems.append(f"{r['inconsistent_edges']} inconsistently oriented edges")
    if r.get("orientable") is False:
        problems.append("non-orientable")
    if r.get("duplicate_faces", 0):
        problems.append(f"{r['duplicate_faces']} duplicate faces")
    if r.get("inverted_faces"):  # a folded-over face's pseudonormal points inward: its near voxels flip sign
        problems.append(f"{r['inverted_faces']} inverted (folded-over) faces")
    if r.get("inside_out_parts"):  # pseudonormals would put its inside outside; |w| and parity do not
        n = r["inside_out_parts"]
        problems.append(f"{n} closed part{'s' if n > 1 else ''} oriented inside out")
    checked = "self_intersections" in r and r["self_intersections"] is not None
    si = r.get("self_intersections") or 0
    if si and not problems:
        return "winding", union_phrase(r)
    if si:
        return "winding", "mesh with " + ", ".join(problems) + "; " + union_phrase(r)
    if not problems:
        if checked:
            return "pseudonormal", ("closed, manifold, consistently oriented mesh without self-intersections: "
                                    "pseudonormal signs are exact")
        why = ("libigl's CGAL module is missing" if "self_intersections" in r
               else "self-intersections not checked")
        return "pseudonormal", (f"closed, manifold, consistently oriented mesh: pseudonormal signs, right unless "
                                f"parts pass through each other ({why})")
    flipped_only = (r.get("closed", False) and r.get("manifold", False) and not r.get("duplicate_faces", 0)
                    and r.get("inconsistent_edges", 0))
    if flipped_only:
        return "rays", "closed mesh with " + ", ".join(problems) + ": ray parity does not depend on orientation"
    return "winding", "mesh with " + ", ".join(problems) + ": generalized winding number"


def inside_by_winding(w: np.ndarray) -> np.ndarray:
    """(n,) bool: inside where |w| > 1/2.  Overlapping parts (w = 2) are inside: the union; a part
    oriented inside out (w = -1) bounds its inside as well; a cavity (an inward shell in an outward
    one, w = 0) is outside."""
    return np.abs(w) > 0.5


def signs(
    vertices: np.ndarray,
    faces: np.ndarray,
    points: np.ndarray,
    closest: np.ndarray,
    face: np.ndarray,
    method: str = "auto",
    *,
    bary: np.ndarray | None = None,
    report: dict[str, Any] | None = None,
    strict: bool = False,
    tables: dict | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """Inside (-1) / outside (+1) sign of each point.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    points : (n, 3) float
        Query points.
    closest : (n, 3) float
        Their closest points on the mesh.
    face : (n,) int
        The closest triangles.
    method : {"pseudonormal", "winding", "rays", "floodfill", "auto"}
        See the module header; "auto" asks :func:`choose_sign_method`.
        "floodfill" needs a band: :func:`sign_band`.
    bary : (n, 3) float, optional
        Barycentric coordinates of the closest points (from BandDistance,
        with exact zeros on edges/vertices); recomputed from ``closest``
        with a 1e-9 tolerance if missing.
    report : dict, optional
        ``mesh_report`` of the mesh, for "auto" (computed if missing).
    strict : bool
        Raise DataError instead of warning when pseudonormal is asked for a
        mesh it is not exact on.
    tables : dict, optional
        What ``mesh_report(..., tables=)`` filled in (the edge table ``face_edges``,
        ``n_edges``), for the pseudonormals.

    Returns
    -------
    s : (n,) int8
    info : dict
        ``method``, ``reason`` (for auto), ``inside`` / ``outside`` counts,
        ``seconds``, method-specific counts, and ``warning`` when the method
        is not reliable on this mesh.
    """
    query = _SignQuery(points, closest, face, bary)
    return _signs(vertices, faces, query, method, report, strict, None, tables)


@dataclass(frozen=True)
class _SignQuery:
    """The points to sign and what is known of them.

    points : (n, 3) float, or None: the centres of the voxels ``index`` of ``grid``
        (computed only by the methods that need them).
    closest, face, bary : their closest points on the mesh (n by 3), closest triangles (n,),
        barycentric coordinates (n by 3, or None).
    grid, index, distance, band : the band of band voxels (Grid, sorted flat indices, unsigned
        distances, half-width in voxels; None for other points), needed by "floodfill" only.
    """

    points: np.ndarray | None
    closest: np.ndarray
    face: np.ndarray
    bary: np.ndarray | None = None
    grid: Any = None
    index: np.ndarray | None = None
    distance: np.ndarray | None = None
    band: float | None = None

    def query_points(self) -> np.ndarray:
        return self.grid.points(self.index) if self.points is None else self.points


def _signs(vertices, faces, query: _SignQuery, method: str, report, strict: bool, max_memory_bytes, tables):
    """:func:`signs` and :func:`sign_band`: the points of ``query`` signed by ``method``."""
    if method not in METHODS:
        raise UsageError(f"unknown sign method {method!r}; choose one of {', '.join(METHODS)}")
    v, f = check_mesh(vertices, faces)
    if query.points is None:
        if query.grid is None or query.index is None:
            raise UsageError("signs needs the query points (sign_band signs the voxels of a band)")
        query = replace(query, index=np.asarray(query.index, dtype=np.int64))
    c = np.asarray(query.closest, dtype=np.float64).reshape(-1, 3)
    fc = np.asarray(query.face, dtype=np.int64).ravel()
    n_points = len(query.index) if query.points is None else len(query.points)
    if not (n_points == len(c) == len(fc)):
        raise UsageError(f"points, closest and face disagree in length ({n_points}, {len(c)}, {len(fc)})")
    if query.points is not None:
        query = replace(query, points=np.asarray(query.points, dtype=np.float64).reshape(-1, 3))
    query = replace(query, closest=c, face=fc)
    p, grid, index, bary = query.points, query.grid, query.index, query.bary
    face_edges, n_edges = (tables or {}).get("face_edges"), (tables or {}).get("n_edges")
    query_points = query.query_points

    t0 = time.perf_counter()
    info: dict[str, Any] = {}
    if method in ("auto", "pseudonormal", "rays"):
        report = with_intersection_check(v, f, report, method)
    if method == "auto":
        method, reason = choose_sign_method(report)
        if method == "floodfill" and grid is None:
            method = "winding"
        info["reason"] = reason
    info["method"] = method
    if n_points == 0:
        info.update(inside=0, outside=0, seconds=0.0)
        return np.zeros(0, dtype=np.int8), info
    if method == "pseudonormal":
        defects = _defects(f, len(v), report)
        if p is None and bary is not None and _pointtri is not None:  # voxel centres: the kernel makes them
            s, extra = _pseudonormal_kernel(v, f, grid, index, fc, bary, c, face_edges, n_edges)
        else:
            s, extra = _pseudonormal_signs(v, f, query_points(), c, fc, bary, 0.0, face_edges, n_edges)
        info.update(extra)
        msg = _pseudonormal_warning(defects, report)
        if msg is not None:
            if strict:
                raise DataError(msg)
            info["warning"] = msg
    elif method == "winding":
        w = winding_numbers(v, f, query_points())
        s = np.where(inside_by_winding(w), -1, 1).astype(np.int8)
        info["uncertain"] = int(np.sum(np.abs(np.abs(w) - 0.5) < 0.25))
    elif method == "rays":
        ins, cast = ray_votes(v, f, query_points())
        s = np.where(2 * ins > cast, -1, 1).astype(np.int8)
        info["rays_cast"] = int(cast.sum())
        info["split_votes"] = int(np.sum((ins > 0) & (ins < cast)))
        if report.get("self_intersections"):
            msg = (f"ray parity counts a point inside two overlapping parts as outside, and this mesh overlaps "
                   f"itself: {_intersection_words(report)} (use --sign winding)")
            if strict:
                raise DataError(msg)
            info["warning"] = msg
    else:  # floodfill
        s, extra = _floodfill(v, f, query, max_memory_bytes)
        info.update(extra)
    info["inside"] = int(np.sum(s < 0))
    info["outside"] = int(np.sum(s > 0))
    info["seconds"] = time.perf_counter() - t0
    return s, info


def _defects(f: np.ndarray, n_vertices: int, report: dict[str, Any] | None) -> dict[str, int]:
    """Boundary, non-manifold and inconsistently oriented edges: mesh_report's counts when it gave them."""
    keys = ("boundary_edges", "nonmanifold_edges", "inconsistent_edges")
    if report is not None and all(isinstance(report.get(k), int) for k in keys):
        return {k: report[k] for k in keys}
    return _orientation_defects(f, n_vertices)


def _pseudonormal_warning(defects: dict[str, int], report: dict[str, Any]) -> str | None:
    """What the pseudonormal signs of a mesh with these defects (and this report) get wrong, or None."""
    bad = {k: n for k, n in defects.items() if n}
    if bad:
        what = ", ".join(f"{n} {k.replace('_', ' ')}" for k, n in bad.items())
        return (f"pseudonormal signs assume a closed, consistently oriented mesh, and this one has {what}: "
                "signs near those edges may be wrong (use --sign winding or rays)")
    if report.get("inside_out_parts"):
        return (f"pseudonormal signs follow the faces' orientation, and {report['inside_out_parts']} closed part(s) "
                "of this mesh are oriented inside out: their inside is signed outside (use --sign winding or rays)")
    if report.get("self_intersections"):
        return (f"pseudonormal signs assume a mesh that does not pass through itself, and this one does: "
                f"{_intersection_words(report)}; signs where it overlaps itself are wrong (use --sign winding)")
    return None


def pseudonormal_band(
    vertices: np.ndarray, faces: np.ndarray, grid, band: float, report: dict[str, Any] | None = None,
    tables: dict | None = None, *, with_u: bool = False, engine: str = "auto", max_memory_bytes: int | None = None,
    strict: bool = False,
) -> tuple[SignedBand, dict[str, Any]] | None:
    """The band's exact distances signed by pseudonormals in one compiled pass
    (:func:`meshlevel.convert.distance.signed_band`): what ``sign_band(..., "pseudonormal")`` of
    ``band_distances`` gives, sign for sign, without the band's closest points in memory.

    Parameters
    ----------
    vertices, faces, grid, band : the mesh, the Grid and the half-width in voxels
    report : ``mesh_report`` of the mesh (its defect counts make the warning; computed if missing)
    tables : what ``mesh_report(..., tables=)`` filled in (the edge table), if it ran
    with_u, engine, max_memory_bytes : as signed_band
    strict : raise DataError instead of warning on a mesh pseudonormals are not exact on

    Returns
    -------
    (SignedBand, info) with info as :func:`sign_band`'s for "pseudonormal", or None when the compiled
    pass cannot run (no kernel, the "igl" engine, memory): then band_distances and sign_band answer.
    """
    v, f = check_mesh(vertices, faces)
    t0 = time.perf_counter()
    report = with_intersection_check(v, f, report, "pseudonormal")
    face_edges, n_edges = _edge_table(f, len(v), (tables or {}).get("face_edges"), (tables or {}).get("n_edges"))
    sb = signed_band(v, f, grid, band, face_edges, n_edges, with_u=with_u, engine=engine,
                     max_memory_bytes=max_memory_bytes)
    if sb is None:
        return None
    info: dict[str, Any] = {"method": "pseudonormal", **sb.sign_counts}
    msg = _pseudonormal_warning(_defects(f, len(v), report), report)
    if msg is not None:
        if strict:
            raise DataError(msg)
        info["warning"] = msg
    inside = int(np.count_nonzero(np.signbit(sb.psi)))
    info.update(inside=inside, outside=sb.n - inside, seconds=time.perf_counter() - t0,
                computed_with_distances=True)
    return sb, info


def with_intersection_check(vertices: np.ndarray, faces: np.ndarray, report: dict[str, Any] | None,
                            method: str = "auto") -> dict[str, Any]:
    """``report`` (``mesh_report(vertices, faces, quality=False)`` when None) with the keys of
    :func:`meshlevel.geometry.self_intersection.self_intersections` added when :func:`needs_intersection_check` says
    they matter to ``method``.  A new dict when it adds them; ``report`` is not changed."""
    if report is None:
        report = mesh_report(vertices, faces, quality=False)
    if needs_intersection_check(report, method):
        report = {**report, **self_intersections(vertices, faces, intersecting_pairs(vertices, faces))}
        if report.get("negative_volume_parts"):
            report["inside_out_parts"] = _inside_out_parts(vertices, faces)
    return report


def union_boundary_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The faces on the boundary of the solid the winding number bounds (|w| > 1/2 inside): (#S by 3).

    A face is on it when the winding number just off its centroid is inside on one side and outside on
    the other; a face buried in another part (inside on both sides, the parts of two overlapping spheres
    within each other) or lying in empty space on both sides is not. Degenerate faces are dropped.
    """
    v, f = check_mesh(vertices, faces)
    x = v[f]
    n = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    area2 = np.sqrt(np.einsum("ij,ij->i", n, n))
    ok = area2 > 0
    c = x[ok].mean(axis=1)
    step = (1e-4 * np.sqrt(area2[ok]) / area2[ok])[:, None] * n[ok]  # 1e-4 of the face's size along its normal
    w = np.abs(winding_numbers(v, f, np.concatenate([c + step, c - step])))
    inside = w > 0.5
    k = len(c)
    return f[np.flatnonzero(ok)[inside[:k] != inside[k:]]]


def intersecting_pairs(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray | None:
    """:func:`meshlevel.geometry.self_intersection.intersecting_faces` of the mesh, pair for pair, with libigl asked
    only about the faces the compiled filter (convert/_intersect.h, in _pointtri) leaves undecided.

    The filter proves, in floating point with certified error bounds and by libigl's own rules
    (shared corners, duplicates, degenerate faces), that most face pairs whose boxes overlap do not
    intersect; libigl's exact test then runs on the sub-mesh of the faces of the other pairs (none on
    a mesh whose faces are clearly apart: neither libigl's import nor its exact arithmetic is paid).
    Without the kernel, libigl checks the whole mesh.

    Returns
    -------
    (k, 2) int64 or None
        Rows (f, g), f < g, sorted; None when some pairs are undecided and libigl's CGAL module
        cannot be imported.
    """
    v, f = check_mesh(vertices, faces)
    if _pointtri is None:
        return intersecting_faces(v, f)
    raw, _ = _pointtri.undecided_pairs(np.ascontiguousarray(v, dtype=np.float64),
                                        np.ascontiguousarray(f, dtype=np.int64), int(min(8, os.cpu_count() or 1)))
    undecided = np.frombuffer(raw, dtype=np.int64).reshape(-1, 2)
    if len(undecided) == 0:
        return np.zeros((0, 2), dtype=np.int64)
    sub = np.unique(undecided)
    pairs = intersecting_faces(v, f[sub])
    if pairs is None:
        return None
    pairs = np.sort(sub[pairs], axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else pairs.reshape(0, 2)


def _inside_out_parts(vertices: np.ndarray, faces: np.ndarray) -> int:
    """Closed parts of negative volume whose inside has winding number -1: inside out, not a cavity's wall.

    Probed just inside each such part, off the centroid of its largest face (its normal points into
    the part), by the exact winding number of the whole mesh: -1 there is an inverted part; 0 is a
    cavity in another part (outside, and every method agrees).
    """
    v, f = check_mesh(vertices, faces)
    face_part, closed, volume = part_orientation(v, f)
    parts = np.flatnonzero(closed & (volume < 0))
    x = v[f]
    n = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    area2 = np.sqrt(np.einsum("ij,ij->i", n, n))
    # the largest face of each candidate part: sort by (part, area), take each part's last
    order = np.lexsort((area2, face_part))
    last = order[np.searchsorted(face_part[order], parts, side="right") - 1]
    step = 1e-4 * np.sqrt(area2[last])
    probe = x[last].mean(axis=1) + (step / np.maximum(area2[last], 1e-300))[:, None] * n[last]
    return int(np.count_nonzero(winding_numbers(v, f, probe, exact=True) < -0.5))


def _intersection_words(report: dict[str, Any]) -> str:
    return describe_self_intersections(report)


def sign_band(
    vertices: np.ndarray, faces: np.ndarray, bd, method: str = "auto",
    report: dict[str, Any] | None = None, strict: bool = False, max_memory_bytes: int | None = None,
    tables: dict | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """:func:`signs` for the voxels of a :class:`~meshlevel.convert.distance.BandDistance`.

    ``tables``: what ``mesh_report(..., tables=)`` filled in (the edge table), if it ran;
    ``max_memory_bytes``: the limit for floodfill's dense label volume.

    Returns
    -------
    s : (nb,) int8
        Multiply ``bd.distance`` by it for the signed distance ψ (negative inside).
    info : dict
    """
    query = _SignQuery(None, bd.closest, bd.face, bd.bary, bd.grid, bd.index, bd.distance, bd.band)
    return _signs(vertices, faces, query, method, report, strict, max_memory_bytes, tables)


