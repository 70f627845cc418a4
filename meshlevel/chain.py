"""Chaining representations: smooth a mesh's fields on its level set and bring them home.

smooth_surface_implicit(surface, fields, flow, timing, grid, *, scheme, ...) -> (Surface, report)
    convert (mesh → band, exact distances, closest-point extension), smooth
    on the band (smooth_levelset), sample back onto the *input* vertices
    with the same tricubic Lagrange interpolation the closest-point scheme
    uses, and report the transfer error beside the result: the data round
    trip mesh → band → vertices without smoothing is the floor under the
    implicit result; geometry and topology of ψ = 0; folds.
choose_backend(report) -> (backend, reason)
    "auto": explicit for a healthy mesh; implicit where the explicit
    operators are known to do badly (thesis §5.2.3 and §5.3): many needle
    triangles, strongly non-uniform edge lengths.

See also: meshlevel.smooth (explicit), meshlevel.smooth_levelset (implicit),
meshlevel.convert, meshlevel.options (TimeSpec, GridSpec).

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006 (§5.2.3, §5.3: where the explicit operators do badly).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence

import numpy as np

from .flows import Flow
from .options import GridSpec, TimeSpec
from .surface import Surface

NEEDLE_FRACTION = 0.05  # more needle faces than this: cotangent weights become unreliable
EDGE_SPREAD = 1.0  # edge-length coefficient of variation above this: strongly non-uniform


def mesh_quality(vertices: np.ndarray, faces: np.ndarray, geometry=None) -> dict:
    """The few numbers choose_backend reads, numpy only (diagnostics.mesh_report imports scipy).

    needle faces: longest/shortest edge above diagnostics.NEEDLE_EDGE_RATIO or
    smallest angle below diagnostics.NEEDLE_MIN_ANGLE_DEG, as ``meshlevel info`` counts them.
    geometry: explicit.massmatrix.corner_geometry(vertices, faces), if the caller has it.
    """
    from .diagnostics import NEEDLE_EDGE_RATIO, NEEDLE_MIN_ANGLE_DEG
    from .explicit.massmatrix import corner_geometry

    _, _, l2, dots = corner_geometry(vertices, faces) if geometry is None else geometry
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio2 = l2.max(axis=1) / l2.min(axis=1)
        # cosine at corner k from its dot product and the two edges meeting there
        cos = dots / np.sqrt(l2[:, [1, 2, 0]] * l2[:, [2, 0, 1]])
    needle = (ratio2 > NEEDLE_EDGE_RATIO**2) | (cos.max(axis=1) > np.cos(np.radians(NEEDLE_MIN_ANGLE_DEG)))
    L = np.sqrt(l2)
    return {"n_faces": len(faces), "needle_faces": int(np.count_nonzero(needle)),
            "edge_length": {"mean": float(L.mean()), "std": float(L.std())}}


def choose_backend(report: dict) -> tuple[str, str]:
    """Which backend ``--backend auto`` uses for a mesh, and why (from mesh_quality or diagnostics.mesh_report)."""
    nf = max(int(report.get("n_faces", 0)), 1)
    needle = int(report.get("needle_faces", 0)) / nf
    el = report.get("edge_length") or {}
    cv = (el.get("std", 0.0) / el["mean"]) if el.get("mean") else 0.0
    if needle > NEEDLE_FRACTION:
        return "implicit", f"{100 * needle:.1f}% needle triangles (> {100 * NEEDLE_FRACTION:g}%): cotangent weights are unreliable"
    if cv > EDGE_SPREAD:
        return "implicit", f"edge lengths vary strongly (coefficient of variation {cv:.2f} > {EDGE_SPREAD:g})"
    return "explicit", f"healthy mesh ({100 * needle:.1f}% needle triangles, edge-length variation {cv:.2f})"


def smooth_surface_implicit(
    surface: Surface,
    fields: Sequence[str],
    flow: Flow,
    timing: TimeSpec,
    grid: GridSpec,
    *,
    scheme: str = "closest-point",
    color_mode: str = "coupled",
    progress: Callable[[float], None] | None = None,
) -> tuple[Surface, dict]:
    """Smooth the fields of a mesh on its level set; results at the mesh's own vertices.

    Parameters
    ----------
    surface : Surface
    fields : names of fields to smooth (all if empty)
    flow : Flow
    timing : TimeSpec (as for :func:`meshlevel.smooth_levelset.smooth_levelset`)
    grid : GridSpec
        The level set's grid; its band defaults to 5 voxels (the
        closest-point scheme's tricubic stencils need ≈ 4.1).
    scheme : one of vocabulary.SCHEMES
    color_mode : one of vocabulary.COLOR_MODES
    progress : called with the fraction done

    Returns
    -------
    out : Surface, a copy with the fields smoothed
    report : dict (conversion, smoothing, transfer error, timings)

    Examples
    --------
    >>> from meshlevel.shapes import icosphere
    >>> V, F = icosphere(4)
    >>> s = Surface(V, F, {"z": V[:, 2].copy()})
    >>> out, rep = smooth_surface_implicit(s, ["z"], Flow("heat"), TimeSpec(time=0.1), GridSpec(resolution=48))
    >>> bool(abs(out.fields["z"] - np.exp(-0.2) * V[:, 2]).max() < 0.01)
    True
    """
    from .convert.pipeline import mesh_to_levelset
    from .convert.transfer import transfer_error
    from .implicit.closest_point import interpolation_matrix
    from .smooth import field_stats, prepare_mesh
    from .smooth_levelset import smooth_levelset

    t0 = _time.perf_counter()
    grid = grid.with_band(5.0)
    mesh, warnings, _ = prepare_mesh(surface, allow_nonmanifold=True)
    names = list(fields) if fields else list(surface.fields)
    ls, crep = mesh_to_levelset(mesh, names, grid)
    t_conv = _time.perf_counter() - t0
    t = _time.perf_counter()
    ls_s, srep = smooth_levelset(ls, names, flow, timing, scheme=scheme, color_mode=color_mode,
                                 vertices=mesh.vertices, faces=mesh.faces, progress=progress)
    t_smooth = _time.perf_counter() - t
    t = _time.perf_counter()
    W = interpolation_matrix(ls, surface.vertices, order=3)
    out = surface.copy()
    roundtrip = {}
    for name in names:
        back = W @ ls_s.fields[name]
        kind = surface.kind(name)
        if kind == "rgb":
            back = np.clip(back, 0, 1)
        out.fields[name] = back.reshape(surface.fields[name].shape)
        ref = surface.fields[name].reshape(surface.n_vertices, -1)
        floor = (W @ ls.fields[name]).reshape(ref.shape) - ref  # mesh → band → vertices, no smoothing
        rms_ref = float(np.sqrt(np.mean(ref**2)))
        roundtrip[name] = {"rms": float(np.sqrt(np.mean(floor**2))), "max": float(np.abs(floor).max()),
                           "relative_rms": float(np.sqrt(np.mean(floor**2))) / rms_ref if rms_ref > 0 else None}
        srep["fields"][name]["after_on_mesh"] = field_stats(out.fields[name])
    tr = transfer_error(mesh, ls, None, [], before=crep["mesh_topology"], extract=True)
    tr["data"] = roundtrip  # measured with the interpolation the result itself used
    t_back = _time.perf_counter() - t
    report = {
        "backend": "implicit",
        "conversion": crep,
        "smoothing": srep,
        "transfer": tr,
        "fields": srep["fields"],
        "flow": srep["flow"],
        "warnings": warnings + srep["warnings"] + tr["warnings"],
        "timings": {"convert": t_conv, "smooth": t_smooth, "back_and_transfer": t_back, "total": _time.perf_counter() - t0},
    }
    return out, report
