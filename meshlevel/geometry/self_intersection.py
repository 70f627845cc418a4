"""Where a mesh passes through itself: intersecting face pairs (libigl's CGAL module), by part.

intersecting_faces(V, F) -> (k, 2) or None
self_intersections(V, F, pairs) -> dict
describe_self_intersections(report) -> str
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .check import check_faces
from .topology import part_orientation

__all__ = ["describe_self_intersections", "intersecting_faces", "self_intersections"]


def _plural(k: int, word: str, plural: str | None = None) -> str:
    return f"{k} {word}" if k == 1 else f"{k} {plural or word + 's'}"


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
    try:  # lazily: libigl's CGAL module is large, and only this question needs it
        from igl.copyleft.cgal import remesh_self_intersections
    except ImportError:
        return None
    v = np.ascontiguousarray(vertices, dtype=np.float64)
    f = check_faces(faces, len(v))
    if len(f) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    pairs = np.asarray(remesh_self_intersections(v, np.ascontiguousarray(f), detect_only=True)[2],
                       dtype=np.int64).reshape(-1, 2)
    pairs = np.sort(pairs, axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else pairs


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
    f = check_faces(faces, len(v))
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
