"""Volume data smoothed along a surface: fMRI voxels along the cortex, not across a sulcus.

smooth_volume_along_surface(volumes, affine, surface, flow, ...) -> (out, report)
    ψ of the surface on the data's own grid (the ``--like`` grid: exact
    shape and affine), then the data's band voxels smoothed along the level
    sets of ψ with the projected-gradient scheme — every level set, so each
    depth of the cortical ribbon diffuses within itself — and voxels outside
    the band left untouched, zeroed or set to NaN.
smooth_nifti_along_surface(in_path, out_path, surface, flow, ...) -> report
    the same for NIfTI files, volume by volume: a 4-D series is read one
    volume at a time and written through a memory-mapped temporary file, so
    a series larger than memory is processed in chunks.

Leaks: where two banks of a sulcus are closer than the band is wide,
band voxels see both (convert.folds); they are counted and reported with
the voxel size that would avoid them.

See also: meshlevel.convert (grid_like, mesh_to_levelset),
meshlevel.implicit.projection, meshlevel.integrate.
"""

from __future__ import annotations

import os
import time as _time

import numpy as np

from .errors import DataError, UsageError
from .flows import Flow
from .surface import Surface

OUTSIDE = ("keep", "zero", "nan")


def _prepare(shape, affine, surface: Surface, flow: Flow, band: float, engine: str, sign: str, max_memory):
    from .convert.folds import count_folds
    from .convert.grid import grid_like
    from .convert.pipeline import mesh_to_levelset
    from .implicit.projection import projection_discretization
    from .integrate import Problem

    grid = grid_like(np.asarray(affine, dtype=np.float64), tuple(int(s) for s in shape[:3]))
    ijk = grid.world_to_index(surface.vertices)
    inside = np.all((ijk >= -0.5) & (ijk <= np.array(grid.shape) - 0.5), axis=1)
    if not inside.any():
        raise DataError("the --surface does not overlap the volume: none of its vertices lies inside the data's grid "
                        "(same space? check the affine / the surface's coordinate system)")
    bare = Surface(surface.vertices, surface.faces, source=surface.source)
    ls, crep = mesh_to_levelset(bare, [], grid, band=band, engine=engine, sign=sign, max_memory=max_memory)
    if ls.n_band == 0:
        raise DataError("the --surface does not overlap the volume: no voxel lies within the band")
    problem = Problem(projection_discretization(ls), flow)
    folds = count_folds(ls, surface.vertices, surface.faces)
    crep["surface_vertices_inside_grid"] = float(inside.mean())
    return ls, problem, crep, folds


def smooth_volume_along_surface(
    volumes: np.ndarray,
    affine: np.ndarray,
    surface: Surface,
    flow: Flow,
    *,
    band: float = 3.0,
    time: float | None = None,
    fwhm: float | None = None,
    steps: int | None = None,
    dt: float | None = None,
    integrator: str = "auto",
    outside: str = "keep",
    engine: str = "auto",
    sign: str = "auto",
    max_memory: int | None = None,
    progress=None,
) -> tuple[np.ndarray, dict]:
    """Smooth (X, Y, Z) or (X, Y, Z, T) data along the surface's level sets (see module header)."""
    data = np.asarray(volumes)
    out = np.array(data, dtype=np.float64, copy=True)
    rep = _run(data.shape, affine, surface, flow, lambda t: data[..., t] if data.ndim == 4 else data,
               lambda t, v: out.__setitem__((Ellipsis, t) if data.ndim == 4 else Ellipsis, v),
               band=band, time=time, fwhm=fwhm, steps=steps, dt=dt, integrator=integrator, outside=outside,
               engine=engine, sign=sign, max_memory=max_memory, progress=progress)
    return out, rep


def _run(shape, affine, surface, flow, get, put, *, band, time, fwhm, steps, dt, integrator, outside, engine, sign,
         max_memory, progress):
    from .integrate import integrate
    from .smooth import resolve_time

    if outside not in OUTSIDE:
        raise UsageError(f"--outside must be one of {', '.join(OUTSIDE)}")
    if len(shape) not in (3, 4):
        raise DataError(f"volume data must be 3-D or 4-D, got shape {tuple(shape)}")
    time = resolve_time(time, fwhm)
    t0 = _time.perf_counter()
    ls, problem, crep, folds = _prepare(shape, affine, surface, flow, band, engine, sign, max_memory)
    t_prep = _time.perf_counter() - t0
    n_t = shape[3] if len(shape) == 4 else 1
    idx = ls.band_index
    info = None
    warnings = []
    if folds.get("fold_voxels"):
        warnings.append(
            f"{folds['fold_voxels']} band voxels ({100 * folds['fold_fraction']:.2f}%) lie between two sheets of the "
            f"surface: data can leak across there; a voxel size ≤ {folds.get('voxel_size_to_avoid', float('nan')):.3g} "
            "or a thinner --band would avoid it"
        )
    nonfinite = 0
    for t in range(n_t):  # one volume at a time: memory stays at one volume whatever the series length
        vol = np.asarray(get(t), dtype=np.float64)
        u = vol.reshape(-1)[idx]
        bad = ~np.isfinite(u)
        if bad.any():
            nonfinite += int(bad.sum())
            raise DataError(f"volume {t} has {int(bad.sum())} NaN/inf voxels inside the band")
        u_s, info = integrate(problem, u, time=time, steps=steps, dt=dt, scheme=integrator)
        res = vol.copy()
        if outside == "zero":
            res[:] = 0.0
        elif outside == "nan":
            res[:] = np.nan
        res.reshape(-1)[idx] = u_s
        put(t, res)
        if progress is not None:
            progress((t + 1) / n_t)
    report = {
        "mode": "volume along surface",
        "scheme": "projection",
        "flow": flow.describe(),
        "band_voxels": int(ls.n_band),
        "grid": list(ls.shape),
        "volumes": int(n_t),
        "outside": outside,
        "integrator": info,
        "conversion": crep,
        "folds": folds,
        "warnings": warnings,
        "timings": {"prepare": t_prep, "total": _time.perf_counter() - t0},
    }
    return report


def smooth_nifti_along_surface(in_path: str, out_path: str, surface: Surface, flow: Flow, **kw) -> dict:
    """File version of :func:`smooth_volume_along_surface`: streams 4-D series volume by volume."""
    import nibabel as nib

    from .io import atomic_output

    try:
        img = nib.load(in_path)
        shape = img.shape
    except Exception as err:  # nibabel raises many kinds for a bad file
        raise DataError(f"cannot read {in_path} as NIfTI: {err}") from None
    if len(shape) == 4 and shape[3] == 1:
        shape = shape[:3]
    proxy = img.dataobj
    folder = os.path.dirname(os.path.abspath(out_path))
    with atomic_output(out_path) as tmp:
        buf_path = tmp + ".buffer.npy"
        try:
            buf = np.lib.format.open_memmap(buf_path, mode="w+", dtype=np.float32, shape=tuple(shape))

            def get(t):
                return np.asarray(proxy[..., t] if len(shape) == 4 else proxy[...]).reshape(shape[:3])

            def put(t, v):
                if len(shape) == 4:
                    buf[..., t] = v
                else:
                    buf[...] = v

            rep = _run(shape, img.affine, surface, flow, get, put, **kw)
            buf.flush()
            hdr = img.header.copy()
            hdr.set_data_dtype(np.float32)
            out = nib.Nifti1Image(buf, img.affine, hdr)
            nib.save(out, tmp)
            del buf, out
        finally:
            if os.path.exists(buf_path):
                os.remove(buf_path)
    del folder
    return rep
