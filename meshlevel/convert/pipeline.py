"""The convert stage, end to end: mesh → level set with data, level set → mesh.

mesh_to_levelset(surface, fields, spec, *, progress) -> (LevelSet, report)
    coincident boundary vertices merged first (merge_vertices: seams and
    poles stored as copies; the level set's closest faces stay the input's),
    a closed manifold mesh checked for self-intersections where they decide
    the sign method (sign.with_intersection_check),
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
from ..geometry.grid import Grid, check_memory
from ..geometry.levelset import BandPsi, LevelSet
from ..geometry.merge_vertices import merge_duplicate_vertices
from ..geometry.outside import fill_signs
from ..geometry.quality import mesh_report
from ..geometry.surface import Surface
from ..options import GridSpec
from ..vocabulary import DEFAULT_BAND
from .distance import band_distances
from .extract import extract_surface
from .sample import sample_band
from .sign import (
    choose_sign_method,
    pseudonormal_band,
    sign_band,
    union_boundary_faces,
    with_intersection_check,
)

_graph = load("meshlevel._graph")  # compiled region fill (meshlevel/_graph.c); scipy.ndimage.label otherwise


#: The band's voxel centres, when the sign step computed them, stay cached on the level set up to this
#: size (a band of 5.6 M voxels); beyond, the memory matters more than computing them again on demand.
KEEP_POINTS_BYTES = 1 << 27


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
    """(nx, ny, nz) ±1 (int8) for every voxel, or float64 ±value: outside.fill_signs on ``grid``'s box
    (the compiled fill when this module's ``_graph`` is loaded, scipy.ndimage otherwise)."""
    return fill_signs(grid.shape, band_index, band_sign, value=value, use_kernel=_graph is not None)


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
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> ls, rep = mesh_to_levelset(Surface(V, F, {"z": V[:, 2].copy()}), ["z"], GridSpec(resolution=32))
    >>> rep["band"]["half_width_voxels"], ls.fields["z"].shape == (ls.n_band,)
    (5.0, True)
    """
    spec = spec.with_band(DEFAULT_BAND)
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
    timings = {}
    # coincident vertices (seams, poles written as fans of copies) merged: the distances, the signs and
    # the topology see the surface, not the file's cuts; the faces keep their corners' positions and
    # order, so closest triangles map back to the input's faces (for the fields) through merged.kept
    t = _time.perf_counter()
    merged = merge_duplicate_vertices(surface.vertices, surface.faces)
    faces = merged.faces
    timings["merge_vertices"] = _time.perf_counter() - t
    tables: dict = {}  # mesh_report's edge table, reused by the pseudonormal signs
    diag = mesh_report(surface.vertices, faces, quality=False, tables=tables)  # the sign choice
    # Embree answers ray queries only: with it, closest points come from the compiled AABB tree
    # (libigl) and inside/outside from Embree's ray votes, unless a sign method is asked for
    dist_engine = "igl" if engine == "embree" else engine
    t = _time.perf_counter()
    # whether parts pass through each other: only where it can change the signs (a closed manifold
    # mesh signed by pseudonormals or ray parity)
    diag = with_intersection_check(surface.vertices, faces, diag, "rays" if sign == "auto" and engine == "embree"
                                   else sign)
    timings["self_intersections"] = _time.perf_counter() - t
    # where parts pass through each other the default grid's thin features are measured on the sheets of
    # their union: crossing sheets come arbitrarily close at the crossing, buried faces are not on ψ = 0
    default_size = spec.like is None and spec.voxel_size is None and spec.resolution is None
    sheet_faces = (union_boundary_faces(surface.vertices, faces)
                   if default_size and diag.get("self_intersections") else None)
    grid = spec.grid_for(surface.vertices, faces, sheet_faces=sheet_faces)
    # per voxel, before any allocation: nothing of the box is allocated here (the band is checked by the
    # distance engines), but a dense ψ expanded later (NIfTI, marching cubes of a dense level set) takes
    # 8 B, and the sign fill 2 B more
    check_memory(grid, 10, max_memory)
    if sign != "auto":
        method, why = sign, "asked for"
    elif engine == "embree" and not diag.get("self_intersections"):
        method, why = "rays", "engine embree: Embree ray votes"
    else:
        method, why = choose_sign_method(diag)
    t = _time.perf_counter()
    # pseudonormal signs come with the distances (one compiled pass, the band only as the level set
    # keeps it); any other method, or no kernel, signs the band of band_distances afterwards
    fused = None
    if method == "pseudonormal":
        fused = pseudonormal_band(surface.vertices, faces, grid, band, report=diag, tables=tables,
                                  with_u=bool(names), engine=dist_engine, max_memory_bytes=max_memory)
    if fused is not None:
        sb, sign_info = fused
        timings["distance"] = _time.perf_counter() - t
        timings["sign"] = 0.0  # in the distance pass
        t = _time.perf_counter()
        psi_band, index, stats, engine_used, vw = sb.psi, sb.index, sb.stats, sb.engine, sb.vw
        closest_face = merged.kept[sb.face] if merged.collapsed else sb.face
        values = extend_fields(surface, names, closest_face, sb.bary()) if names else {}
        points = None
        del sb
    else:
        bd = band_distances(surface.vertices, faces, grid, band=band, engine=dist_engine,
                            max_memory_bytes=max_memory)
        timings["distance"] = _time.perf_counter() - t
        t = _time.perf_counter()
        s, sign_info = sign_band(surface.vertices, faces, bd, method, report=diag, max_memory_bytes=max_memory,
                                 tables=tables)
        timings["sign"] = _time.perf_counter() - t
        t = _time.perf_counter()
        # ψ on the band only: s·d keeps the sign of a zero distance (−0.0 inside), so the outside signs,
        # recomputed from the band's when a dense ψ is asked for (LevelSet.psi), are the ones the band had
        psi_band = s * bd.distance
        closest_face = merged.kept[bd.face] if merged.collapsed else bd.face
        values = extend_fields(surface, names, closest_face, bd.bary)
        points = bd.computed_points
        if points is not None and points.nbytes > KEEP_POINTS_BYTES:
            points = None
        bd.release_points()  # before the level set's own copies of the closest triangles
        index, stats, engine_used, vw = bd.index, bd.stats, bd.engine, bd.bary
        del bd, s
    timings["assemble"] = _time.perf_counter() - t
    ls = LevelSet(
        BandPsi(psi_band, grid.shape), grid.affine, float(band), index, fields=values,
        kinds={n: surface.kind(n) for n in names}, closest_face=closest_face, closest_bary=vw,
        provenance={"source": surface.source},
    )
    del vw
    if points is not None:  # the sign step computed them: spare the smoothing a second pass
        ls.remember_band_points(points)
    timings["total"] = _time.perf_counter() - t0
    report = {
        "grid": {"shape": list(grid.shape), "voxel_size": [float(x) for x in grid.spacing],
                 "affine": grid.affine.tolist(), "voxels": int(grid.n_voxels)},
        "band": {"half_width_voxels": float(band), "voxels": int(index.size),
                 "fraction": float(index.size / grid.n_voxels)},
        "distance_engine": engine_used,
        "distance_stats": stats,
        "sign": {"method": method, "why": why, **{k: v for k, v in sign_info.items() if k != "signs"}},
        "fields": names,
        "timings": timings,
        "mesh_topology": {"components": diag["components"], "euler_characteristic": diag["euler_characteristic"],
                          **{k: diag[k] for k in INTERSECTION_KEYS if k in diag}},
        "merged_vertices": {"vertices": merged.merged, "collapsed_faces": merged.collapsed},
        "grid_description": grid.description,
        "grid_spec": spec.describe(),
    }
    return ls, report


#: The keys of geometry.self_intersection.self_intersections that the report's mesh_topology carries (when checked).
INTERSECTION_KEYS = ("parts", "closed_parts", "self_intersections", "intersecting_part_pairs",
                     "self_intersecting_parts")


def levelset_to_mesh(ls: LevelSet, level: float = 0.0, interp: str = "linear", onto: Surface | None = None,
                     fields=None) -> Surface:
    """Marching-cubes mesh of ψ = level with the fields, or the fields sampled at ``onto``'s vertices."""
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
