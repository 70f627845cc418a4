"""The library's entry points: what ``meshlevel smooth`` computes for a mesh.

smooth_fields(surface, fields, flow, timing, smoothing) -> (Surface, report)
    A Surface's per-vertex fields along the route plan_route chooses
    (meshlevel.route), on the domain asked for (meshlevel.domain): the
    ``meshlevel smooth MESH`` command and batch run exactly this.
smooth_data(vertices, faces, data, *, fwhm=None, time=None, flow="heat", ...) -> array
    The same from and to plain arrays: no files, no Surface.

MeshSmoothing holds the choices that travel together beside the flow and its
time: the route asked for, the level set's grid and scheme, the mesh's mass,
colours, angles, the domain.

See also: meshlevel.route, meshlevel.smooth, meshlevel.chain, meshlevel.domain,
meshlevel.options (TimeSpec, GridSpec), meshlevel.flows.

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006.
M. Meyer, M. Desbrun, P. Schröder and A. H. Barr, "Discrete
differential-geometry operators for triangulated 2-manifolds",
Visualization and Mathematics III, 2003 (the mesh (explicit) backend's operator).
S. J. Ruuth and B. Merriman, "A simple embedding method for solving
partial differential equations on surfaces", J. Comput. Phys. 227, 2008
(the level-set (implicit) backend's scheme).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .angles import check_units, smooth_angles
from .chain import smooth_surface_implicit
from .compare import compare_fields
from .domain import Domain, DomainSpec, restrict
from .errors import DataError, ParameterError, UsageError
from .fields import check_choice
from .flows import Flow
from .geometry.surface import Surface
from .options import GridSpec, TimeSpec
from .route import Route, RouteRequest, plan_route
from .smooth import smooth_surface
from .snapshots import smooth_snapshots
from .vocabulary import (
    COLOR_MODES,
    DATA_BACKENDS,
    DEFAULT_BAND,
    FLOWS,
    MASSES,
    SCHEMES,
)

__all__ = ["MeshSmoothing", "smooth_data", "smooth_fields"]

#: What the level set's band holds on the mesh's own domain: said in the report of a restricted run.
DOMAIN_LEVEL_SET = ("built from the domain's triangles: ψ = 0 closes the domain's border with a film (winding "
                    "number ½), whose band carries the border's values")


@dataclass(frozen=True)
class MeshSmoothing:
    """How a mesh's fields are smoothed, beside the flow and its time.

    Attributes
    ----------
    route : RouteRequest, the backend and operator asked for (meshlevel.route)
    grid : GridSpec, the level set's grid (its band DEFAULT_BAND voxels unless given)
    scheme : one of vocabulary.SCHEMES, the level set's spatial scheme
    mass : one of vocabulary.MASSES, the mesh's lumped mass
    color_mode : one of vocabulary.COLOR_MODES
    angles : names of fields that are angles (smoothed as unit vectors, meshlevel.angles)
    units : the angles' units
    domain : DomainSpec or None, where the flow runs (None: everywhere)
    snapshot_every : steps between the frames handed to ``on_frame`` (the mesh backend only), or None
    """

    route: RouteRequest = field(default_factory=RouteRequest)
    grid: GridSpec = field(default_factory=GridSpec)
    scheme: str = "closest-point"
    mass: str = "voronoi"
    color_mode: str = "coupled"
    angles: tuple[str, ...] = ()
    units: str = "radians"
    domain: DomainSpec | None = None
    snapshot_every: int | None = None

    def __post_init__(self) -> None:
        check_choice("scheme", self.scheme, SCHEMES)
        check_choice("mass", self.mass, MASSES)
        check_choice("color_mode", self.color_mode, COLOR_MODES)
        check_units(self.units)
        if self.snapshot_every is not None and self.snapshot_every < 1:
            raise UsageError(f"--snapshot-every must be ≥ 1, got {self.snapshot_every}")


def smooth_fields(
    surface: Surface,
    fields: Sequence[str],
    flow: Flow,
    timing: TimeSpec,
    smoothing: MeshSmoothing = MeshSmoothing(),
    *,
    on_frame: Callable[[int, float, Surface], None] | None = None,
    progress_of: Callable[[str], Callable[[float], None] | None] | None = None,
    give_input: bool = False,
) -> tuple[Surface, dict]:
    """Smooth a mesh's per-vertex fields along the route its request takes.

    Parameters
    ----------
    surface : Surface, #V vertices (#F faces, 0 for a point cloud)
    fields : names of fields of ``surface`` to smooth (all of them if empty)
    flow : Flow
    timing : TimeSpec; its ``region`` (vertex indices, for ``until_std``) is the mesh's only
    smoothing : MeshSmoothing
    on_frame : with ``smoothing.snapshot_every``: called as on_frame(index, time, surface) for the
        frames of the evolution (meshlevel.snapshots)
    progress_of : called with a stage's name ("smoothing", "smoothing on the level set"), returns
        that stage's progress callback (fraction done) or None
    give_input : the caller has no further use for ``surface``'s field arrays: with a domain the
        results may be written into them (a copy of each saved); never for a caller's own data

    Returns
    -------
    out : Surface, a copy of ``surface`` with the fields smoothed (under "both", the mesh's result)
    report : dict, JSON-serializable: the route (backend, backend_reason, operator, mesh_quality),
        the smoothing's report (under "both": "explicit", "implicit" and their "difference" per
        field), and "domain" when ``smoothing.domain`` is given

    Raises UsageError for choices that do not go together (a level-set route on a point cloud,
    ``until_std`` or snapshots off the mesh, angles not among the fields, a domain with a region or
    snapshots) and DataError for a domain that leaves nothing to smooth.

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> out, rep = smooth_fields(Surface(V, F, {"z": V[:, 2].copy()}), ["z"], Flow("heat"), TimeSpec(time=0.1))
    >>> rep["backend"], rep["operator"]
    ('explicit', 'cotan')
    """
    names = list(fields) if fields else list(surface.fields)
    angles = list(smoothing.angles)
    absent = [a for a in angles if a not in names]
    if absent:
        raise UsageError(f"--angle {absent[0]}: not among the smoothed fields ({', '.join(names)})")
    if (smoothing.snapshot_every is None) != (on_frame is None):
        raise ParameterError("on_frame", "snapshots need both snapshot_every and on_frame")
    full, domain, spec = surface, None, smoothing.domain
    if spec is not None:
        surface, domain = restricted(surface, names, spec, timing, smoothing)
    route = plan_route(surface, flow, smoothing.route)
    if route.backend != "explicit" and timing.until_std is not None:
        raise UsageError("--until-std works on the mesh only (--backend explicit)")
    if smoothing.snapshot_every is not None and route.backend != "explicit":
        raise UsageError("--snapshot-every writes the mesh's evolution: it needs --backend explicit")

    def stage(name: str):
        return progress_of(name) if progress_of is not None else None

    others = [n for n in names if n not in angles]
    results = {}
    if route.backend in ("explicit", "both"):
        options = dict(operator=route.operator, mass=smoothing.mass, color_mode=smoothing.color_mode,
                       allow_nonmanifold=smoothing.route.allow_nonmanifold, geometry=route.tables,
                       progress=stage("smoothing"))
        if smoothing.snapshot_every is not None:
            results["explicit"] = smooth_snapshots(surface, names, flow, timing, smoothing.snapshot_every, on_frame,
                                                   angles=angles, units=smoothing.units, **options)
        elif angles:
            results["explicit"] = smooth_angles(surface, angles, flow, timing, units=smoothing.units, others=others,
                                                **options)
        else:
            results["explicit"] = smooth_surface(surface, names, flow, timing, **options)
    if route.backend in ("implicit", "both"):
        grid = smoothing.grid.with_band(DEFAULT_BAND)
        options = dict(scheme=smoothing.scheme, color_mode=smoothing.color_mode,
                       progress=stage("smoothing on the level set"))
        if angles:
            def on_level_set(s, fields, flow, timing, **kw):
                return smooth_surface_implicit(s, fields, flow, timing, grid, **kw)

            results["implicit"] = smooth_angles(surface, angles, flow, timing, units=smoothing.units, others=others,
                                                smoother=on_level_set, **options)
        else:
            results["implicit"] = smooth_surface_implicit(surface, names, flow, timing, grid, **options)
    out, rep = route_result(route, results, names)
    if domain is not None:
        del surface, results  # the sub-surface and its runs: not needed beside the extended result
        out = domain.extend(out, full, names, spec.outside, reuse_original=give_input)
        rep["domain"] = {"missing": spec.missing, "outside_values": spec.outside, **domain.describe()}
        if route.backend in ("implicit", "both"):
            rep["domain"]["level_set"] = DOMAIN_LEVEL_SET
    return out, rep


def restricted(surface: Surface, names: Sequence[str], spec: DomainSpec, timing: TimeSpec,
               smoothing: MeshSmoothing) -> tuple[Surface, Domain]:
    """The sub-surface ``spec`` leaves of ``surface`` and its Domain (meshlevel.domain.restrict)."""
    if timing.region is not None:
        raise UsageError("--region (for --until-std) and --roi/--missing cannot be combined: give --until-std's "
                         "region inside the domain by smoothing the sub-mesh itself")
    if smoothing.snapshot_every is not None:
        raise UsageError("--snapshot-every writes the whole mesh's evolution: not with --roi or --missing")
    if spec.roi is not None and not np.asarray(spec.roi).any():
        raise DataError("the region of interest (--roi) selects no vertex")
    inside = spec.inside(surface, [n for n in names if n in surface.fields])
    if not inside.any():
        raise DataError(f"--missing {spec.missing}: no vertex {'of the --roi ' if spec.roi is not None else ''}"
                        "has data")
    return restrict(surface, inside)


def route_result(route: Route, results: dict, names: Sequence[str]) -> tuple[Surface, dict]:
    """The surface and report of a route's runs (``results``: backend -> (Surface, report))."""
    rep = route.describe()
    if route.backend == "both":
        rep["explicit"], rep["implicit"] = results["explicit"][1], results["implicit"][1]
        rep["difference"] = {n: compare_fields(results["explicit"][0].fields[n], results["implicit"][0].fields[n])
                             for n in names}
        return results["explicit"][0], rep  # the mesh's result; the report has both
    out, sub = results[route.backend]
    rep.update(sub)
    return out, rep


def smooth_data(
    vertices: np.ndarray,
    faces: np.ndarray,
    data: np.ndarray,
    *,
    fwhm: float | None = None,
    time: float | None = None,
    flow: str | Flow = "heat",
    backend: str = "auto",
    domain: DomainSpec | None = None,
    return_report: bool = False,
) -> np.ndarray | tuple[np.ndarray, dict]:
    """Smooth per-vertex data on a triangle mesh with a PDE flow.

    Parameters
    ----------
    vertices : (#V, 3) float
        Vertex positions (world units, e.g. mm).
    faces : (#F, 3) int
        Triangles, counter-clockwise; (0, 3) for a point cloud.
    data : (#V,) or (#V, C) float
        The values at the vertices; C channels are smoothed jointly (one
        gradient norm, one Beltrami metric) unless the Flow's ``coupled``
        says otherwise. float32 data are smoothed to float32's precision
        (heat's series stops at its rounding unit, TimeSpec.precision), as
        the CLI smooths for a float32 output file.
    fwhm : float ≥ 0, optional
        Heat-equivalent smoothing as a Gaussian's full width at half
        maximum in world units (t = FWHM² / (16 ln 2)); excludes ``time``.
    time : float ≥ 0, optional
        The flow's time in world units² (heat: σ² = 2t).
    flow : one of vocabulary.FLOWS, or a Flow
        A name takes the flow's default parameters; a Flow carries its own
        (``Flow("beltrami", beta=3)``: Beltrami's aspect ratio β,
        ``Flow("tv", epsilon=…)``, ``Flow("perona-malik", kappa=…)``, and
        ``coupled``: whether the nonlinear flows' channels share one
        conductance).
    backend : one of vocabulary.DATA_BACKENDS ("auto", "explicit" or "implicit")
        "auto" (the default) takes the route ``meshlevel smooth`` takes
        (meshlevel.route.plan_route: the mesh operator the mesh's quality
        asks for, e.g. the intrinsic-Delaunay one for heat on a
        non-Delaunay mesh, the level set for a cracked mesh, the
        point-cloud Laplacian without faces).
    domain : DomainSpec, optional
        Where the flow runs (a region of interest, missing data, what the
        rest becomes): ``meshlevel smooth --roi/--missing/--outside``.
    return_report : bool
        Also return the report (the route taken and why, the smoothing's
        numbers), as ``meshlevel smooth --report`` writes it.

    Returns
    -------
    (#V,) or (#V, C) float64
        The smoothed data, of ``data``'s shape; with ``return_report``,
        (data, report).

    See also: :func:`smooth_fields` (a Surface's fields, every choice of
    ``meshlevel smooth``: integrator, operator, grid, colours, angles).

    Raises ParameterError (naming the parameter) for a bad option and
    DataError for data that do not fit the mesh or are not finite.

    Examples
    --------
    The z coordinate on the unit sphere is a degree-1 spherical harmonic:
    heat damps it by exp(−2t).

    >>> import meshlevel
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(4)
    >>> u = meshlevel.smooth_data(V, F, V[:, 2], time=0.1)
    >>> bool(np.abs(u - np.exp(-0.2) * V[:, 2]).max() < 1e-3)
    True

    NaN meaning no data, on a polar cap:

    >>> w = np.where(V[:, 2] > -0.5, 1.0, np.nan)
    >>> s = meshlevel.smooth_data(V, F, w, fwhm=0.3, domain=DomainSpec(missing="nan"))
    >>> bool(np.allclose(s[V[:, 2] > -0.4], 1.0) and np.isnan(s[V[:, 2] < -0.6]).all())
    True

    References
    ----------
    .. [1] M. López-Pérez, *Regularisation of images defined on non-flat
       surfaces*, PhD thesis, 2006.
    """
    if backend not in DATA_BACKENDS:
        raise ParameterError("backend", f"must be one of {', '.join(DATA_BACKENDS)}, got {backend!r}")
    if not isinstance(flow, Flow) and flow not in FLOWS:
        raise ParameterError("flow", f"must be a Flow or one of {', '.join(FLOWS)}, got {flow!r}")
    precision = "float32" if np.asarray(data).dtype == np.float32 else "float64"
    timing = TimeSpec(time=time, fwhm=fwhm, precision=precision)
    fl = flow if isinstance(flow, Flow) else Flow(flow)
    surface = Surface(np.asarray(vertices), np.asarray(faces))
    values = np.asarray(data, dtype=np.float64)
    if values.ndim not in (1, 2) or values.shape[0] != surface.n_vertices:
        raise DataError(f"data must be (#V,) or (#V, C) with #V = {surface.n_vertices}, got shape {values.shape}")
    surface.add_field("data", values)
    out, rep = smooth_fields(surface, ["data"], fl, timing, MeshSmoothing(RouteRequest(backend), domain=domain))
    result = np.asarray(out.fields["data"], dtype=np.float64).reshape(values.shape)
    return (result, rep) if return_report else result
