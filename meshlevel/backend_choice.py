"""What ``--backend auto`` runs: the surface operator that is accurate on this mesh.

mesh_quality(vertices, faces, geometry, tables) -> dict
    The defects the choice reads (geometry.quality.operator_diagnostics).
choose_route(report, allow_nonmanifold, linear) -> (backend, operator, reason)
    backend "explicit" or "implicit"; operator "cotan", "intrinsic-delaunay"
    or "point-cloud" for the mesh (explicit) backend, None for the implicit one.
explicit_operator(report, linear) -> (operator, reason)
    The mesh operator auto takes whenever it runs on the mesh (``--backend
    both``'s explicit side, or auto sent to the mesh by a mesh-only flag).
choose_backend(report) -> (backend, reason)
    The backend alone (callers that do not pass an operator on).

The rule follows what the cotangent operator is sensitive to (thesis §5.2.3,
§5.3, and the table benchmarks/bench_operators.py prints), among the routes
that accept the mesh (auto never refuses a mesh some route accepts):

1. No faces: a point cloud, smoothed with the point-cloud Laplacian.
   Non-manifold edges (shared by three or more triangles, where the
   cotangent operator is undefined): heat takes the intrinsic-Delaunay
   Laplacian of their tufted cover (Sharp & Crane 2020), which accepts
   them (never the cotangent operator with its negative weights); the
   nonlinear flows (which need face gradients) the cotangent operator when
   the caller allows non-manifold meshes (stable whatever its weights; the
   result check guards its overshoot), else the level set, which accepts
   any triangle soup.
2. T-junctions or crack edges (boundary lying on other boundary): the mesh
   operators see a cut where the surface is whole, so data cannot diffuse
   across it; the level set does not see the crack -> implicit.
3. Folded-over (inverted) faces above INVERTED_FRACTION of the faces: both
   mesh operators integrate over the folds as if they were surface (area
   counted twice, gradients reversed), the level set rebuilds the surface
   from the distance (winding-number signs there) -> implicit.
4. Non-Delaunay edges (negative cotangent weights: caps, obtuse pairs)
   above NONDELAUNAY_FRACTION of the edges -> the intrinsic-Delaunay
   Laplacian, whose weights are never negative (heat; the nonlinear flows
   keep the cotangent operator, the only one with face gradients).
5. Otherwise the cotangent operator, needles included: long thin triangles
   with no obtuse angle keep the cotangent weights positive and accurate.

The earlier rule wins: a cracked mesh stays cracked intrinsically, and
flipping edges does not unfold a face.

See also: meshlevel.geometry.quality, meshlevel.explicit.intrinsic_delaunay,
meshlevel.chain.smooth_surface_implicit.
"""

from __future__ import annotations

import numpy as np

from .errors import UsageError
from .geometry.quality import operator_diagnostics

__all__ = ["INVERTED_FRACTION", "NONDELAUNAY_FRACTION", "check_backend", "choose_backend", "choose_route",
           "explicit_operator", "mesh_quality"]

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
    """The numbers :func:`choose_route` reads (see geometry.quality.operator_diagnostics).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int, #F may be 0 (a point cloud)
    geometry : geometry.corners.corner_geometry(vertices, faces), if the caller has it
    tables : dict, optional
        Receives "corners" (that geometry) and "edges" (edges (#E, 2), face_edges (#F, 3), as from
        geometry.edges.edges_unique) when the mesh has faces: pass it on as smooth_surface's
        ``geometry`` so that the operators do not build them again.

    Returns
    -------
    dict, JSON-serializable
    """
    return operator_diagnostics(vertices, faces, geometry, tables)


def explicit_operator(report: dict, linear: bool = True) -> tuple[str, str]:
    """(operator, reason): the mesh operator auto takes for a :func:`mesh_quality` report when it
    smooths on the mesh (rules 1, 4 and 5 of the module header; ``linear``: the flow is heat)."""
    if int(report.get("n_faces", 0)) == 0:
        return "point-cloud", "no faces: a point cloud, smoothed with the point-cloud Laplacian"
    nm = int(report.get("nonmanifold_edges") or 0)
    frac = float(report.get("nondelaunay_fraction") or 0.0)
    if nm:
        if linear:
            return ("intrinsic-delaunay", f"{nm} non-manifold edges: the intrinsic-Delaunay Laplacian of their tufted "
                                          "cover, which accepts them")
        return "cotan", f"{nm} non-manifold edges: the cotangent operator (the only one with face gradients)"
    if frac > NONDELAUNAY_FRACTION:
        why = (f"{100 * frac:.1f}% non-Delaunay edges (> {100 * NONDELAUNAY_FRACTION:g}%: negative cotangent "
               "weights)")
        if linear:
            return "intrinsic-delaunay", why + ": the intrinsic-Delaunay Laplacian"
        return "cotan", why + ": the cotangent operator all the same (intrinsic-delaunay serves heat only)"
    needle = int(report.get("needle_faces") or 0) / max(int(report.get("n_faces", 1)), 1)
    return "cotan", (f"{100 * frac:.1f}% non-Delaunay edges (<= {100 * NONDELAUNAY_FRACTION:g}%), "
                     f"{100 * needle:.1f}% needle triangles (harmless without obtuse angles): the cotangent operator")


def choose_route(report: dict, allow_nonmanifold: bool = False, linear: bool = True) -> tuple[str, str | None, str]:
    """(backend, operator, reason) for a :func:`mesh_quality` or ``geometry.quality.mesh_report`` dict.

    ``allow_nonmanifold``: whether the caller accepts the cotangent operator on a mesh with
    non-manifold edges (a nonlinear flow then stays on the mesh; heat takes the intrinsic-Delaunay
    Laplacian either way).
    ``linear``: whether the flow is heat (the intrinsic-Delaunay Laplacian serves heat only).
    Every route returned accepts the mesh (module header).

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> choose_route(mesh_quality(*icosphere(3)))[:2]
    ('explicit', 'cotan')
    """
    nf = int(report.get("n_faces", 0))
    if nf == 0:
        return ("explicit", *explicit_operator(report, linear))
    nm = int(report.get("nonmanifold_edges") or 0)
    frac = float(report.get("nondelaunay_fraction") or 0.0)
    if nm:
        if linear:
            return ("explicit", *explicit_operator(report, linear))
        if allow_nonmanifold:
            return ("explicit", "cotan", f"{nm} non-manifold edges, allowed: the cotangent operator (the only one "
                                         f"with face gradients; {100 * frac:.1f}% non-Delaunay edges)")
        return ("implicit", None,
                f"{nm} non-manifold edges: the cotangent operator refuses them unless allowed and the "
                "intrinsic-Delaunay one serves heat only; the level set accepts them")
    tj, crack = int(report.get("t_junctions") or 0), int(report.get("crack_edges") or 0)
    if tj or crack:
        return ("implicit", None,
                (f"{tj} T-junctions and {crack} crack edges: the mesh operators see cuts where the surface is "
                "whole; the level set does not"))
    inv = int(report.get("inverted_faces") or 0)
    if inv > INVERTED_FRACTION * nf:
        return ("implicit", None,
                (f"{inv} inverted (folded-over) faces ({100 * inv / nf:.2f}% > {100 * INVERTED_FRACTION:g}%): "
                 "the mesh operators smooth across the folds; the level set rebuilds the surface"))
    operator, why = explicit_operator(report, linear)
    if inv:
        why += f"; {inv} inverted faces"
    return "explicit", operator, why


def choose_backend(report: dict, allow_nonmanifold: bool = False, linear: bool = True) -> tuple[str, str]:
    """Which backend ``--backend auto`` uses, and why: :func:`choose_route` without the operator."""
    backend, _, why = choose_route(report, allow_nonmanifold, linear)
    return backend, why


def check_backend(backend: str, n_faces: int) -> None:
    """Refuse (UsageError) the level-set backends for a point cloud: there is no surface to convert."""
    if n_faces == 0 and backend in ("implicit", "both"):
        raise UsageError(f"--backend {backend} needs triangles: the input is a point cloud (no faces); "
                         "use --backend explicit (the point-cloud Laplacian)")
