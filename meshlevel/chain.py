"""Chaining representations: smooth a mesh's fields on its level set and bring them home.

smooth_surface_implicit(surface, fields, flow, ...) -> (Surface, report)
    convert (mesh → band, exact distances, closest-point extension), smooth
    on the band (smooth_levelset), sample back onto the *input* vertices
    with the same tricubic Lagrange interpolation the closest-point scheme
    uses, and report the transfer error beside the result: the data round
    trip mesh → band → vertices without smoothing is the floor under the
    implicit result; geometry and topology of ψ = 0; folds.
choose_backend, mesh_quality
    "auto": re-exported from meshlevel.backend_choice (the rule is there).

See also: meshlevel.smooth (explicit), meshlevel.smooth_levelset (implicit),
meshlevel.convert.
"""

from __future__ import annotations

import time as _time

import numpy as np

from .backend_choice import choose_backend, mesh_quality  # noqa: F401  (re-exported: --backend auto)
from .flows import Flow
from .surface import Surface


def smooth_surface_implicit(
    surface: Surface,
    fields,
    flow: Flow,
    *,
    voxel_size: float | None = None,
    resolution: int | None = None,
    band: float = 5.0,
    engine: str = "auto",
    sign: str = "auto",
    max_memory: int | None = None,
    scheme: str = "closest-point",
    time: float | None = None,
    fwhm: float | None = None,
    steps: int | None = None,
    dt: float | None = None,
    integrator: str = "auto",
    order: int = 2,
    color_mode: str = "coupled",
    progress=None,
) -> tuple[Surface, dict]:
    """Smooth the fields of a mesh on its level set; results at the mesh's own vertices."""
    from .convert.grid import grid_for_mesh
    from .convert.pipeline import mesh_to_levelset
    from .convert.transfer import transfer_error
    from .implicit.closest_point import interpolation_matrix
    from .smooth import field_stats, prepare_mesh
    from .smooth_levelset import smooth_levelset

    t0 = _time.perf_counter()
    mesh, warnings, _ = prepare_mesh(surface, allow_nonmanifold=True)
    names = list(fields) if fields else list(surface.fields)
    grid = grid_for_mesh(mesh.vertices, mesh.faces, voxel_size=voxel_size, resolution=resolution, band=band)
    ls, crep = mesh_to_levelset(mesh, names, grid, band=band, engine=engine, sign=sign, max_memory=max_memory)
    t_conv = _time.perf_counter() - t0
    t = _time.perf_counter()
    ls_s, srep = smooth_levelset(ls, names, flow, scheme=scheme, time=time, fwhm=fwhm, steps=steps, dt=dt,
                                 integrator=integrator, order=order, color_mode=color_mode,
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
