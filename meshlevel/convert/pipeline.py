"""The convert stage, end to end: mesh → level set with data, level set → mesh.

mesh_to_levelset(surface, fields, spec, *, progress) -> (LevelSet, report)
    exact band distances (distance.band_distances), signs (sign.signs), ψ
    clamped to ±(W+1)h outside the band with the inside/outside of every
    other voxel from the band's signs (flood fill of the non-band regions),
    and each field carried into the band by closest-point extension:
    barycentric interpolation on the closest triangle (constant along
    normals, what the projected scheme assumes).
levelset_to_mesh(ls, level, interp, onto) -> Surface
    marching cubes (extract.extract_surface), or sampling the band fields at
    the vertices of a given mesh (how implicit results come home).

See also: grid, distance, sign, extract, transfer, meshlevel.options (GridSpec).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence

import numpy as np

from .._kernels import load
from ..errors import DataError, UsageError
from ..levelset import LevelSet
from ..options import GridSpec
from ..surface import Surface
from .grid import Grid, check_memory

_graph = load("meshlevel._graph")  # compiled region fill (meshlevel/_graph.c); scipy.ndimage.label otherwise


def extend_fields(surface: Surface, names, face: np.ndarray, bary: np.ndarray) -> dict:
    """Closest-point extension: (#B,) or (#B, C) values per field from the closest triangles."""
    out = {}
    if not names:
        return out
    F = surface.faces[face]
    for name in names:
        U = surface.fields[name]
        if U.ndim == 1:
            out[name] = np.einsum("bk,bk->b", bary, U[F])
        else:
            out[name] = np.einsum("bk,bkc->bc", bary, U[F])
    return out


def _fill_signs(grid: Grid, band_index: np.ndarray, band_sign: np.ndarray, value: float | None = None) -> np.ndarray:
    """(nx, ny, nz) ±1 (int8) for every voxel: band voxels their own, others their region's.

    The band separates the grid into regions of non-band voxels (6-connected);
    each takes the majority sign of the band voxels touching it. With ``value``:
    float64 ±value instead (the clamped ψ outside the band, in one pass).
    """
    shape = grid.shape
    if _graph is not None and shape[2] < 2**31 - 1:
        # compiled run-based union-find: the same rule without importing scipy.ndimage
        signs = np.zeros(int(np.prod(shape)), dtype=np.int8)
        signs[band_index] = band_sign
        full = np.empty(signs.shape, dtype=np.int8 if value is None else np.float64)
        _graph.fill_signs(signs, *shape, full, 1.0 if value is None else float(value))
        return full.reshape(shape)
    from scipy import ndimage

    inband = np.zeros(shape, dtype=bool)
    inband.reshape(-1)[band_index] = True
    labels, n = ndimage.label(~inband)
    sign_vol = np.zeros(int(np.prod(shape)), dtype=np.int8)
    sign_vol[band_index] = band_sign
    sign_vol = sign_vol.reshape(shape)
    votes = np.zeros(n + 1)
    for axis in range(3):  # band/non-band neighbours along each axis, both ways
        for a, b in ((slice(None, -1), slice(1, None)), (slice(1, None), slice(None, -1))):
            sa = [slice(None)] * 3
            sb = [slice(None)] * 3
            sa[axis], sb[axis] = a, b
            la = labels[tuple(sa)]
            sbv = sign_vol[tuple(sb)]
            touch = (la > 0) & inband[tuple(sb)]
            votes += np.bincount(la[touch], weights=sbv[touch].astype(np.float64), minlength=n + 1)
    region_sign = np.where(votes >= 0, 1, -1).astype(np.int8)  # a region touching no band: outside
    full = region_sign[labels]
    full.reshape(-1)[band_index] = band_sign
    if value is not None:
        out = full.astype(np.float64)
        out *= value
        return out
    return full


def mesh_to_levelset(
    surface: Surface,
    fields: Sequence[str] = (),
    spec: GridSpec = GridSpec(),  # noqa: B008 (frozen: one shared default is safe)
    *,
    progress: Callable[[float], None] | None = None,
) -> tuple[LevelSet, dict]:
    """Signed distance of a mesh on a grid, with its fields carried into the band.

    Parameters
    ----------
    surface : Surface
    fields : names of fields to carry (all if empty)
    spec : GridSpec
        The grid (``spec.grid_for``: ``like`` exactly, or one around the mesh
        from ``voxel_size`` / ``resolution`` / ``margin``); the band's
        half-width in voxels (5 when None: the closest-point scheme's
        tricubic stencils need ≈ 4.1); the distance ``engine``
        (vocabulary.ENGINES: "embree" takes libigl's AABB tree for the
        closest points and Embree's ray votes for the signs when ``sign`` is
        "auto"); the ``sign`` method (vocabulary.SIGN_METHODS); ``max_memory``,
        the bytes dense volumes may take (default: grid.default_max_memory).
    progress : accepted for symmetry with the smoothing functions; unused

    Returns
    -------
    LevelSet, report dict (grid, band voxels, timings, sign method and why, the spec)

    Examples
    --------
    >>> from meshlevel.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> ls, rep = mesh_to_levelset(Surface(V, F, {"z": V[:, 2].copy()}), ["z"], GridSpec(resolution=32))
    >>> rep["band"]["half_width_voxels"], ls.fields["z"].shape == (ls.n_band,)
    (5.0, True)
    """
    from ..diagnostics import mesh_report
    from .distance import band_distances
    from .sign import choose_sign_method, sign_band

    spec = spec.with_band(5.0)
    band, engine, sign, max_memory = spec.band, spec.engine, spec.sign, spec.max_memory
    t0 = _time.perf_counter()
    if surface.n_faces == 0:
        raise DataError("the mesh has no triangles")
    if not np.all(np.isfinite(surface.vertices)):
        raise DataError("the mesh has non-finite (NaN or inf) vertex coordinates")
    names = list(fields) if fields else list(surface.fields)
    for name in names:
        if name not in surface.fields:
            raise UsageError(f"no field '{name}' in the input (fields: {', '.join(surface.fields) or 'none'})")
        if not np.all(np.isfinite(surface.fields[name])):
            raise DataError(f"field '{name}' has NaN or inf values")
    grid = spec.grid_for(surface.vertices, surface.faces)
    # per voxel, before any allocation: the band's signs and ψ, which the compiled fill writes directly
    # (1 + 8 B; its runs are a few per row), or scipy's labels, masks and result besides (~16 B)
    check_memory(grid, 16, max_memory)
    timings = {}
    tables: dict = {}  # mesh_report's edge table, reused by the pseudonormal signs
    diag = mesh_report(surface.vertices, surface.faces, quality=False, tables=tables)  # the sign choice
    # Embree answers ray queries only: with it, closest points come from the compiled AABB tree
    # (libigl) and inside/outside from Embree's ray votes, unless a sign method is asked for
    dist_engine = "igl" if engine == "embree" else engine
    if sign != "auto":
        method, why = sign, "asked for"
    elif engine == "embree":
        method, why = "rays", "engine embree: Embree ray votes"
    else:
        method, why = choose_sign_method(diag)
    t = _time.perf_counter()
    bd = band_distances(surface.vertices, surface.faces, grid, band=band, engine=dist_engine,
                        max_memory_bytes=max_memory)
    timings["distance"] = _time.perf_counter() - t
    t = _time.perf_counter()
    s, sign_info = sign_band(surface.vertices, surface.faces, bd, method, report=diag, max_memory_bytes=max_memory,
                             tables=tables)
    timings["sign"] = _time.perf_counter() - t
    t = _time.perf_counter()
    h = grid.h
    psi = _fill_signs(grid, bd.index, s.astype(np.int8), value=(band + 1) * h)
    psi.reshape(-1)[bd.index] = s * bd.distance
    values = extend_fields(surface, names, bd.face, bd.bary)
    timings["assemble"] = _time.perf_counter() - t
    ls = LevelSet(
        psi=psi, affine=grid.affine, band=float(band), band_index=bd.index, fields=values,
        kinds={n: surface.kind(n) for n in names}, closest_face=bd.face, closest_bary=bd.bary,
        provenance={"source": surface.source},
    )
    if bd.computed_points is not None:  # the sign step computed them: spare the smoothing a second pass
        ls.remember_band_points(bd.computed_points)
    timings["total"] = _time.perf_counter() - t0
    report = {
        "grid": {"shape": list(grid.shape), "voxel_size": [float(x) for x in grid.spacing],
                 "affine": grid.affine.tolist(), "voxels": int(grid.n_voxels)},
        "band": {"half_width_voxels": float(band), "voxels": int(bd.index.size),
                 "fraction": float(bd.index.size / grid.n_voxels)},
        "distance_engine": bd.engine,
        "distance_stats": bd.stats,
        "sign": {"method": method, "why": why, **{k: v for k, v in sign_info.items() if k != "signs"}},
        "fields": names,
        "timings": timings,
        "mesh_topology": {"components": diag["components"], "euler_characteristic": diag["euler_characteristic"]},
        "grid_spec": spec.describe(),
    }
    return ls, report


def levelset_to_mesh(ls: LevelSet, level: float = 0.0, interp: str = "linear", onto: Surface | None = None,
                     fields=None) -> Surface:
    """Marching-cubes mesh of ψ = level with the fields, or the fields sampled at ``onto``'s vertices."""
    from .extract import extract_surface
    from .sample import sample_band

    if onto is None:
        return extract_surface(ls, level=level, interp=interp, fields=fields)
    out = onto.copy()
    for name in (ls.fields if fields is None else fields):
        vals = sample_band(ls, ls.fields[name], onto.vertices, interp)
        bad = ~np.all(np.isfinite(vals.reshape(len(vals), -1)), axis=1)
        if bad.any():
            raise DataError(f"{int(bad.sum())} vertices of the --onto mesh lie outside the band: "
                            "is it the same surface, on the same grid?")
        out.add_field(name, vals, ls.kinds.get(name))
    return out
