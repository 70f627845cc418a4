"""Topology of a triangle mesh: components, Euler characteristic, boundary, manifoldness, orientation.

surface_topology(F, n) -> SurfaceTopology
    Everything meshlevel info reports of the mesh's topology, with the edge tables it was read from
    (for the quality checks next: meshlevel.geometry.quality.mesh_report).
topology(V, F) -> {components, euler_characteristic}
    Those two alone, at a fraction of the cost (what a transfer-error check compares).
connected_components(F, n) -> (count, labels)
    Components through faces.
graph_components(n, rows, cols) -> (count, labels)
    Components of any graph given by its edges (union-find in C, scipy's csgraph otherwise).
part_orientation(V, F) -> (face_part, closed, volume)
    The parts, which are closed, their signed volumes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._kernels import load
from .check import check_faces
from .edges import edge_groups

_graph = load("meshlevel._graph")  # union-find in C (meshlevel/_graph.c): spares the scipy.sparse.csgraph import

__all__ = ["SurfaceTopology", "connected_components", "graph_components", "part_orientation", "surface_topology",
           "topology"]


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
    f = check_faces(faces, n_vertices)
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


def graph_components(n: int, rows: np.ndarray, cols: np.ndarray) -> tuple[int, np.ndarray]:
    """Connected components of the graph on nodes 0..n-1 with edges (rows[i], cols[i]): (count, labels)."""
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


@dataclass(frozen=True)
class SurfaceTopology:
    """What :func:`surface_topology` found, and the tables it found it with.

    ``counts`` holds the report's keys (n_edges, components, euler_characteristic, closed, manifold,
    orientable, genus, boundary_edges, boundary_loops, nonmanifold_edges, nonmanifold_vertices,
    inconsistent_edges). The arrays: ``edges`` (#E, 2), ``he_edge`` (3#F,) the edge of each half-edge,
    ``per_edge`` (#E,) faces per edge, ``g1``/``g2`` the two faces of each two-face edge,
    ``same_dir`` whether both traverse it the same way, ``b_edges`` the boundary edges and
    ``b_label`` (#V,) the boundary component of each vertex (None without a boundary).
    """

    counts: dict
    edges: np.ndarray
    he_edge: np.ndarray
    per_edge: np.ndarray
    g1: np.ndarray
    g2: np.ndarray
    same_dir: np.ndarray
    b_edges: np.ndarray
    b_label: np.ndarray | None


def surface_topology(f: np.ndarray, n: int, n_used: int) -> SurfaceTopology:
    """The topology of the checked (#F, 3) int64 faces ``f`` over ``n`` vertices, ``n_used`` of which
    some face uses (see :class:`SurfaceTopology`; the definitions are mesh_report's)."""
    m = len(f)
    if m:
        edges, he_edge, order = edge_groups(f, n)
    else:
        edges, he_edge, order = (np.zeros((0, 2), np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64))
    n_e = len(edges)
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
        n_fans, corner_label = graph_components(3 * m, rows, cols)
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
        _, side_label = graph_components(2 * m, rows, cols)
        orientable = bool(np.all(side_label[:m] != side_label[m:]))

    n_comp, _ = connected_components(f, n)
    chi = n_used - n_e + m

    b_edges = edges[boundary]
    if len(b_edges):
        b_vertices = np.unique(b_edges)
        _, b_label = graph_components(n, b_edges[:, 0], b_edges[:, 1])
        loops = len(b_edges) - len(b_vertices) + len(np.unique(b_label[b_vertices]))
    else:
        b_label, loops = None, 0

    closed = m > 0 and not boundary.any()
    manifold = not nonmanifold_e.any() and nonmanifold_v == 0
    genus = None
    if closed and manifold and orientable and (2 * n_comp - chi) >= 0 and (2 * n_comp - chi) % 2 == 0:
        genus = (2 * n_comp - chi) // 2

    # Duplicates: sort each face's indices, then sort the faces, then compare neighbours.
    counts = {
        "n_edges": n_e,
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
    }
    return SurfaceTopology(counts, edges, he_edge, per_edge, g1, g2, same_dir, b_edges, b_label)


def topology(vertices: np.ndarray, faces: np.ndarray) -> dict[str, int]:
    """Components and Euler characteristic only: what a transfer-error check compares.

    A fraction of mesh_report's cost (which also classifies every edge, face
    and vertex): one edge table and one connected-components pass.
    """
    f = check_faces(faces, len(vertices))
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
    f = check_faces(faces, len(v))
    n_parts, labels = connected_components(f, len(v))
    if len(f) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=bool), np.zeros(0)
    face_part = labels[f[:, 0]]
    edges, he_edge, _ = edge_groups(f, len(v))
    per_edge = np.bincount(he_edge, minlength=len(edges))
    closed = np.ones(n_parts, dtype=bool)
    closed[face_part[np.flatnonzero(per_edge[he_edge] == 1) // 3]] = False   # half-edge 3 f + k is face f's
    x = v[f]
    six = np.einsum("ij,ij->i", x[:, 0], np.cross(x[:, 1], x[:, 2]))
    return face_part, closed, np.bincount(face_part, weights=six, minlength=n_parts) / 6.0
