"""Smoothing of per-vertex fields on a triangle mesh: dispatch of flows and fields.

smooth_surface(surface, fields, flow, timing, *, operator, mass, ...) -> (Surface, report)

Reads nothing and writes nothing: it takes a Surface and returns a new one
whose named fields are smoothed, plus a report dict (parameters, the
integrator's actual dt and steps, timings, field statistics, warnings).

What both backends share about fields (selection, statistics, colours, the
kinds' dispatch) is meshlevel.fields.

Field kinds: scalars are one channel; vectors are C channels (heat, TV and
Perona–Malik act channel by channel with a joint gradient norm, Beltrami
through one metric); colours ("rgb") either the same way as vectors
(color_mode="coupled") or as brightness |RGB| plus chromaticity RGB/|RGB|
on the unit sphere, renormalized after every step (color_mode="chromaticity",
thesis §6.2.2).

See also: meshlevel.integrate, meshlevel.flows, meshlevel.explicit,
meshlevel.options (TimeSpec).

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006 (§6.2.2: colour as brightness and chromaticity).
M. Meyer, M. Desbrun, P. Schröder and A. H. Barr, "Discrete
differential-geometry operators for triangulated 2-manifolds",
Visualization and Mathematics III, 2003 (cotangent operator, mixed
Voronoi mass).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from .errors import DataError, ParameterError
from .explicit.discretization import mesh_discretization
from .explicit.intrinsic_delaunay import robust_problem
from .explicit.parametric import parametric_laplacian
from .fields import check_choice, chromaticity_project, field_stats, refuse_labels, select_fields, smooth_by_kind
from .flows import Flow
from .geometry.areas import degenerate_face_mask
from .geometry.corners import corner_geometry
from .geometry.edges import edges_unique
from .geometry.merge_vertices import merge_surface_vertices
from .geometry.quality import DEGENERATE_REL_AREA
from .geometry.surface import Surface
from .integrate import Problem, integrate
from .options import TimeSpec
from .result_check import Route, check_result
from .vocabulary import COLOR_MODES, HEAT_ONLY_OPERATORS, MASSES, OPERATORS


def prepare_mesh(surface: Surface, allow_nonmanifold: bool = False, geometry=None,
                 edges=None) -> tuple[Surface, list[str], dict]:
    """Check the mesh the operators are about to use; remove degenerate faces.

    Returns the (possibly repaired) surface, warnings, and the diagnostics.
    Refuses (DataError) an empty mesh, non-finite coordinates, and — unless
    allowed — non-manifold edges, where "the surface" is not a surface.
    ``geometry`` is geometry.corners.corner_geometry of the surface and
    ``edges`` its geometry.edges.edges_unique (edges (#E, 2), face_edges (#F, 3)),
    if the caller has them (backend_choice.mesh_quality fills both).
    """
    warnings: list[str] = []
    if surface.n_vertices == 0 or surface.n_faces == 0:
        raise DataError("the mesh has no triangles")
    if not np.all(np.isfinite(surface.vertices)):
        raise DataError("the mesh has non-finite (NaN or inf) vertex coordinates")
    if surface.faces.min() < 0 or surface.faces.max() >= surface.n_vertices:
        raise DataError("the mesh has faces referring to vertices that do not exist")
    edges, face_edges = edges_unique(surface.faces, surface.n_vertices) if edges is None else edges
    V = surface.vertices
    if geometry is None:
        mean_edge = float(np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1).mean())
        bad = degenerate_face_mask(V, surface.faces, mean_edge_length=mean_edge)
    else:  # geometry.corners.corner_geometry, computed once by the caller for the operators too
        area, _, l2, _ = geometry
        f = surface.faces
        repeated = (f[:, 0] == f[:, 1]) | (f[:, 1] == f[:, 2]) | (f[:, 2] == f[:, 0])
        bad = repeated | ~(area > DEGENERATE_REL_AREA * float(np.sqrt(l2).mean()) ** 2)
    if bad.any():
        surface = Surface(surface.vertices, surface.faces[~bad], surface.fields, surface.kinds, surface.source)
        warnings.append(f"removed {int(bad.sum())} degenerate (zero-area) triangles")
        if surface.n_faces == 0:
            raise DataError("every triangle of the mesh is degenerate")
        edges, face_edges = edges_unique(surface.faces, surface.n_vertices)
        if geometry is not None:
            geometry = tuple(g[~bad] for g in geometry)
    # only what the operators need to know: geometry.quality.mesh_report computes far more than they read
    per_edge = np.bincount(face_edges.ravel(), minlength=len(edges))
    nm = int(np.count_nonzero(per_edge > 2))
    used = int(np.count_nonzero(np.bincount(surface.faces.ravel(), minlength=surface.n_vertices)))
    report = {
        "n_vertices": surface.n_vertices,
        "n_faces": surface.n_faces,
        "euler_characteristic": used - len(edges) + surface.n_faces,
        "boundary_edges": int(np.count_nonzero(per_edge == 1)),
        "nonmanifold_edges": nm,
        "_edges": (edges, face_edges),
        "_geometry": geometry,
    }
    if nm:
        msg = f"the mesh has {nm} non-manifold edges (shared by more than two triangles)"
        if not allow_nonmanifold:
            raise DataError(msg + " for the cotangent operator; repair it, allow non-manifold meshes "
                                  "({allow_nonmanifold}) to smooth anyway, or use {operator} intrinsic-delaunay "
                                  "(heat) or {backend} implicit, which accept them", parameters=True)
        warnings.append(msg + "; smoothing anyway (non-manifold meshes allowed)")
    return surface, warnings, report


def explicit_suggestions(operator: str, flow: Flow, info: dict) -> tuple[str, ...]:
    """What to try when a result of the mesh (explicit) backend fails the check (result_check.Route)."""
    out = []
    if info.get("integrator") == "explicit":
        out.append("--integrator semi-implicit")
    if operator == "cotan" and flow.linear:
        out.append("--operator intrinsic-delaunay (weights never negative)")
    elif operator == "cotan" and info.get("integrator") == "explicit":
        out.append("--clamp (the discrete maximum principle, enforced)")
    out.append("--backend implicit")
    return tuple(out)


def smooth_surface(
    surface: Surface,
    fields: Sequence[str],
    flow: Flow,
    timing: TimeSpec,
    *,
    operator: str = "cotan",
    mass: str = "voronoi",
    color_mode: str = "coupled",
    allow_nonmanifold: bool = False,
    geometry=None,
    progress: Callable[[float], None] | None = None,
) -> tuple[Surface, dict]:
    """Smooth the named per-vertex fields of a surface with one flow.

    Parameters
    ----------
    surface : Surface
    fields : names of fields of ``surface`` to smooth (all of them if empty)
    flow : Flow
    timing : TimeSpec
        How long and how (see :func:`meshlevel.integrate.integrate`); its
        ``region`` lists vertex indices.
    operator : one of vocabulary.OPERATORS (vocabulary.HEAT_ONLY_OPERATORS serve heat only)
    mass : one of vocabulary.MASSES
    color_mode : one of vocabulary.COLOR_MODES
    allow_nonmanifold : smooth a mesh with non-manifold edges (with a warning)
    geometry : geometry.corners.corner_geometry(vertices, faces), if the caller has it; or the
        ``tables`` dict backend_choice.mesh_quality filled (that tuple as "corners", and "edges":
        the edge table, built once for the diagnostics and the operators)
    progress : called with the fraction done

    Returns
    -------
    out : Surface, a copy with the fields smoothed (vertices and faces as given: duplicated
        vertices are merged for the operators, merge_surface_vertices, and every copy gets
        the result of the vertex they were merged into); float64, but float32 for heat on more
        than CHANNEL_BLOCK channels when ``timing.precision`` is "float32" (what the output keeps)
    report : dict

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> s = Surface(V, F, {"z": V[:, 2].copy()})
    >>> out, rep = smooth_surface(s, ["z"], Flow("heat"), TimeSpec(time=0.1))
    >>> bool(abs(out.fields["z"] - np.exp(-0.2) * V[:, 2]).max() < 0.01)
    True
    """
    t_start = _time.perf_counter()
    check_choice("operator", operator, OPERATORS)
    check_choice("mass", mass, MASSES)
    check_choice("color_mode", color_mode, COLOR_MODES)
    if operator in HEAT_ONLY_OPERATORS and not flow.linear:
        raise ParameterError("operator", f"{operator} has a Laplacian but no face gradients: use it with --flow "
                                         "heat")
    names = select_fields(surface.fields, fields, "the input", "vertices", "name one with --field-file")
    refuse_labels(surface, names)
    region = timing.region
    if region is not None and region.size and (region.min() < 0 or region.max() >= surface.n_vertices):
        raise DataError(f"the region lists vertex indices outside 0..{surface.n_vertices - 1}")

    original = surface
    surface, inverse, merged_note = merge_surface_vertices(surface)
    if inverse is not None:
        geometry = None  # the caller's tables are the unmerged mesh's
        if region is not None:
            timing = replace(timing, region=np.unique(inverse[region]))

    # the intrinsic-Delaunay and point-cloud Laplacians (heat only) are linear operators of their own
    if operator == "intrinsic-delaunay" or surface.n_faces == 0:
        t_ops = _time.perf_counter()
        mesh, warnings, diag, linear = robust_problem(surface, flow, operator)
        disc, operator, linear_mass = None, diag["operator"], diag.pop("_mass")
        t_ops = _time.perf_counter() - t_ops
    else:
        edges = None
        if isinstance(geometry, dict):
            geometry, edges = geometry.get("corners"), geometry.get("edges")
        if geometry is None:
            geometry = corner_geometry(surface.vertices, surface.faces)
        mesh, warnings, diag = prepare_mesh(surface, allow_nonmanifold, geometry, edges)
        t_ops = _time.perf_counter()
        disc = mesh_discretization(mesh.vertices, mesh.faces, mass, edges=diag.pop("_edges"),
                                   geometry=diag.pop("_geometry"))
        linear = linear_mass = None
        if operator == "parametric":
            linear = parametric_laplacian(mesh.vertices, mesh.faces)
        t_ops = _time.perf_counter() - t_ops

    if merged_note:
        warnings.insert(0, merged_note)
        diag["duplicate_vertices_merged"] = int(original.n_vertices - surface.n_vertices)
    # the fields to smooth are replaced by their results below: not copied first
    out = Surface(original.vertices.copy(), original.faces.copy(),
                  {k: (v if k in names else v.copy()) for k, v in original.fields.items()}, dict(original.kinds),
                  original.source, dict(original.headers))
    per_field: dict = {}
    for name in names:
        values = original.fields[name]
        kind = surface.kind(name)
        U = np.asarray(surface.fields[name], dtype=np.float64).reshape(surface.n_vertices, -1)  # read, never written
        t0 = _time.perf_counter()

        checks: list[dict] = []

        def run(data: np.ndarray, fl: Flow, renorm: bool, checks: list = checks, name: str = name,
                kind: str = kind) -> tuple[np.ndarray, dict]:
            prob = Problem(disc, fl) if linear is None else Problem(
                linear=linear, symmetric=operator in ("intrinsic-delaunay", "point-cloud"), mass=linear_mass)
            R, info = integrate(prob, data, timing, project=chromaticity_project if renorm else None,
                                progress=progress)
            warnings.extend(w for w in info.pop("warnings", []) if w not in warnings)
            route = Route("explicit", operator, info["integrator"], explicit_suggestions(operator, fl, info))
            checks.append(check_result(data, R, info, route, name=name,
                                       kind="unit" if renorm else ("vector" if kind == "vector" else "scalar")))
            return R, info

        R, info = smooth_by_kind(U, kind, flow, color_mode, run,
                                 np.float32 if timing.precision == "float32" else np.float64)
        if inverse is not None:
            del U, surface.fields[name]  # the merged copy of the input (ours): freed before the result is spread
            R = R[inverse]  # every copy of a merged vertex carries its result
        result = R[:, 0] if values.ndim == 1 else R.reshape(values.shape)
        out.fields[name] = result
        per_field[name] = {
            "kind": kind,
            "before": field_stats(values),
            "after": field_stats(result),
            "integrator": info,
            "result_check": checks[0] if len(checks) == 1 else checks,
            "seconds": _time.perf_counter() - t0,
        }

    report = {
        "backend": "explicit",
        "operator": operator,
        "mass": mass if operator == "cotan" else None,
        "flow": flow.describe(),
        "color_mode": color_mode,
        "time_requested": timing.requested_time,
        "fwhm_requested": timing.fwhm,
        "timing": timing.describe(),
        "mesh": diag,
        "fields": per_field,
        "warnings": warnings,
        "timings": {"operators": t_ops, "total": _time.perf_counter() - t_start},
    }
    return out, report
