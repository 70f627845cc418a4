"""Smoothing a dense CIFTI-2 file: every surface structure on its surface, the volume structures in 3-D.

A dense CIFTI file (meshlevel.io.cifti) holds a whole brain as grayordinates: the vertices of each
cortical (or cerebellar) surface minus its medial wall, and the voxels of the subcortical structures.
As ``wb_command -cifti-smoothing`` does, each structure is smoothed on its own:

* a surface structure on its surface restricted to the structure's vertices (meshlevel.domain.restrict:
  the triangles whose three corners are in the structure, natural boundary at the medial wall's border,
  so nothing flows across it), by any flow and either backend (meshlevel.smooth.smooth_surface on the
  mesh, meshlevel.chain.smooth_surface_implicit on its level set); the maps are frames (columns), each
  its own conductance under a nonlinear flow unless the flow is coupled; structure vertices on no
  triangle of the structure keep their values;
* a volume structure by heat on the graph of its voxels: the 6-neighbour Laplacian with the grid's
  spacing (weight 1/h_d² along axis d), Neumann (no flux) at the structure's border, so no voxel of one
  structure reaches another; ``merged_volume`` joins all volume structures into one graph (Workbench's
  ``-merged-volume``). The heat time is the surface's (the same units: mm²) or that of ``volume_fwhm``
  (FWHM = 4√(ln2·t)), advanced by meshlevel.integrate (Chebyshev series, a maximum principle).

smooth_cifti(cifti, surfaces, options, *, progress) -> (values, report)
    The smoothed (maps, grayordinates) matrix in the file's dtype and a report naming each structure's
    route (backend, operator or scheme, vertex or voxel count).
CiftiSmoothing
    The options that travel together (flow, timing, volume FWHM, backend, operator, grid ...).
voxel_graph_laplacian(voxels, labels, shape, spacing) -> K
    The voxel graph's stiffness (#N by #N, symmetric, rows summing to zero).

Known bugs / limitations
    * The volume structures are smoothed by heat whatever the flow on the surfaces (a nonlinear flow on
      voxels is not offered): with a nonlinear flow, ``volume_fwhm`` is required (0 leaves them as read).
    * The discrete heat kernel of the voxel graph is not the sampled Gaussian Workbench uses: at kernels
      narrower than a voxel (FWHM 4 mm on a 2 mm grid) the two differ on voxel-scale noise.

See also: meshlevel.io.cifti, meshlevel_cli (``smooth in.dtseries.nii out.dtseries.nii --left-surface``).
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .chain import smooth_surface_implicit
from .domain import restrict
from .errors import DataError, ParameterError, UsageError
from .fields import merge_block_infos, smooth_by_kind
from .flows import Flow
from .geometry.surface import Surface
from .integrate import Problem, integrate
from .io.cifti import CiftiFile, CiftiStructure
from .options import GridSpec, TimeSpec, fwhm_to_time
from .result_check import Route, check_result
from .smooth import smooth_surface
from .vocabulary import DEFAULT_BAND

#: The surfaces smooth_cifti takes (its ``surfaces`` keys), by the CIFTI structure each one carries.
SURFACE_STRUCTURES = {"left": "CIFTI_STRUCTURE_CORTEX_LEFT", "right": "CIFTI_STRUCTURE_CORTEX_RIGHT",
                      "cerebellum": "CIFTI_STRUCTURE_CEREBELLUM"}
#: Maps (frames) smoothed at once when they are independent: the working set is a few float64 copies of
#: this many maps of one structure, not of the whole run (half smooth.CHANNEL_BLOCK: the mesh smoother
#: holds several copies of its field; benchmarks/README.md has what each size costs).
FRAME_BLOCK = 32
#: The backends of the surface structures.
CIFTI_BACKENDS = ("explicit", "implicit")


@dataclass(frozen=True)
class CiftiSmoothing:
    """How smooth_cifti smooths each structure (validated on construction).

    Attributes
    ----------
    flow : Flow of the surface structures
    timing : TimeSpec of the surface structures (and of the volume's heat when ``volume_fwhm`` is None
        and the flow is heat)
    volume_fwhm : float ≥ 0 in mm or None: the volume structures' heat as a Gaussian FWHM (0: left as read)
    merged_volume : smooth the volume structures as one (across their borders)
    backend : one of CIFTI_BACKENDS ("explicit": on the mesh; "implicit": on its level set)
    operator, mass : the mesh operator and mass (explicit backend; meshlevel.vocabulary)
    grid : GridSpec of the level sets (implicit backend; None: its defaults)
    scheme : the level set's scheme (implicit backend; meshlevel.vocabulary.SCHEMES)
    """

    flow: Flow
    timing: TimeSpec
    volume_fwhm: float | None = None
    merged_volume: bool = False
    backend: str = "explicit"
    operator: str = "cotan"
    mass: str = "voronoi"
    grid: GridSpec | None = field(default=None)
    scheme: str = "closest-point"

    def __post_init__(self) -> None:
        if self.backend not in CIFTI_BACKENDS:
            raise ParameterError("backend", f"must be one of {', '.join(CIFTI_BACKENDS)}, got {self.backend!r}")
        if self.volume_fwhm is not None:
            fwhm_to_time(self.volume_fwhm)  # finite and ≥ 0, or ParameterError("fwhm")
        if self.timing.until_std is not None:
            raise ParameterError("until_std", "a CIFTI file's structures are smoothed to one time, not to a "
                                              "standard deviation")

    def volume_timing(self) -> TimeSpec | None:
        """The volume structures' TimeSpec (None: leave them as read)."""
        if self.volume_fwhm is not None:
            return None if self.volume_fwhm == 0 else TimeSpec(fwhm=self.volume_fwhm)
        if not self.flow.linear:
            raise ParameterError("volume_fwhm", f"the volume structures are smoothed by heat, and the "
                                 f"{self.flow.name} flow's time is no heat time: give {{volume_fwhm}} "
                                 "(0 leaves them as read)")
        return self.timing


def smooth_cifti(cifti: CiftiFile, surfaces: Mapping[str, Surface], options: CiftiSmoothing, *,
                 out: np.ndarray | None = None,
                 progress: Callable[[float], None] | None = None) -> tuple[np.ndarray, dict]:
    """Smooth every structure of a dense CIFTI file (see the module docstring).

    Parameters
    ----------
    cifti : CiftiFile (meshlevel.io.cifti.read_cifti), a series or scalar file
    surfaces : the meshes of the surface structures, by SURFACE_STRUCTURES key ("left", "right",
        "cerebellum"); each with as many vertices as its structure's surface
    options : CiftiSmoothing
    out : (maps, grayordinates) float array to write the result into, or None (a new one). It may be
        ``cifti.values`` itself: each structure's columns are read, a block of frames at a time, before
        they are written, so the file is smoothed in place (the command does: one copy of a long run)
    progress : called with the fraction of grayordinates done

    Returns
    -------
    values : (maps, grayordinates) array in the file's dtype (float32 stays float32)
    report : dict; "structures" lists each structure's route: model, backend and operator (surfaces) or
        the voxel graph (volume), vertex or voxel counts, the integrator's report, the result check

    Raises
    ------
    DataError
        A label file (.dlabel.nii), NaN or inf values, a surface whose vertex count is not its
        structure's, a result that fails its check.
    UsageError
        A surface structure without its surface, or a surface for a structure the file does not have.
    ParameterError
        A nonlinear flow with volume structures and no ``volume_fwhm``; ``volume_fwhm`` or
        ``merged_volume`` for a file without volume structures.
    """
    t0 = _time.perf_counter()
    if cifti.kind == "label":
        raise DataError(f"{cifti.path} holds label maps (.dlabel.nii: the integer keys of label tables): "
                        "smoothing would mix keys into values that name no label")
    by_name = {v: k for k, v in SURFACE_STRUCTURES.items()}
    present = {s.name for s in cifti.structures if s.surface}
    for key in surfaces:
        if key not in SURFACE_STRUCTURES:
            raise UsageError(f"unknown surface {key!r}: one of {', '.join(SURFACE_STRUCTURES)}")
        if SURFACE_STRUCTURES[key] not in present:
            raise UsageError(f"a {key} surface was given, but {cifti.path} has no surface structure "
                             f"{SURFACE_STRUCTURES[key].removeprefix('CIFTI_STRUCTURE_')}")
    for s in cifti.structures:
        if not s.surface:
            continue
        key = by_name.get(s.name)
        if key is None:
            raise DataError(f"{cifti.path}: surface structure {s.short_name} is none of "
                            f"{', '.join(v.removeprefix('CIFTI_STRUCTURE_') for v in SURFACE_STRUCTURES.values())}")
        if key not in surfaces:
            raise UsageError(f"{cifti.path} has the surface structure {s.short_name} ({s.size} of "
                             f"{s.n_surface_vertices} vertices): give its {key} surface")
        n = surfaces[key].n_vertices
        if n != s.n_surface_vertices:
            source = surfaces[key].source or f"the {key} surface"
            raise DataError(f"{source} has {n} vertices, but {s.short_name} of {cifti.path} is on a surface of "
                            f"{s.n_surface_vertices} vertices")
    volume = [s for s in cifti.structures if not s.surface]
    volume_timing = options.volume_timing() if volume else None
    if not volume and (options.volume_fwhm is not None or options.merged_volume):
        raise ParameterError("volume_fwhm" if options.volume_fwhm is not None else "merged_volume",
                             f"applies to volume structures, and {cifti.path} has none")
    bad = np.zeros(cifti.values.shape[1], dtype=bool)
    for rows in frame_blocks(cifti.n_maps, True):  # a block of maps at a time: no whole-run temporary
        bad |= ~np.all(np.isfinite(cifti.values[rows]), axis=0)
    if bad.any():
        raise DataError(f"{cifti.path} has NaN or inf values at {int(bad.sum())} of {bad.size} grayordinates")

    if out is None:
        out = cifti.values.copy() if cifti.values.dtype.kind == "f" else cifti.values.astype(np.float32)
    elif out.shape != cifti.values.shape or out.dtype.kind != "f":
        raise ParameterError("out", f"must be a float array of shape {cifti.values.shape}, got {out.dtype} "
                                    f"{out.shape}")
    elif out is not cifti.values:
        out[...] = cifti.values
    total = max(1, sum(s.size for s in cifti.structures))
    done = 0
    routes: list[dict] = []
    warnings: list[str] = []
    for s in cifti.structures:
        if s.surface:
            rep = smooth_surface_structure(cifti, s, surfaces[by_name[s.name]], options, out)
            warnings += [f"{s.short_name}: {w}" for w in rep.pop("warnings", [])]
            routes.append(rep)
            done += s.size
            if progress is not None:
                progress(done / total)
    if volume:
        groups = [volume] if options.merged_volume else [[s] for s in volume]
        for group in groups:
            routes.append(smooth_volume_structures(cifti, group, volume_timing, out))
            done += sum(s.size for s in group)
            if progress is not None:
                progress(done / total)
    report = {
        "file": cifti.describe(),
        "flow": options.flow.describe(),
        "backend": options.backend,
        "time_requested": options.timing.requested_time,
        "fwhm_requested": options.timing.fwhm,
        "volume_fwhm": None if volume_timing is None else volume_timing.fwhm,
        "merged_volume": bool(options.merged_volume),
        "structures": routes,
        "warnings": warnings,
        "timings": {"total": _time.perf_counter() - t0},
    }
    return out, report


def frame_blocks(n_maps: int, independent: bool) -> list[slice]:
    """The blocks of FRAME_BLOCK maps a structure is smoothed in (all maps at once when they are coupled)."""
    step = FRAME_BLOCK if independent else max(n_maps, 1)
    return [slice(a, min(a + step, n_maps)) for a in range(0, n_maps, step)]


def smooth_surface_structure(cifti: CiftiFile, s: CiftiStructure, surface: Surface, options: CiftiSmoothing,
                             out: np.ndarray) -> dict:
    """Smooth one surface structure on ``surface`` restricted to its vertices, FRAME_BLOCK maps at a time
    when the maps are independent (heat, or a nonlinear flow not coupled); writes its columns of ``out``
    (maps, grayordinates) in place and returns its route for the report."""

    inside = np.zeros(surface.n_vertices, dtype=bool)
    inside[s.vertices] = True
    sub, domain = restrict(Surface(surface.vertices, surface.faces, source=surface.source), inside)
    column_of = np.empty(surface.n_vertices, dtype=np.int64)
    column_of[s.vertices] = np.arange(s.size)
    cols = s.columns.start + column_of[domain.kept]     # the grayordinate of each sub-surface vertex
    independent = options.flow.linear or options.flow.coupled is not True
    reports = []
    for rows in frame_blocks(cifti.n_maps, independent):
        block = cifti.values[rows, cols]                 # (b, #D): read before ``out`` (maybe the same) is written
        sub.fields.clear()
        sub.add_field("data", block.T, kind="frames" if block.shape[0] > 1 else None)
        if options.backend == "explicit":

            res, rep = smooth_surface(sub, ["data"], options.flow, options.timing, operator=options.operator,
                                      mass=options.mass)
        else:

            grid = (options.grid or GridSpec()).with_band(DEFAULT_BAND)
            res, rep = smooth_surface_implicit(sub, ["data"], options.flow, options.timing, grid,
                                               scheme=options.scheme)
        out[rows, cols] = res.fields["data"].reshape(sub.n_vertices, -1).T
        reports.append(rep)
    rep = reports[0]
    if options.backend == "explicit":
        how = {"operator": rep["operator"], "mass": rep["mass"]}
        route = f"surface, explicit backend, operator {rep['operator']}"
    else:
        how = {"scheme": options.scheme, "transfer": rep.get("transfer")}
        route = f"surface, implicit backend, scheme {options.scheme}"
    d = domain.describe()
    warnings = list(dict.fromkeys(w for r in reports for w in r.get("warnings", [])))
    return {"structure": s.short_name, "model": "surface", "backend": options.backend, **how, "route": route,
            "vertices": s.size, "surface_vertices": s.n_surface_vertices,
            "smoothed_vertices": d["smoothed_vertices"], "isolated": d["isolated"], "triangles": int(sub.n_faces),
            "frame_blocks": len(reports), "field": rep.get("fields", {}).get("data"),
            "seconds": float(sum(r.get("timings", {}).get("total", 0.0) for r in reports)), "warnings": warnings}


def voxel_graph_laplacian(voxels: np.ndarray, labels: np.ndarray, shape: tuple[int, int, int],
                          spacing: np.ndarray):
    """The stiffness K of heat on a set of voxels: Σ over face-neighbour pairs of one label of
    (u_i − u_j)² / h_d², h_d the spacing along the pair's axis.

    Parameters
    ----------
    voxels : (#N, 3) int, voxel indices i, j, k on a grid of ``shape``, none twice
    labels : (#N,) int, voxels of different labels are not neighbours (structure borders)
    shape : the grid's shape
    spacing : (3,) float, the grid's spacing along its axes (mm)

    Returns
    -------
    scipy.sparse.csr_matrix (#N by #N), symmetric positive semidefinite, rows summing to zero: −K is the
    6-neighbour Laplacian with the no-flux (Neumann) condition at the voxels' border.
    """
    import scipy.sparse as sp

    voxels = np.asarray(voxels, dtype=np.int64)
    n = voxels.shape[0]
    linear = np.ravel_multi_index(voxels.T, shape)
    order = np.argsort(linear)
    ordered = linear[order]
    strides = (shape[1] * shape[2], shape[2], 1)
    rows, cols, weights = [], [], []
    for d in range(3):  # the three axes: each voxel's neighbour at +1 along the axis, found by binary search
        target = linear + strides[d]
        pos = np.minimum(np.searchsorted(ordered, target), max(n - 1, 0))
        hit = (voxels[:, d] + 1 < shape[d]) & (ordered[pos] == target) if n else np.zeros(0, bool)
        i = np.flatnonzero(hit)
        j = order[pos[hit]]
        keep = labels[i] == labels[j]
        rows.append(i[keep])
        cols.append(j[keep])
        weights.append(np.full(int(keep.sum()), 1.0 / float(spacing[d]) ** 2))
    r, c, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(weights)
    W = sp.coo_matrix((w, (r, c)), shape=(n, n)).tocsr()
    W = W + W.T
    return (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()


def smooth_volume_structures(cifti: CiftiFile, group: list[CiftiStructure], timing: TimeSpec | None,
                             out: np.ndarray) -> dict:
    """Heat on the voxel graph of ``group`` (one structure, or all when merged), to ``timing``; writes
    their columns of ``out`` in place and returns the route for the report."""

    names = [s.short_name for s in group]
    voxels = np.concatenate([s.voxels for s in group])
    labels = np.zeros(voxels.shape[0], dtype=np.int64)  # one graph: the structure's, or all of them merged
    spacing = cifti.voxel_size
    K = voxel_graph_laplacian(voxels, labels, cifti.volume_shape, spacing)
    n_edges = int((K.nnz - voxels.shape[0]) // 2) if K.nnz else 0
    route = {"structure": "+".join(names), "model": "volume", "voxels": int(voxels.shape[0]),
             "neighbour_pairs": n_edges, "voxel_size": spacing.tolist(),
             "operator": "voxel-graph (6-neighbour Laplacian, Neumann at the structure border)"}
    if timing is None or n_edges == 0:
        why = "volume FWHM 0" if timing is None else "no neighbouring voxels"
        route["route"] = f"volume, left as read ({why})"
        return route
    columns = np.concatenate([np.arange(s.columns.start, s.columns.stop) for s in group])
    volume = float(np.prod(spacing))
    problem = Problem(linear=-K, symmetric=True, mass=np.full(voxels.shape[0], volume))
    checks: list[dict] = []

    def run(data: np.ndarray, fl: Flow, renorm: bool) -> tuple[np.ndarray, dict]:
        R, info = integrate(problem, data, timing)
        checks.append(check_result(data, R, info, Route("volume", "voxel-graph", info["integrator"]),
                                   name="+".join(names), nodes="voxels"))
        return R, info

    infos = []
    for rows in frame_blocks(cifti.n_maps, True):
        U = np.asarray(cifti.values[rows, columns], dtype=np.float64).T   # (#N, b), read before it is written
        R, info = smooth_by_kind(U, "frames", Flow("heat"), "coupled", run)
        out[rows, columns] = R.T
        infos.append(info)
    info = merge_block_infos(infos) if len(infos) > 1 else infos[0]
    route.update(route=f"volume, heat on the voxel graph ({'merged' if len(group) > 1 else 'within the structure'})",
                 time=timing.total_time,
                 sigma_mm=math.sqrt(2.0 * timing.total_time) if timing.total_time else None,
                 integrator=info, result_check=checks[0] if len(checks) == 1 else checks)
    return route
