"""What ``--backend auto`` runs: the surface operator that is accurate on this mesh.

mesh_quality(vertices, faces, geometry, tables) -> dict
    The defects the choice reads (diagnostics.operator_diagnostics).
choose_route(report) -> (backend, operator, reason)
    backend "explicit" or "implicit"; operator "cotan", "intrinsic-delaunay"
    or "point-cloud" for the explicit backend, None for the implicit one.
choose_backend(report) -> (backend, reason)
    The backend alone (callers that do not pass an operator on).

The rule follows what the cotangent operator is sensitive to (thesis §5.2.3,
§5.3, and the table benchmarks/bench_operators.py prints):

1. No faces: a point cloud, smoothed with the point-cloud Laplacian.
   Non-manifold edges: the cotangent operator, which refuses them unless
   allowed; allowed, the intrinsic-Delaunay Laplacian (see choose_route).
2. T-junctions or crack edges (boundary lying on other boundary): the mesh
   operators see a cut where the surface is whole, so data cannot diffuse
   across it; the level set does not see the crack -> implicit.
3. Folded-over (inverted) faces above INVERTED_FRACTION of the faces: both
   mesh operators integrate over the folds as if they were surface (area
   counted twice, gradients reversed), the level set rebuilds the surface
   from the distance (winding-number signs there) -> implicit.
4. Non-Delaunay edges (negative cotangent weights: caps, obtuse pairs)
   above NONDELAUNAY_FRACTION of the edges -> the intrinsic-Delaunay
   Laplacian, whose weights are never negative.
5. Otherwise the cotangent operator, needles included: long thin triangles
   with no obtuse angle keep the cotangent weights positive and accurate.

The earlier rule wins: a cracked mesh stays cracked intrinsically, and
flipping edges does not unfold a face.

See also: meshlevel.diagnostics, meshlevel.explicit.intrinsic_delaunay,
meshlevel.chain.smooth_surface_implicit.
"""

from __future__ import annotations

import numpy as np

from .errors import UsageError

__all__ = ["INVERTED_FRACTION", "NONDELAUNAY_FRACTION", "check_backend", "choose_backend", "choose_route",
           "mesh_quality"]

#: Share of non-Delaunay edges above which auto takes the intrinsic-Delaunay
#: operator. Calibrated on benchmarks/bench_operators.py: the caps mesh (13.8 %)
#: gains 1.5x with it; meshes at or under 1.1 % (pulled vertices, noisy
#: icospheres) are within 1.1x either way, and the cotangent operator is
#: cheaper and keeps the nonlinear flows.
NONDELAUNAY_FRACTION = 0.02
#: Share of inverted faces above which auto takes the level set. Calibrated on
#: the same table: at 0.07 % (noise 0.2 edge) the mesh operators are 2x better
#: than the level set; from 0.8 % (pulled vertices, noise 0.25 edge) on the
#: level set is as good or up to 4x better.
INVERTED_FRACTION = 0.005


def mesh_quality(vertices: np.ndarray, faces: np.ndarray, geometry=None, tables: dict | None = None) -> dict:
    """The numbers :func:`choose_route` reads (see diagnostics.operator_diagnostics).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int, #F may be 0 (a point cloud)
    geometry : explicit.massmatrix.corner_geometry(vertices, faces), if the caller has it
    tables : dict, optional
        Receives "corners" (that geometry) and "edges" (edges (#E, 2), face_edges (#F, 3), as from
        diagnostics.edges_unique) when the mesh has faces: pass it on as smooth_surface's
        ``geometry`` so that the operators do not build them again.

    Returns
    -------
    dict, JSON-serializable
    """
    from .diagnostics import operator_diagnostics

    return operator_diagnostics(vertices, faces, geometry, tables)


def choose_route(report: dict, allow_nonmanifold: bool = False) -> tuple[str, str | None, str]:
    """(backend, operator, reason) for a :func:`mesh_quality` or ``diagnostics.mesh_report`` dict.

    ``allow_nonmanifold``: whether the caller accepts smoothing a mesh with
    non-manifold edges. Without it such a mesh gets the cotangent operator,
    which refuses it with a message saying how to proceed (auto never takes a
    route just because it tolerates a defect the user was not told of);
    with it, the intrinsic-Delaunay operator, which is built for them.

    Examples
    --------
    >>> from meshlevel.shapes import icosphere
    >>> choose_route(mesh_quality(*icosphere(3)))[:2]
    ('explicit', 'cotan')
    """
    nf = int(report.get("n_faces", 0))
    if nf == 0:
        return "explicit", "point-cloud", "no faces: a point cloud, smoothed with the point-cloud Laplacian"
    nm = int(report.get("nonmanifold_edges") or 0)
    if nm:
        if not allow_nonmanifold:
            return "explicit", "cotan", f"{nm} non-manifold edges: refused unless allowed"
        return ("explicit", "intrinsic-delaunay",
                f"{nm} non-manifold edges, allowed: the intrinsic-Delaunay Laplacian of their tufted cover")
    tj, crack = int(report.get("t_junctions") or 0), int(report.get("crack_edges") or 0)
    if tj or crack:
        return ("implicit", None,
                (f"{tj} T-junctions and {crack} crack edges: the mesh operators see cuts where the surface is "
                "whole; the level set does not"))
    frac = float(report.get("nondelaunay_fraction") or 0.0)
    inv = int(report.get("inverted_faces") or 0)
    if inv > INVERTED_FRACTION * nf:
        return ("implicit", None,
                (f"{inv} inverted (folded-over) faces ({100 * inv / nf:.2f}% > {100 * INVERTED_FRACTION:g}%): "
                 "the mesh operators smooth across the folds; the level set rebuilds the surface"))
    extra = f", {inv} inverted faces" if inv else ""
    if frac > NONDELAUNAY_FRACTION:
        return ("explicit", "intrinsic-delaunay",
                (f"{100 * frac:.1f}% non-Delaunay edges (> {100 * NONDELAUNAY_FRACTION:g}%: negative cotangent "
                f"weights{extra}): the intrinsic-Delaunay Laplacian"))
    needle = int(report.get("needle_faces") or 0) / nf
    return ("explicit", "cotan",
            (f"{100 * frac:.1f}% non-Delaunay edges (<= {100 * NONDELAUNAY_FRACTION:g}%){extra}, "
            f"{100 * needle:.1f}% needle triangles (harmless without obtuse angles): the cotangent operator"))


def choose_backend(report: dict, allow_nonmanifold: bool = False) -> tuple[str, str]:
    """Which backend ``--backend auto`` uses, and why: :func:`choose_route` without the operator."""
    backend, _, why = choose_route(report, allow_nonmanifold)
    return backend, why


def check_backend(backend: str, n_faces: int) -> None:
    """Refuse (UsageError) the level-set backends for a point cloud: there is no surface to convert."""
    if n_faces == 0 and backend in ("implicit", "both"):
        raise UsageError(f"--backend {backend} needs triangles: the input is a point cloud (no faces); "
                         "use --backend explicit (the point-cloud Laplacian)")
