"""Volume data smoothed along a surface: fMRI voxels along the cortex, not across a sulcus.

smooth_volume_along_surface(volumes, affine, surface, flow, timing, grid, *, outside) -> (out, report)
    ψ of the surface on the data's own grid (exact shape and affine), then the data's band voxels smoothed along
    the level sets of ψ with the projected-gradient scheme — every level set, so each
    depth of the cortical ribbon diffuses within itself — and voxels outside
    the band left untouched, zeroed or set to NaN.
smooth_nifti_along_surface(in_path, out_path, surface, flow, timing, grid, *, outside) -> report
    the same for NIfTI files, volume by volume: a 4-D series is read one
    volume at a time and written through a memory-mapped temporary file, so
    a series larger than memory is processed in chunks.

Sheets: where two banks of a sulcus are closer than the band is wide,
band voxels see both (convert.folds counts them). Nothing leaks across:
the scheme runs on implicit.sheets.SheetBand, where a voxel between two
banks gives its value to one copy per bank, each bank smooths its copies
with its own neighbours only (the 3-D stencil never joins voxels whose
closest triangles are far apart along the mesh), and the output voxel is
the mean of its copies weighted by the inverse of its distance to each
bank (plus h/2): a voxel samples both banks (partial volume), the nearer
one more. With one sheet only, the plain projected-gradient scheme.

The grid is always the data's own: the GridSpec given carries the band
(3 voxels when None), the distance engine, the sign method and the memory
cap; a voxel size, resolution or reference grid in it is refused
(ParameterError).

See also: meshlevel.convert (grid_like, mesh_to_levelset),
meshlevel.implicit.projection, meshlevel.integrate.

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006 (the projected-gradient scheme on every level set).
"""

from __future__ import annotations

import os
import time as _time
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from .convert.folds import count_folds
from .convert.pipeline import mesh_to_levelset
from .errors import DataError, ParameterError
from .fields import check_choice
from .flows import Flow
from .geometry.grid import grid_like
from .geometry.surface import Surface
from .implicit.band import band_normals
from .implicit.projection import projection_discretization
from .implicit.sheets import NEIGHBOUR_RADIUS, SheetBand, Sheets
from .integrate import Problem, integrate
from .io import atomic_output
from .io.nifti import load_nifti
from .options import GridSpec, TimeSpec
from .result_check import Route, check_result
from .vocabulary import DEFAULT_VOLUME_BAND, OUTSIDE


def _data_grid_spec(grid: GridSpec) -> GridSpec:
    """``grid`` with its band defaulted to 3 voxels, refusing what would choose another grid than the data's."""
    for name in ("voxel_size", "resolution", "like"):
        if getattr(grid, name) is not None:
            raise ParameterError(name, "cannot be set for volume data: they are smoothed on their own grid")
    return grid.with_band(DEFAULT_VOLUME_BAND)


def _prepare(shape, affine, surface: Surface, flow: Flow, spec: GridSpec):
    grid = grid_like(np.asarray(affine, dtype=np.float64), tuple(int(s) for s in shape[:3]))
    ijk = grid.world_to_index(surface.vertices)
    inside = np.all((ijk >= -0.5) & (ijk <= np.array(grid.shape) - 0.5), axis=1)
    if not inside.any():
        raise DataError("the surface does not overlap the volume: none of its vertices lies inside the data's grid "
                        "(same space? check the affine / the surface's coordinate system)")
    bare = Surface(surface.vertices, surface.faces, source=surface.source)
    ls, crep = mesh_to_levelset(bare, [], replace(spec, like=grid, margin=None))
    if ls.n_band == 0:
        raise DataError("the surface does not overlap the volume: no voxel lies within the band")
    folds = count_folds(ls, surface.vertices, surface.faces)
    # the band between two sheets: one value per sheet at the voxels there (implicit.sheets.SheetBand)
    band = SheetBand(ls, Sheets(surface.vertices, surface.faces, ls.h, radius=NEIGHBOUR_RADIUS), band_normals(ls))
    if band.copy_pos.size:
        problem = Problem(band.discretization(ls.affine), flow)
    else:  # one sheet: the plain scheme, to the last bit
        problem, band = Problem(projection_discretization(ls), flow), None
    crep["surface_vertices_inside_grid"] = float(inside.mean())
    return ls, problem, crep, folds, band


def smooth_volume_along_surface(
    volumes: np.ndarray,
    affine: np.ndarray,
    surface: Surface,
    flow: Flow,
    timing: TimeSpec,
    grid: GridSpec,
    *,
    outside: str = "keep",
    progress: Callable[[float], None] | None = None,
) -> tuple[np.ndarray, dict]:
    """Smooth (X, Y, Z) or (X, Y, Z, T) data along the surface's level sets (see module header).

    Parameters
    ----------
    volumes : (X, Y, Z) or (X, Y, Z, T) float
    affine : (4, 4) voxel index → world (the surface's coordinates)
    surface : Surface
    flow : Flow
    timing : TimeSpec (``until_std`` is read on meshes only)
    grid : GridSpec: band (3 voxels when None), engine, sign, max_memory
    outside : one of vocabulary.OUTSIDE: voxels outside the band kept, zeroed or NaN
    progress : called with the fraction of volumes done

    Returns
    -------
    out : float64 array of the shape of ``volumes``
    report : dict
    """
    data = np.asarray(volumes)
    out = np.array(data, dtype=np.float64, copy=True)
    rep = _run(data.shape, affine, surface, flow, lambda t: data[..., t] if data.ndim == 4 else data,
               lambda t, v: out.__setitem__((Ellipsis, t) if data.ndim == 4 else Ellipsis, v),
               timing, grid, outside, progress)
    return out, rep


def _run(shape, affine, surface, flow, get, put, timing: TimeSpec, grid: GridSpec, outside: str, progress):
    """The volume loop: ``get(t)`` reads volume t, ``put(t, v)`` stores its result."""
    check_choice("outside", outside, OUTSIDE)
    if timing.until_std is not None:
        raise ParameterError("until_std", "is read on meshes only (smooth_surface)")
    spec = _data_grid_spec(grid)
    if len(shape) not in (3, 4):
        raise DataError(f"volume data must be 3-D or 4-D, got shape {tuple(shape)}")
    t0 = _time.perf_counter()
    ls, problem, crep, folds, band = _prepare(shape, affine, surface, flow, spec)
    t_prep = _time.perf_counter() - t0
    n_t = shape[3] if len(shape) == 4 else 1
    idx = ls.band_index
    info = check = None
    warnings: list[str] = []
    n_copies = 0 if band is None else int(band.copy_pos.size)
    sheets_rep = {"copies": n_copies, "copy_share": n_copies / ls.n_band,
                  "edges_cut_between_sheets": 0 if band is None else int(band.cuts[0].size),
                  "combine": "inverse-distance mean of a voxel's copies (implicit.sheets.SheetBand.combine)"}
    for t in range(n_t):  # one volume at a time: memory stays at one volume whatever the series length
        vol = np.asarray(get(t), dtype=np.float64)
        u = vol.reshape(-1)[idx]
        bad = ~np.isfinite(u)
        if bad.any():
            raise DataError(f"volume {t} has {int(bad.sum())} NaN/inf voxels inside the band")
        if band is None:
            u_s, info = integrate(problem, u, timing)
        else:  # each bank smooths its own copy of the voxels between them
            U, info = integrate(problem, band.spread(u), timing)
            u_s = band.combine(U)  # a convex combination of the copies: the range check holds for it too
        warnings.extend(w for w in info.pop("warnings", []) if w not in warnings)
        tries = ("--integrator semi-implicit",) if info["integrator"] != "semi-implicit" else ()
        check = check_result(u, u_s, info, Route("implicit", "projection", info["integrator"], tries),
                             name=f"volume {t}", nodes="band voxels")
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
        "result_check": check,
        "timing": timing.describe(),
        "conversion": crep,
        "folds": folds,
        "sheets": sheets_rep,
        "warnings": warnings,
        "timings": {"prepare": t_prep, "total": _time.perf_counter() - t0},
    }
    return report


def smooth_nifti_along_surface(
    in_path: str,
    out_path: str,
    surface: Surface,
    flow: Flow,
    timing: TimeSpec,
    grid: GridSpec,
    *,
    outside: str = "keep",
    progress: Callable[[float], None] | None = None,
) -> dict:
    """File version of :func:`smooth_volume_along_surface`: streams 4-D series volume by volume.

    Reads ``in_path`` (NIfTI), writes ``out_path`` (NIfTI, float32, the
    input's header and affine) atomically; the other parameters are
    smooth_volume_along_surface's. Returns its report.
    """
    import nibabel as nib

    img = load_nifti(in_path)  # not CIFTI, a finite invertible affine, a 3-D or 4-D shape
    shape = img.shape
    if len(shape) == 4 and shape[3] == 1:
        shape = shape[:3]
    proxy = img.dataobj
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

            rep = _run(shape, img.affine, surface, flow, get, put, timing, grid, outside, progress)
            buf.flush()
            hdr = img.header.copy()
            hdr.set_data_dtype(np.float32)
            out = nib.Nifti1Image(buf, img.affine, hdr)
            nib.save(out, tmp)
            buf = out = None  # release the memory map before its file is removed
        finally:
            if os.path.exists(buf_path):
                os.remove(buf_path)
    return rep
