"""Coincident vertices of a triangle mesh merged into one, the faces renumbered.

merge_duplicate_vertices(vertices, faces, tolerance=0.0, where="boundary") -> MergedVertices
    vertices : #V by 3, faces : #F by 3.  Vertices at the same position
    (bit for bit after -0.0 = 0.0, or within ``tolerance``) become one: each
    takes the smallest index of its group.  By default only vertices on the
    boundary (on an edge with one face) are merged: that closes the cracks
    of seams, and leaves alone two closed parts that touch at a vertex
    (merging them would make a pinch, a non-manifold vertex, out of two
    clean parts).  The vertex array itself is not
    changed (the dropped duplicates stay as unused rows), so per-vertex data
    keeps its rows and a face's corners keep their positions.  Faces that
    collapse (two corners merged: a segment, no area) are dropped.

merge_surface_vertices(surface) -> (merged, inverse, note)
    The same for a Surface before an operator is built on it: boundary vertices within
    DUPLICATE_TOL of the mesh's size merged, the vertex array compacted, fields averaged over the
    copies, and the map back to the input's vertices.

Meshes come like this from exporters that split vertices at texture or
normal seams (a globe's date line and its two poles, each pole a fan of
copies), or that write each part's or each face's corners separately.
Such a mesh is open along its seams and has one component per loose piece
as stored, although its surface is closed: the topology, the sign choice
and the operators see the true surface only after merging.

See also: meshlevel.geometry.quality.mesh_report (the topology of the merged
mesh), meshlevel.convert.pipeline.mesh_to_levelset (merges before the
distances and signs).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .areas import repeated_vertex
from .edges import edges_unique
from .pairs import PAIRWISE_MAX, close_pairs
from .surface import Surface

__all__ = ["DUPLICATE_TOL", "MergedVertices", "merge_duplicate_vertices", "merge_surface_vertices"]

#: Boundary vertices closer than this fraction of the bounding box's diagonal are one vertex
#: (merge_surface_vertices): far below any mesh's edge, far above the round-off of exported
#: coordinates (cos 90° = 6e-17 leaves the copies of a pole that far apart).
DUPLICATE_TOL = 1e-9


@dataclass(frozen=True)
class MergedVertices:
    """The outcome of :func:`merge_duplicate_vertices`.

    Attributes
    ----------
    representative : (#V,) int64
        The vertex each vertex is merged into (itself when it is unique): the
        smallest index at its position.
    faces : (#F', 3) int64
        The kept faces, corners renumbered to representatives (indices into
        the unchanged vertex array).
    kept : (#F',) int64
        For each row of ``faces``, the row of the input faces it comes from
        (increasing).
    merged : int
        Vertices some face uses that were merged into another one.
    collapsed : int
        Faces dropped because two of their corners merged.
    """

    representative: np.ndarray
    faces: np.ndarray
    kept: np.ndarray
    merged: int
    collapsed: int

    @property
    def changed(self) -> bool:
        """Whether the faces differ from the input's (a used vertex merged)."""
        return self.merged > 0


def _exact_groups(v: np.ndarray) -> np.ndarray:
    # Byte keys of the rows; adding 0.0 turns -0.0 into 0.0 so that equal positions get equal keys.
    pts = np.ascontiguousarray(v, dtype=np.float64) + 0.0
    keys = pts.view(np.dtype((np.void, 24))).reshape(-1)
    _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
    return first[inverse.reshape(-1)].astype(np.int64)   # the first occurrence is the smallest index


def _tolerance_groups(v: np.ndarray, tolerance: float) -> np.ndarray:
    n = len(v)
    pairs = close_pairs(v, tolerance)
    rep = np.arange(n, dtype=np.int64)
    if len(pairs) == 0:
        return rep
    if n <= PAIRWISE_MAX:  # few points (a border): the smallest index spreads along the links, a few rounds
        while True:
            m = np.minimum(rep[pairs[:, 0]], rep[pairs[:, 1]])
            before = rep.copy()
            np.minimum.at(rep, pairs[:, 0], m)
            np.minimum.at(rep, pairs[:, 1], m)
            if np.array_equal(rep, before):
                return rep
    # lazily: scipy's csgraph costs start-up that meshes without a boundary never need
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    g = sp.coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(g, directed=False)
    smallest = np.full(label.max() + 1, n, dtype=np.int64)
    np.minimum.at(smallest, label, rep)
    return smallest[label]


def merge_duplicate_vertices(vertices: np.ndarray, faces: np.ndarray, tolerance: float = 0.0,
                             where: str = "boundary") -> MergedVertices:
    """Merge coincident vertices; see the module header.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int, valid indices into ``vertices``
    tolerance : float ≥ 0
        0: positions equal bit for bit (-0.0 = 0.0).  Otherwise vertices
        closer than this (world units) are merged, transitively: a chain of
        close vertices becomes one even where its ends are farther apart.
    where : {"boundary", "all"}
        Which vertices may merge: those on a boundary edge (the default), or all.

    Returns
    -------
    MergedVertices

    Examples
    --------
    >>> import numpy as np
    >>> v = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, 0], [1, 1, 0]])
    >>> m = merge_duplicate_vertices(v, [[0, 1, 2], [3, 4, 2]])    # a crack along 1-2 / 3-2
    >>> m.faces.tolist(), m.merged
    ([[0, 1, 2], [1, 4, 2]], 1)
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not (np.isfinite(tolerance) and tolerance >= 0):
        raise ParameterError("tolerance", f"must be a finite number ≥ 0, got {tolerance}")
    if where not in ("boundary", "all"):
        raise ParameterError("where", f"must be boundary or all, got {where!r}")
    used = np.zeros(len(v), dtype=bool)
    used[f.ravel()] = True
    if where == "boundary":
        edges, face_edges = edges_unique(f, len(v))
        once = np.bincount(face_edges.ravel(), minlength=len(edges)) == 1
        candidates = np.zeros(len(v), dtype=bool)
        candidates[edges[once].ravel()] = True
    else:
        candidates = used
    rep = np.arange(len(v), dtype=np.int64)
    pick = np.flatnonzero(candidates)
    if len(pick) > 1:
        sub = _exact_groups(v[pick]) if tolerance == 0 else _tolerance_groups(v[pick], float(tolerance))
        rep[pick] = pick[sub]
    moved = rep != np.arange(len(v))
    merged = int(np.count_nonzero(moved & used))
    if merged == 0:
        return MergedVertices(rep, f, np.arange(len(f), dtype=np.int64), 0, 0)
    g = rep[f]
    ok = (g[:, 0] != g[:, 1]) & (g[:, 1] != g[:, 2]) & (g[:, 2] != g[:, 0])
    # faces that already repeated an index are degenerate as given, not collapsed by the merge
    was = repeated_vertex(f)
    keep = ok | was
    kept = np.flatnonzero(keep)
    return MergedVertices(rep, g[kept], kept, merged, int(np.count_nonzero(~keep)))


def merge_surface_vertices(surface: Surface) -> tuple[Surface, np.ndarray | None, str | None]:
    """The surface with its duplicated vertices merged: (merged, inverse, note).

    Duplicates are vertices on the mesh's boundary (edges of one triangle) within DUPLICATE_TOL of
    the bounding box's diagonal of each other: the copies of a pole, the two sides of a texture
    seam, parts exported with their own vertices along a shared rim. Such a mesh is cracked where
    the surface is whole: data cannot cross the crack on the mesh, and its topology (χ, the
    boundary) is not the surface's. Interior vertices are never merged (two closed parts touching
    at a vertex stay two parts). Triangles left with a repeated vertex are dropped.

    Returns
    -------
    merged : Surface (the input itself when nothing was merged); fields are the mean of their
        copies' values
    inverse : (#V,) int64, the merged vertex of each input vertex (``merged_values[inverse]`` maps
        a per-vertex result back to the input's vertices), or None when nothing was merged
    note : a warning saying what was merged, or None
    """
    V, F = surface.vertices, surface.faces
    n = surface.n_vertices
    if F.shape[0] == 0 or n < 2:
        return surface, None, None
    used = np.unique(F.ravel())
    diag = float(np.linalg.norm(V[used].max(axis=0) - V[used].min(axis=0)))
    if not np.isfinite(diag):
        return surface, None, None  # non-finite coordinates: the operators' mesh check refuses them
    m = merge_duplicate_vertices(V, F, DUPLICATE_TOL * diag)
    if not m.changed:
        return surface, None, None
    keep = m.representative == np.arange(n)
    new_index = np.cumsum(keep) - 1
    inverse = new_index[m.representative]
    F2 = new_index[m.faces]
    repeated = repeated_vertex(F2)
    F2 = F2[~repeated]
    dropped = len(F) - len(F2)
    k = int(keep.sum())
    count = np.bincount(inverse, minlength=k).astype(np.float64)
    # each field's mean over the copies: the representative's row (the smallest index of its group) plus the
    # other copies in index order, divided where a group has several, every column at once
    copies = np.flatnonzero(~keep)
    groups = np.unique(inverse[copies])
    fields = {}
    for name, values in surface.fields.items():
        U = values.reshape(n, -1)
        mean = np.array(U[keep], dtype=np.float64)
        np.add.at(mean, inverse[copies], U[copies])
        mean[groups] /= count[groups, None]
        fields[name] = mean.reshape((k,) + values.shape[1:])
    merged = Surface(V[keep], F2, fields, dict(surface.kinds), surface.source)
    note = (f"merged {n - k} duplicated vertices into {int(np.count_nonzero(count > 1))} (boundary vertices within "
            f"{DUPLICATE_TOL:g} of the mesh's size: poles, seams)"
            + (f", dropping {dropped} degenerate triangles (a repeated vertex)" if dropped else "")
            + "; results are given at every input vertex")
    return merged, inverse, note
