"""Chaining representations: smooth a mesh's fields on its level set and bring them home.

smooth_surface_implicit(surface, fields, flow, timing, grid, *, scheme, ...) -> (Surface, report)
    convert (mesh → band, exact distances, closest-point extension), smooth
    on the band (smooth_levelset), sample back onto the *input* vertices
    with the same tricubic Lagrange interpolation the closest-point scheme
    uses, and report the transfer error beside the result: the data round
    trip mesh → band → vertices without smoothing is the floor under the
    implicit result; geometry and topology of ψ = 0; folds.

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

from .convert.pipeline import mesh_to_levelset
from .convert.transfer import transfer_error
from .fields import field_stats, refuse_labels
from .flows import Flow
from .geometry.levelset import LevelSet
from .geometry.merge_vertices import merge_surface_vertices
from .geometry.surface import Surface
from .implicit.sheets import vertex_interpolation_matrix
from .options import GridSpec, TimeSpec
from .result_check import ResultError, Route, check_result
from .smooth import prepare_mesh
from .smooth_levelset import smooth_levelset

MESH_ROUTE = "--backend explicit (the mesh's own operator)"  # what to try when the level set's result fails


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
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(4)
    >>> s = Surface(V, F, {"z": V[:, 2].copy()})
    >>> out, rep = smooth_surface_implicit(s, ["z"], Flow("heat"), TimeSpec(time=0.1), GridSpec(resolution=48))
    >>> bool(abs(out.fields["z"] - np.exp(-0.2) * V[:, 2]).max() < 0.01)
    True
    """
    t0 = _time.perf_counter()
    grid = grid.with_band(5.0)
    # duplicated vertices (poles, seams) merged first: the level set, its sheets and the read-back then see
    # the surface whole, and the topology compared after the passage is the surface's
    merged, inverse, note = merge_surface_vertices(surface)
    mesh, warnings, _ = prepare_mesh(merged, allow_nonmanifold=True)
    if note:
        warnings.insert(0, note)
    names = list(fields) if fields else list(surface.fields)
    refuse_labels(surface, names)
    ls, crep = mesh_to_levelset(mesh, names, grid)
    t_conv = _time.perf_counter() - t0
    t = _time.perf_counter()
    try:
        ls_s, srep = smooth_levelset(ls, names, flow, timing, scheme=scheme, color_mode=color_mode,
                                     vertices=mesh.vertices, faces=mesh.faces, progress=progress)
    except ResultError as err:
        raise err.with_suggestion(MESH_ROUTE) from None
    t_smooth = _time.perf_counter() - t
    t = _time.perf_counter()
    # read back on each vertex's own sheet only: a vertex on one bank of a narrow sulcus never reads the other's voxels
    # vertices on no triangle (left in a hole's place, say) are off the surface and may be off the band: they
    # keep their values, as on the mesh operators (no stiffness row)
    on = np.zeros(mesh.n_vertices, dtype=bool)
    on[mesh.faces.ravel()] = True
    W = vertex_interpolation_matrix(ls, mesh.vertices[on], mesh.faces) if on.all() else \
        on_surface_rows(ls, mesh, on)
    if inverse is not None:
        W = W[inverse]  # every copy of a merged vertex reads back at the vertex it was merged into
        on = on[inverse]
    if not on.all():
        warnings.append(f"{int(np.count_nonzero(~on))} vertices on no triangle keep their values")
    out = surface.copy()
    roundtrip = {}
    for name in names:
        back = W @ ls_s.fields[name]
        if not on.all():
            back = np.where(on.reshape((-1,) + (1,) * (back.ndim - 1)), back,
                            surface.fields[name].reshape(back.shape))
        kind = surface.kind(name)
        # the read-back's tricubic weights are partly negative: no maximum principle (result_check.GUARD)
        sub = srep["fields"][name]["integrator"]
        route = Route("implicit", scheme, sub.get("brightness", sub).get("integrator", "auto"),
                      (MESH_ROUTE, "a finer grid"))
        srep["fields"][name]["result_check_on_mesh"] = check_result(
            surface.fields[name], back, {"monotone": False}, route, name=name,
            kind="vector" if kind == "vector" else "scalar")
        if kind == "rgb":
            back = np.clip(back, 0, 1)
        out.fields[name] = back.reshape(surface.fields[name].shape)
        ref = surface.fields[name].reshape(surface.n_vertices, -1)
        floor = (W @ ls.fields[name]).reshape(ref.shape) - ref  # mesh → band → vertices, no smoothing
        floor[~on] = 0.0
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
        "timings": {"convert": t_conv, "smooth": t_smooth, "back_and_transfer": t_back,
                    "total": _time.perf_counter() - t0},
    }
    return out, report


def on_surface_rows(ls: LevelSet, mesh: Surface, on: np.ndarray):
    """vertex_interpolation_matrix's rows for the vertices where ``on`` holds, zero rows elsewhere
    (#V by #B scipy CSR); faces renumbered to the vertices kept."""
    import scipy.sparse as sp  # lazy: only a mesh with vertices on no triangle needs it here

    keep = np.flatnonzero(on)
    renumber = np.full(mesh.n_vertices, -1, dtype=np.int64)
    renumber[keep] = np.arange(keep.size)
    W = vertex_interpolation_matrix(ls, mesh.vertices[keep], renumber[mesh.faces]).tocoo()
    return sp.csr_matrix((W.data, (keep[W.row], W.col)), shape=(mesh.n_vertices, ls.n_band))
