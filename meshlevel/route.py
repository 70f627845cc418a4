"""The route a smoothing request takes on a mesh: the backend, the mesh operator, and why.

plan_route(surface, flow, request) -> Route
    The one place the choice is made: ``meshlevel smooth``, batch,
    :func:`meshlevel.api.smooth_fields` and :func:`meshlevel.smooth_data`
    all call it, and the report names what it returns.

The choices a user makes (:class:`RouteRequest`) are read in this order:

1. ``backend`` other than "auto" is taken as asked ("both": both, and
   their difference reported).
2. "auto" with a choice only the level set reads (``implicit_by``: a grid
   flag) takes the level set; with a choice only the mesh reads
   (``explicit_by``: ``--until-std``, ``--operator``…) the mesh.
3. Otherwise the mesh's quality decides (backend_choice.choose_route:
   cracks and folds to the level set, non-manifold and non-Delaunay
   meshes to the intrinsic-Delaunay Laplacian for heat, point clouds to
   the point-cloud Laplacian, else the cotangent operator).

Whenever the mesh is smoothed under "auto" or "both" and no operator was
asked for, the operator is the one the mesh's quality asks for (rule 3's,
even when rule 2 sent the request to the mesh).

See also: meshlevel.backend_choice, meshlevel.api.
"""

from __future__ import annotations

from dataclasses import dataclass

from .backend_choice import check_backend, choose_route, explicit_operator, mesh_quality
from .errors import ParameterError, UsageError
from .flows import Flow
from .geometry.corners import corner_geometry
from .geometry.merge_vertices import merge_surface_vertices
from .geometry.surface import Surface
from .vocabulary import BACKENDS, DEFAULT_OPERATOR, OPERATORS

__all__ = ["Route", "RouteRequest", "plan_route"]


@dataclass(frozen=True)
class RouteRequest:
    """The user's choices that decide a route.

    Attributes
    ----------
    backend : one of vocabulary.BACKENDS ("auto" lets the mesh decide)
    operator : one of vocabulary.OPERATORS, or None: the route's (the mesh's quality under "auto"
        and "both", DEFAULT_OPERATOR under "explicit")
    allow_nonmanifold : whether the cotangent operator may run on non-manifold edges (widens
        auto's choice for the nonlinear flows; heat takes the intrinsic-Delaunay Laplacian anyway)
    implicit_by : the name of a choice only the level set reads (e.g. "--resolution"), or None
    explicit_by : the name of a choice only the mesh reads (e.g. "--until-std"), or None
    """

    backend: str = "auto"
    operator: str | None = None
    allow_nonmanifold: bool = False
    implicit_by: str | None = None
    explicit_by: str | None = None

    def __post_init__(self) -> None:
        if self.backend not in BACKENDS:
            raise ParameterError("backend", f"must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.operator is not None and self.operator not in OPERATORS:
            raise ParameterError("operator", f"must be one of {', '.join(OPERATORS)}, got {self.operator!r}")
        if self.backend == "implicit" and self.operator is not None:
            raise UsageError("--operator applies to the mesh (explicit) backend only")


@dataclass(frozen=True)
class Route:
    """A planned route.

    Attributes
    ----------
    backend : "explicit", "implicit" or "both"
    reason : why that backend
    operator : the mesh operator (None on the level set alone)
    operator_reason : why that operator when the mesh's quality chose it under "both", else None
    quality : the mesh-quality numbers read (backend_choice.mesh_quality), or None when unread
    tables : the geometry tables built for the choice (pass on as smooth_surface's ``geometry``),
        or None
    """

    backend: str
    reason: str
    operator: str | None
    operator_reason: str | None = None
    quality: dict | None = None
    tables: dict | None = None

    def describe(self) -> dict:
        """The route as the report holds it (JSON-serializable)."""
        out: dict = {"backend": self.backend, "backend_reason": self.reason, "operator": self.operator}
        if self.operator_reason is not None:
            out["operator_reason"] = self.operator_reason
        if self.quality is not None:
            out["mesh_quality"] = self.quality
        return out


def plan_route(surface: Surface, flow: Flow, request: RouteRequest = RouteRequest()) -> Route:
    """The route ``request`` takes for smoothing ``surface``'s fields with ``flow`` (module header).

    Parameters
    ----------
    surface : Surface, #V vertices and #F faces (#F = 0: a point cloud)
    flow : Flow (the intrinsic-Delaunay Laplacian serves heat only)
    request : RouteRequest

    Returns
    -------
    Route

    Raises UsageError for a level-set route on a point cloud.

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> r = plan_route(Surface(*icosphere(3)), Flow("heat"))
    >>> r.backend, r.operator
    ('explicit', 'cotan')
    """
    backend, why = request.backend, "asked for"
    if backend == "auto" and request.implicit_by:
        backend, why = "implicit", f"{request.implicit_by} given"
    auto_operator = request.operator is None and backend in ("auto", "both")
    if backend == "auto" and request.explicit_by:
        backend, why = "explicit", f"{request.explicit_by} given"
    operator = request.operator or DEFAULT_OPERATOR
    operator_why = quality = None
    # the choice reads the mesh the operators will see: duplicated vertices merged (the smoothing
    # merges them again and gives the results back at every input vertex)
    whole, merged_into, _ = merge_surface_vertices(Surface(surface.vertices, surface.faces))  # geometry only
    tables: dict | None = None
    if backend == "auto" or auto_operator:
        tables = {}
        geometry = corner_geometry(whole.vertices, whole.faces) if whole.n_faces else None
        quality = mesh_quality(whole.vertices, whole.faces, geometry, tables)
        route_operator = None
        if backend == "auto":
            backend, route_operator, why = choose_route(quality, request.allow_nonmanifold, flow.linear)
        elif backend in ("explicit", "both"):  # auto sent to the mesh by a mesh-only choice, or both's mesh side
            route_operator, operator_why = explicit_operator(quality, flow.linear)
            if backend == "explicit":
                why += f"; {operator_why}"
                operator_why = None
        if auto_operator and route_operator not in (None, "point-cloud"):
            operator = route_operator  # the operator the mesh's quality asks for
        tables = tables or None
    if merged_into is not None:
        tables = None  # the merged mesh's tables: the smoothing builds its own after merging
    check_backend(backend, surface.n_faces)
    return Route(backend, why, operator if backend != "implicit" else None, operator_why, quality, tables)
