"""Smoothing of band fields on a level set: the level-set (implicit) backend's dispatch.

smooth_levelset(ls, fields, flow, timing, *, scheme="closest-point", ...) -> (LevelSet, report)

Schemes (vocabulary.SCHEMES; meshlevel.implicit):

closest-point (default)
    The Closest Point Method: the flat 3-D operator on the band, followed by
    closest-point re-extension with tricubic Lagrange interpolation after
    every step. Second order (tests/test_implicit.py; benchmarks/README.md).
    Needs a band of ≥ 5 voxels (SSP-RK2 steps). ``auto`` takes the
    integrator's one rule (integrate.auto_stepper, given the semi-implicit
    steps: not TV with a small ε, whose stable step is 1/ε below heat's),
    semi-implicit BDF2 with dt ≈ 0.3 h² where it does not step explicitly.
projection
    The thesis's projected-gradient scheme: smooths every level set of the
    band (what volume data along the cortex needs), but on a surface it
    does not converge (0.3–1.3 %, growing as h falls) because each shell
    |ψ| = r diffuses on its own.

Time is in the same units as on meshes (world units², σ² = 2T for heat).

See also: meshlevel.smooth (meshes), meshlevel.chain (mesh → level set →
mesh), meshlevel.implicit.

References
----------
S. J. Ruuth and B. Merriman, "A simple embedding method for solving
partial differential equations on surfaces", J. Comput. Phys. 227, 2008
(the Closest Point Method).
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006 (the projected-gradient scheme).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from .errors import DataError, ParameterError
from .fields import check_choice, chromaticity_project, field_stats, select_fields, smooth_by_kind
from .flows import Flow
from .geometry.levelset import LevelSet
from .implicit.band import band_normals
from .implicit.closest_point import closest_points, cpm_problem, semi_implicit_steps
from .implicit.projection import projection_discretization
from .implicit.sheets import NEIGHBOUR_RADIUS, SheetBand, Sheets
from .implicit.stencil import orthogonal_axes
from .integrate import Problem, auto_stepper, integrate, refuse_long_run
from .options import TimeSpec
from .result_check import Route, check_result
from .vocabulary import COLOR_MODES, SCHEMES

NORM_TOLERANCE = 0.2  # a band voxel with ||∇ψ| − 1| above this is not on a distance function


def check_distance(ls: LevelSet) -> dict:
    """How close ψ is to a signed distance in the band: refuse if it is not one.

    The implicit schemes read normals and closest points off ψ; a ψ that is,
    say, an image intensity or a distance scaled by 10 would give wrong
    closest points and wrong time units. We refuse rather than
    reinitialize: a faithful reinitialization needs the surface, and with
    the surface one should rebuild ψ exactly (meshlevel convert).
    """
    N = band_normals(ls)
    g = np.linalg.norm(N, axis=1)
    inner = np.abs(ls.psi_band) <= (ls.band - 1) * ls.h
    g_in = g[inner] if inner.any() else g
    bad = float(np.mean(np.abs(g_in - 1.0) > NORM_TOLERANCE))
    out = {"grad_norm_median": float(np.median(g_in)), "grad_norm_p5": float(np.percentile(g_in, 5)),
           "grad_norm_p95": float(np.percentile(g_in, 95)), "fraction_off": bad}
    # a true distance of a folded surface has ridges (|∇ψ| < 1 between close sheets) on a few
    # per cent of a coarse band; a scaled or non-distance ψ is off almost everywhere
    if abs(out["grad_norm_median"] - 1.0) > NORM_TOLERANCE or bad > 0.5:
        raise DataError(
            f"ψ is not a signed distance: |∇ψ| is off 1 by more than {NORM_TOLERANCE} on {100 * bad:.0f}% of the band "
            f"(median {out['grad_norm_median']:.3g}); rebuild it from the surface with 'meshlevel convert'"
        )
    return out


def smooth_levelset(
    ls: LevelSet,
    fields: Sequence[str],
    flow: Flow,
    timing: TimeSpec,
    *,
    scheme: str = "closest-point",
    color_mode: str = "coupled",
    vertices: np.ndarray | None = None,
    faces: np.ndarray | None = None,
    exact_closest_points: bool = False,
    progress: Callable[[float], None] | None = None,
) -> tuple[LevelSet, dict]:
    """Smooth the named band fields of a level set (see module header).

    Parameters
    ----------
    ls : LevelSet
    fields : field names (all if empty)
    flow : Flow
    timing : TimeSpec
        As for meshes (meshlevel.integrate.integrate); ``until_std`` is
        read on meshes only.
    scheme : one of vocabulary.SCHEMES
    color_mode : one of vocabulary.COLOR_MODES
    vertices, faces : (#V, 3) and (#F, 3), the source mesh. With it (and
        ``ls.closest_face``) the band is cut between sheets of the surface
        (implicit.sheets: no stencil joins voxels whose closest triangles
        are far apart along the mesh, so heat never crosses the gap between
        two banks of a sulcus); without it, only the one-series heat scheme
        cuts the ridges of ψ. Where ψ has a
        ridge its exact closest points replace x − ψ∇ψ; everywhere only
        with ``exact_closest_points=True``: on a polyhedron the
        closest-point map is kinked at every edge and the extension with
        it, which costs accuracy (unit icosphere, 5 subdivisions, 79³:
        0.65 % against 0.062 % with the closest points from ψ, whose
        central differences smooth the kinks)
    progress : called with the fraction done

    Returns
    -------
    LevelSet (a copy with the fields smoothed), report dict

    Examples
    --------
    >>> from meshlevel.convert.pipeline import mesh_to_levelset
    >>> from meshlevel.options import GridSpec
    >>> from meshlevel.geometry.shapes import icosphere
    >>> from meshlevel.geometry.surface import Surface
    >>> V, F = icosphere(4)
    >>> ls, _ = mesh_to_levelset(Surface(V, F, {"z": V[:, 2].copy()}), ["z"], GridSpec(resolution=40))
    >>> out, rep = smooth_levelset(ls, ["z"], Flow("heat"), TimeSpec(time=0.1))
    >>> rep["scheme"], rep["fields"]["z"]["integrator"]["integrator"]
    ('closest-point', 'chebyshev')
    """
    t0 = _time.perf_counter()
    check_choice("scheme", scheme, SCHEMES)
    check_choice("color_mode", color_mode, COLOR_MODES)
    if timing.until_std is not None:
        raise ParameterError("until_std", "is read on meshes only (smooth_surface)")
    time = timing.requested_time
    # NaN on band voxels: the data do not cover the band (a field volume masked to a ribbon, say)
    names = select_fields(ls.fields, fields, "the level set", "band voxels",
                          "convert the mesh with --field or --field-file")
    dist = check_distance(ls)
    t_ops = _time.perf_counter()
    exact_cp = exact_closest_points and vertices is not None and faces is not None and ls.closest_face is not None
    cp_fixed = 0
    if scheme == "closest-point":
        cp = closest_points(ls, vertices if exact_cp else None, faces if exact_cp else None)
        if not exact_cp:
            # x − ψ∇ψ is only a closest point where ψ is smooth: on the ridge between two sheets closer
            # than the band (|∇ψ| ≪ 1) it lands far off; take the mesh's exact closest points there
            dist_cp = np.linalg.norm(cp - ls.band_points(), axis=1)
            off = np.abs(dist_cp - np.abs(ls.psi_band)) > 0.5 * ls.h
            with_mesh = ls.closest_face is not None and vertices is not None and faces is not None
            if with_mesh:
                # with the mesh, also where x − ψ∇ψ is the right distance away but in a wrong direction (∇ψ
                # spoiled by a nearby ridge or a sign error between parts pushed into each other): it would
                # land off the surface, where the tricubic stencil may leave the band
                exact = closest_points(ls, vertices, faces)
                off |= np.linalg.norm(cp - exact, axis=1) > 0.5 * ls.h
            if off.any():
                if ls.closest_face is None or vertices is None or faces is None:
                    raise DataError(
                        f"{int(off.sum())} band voxels lie on a ridge of ψ (two sheets closer than the band is wide): "
                        "closest points cannot be read off ψ there; smooth the mesh with --backend implicit, "
                        "or use a finer grid or a thinner band"
                    )
                cp[off] = exact[off]
                cp_fixed = int(off.sum())
    # sheets: with the mesh, no stencil connects voxels whose closest triangles are far apart along it
    sheets = (Sheets(vertices, faces, ls.h) if vertices is not None and faces is not None
              and ls.closest_face is not None else None)
    t_ops = _time.perf_counter() - t_ops

    out = ls.with_fields(dict(ls.fields), dict(ls.kinds))
    per_field = {}
    warnings: list[str] = []
    cut_edges = [0]
    for name in names:
        U0 = ls.fields[name].reshape(ls.n_band, -1).astype(np.float64)
        kind = ls.kind(name)
        t1 = _time.perf_counter()

        checks: list[dict] = []

        def run(data: np.ndarray, fl: Flow, renorm: bool, checks: list = checks, name: str = name,
                kind: str = kind) -> tuple[np.ndarray, dict]:
            R, info = advance(data, fl, renorm)
            warnings.extend(w for w in info.pop("warnings", []) if w not in warnings)
            tries = ("--integrator semi-implicit",) if info["integrator"] != "semi-implicit" else ()
            route = Route("implicit", scheme, info["integrator"], (*tries, "a finer grid"))
            checks.append(check_result(data, R, info, route, name=name, nodes="band voxels",
                                       kind="unit" if renorm else ("vector" if kind == "vector" else "scalar")))
            return R, info

        def advance(data: np.ndarray, fl: Flow, renorm: bool) -> tuple[np.ndarray, dict]:
            if scheme == "projection":
                # one-voxel stencils: the voxels between two sheets carry one value per sheet (SheetBand),
                # combined back into one value per voxel at the end (volume_smooth does the same)
                band = (SheetBand(ls, Sheets(vertices, faces, ls.h, radius=NEIGHBOUR_RADIUS), band_normals(ls))
                        if sheets is not None else None)
                if band is None or band.copy_pos.size == 0:
                    prob = Problem(projection_discretization(ls), fl)
                    return integrate(prob, data, timing, project=chromaticity_project if renorm else None,
                                     progress=progress)
                cut_edges[0] = int(band.cuts[0].size)
                U, inf = integrate(Problem(band.discretization(ls.affine), fl), band.spread(data, measured=False),
                                   timing, project=chromaticity_project if renorm else None, progress=progress)
                return band.combine(U), inf
            integrator, steps, dt = timing.integrator, timing.steps, timing.dt
            # heat on an orthogonal grid: one Chebyshev series of the stabilized operator, with fewer
            # extensions than SSP-RK2 steps (ClosestPointProblem.chebyshev_form)
            cheb_ok = fl.linear and not timing.fixed_steps and orthogonal_axes(ls.affine)
            if integrator == "chebyshev" and not cheb_ok:
                raise ParameterError("integrator", "chebyshev on the closest-point scheme needs heat, a {time} or "
                                                   "an {fwhm} (not {steps} or {dt}), and a grid with orthogonal axes")
            use_cheb = integrator == "chebyshev" or (integrator == "auto" and cheb_ok)
            reach = 1 if use_cheb or timing.order == 1 else 2
            # with the mesh, every integrator runs on operators cut between sheets (implicit.sheets); without
            # it, one series with no re-extension in between would carry data from bank to bank through the
            # 3-D stencil across a sulcus's ridge: the series cuts the ridge's stencil edges (stepped
            # integration, re-extended after every step, is less accurate with that cut)
            prob, extend = cpm_problem(ls, fl, cp=cp, reach=reach, strict_reach=False, cut_folds=use_cheb,
                                       sheets=sheets)
            for w in prob.warnings:
                if w not in warnings:
                    warnings.append(w)
            cut_edges[0] = prob.cut_edges
            proj = (lambda U: chromaticity_project(extend(U))) if renorm else extend
            integrator, st = ("chebyshev" if use_cheb else integrator), steps
            if integrator == "auto":
                # explicit SSP-RK2 at its stable step: two products with the 7-point operator and one
                # extension per step, where each semi-implicit step needs a CG solve for twice the step at
                # the same accuracy; semi-implicit for very long runs, and where the flow's stable step is far
                # below heat's (TV's 1/ε conductance): every re-extension adds its interpolation error (and
                # where E amplifies, near the rim of an open surface, its growth), so many more of them than
                # the semi-implicit steps would take cost accuracy and may not stay stable
                T_total = timing.total_time or 0.0
                n_expl = T_total / prob.dt_stable() if dt is None else (steps or 0)
                n_semi = semi_implicit_steps(prob, T_total) if dt is None and steps is None else n_expl
                integrator = auto_stepper(n_expl, n_semi)
            if integrator == "semi-implicit" and st is None and dt is None:
                st = semi_implicit_steps(prob, time)
                refuse_long_run(prob, integrator, st, data.shape[1], timing)  # named by the time asked for
            return integrate(prob, extend(data), replace(timing, integrator=integrator, steps=st), project=proj,
                             progress=progress)

        R, info = smooth_by_kind(U0, kind, flow, color_mode, run)
        v = ls.fields[name]
        out.fields[name] = R[:, 0] if v.ndim == 1 else R
        per_field[name] = {"kind": kind, "before": field_stats(v), "after": field_stats(out.fields[name]),
                           "integrator": info, "result_check": checks[0] if len(checks) == 1 else checks,
                           "seconds": _time.perf_counter() - t1}
    report = {
        "backend": "implicit",
        "scheme": scheme,
        "closest_points": (("exact, from the mesh" if exact_cp else "from ψ (x − ψ∇ψ)")
                           if scheme == "closest-point" else None),
        "closest_points_from_mesh_on_ridges": cp_fixed,
        "stencil_edges_cut_between_sheets": cut_edges[0],
        "sheets": ({"decided_by": "closest triangles along the mesh", "rings": sheets.rings}
                   if sheets is not None else
                   {"decided_by": "ridges of ψ (no mesh)" if scheme == "closest-point" else None}),
        "flow": flow.describe(),
        "band_voxels": ls.n_band,
        "grid": list(ls.shape),
        "voxel_size": ls.h,
        "distance_check": dist,
        "time_requested": time,
        "timing": timing.describe(),
        "fields": per_field,
        "warnings": warnings,
        "timings": {"operators": t_ops, "total": _time.perf_counter() - t0},
    }
    return out, report
