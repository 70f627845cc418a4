"""Transfer error: what a passage mesh → level set → mesh costs.

transfer_error(surface, ls, extracted=None, fields=()) -> dict

* geometry: distance from the extracted (marching-cubes) vertices to the
  input mesh, exact: a compiled near-point search whose radius the band
  bounds (|p − v| + |ψ(v)| through the nearest band voxel v), libigl's tree
  where no such bound exists, the closest triangles of the eight voxels
  around each vertex and their neighbours without either; and from the input
  vertices to ψ = 0, estimated by |ψ| interpolated trilinearly (what the
  zero level set of the interpolant is at first order); max, mean, RMS in
  world units and in voxels;
* topology: components and Euler characteristic before and after, with a
  warning when they differ that says why when it can: a part thinner than
  THIN_VOXELS voxels (grid.part_thickness; the warning names the voxel
  size that would keep it), or parts that intersect (their union is what the
  level set bounds, and its topology is not the parts');
* data: each field carried mesh → band → back onto the *input* vertices
  (trilinear, no smoothing): relative RMS and max error — the floor under
  any result computed on the level set;
* folds: see folds.count_folds (counted on a second thread while the rest is measured).

See also: extract.extract_surface, sample.sample_band, folds.count_folds.
"""

from __future__ import annotations

import os

import numpy as np

from .._kernels import load
from ..errors import DataError
from ..geometry.band_index import CHUNK, lookup
from ..geometry.grid import THIN_VOXELS, part_thickness
from ..geometry.levelset import LevelSet
from ..geometry.merge_vertices import merge_duplicate_vertices
from ..geometry.surface import Surface
from ..geometry.topology import topology
from ..threads import held_signals
from .distance import DEGENERATE_REL, closest_points_on_triangles
from .folds import count_folds
from .pipeline import levelset_to_mesh
from .sample import sample_band

_pointtri = load("meshlevel.convert._pointtri")  # the compiled near-point search, or None


def _stats(d: np.ndarray, h: float) -> dict:
    d = np.abs(d[np.isfinite(d)])
    if d.size == 0:
        return {"max": None, "mean": None, "rms": None}
    out = {"max": float(d.max()), "mean": float(d.mean()), "rms": float(np.sqrt(np.mean(d**2)))}
    out.update({k + "_voxels": v / h for k, v in list(out.items())})
    return out


#: Bands up to this many voxels count their folds on a second thread while the surface is extracted;
#: larger ones count them first, alone (the two passes' temporaries would add up).
CONCURRENT_FOLDS_MAX_BAND = 1 << 23


def _near_distance(ls: LevelSet, V: np.ndarray, F: np.ndarray, points: np.ndarray) -> np.ndarray | None:
    """Exact distances by the compiled near-point search (convert/_pointtri.c near_distance), or None.

    Its radius R comes from the band: a point's distance is at most its distance to the nearest
    voxel centre plus that voxel's exact |ψ|, so R = the largest of those bounds is safe. None when
    the kernel is missing, the level set has no closest-triangle table, or some point's nearest
    voxel is not a band voxel (then the caller's tree answers).
    """
    if _pointtri is None or ls.closest_face is None or len(points) == 0 or len(F) == 0:
        return None
    # d(p) ≤ |p − v| + d(v) for the nearest voxel centre v, exact where v is a band voxel (|ψ| ≤ W h;
    # outside the band ψ is clamped and bounds nothing)
    scale = float(np.abs(V).max()) if len(V) else 1.0
    threads = int(min(8, os.cpu_count() or 1))
    limit = float(ls.band * ls.h * (1 + 1e-9))
    if ls.has_dense:
        ub = np.empty(len(points))
        status, top = _pointtri.band_bounds(
            np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(ls.psi, dtype=np.float64),
            np.asarray(ls.shape, dtype=np.int64), np.ascontiguousarray(np.linalg.inv(ls.affine)[:3]),
            np.ascontiguousarray(ls.affine[:3], dtype=np.float64), limit, scale, ub, threads)
    else:  # the band alone: each point's voxel found in the band's rows (band_bounds' numbers, compiled)
        ub = np.empty(len(points))
        status, top = _pointtri.band_bounds(
            np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(ls.psi_band, dtype=np.float64),
            np.asarray(ls.shape, dtype=np.int64), np.ascontiguousarray(np.linalg.inv(ls.affine)[:3]),
            np.ascontiguousarray(ls.affine[:3], dtype=np.float64), limit, scale, ub, threads,
            np.ascontiguousarray(ls.band_index, dtype=np.int64))
    if status < 0:
        return None
    R = float(top) + 1e-300
    d2 = np.empty(len(points))
    n_far = _pointtri.near_distance(np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64),
                                    np.ascontiguousarray(points, dtype=np.float64), ub, R, float(DEGENERATE_REL), d2,
                                    threads)
    if n_far:  # cannot happen with a valid bound; answered by the tree rather than trusted
        return None
    return np.sqrt(d2)


def distance_to_input(ls: LevelSet, surface: Surface, points: np.ndarray) -> np.ndarray:
    """(#P,) exact distance from points to the mesh the level set was built from.

    The compiled near-point search when the band bounds every point's distance (the usual case:
    points on or next to ψ = 0), else libigl's AABB tree when it is installed; otherwise exact distances to
    the candidates of the band's closest-triangle table: the closest
    triangles of the 8 voxels around each point and every triangle sharing
    a vertex with them (one triangle's worth of lateral slack, which the
    corners' own closest triangles alone do not give: 6 % of marching-cubes
    vertices on an icosphere were off without it).
    """
    V, F = surface.vertices, surface.faces
    near = _near_distance(ls, V, F, np.asarray(points, dtype=np.float64))
    if near is not None:
        return near
    try:
        import igl

        d2, _, _ = igl.point_mesh_squared_distance(np.ascontiguousarray(points, dtype=np.float64), V,
                                                   np.ascontiguousarray(F, dtype=np.int64))
        return np.sqrt(d2)
    except ImportError:
        pass
    # vertex → incident faces, as CSR
    order = np.argsort(F.ravel(), kind="stable")
    vf_faces = order // 3
    vf_ptr = np.concatenate([[0], np.cumsum(np.bincount(F.ravel(), minlength=V.shape[0]))])
    shape = np.array(ls.shape)
    base = np.floor(ls.world_to_index(points)).astype(np.int64)
    best = np.full(points.shape[0], np.inf)
    for off in np.array(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij")).reshape(3, -1).T:
        idx = np.clip(base + off, 0, shape - 1)
        pos = lookup(ls, idx)  # the band's closest triangles, no box-sized table
        f = np.where(pos >= 0, np.asarray(ls.closest_face, dtype=np.int64)[np.maximum(pos, 0)], -1)
        for corner in range(3):  # the one-rings of the candidate's three vertices
            ok = np.flatnonzero(f >= 0)
            v = F[f[ok], corner]
            counts = vf_ptr[v + 1] - vf_ptr[v]
            rows = np.repeat(ok, counts)
            starts = np.repeat(vf_ptr[v] - np.concatenate([[0], np.cumsum(counts)[:-1]]), counts)
            cand = vf_faces[starts + np.arange(rows.size)]
            d2, _, _ = closest_points_on_triangles(points[rows], V[F[cand, 0]], V[F[cand, 1]], V[F[cand, 2]])
            np.minimum.at(best, rows, np.sqrt(d2))
    return best


def trilinear(volume: np.ndarray, ijk: np.ndarray) -> np.ndarray:
    """(#P,) trilinear interpolation of a (nx, ny, nz) volume at index coordinates (#P, 3); points
    outside the grid take the nearest grid point's value: scipy.ndimage.map_coordinates(order=1,
    mode="nearest") value for value, without importing scipy.ndimage on the convert path."""
    flat = volume.reshape(-1)
    return _trilinear(volume.shape, lambda idx: flat[idx], ijk)


def trilinear_band(ls: LevelSet, ijk: np.ndarray) -> np.ndarray:
    """:func:`trilinear` of ``ls.psi`` from the band values alone (no dense ψ), value for value.

    A point whose eight corners are not all band voxels (none, for points on the surface of a band
    wider than √3 voxels) sends the whole call to the dense ψ. Compiled (convert/_pointtri.c
    ``band_trilinear``, the same arithmetic) when the kernel is loaded.
    """
    if _pointtri is not None:
        out = np.empty(len(ijk))
        missing = _pointtri.band_trilinear(
            np.ascontiguousarray(ls.band_index, dtype=np.int64), np.ascontiguousarray(ls.psi_band, dtype=np.float64),
            np.asarray(ls.shape, dtype=np.int64), np.ascontiguousarray(ijk, dtype=np.float64), out,
            int(min(8, os.cpu_count() or 1)))
        return trilinear(ls.psi, ijk) if missing else out

    shape = np.array(ls.shape, dtype=np.int64)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    missing = []

    def gather(idx: np.ndarray) -> np.ndarray:
        ijk3 = np.stack([idx // strides[0], idx // strides[1] % shape[1], idx % shape[2]], axis=-1)
        pos = lookup(ls, ijk3)
        missing.append(bool((pos < 0).any()))
        return np.where(pos >= 0, ls.psi_band[np.maximum(pos, 0)], np.nan)

    out = _trilinear(ls.shape, gather, ijk)
    if any(missing):
        return trilinear(ls.psi, ijk)
    return out


def _trilinear(shape, gather, ijk: np.ndarray) -> np.ndarray:
    shape = np.array(shape)
    p = np.clip(ijk, 0, shape - 1)
    base = np.minimum(np.floor(p).astype(np.int64), np.maximum(shape - 2, 0))
    t = p - base
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    out = np.zeros(len(p))
    for corner in range(8):
        d = np.array([(corner >> 2) & 1, (corner >> 1) & 1, corner & 1])
        w = np.prod(np.where(d == 1, t, 1.0 - t), axis=1)
        idx = np.minimum(base + d, shape - 1) @ strides
        out += w * gather(idx)
    return out


def band_bounds(ls: LevelSet, points: np.ndarray, limit: float, scale: float) -> tuple[int, float, np.ndarray]:
    """The compiled ``band_bounds`` of convert/_pointtri.c from the band values (no dense ψ), number for number.

    Returns
    -------
    status : int
        0; −2 when some nearest voxel is not a band voxel or |ψ| > limit
        there (no bound); else −1 when a point's nearest voxel is outside
        the grid.
    top : float
        The largest bound.
    ub : (#P,) float64
        (|p − v| + |ψ(v)|)(1 + 1e-9) + 1e-12 scale, v the nearest voxel
        centre; inf for points outside the grid.
    """
    P = np.asarray(points, dtype=np.float64)
    if P.shape[0] > CHUNK:  # in pieces: the temporaries stay a few MB
        parts = [band_bounds(ls, P[i:i + CHUNK], limit, scale) for i in range(0, P.shape[0], CHUNK)]
        return min(p[0] for p in parts), max(p[1] for p in parts), np.concatenate([p[2] for p in parts])
    inv, aff = np.linalg.inv(ls.affine)[:3], ls.affine[:3]
    shape = np.array(ls.shape)
    v = np.empty_like(P)
    for a in range(3):  # the kernel's sums, in its order
        v[:, a] = np.rint(P[:, 0] * inv[a, 0] + P[:, 1] * inv[a, 1] + P[:, 2] * inv[a, 2] + inv[a, 3])
    inside = np.all((v >= 0) & (v <= shape - 1), axis=1)
    pos = lookup(ls, np.where(inside[:, None], v, 0).astype(np.int64))
    d = np.where(pos >= 0, np.abs(ls.psi_band[np.maximum(pos, 0)]), np.inf)
    s = np.zeros(len(P))
    for c in range(3):
        w = aff[c, 0] * v[:, 0] + aff[c, 1] * v[:, 1] + aff[c, 2] * v[:, 2] + aff[c, 3] - P[:, c]
        s += w * w
    ub = np.where(inside, (np.sqrt(s) + d) * (1.0 + 1e-9) + 1e-12 * scale, np.inf)
    status = -2 if (d[inside] > limit).any() else (-1 if not inside.all() else 0)  # the kernel's min
    finite = ub[np.isfinite(ub)]
    return status, float(finite.max()) if finite.size else 0.0, ub


def transfer_error(surface: Surface, ls: LevelSet, extracted: Surface | None = None, fields=(),
                   before: dict | None = None, extract: bool = False) -> dict:
    """The costs of the round trip (see the module header). ``before``: the input's topology, if known;
    ``extract``: extract the zero level set here when ``extracted`` is None (while the fold count runs)."""
    import threading

    # the fold count is one compiled pass that needs nothing below: it runs on a second thread
    # (the kernels release the GIL) while the surface is extracted and measured
    folds: dict = {}
    counter = None
    if ls.closest_face is not None:
        def count() -> None:
            try:
                folds["result"] = count_folds(ls, surface.vertices, surface.faces)
            except BaseException as err:  # re-raised in the caller's thread
                folds["error"] = err

        counter = threading.Thread(target=count, name="count-folds")
        if ls.n_band <= CONCURRENT_FOLDS_MAX_BAND:
            with held_signals():  # a signal during start() would leave the thread unable to run
                counter.start()
        else:  # a large band: first, alone, so that its memory and the extraction's do not add up
            count()
            counter = None
    try:
        if extracted is None and extract:
            if not _crosses_zero(ls):
                raise DataError("the surface vanished on this grid (ψ never crosses 0: every voxel is outside)"
                                + (f": {_thin_advice(surface, ls.h, always=True)}" if surface.n_faces else ""))
            extracted = levelset_to_mesh(ls, fields=[])
        out = _transfer(surface, ls, extracted, fields, before, topology)
    finally:
        if counter is not None:
            counter.join()
    if "error" in folds:
        raise folds["error"]
    if "result" in folds:
        out["folds"] = f = folds["result"]
        if f.get("fold_voxels"):
            out["warnings"].append(
                f"{f['fold_voxels']} band voxels ({100 * f['fold_fraction']:.2f}%) see two sheets of the surface: "
                "smoothed with its mesh the band is cut between them (no leak); a level set smoothed without "
                f"its mesh can leak across (a voxel size ≤ {f.get('voxel_size_to_avoid', float('nan')):.3g} "
                "would avoid that)"
            )
    return out


def _transfer(surface: Surface, ls: LevelSet, extracted: Surface | None, fields, before: dict | None,
              topology) -> dict:
    h = ls.h
    out: dict = {"voxel_size": h}
    before = topology(surface.vertices, surface.faces) if before is None else before
    topo = {"before": {"components": before["components"], "euler_characteristic": before["euler_characteristic"]}}
    warnings = []
    # ψ from the band (a dense ψ already in memory directly): the same trilinear interpolation, at the
    # vertices of triangles (a vertex on none is not on the surface ψ = 0 stands for)
    on = np.zeros(surface.n_vertices, dtype=bool)
    on[surface.faces.ravel()] = True
    ijk = ls.world_to_index(surface.vertices[on])
    psi_at_input = trilinear(ls.psi, ijk) if ls.has_dense else trilinear_band(ls, ijk)
    geo = {"input_to_levelset": _stats(psi_at_input, h)}
    if extracted is not None:
        after = topology(extracted.vertices, extracted.faces)
        topo["after"] = {"components": after["components"], "euler_characteristic": after["euler_characteristic"]}
        if ls.closest_face is not None:
            geo["extracted_to_input"] = _stats(distance_to_input(ls, surface, extracted.vertices), h)
        if topo["after"] != topo["before"]:
            cause = _topology_cause(surface, h, before)
            warnings.append(
                f"topology changed: {before['components']} component(s), χ = {before['euler_characteristic']} before; "
                f"{after['components']}, χ = {after['euler_characteristic']} after ({cause})"
            )
    out["geometry"] = geo
    out["topology"] = topo
    data = {}
    for name in fields:
        if name not in ls.fields or name not in surface.fields:
            continue
        back = sample_band(ls, ls.fields[name], surface.vertices, "linear")
        ref = surface.fields[name].reshape(surface.n_vertices, -1)
        back = back.reshape(ref.shape)
        ok = np.all(np.isfinite(back), axis=1)
        diff = back[ok] - ref[ok]
        rms_ref = float(np.sqrt(np.mean(ref[ok] ** 2))) if ok.any() else 0.0
        rms = float(np.sqrt(np.mean(diff**2))) if ok.any() else float("nan")
        data[name] = {
            "rms": rms,
            "relative_rms": rms / rms_ref if rms_ref > 0 else None,
            "max": float(np.abs(diff).max()) if ok.any() else None,
            "vertices_outside_band": int((~ok).sum()),
        }
    out["data"] = data
    out["warnings"] = warnings
    return out


def _crosses_zero(ls: LevelSet) -> bool:
    """Whether ψ has a voxel inside (< 0, or −0.0) and one outside: a surface to extract."""
    psi = ls.psi_band
    inside = np.signbit(psi)
    return bool(inside.any() and not inside.all()) if len(psi) else False


def _thin_advice(surface: Surface, h: float, always: bool = False) -> str | None:
    """"the thinnest part is T thick (K voxels): a --voxel-size ≤ H (or auto-thin) would keep it", or
    None when it is THIN_VOXELS voxels thick or more (unless ``always``) or nothing has an inside."""
    faces = merge_duplicate_vertices(surface.vertices, surface.faces).faces
    th = part_thickness(surface.vertices, faces)
    thin = th.thinnest()
    if thin is None:
        return None
    k, t = thin
    if t >= THIN_VOXELS * h and not always:
        return None
    which = "the mesh" if len(th.thickness) == 1 else f"part {k + 1} of {len(th.thickness)}"
    return (f"the thinnest part ({which}) is {t:.4g} thick, {t / h:.2g} voxels: --voxel-size {t / THIN_VOXELS:.3g} "
            "(or auto-thin) would keep it")


def _topology_cause(surface: Surface, h: float, before: dict) -> str:
    """Why the extracted surface's topology may differ from the input's, for the warning."""
    causes = []
    if before.get("self_intersections"):
        causes.append("the mesh's parts intersect: the level set bounds their union, whose topology is not "
                      "the parts'")
    thin = _thin_advice(surface, h)
    if thin:
        causes.append(thin)
    return "; ".join(causes) if causes else "grid too coarse for this surface? two sheets closer than a voxel fuse"


def format_transfer(t: dict) -> str:
    """A few lines for stderr: what the passage cost."""
    lines = []
    g = t["geometry"]
    if "extracted_to_input" in g and g["extracted_to_input"]["max"] is not None:
        e = g["extracted_to_input"]
        lines.append(f"geometry: new vertices to input mesh max {e['max']:.3g} ({e['max_voxels']:.3f} voxels), "
                     f"RMS {e['rms']:.3g} ({e['rms_voxels']:.3f} voxels)")
    e = g["input_to_levelset"]
    if e["max"] is not None:
        lines.append(f"geometry: input vertices to ψ=0 max {e['max']:.3g} ({e['max_voxels']:.3f} voxels), "
                     f"RMS {e['rms']:.3g} ({e['rms_voxels']:.3f} voxels)")
    tp = t["topology"]
    b = tp["before"]
    a = tp.get("after")
    lines.append(f"topology: {b['components']} component(s), χ = {b['euler_characteristic']}"
                 + (f" -> {a['components']}, χ = {a['euler_characteristic']}" if a else ""))
    for name, d in t["data"].items():
        rel = d["relative_rms"]
        lines.append(f"data '{name}': round-trip relative RMS {100 * rel:.3g}%, max {d['max']:.3g}" if rel is not None
                     else f"data '{name}': round-trip RMS {d['rms']:.3g}")
    if "folds" in t and t["folds"].get("fold_voxels") is not None:
        f = t["folds"]
        lines.append(f"folds: {f['fold_voxels']} of {f['band_voxels']} band voxels see two sheets")
    return "\n".join("transfer " + ln for ln in lines)
