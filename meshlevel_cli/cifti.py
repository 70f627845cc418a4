"""CIFTI-2 dense files on the command line: ``smooth``'s CIFTI options and path, ``info``'s listing.

cifti_options
    The decorator of ``smooth``'s CIFTI flags (--left-surface, --right-surface, --cerebellum-surface,
    --volume-fwhm, --merged-volume); the command's function does not receive them (they are read from
    the context by smooth_cifti_input).
smooth_cifti_input(ctx) -> bool
    For a CIFTI INPUT: smooth it (meshlevel.cifti_smooth.smooth_cifti), write OUTPUT, True. For any other
    INPUT: refuse the CIFTI flags, False.
info_cifti(path, as_json)
    ``meshlevel info`` of a CIFTI file: its structures, vertex and voxel counts, maps and units.
"""

from __future__ import annotations

import functools
import json
import time

import click

from meshlevel.cifti_smooth import CiftiSmoothing, smooth_cifti
from meshlevel.errors import UsageError
from meshlevel.io import read_surface
from meshlevel.io.cifti import cifti_kind, is_cifti_name, read_cifti, write_cifti
from meshlevel.report import clean, versions, write_report

from .flags import GRID_FLAGS, build_flow, build_grid, build_timing
from .loading import command_plan
from .results import absolute, input_records
from .spelling import given, refuse_unused, spelling
from .talk import Talk

#: The CIFTI flags' parameter names (and the surface key of each surface flag).
SURFACE_FLAGS = {"left_surface": "left", "right_surface": "right", "cerebellum_surface": "cerebellum"}
CIFTI_FLAGS = (*SURFACE_FLAGS, "volume_fwhm", "merged_volume")
#: smooth's flags that a CIFTI INPUT does not read (its data, structures and medial walls are in the file).
NOT_FOR_CIFTI = ("fields", "field_files", "surface_path", "roi", "missing", "outside", "angles", "units",
                 "snapshot_every", "snapshot_dir", "region", "until_std", "allow_nonmanifold", "color_mode")


def cifti_options(f):
    """Add the CIFTI flags to a command; they reach the context's params, not ``f``'s arguments."""
    @functools.wraps(f)
    def without_cifti_flags(*args, **kwargs):
        for name in CIFTI_FLAGS:
            kwargs.pop(name, None)
        return f(*args, **kwargs)

    options = [
        click.option("--left-surface", "left_surface", type=click.Path(), default=None, metavar="SURF",
                     help="CIFTI INPUT: the left hemisphere's surface (e.g. L.midthickness.surf.gii), on which "
                          "CORTEX_LEFT is smoothed (its vertices only: the medial wall is outside)."),
        click.option("--right-surface", "right_surface", type=click.Path(), default=None, metavar="SURF",
                     help="CIFTI INPUT: the right hemisphere's surface (CORTEX_RIGHT)."),
        click.option("--cerebellum-surface", "cerebellum_surface", type=click.Path(), default=None, metavar="SURF",
                     help="CIFTI INPUT: the cerebellum's surface, where the file has a CEREBELLUM surface structure."),
        click.option("--volume-fwhm", "volume_fwhm", type=float, default=None, metavar="MM",
                     help="CIFTI INPUT: the subcortical structures' heat as a Gaussian FWHM in mm (default: the "
                          "surface's time under heat; required with a nonlinear flow; 0 leaves them)."),
        click.option("--merged-volume", "merged_volume", is_flag=True,
                     help="CIFTI INPUT: smooth the subcortical structures together, across their borders "
                          "(default: each within itself)."),
    ]
    for option in reversed(options):
        without_cifti_flags = option(without_cifti_flags)
    return without_cifti_flags


def smooth_cifti_input(ctx: click.Context) -> bool:
    """``meshlevel smooth`` of a CIFTI INPUT (True, OUTPUT written), or the refusal of the CIFTI flags
    with any other INPUT (False)."""

    p = ctx.params
    if not is_cifti_name(p["input"]):
        refuse_unused(ctx, CIFTI_FLAGS, "an INPUT that is not CIFTI (they name a CIFTI file's surfaces and volume)")
        return False
    _smooth(ctx)
    return True


def _backend(ctx: click.Context) -> str:
    """The surface structures' backend: explicit unless asked for (or a level-set flag selects) implicit."""

    p = ctx.params
    grid_given = [n for n in (*GRID_FLAGS, "scheme") if given(ctx, n)]
    backend = p["backend"]
    if backend == "both":
        raise UsageError("--backend both does not apply to a CIFTI INPUT (one result a structure): give explicit "
                         "or implicit")
    if backend == "auto":
        backend = "implicit" if grid_given else "explicit"
    if backend == "explicit" and grid_given:
        raise UsageError(f"{spelling(ctx, grid_given[0])} does not apply to --backend explicit (it sets up the "
                         "level set)")
    if backend == "implicit":
        refuse_unused(ctx, ["operator", "mass", "clamp"], "the implicit backend (the level set is smoothed)")
    return backend


def _smooth(ctx: click.Context) -> None:
    p = ctx.params
    talk = Talk(p["quiet"])
    t0 = time.perf_counter()
    source, output, report_path = p["input"], p["output"], p["report_path"]
    refuse_unused(ctx, NOT_FOR_CIFTI, "a CIFTI INPUT (its maps, structures and medial walls are in the file)")
    if cifti_kind(output) != cifti_kind(source) or cifti_kind(source) is None:
        raise UsageError(f"{output}: a CIFTI INPUT ({source}) is written as CIFTI of the same kind "
                         "(.dtseries.nii, .dscalar.nii)")
    surfaces = {SURFACE_FLAGS[n]: p[n] for n in SURFACE_FLAGS if p[n] is not None}
    plan = command_plan([source], (), {f"--{n.replace('_', '-')}": p[n] for n in SURFACE_FLAGS},
                        {"OUTPUT": output, "--report": report_path})
    fl = build_flow(ctx, p["flow"], p["beta"], p["epsilon"], p["kappa"], p["pm_kind"], p["coupled"])
    timing = build_timing(ctx, p["time_"], p["fwhm"], p["steps"], p["dt"], None, None, p["integrator"], p["order"],
                          p["clamp"])
    grid = build_grid(p["voxel_size"], p["resolution"], p["band"], p["engine"], p["sign"], p["max_memory"])
    options = CiftiSmoothing(fl, timing, p["volume_fwhm"], p["merged_volume"], _backend(ctx), p["operator"],
                             p["mass"], grid, p["scheme"] or "closest-point")
    with plan.commit_on_success():
        t_read = time.perf_counter()
        cifti = read_cifti(source)
        meshes = {key: read_surface(path) for key, path in surfaces.items()}
        t_read = time.perf_counter() - t_read
        # in place: a long run is held once (its structures are read before they are written)
        values, rep = smooth_cifti(cifti, meshes, options, out=cifti.values, progress=talk.progress("smoothing"))
        talk.warn_all(rep["warnings"])
        for s in rep["structures"]:
            count = f"{s['vertices']} vertices" if s["model"] == "surface" else f"{s['voxels']} voxels"
            talk.say(f"{s['structure']}: {count}, {s['route']}")
        t_write = time.perf_counter()
        write_cifti(values, plan.temp(output), cifti)
        rep["timings"].update(read=t_read, write=time.perf_counter() - t_write)
        if report_path:
            inputs = [source, *surfaces.values()]
            rep.update(command="smooth", inputs=input_records(inputs), output=absolute(output), versions=versions())
            rep["timings"]["wall"] = time.perf_counter() - t0
            write_report(rep, plan.temp(report_path))
    talk.say(f"wrote {output} ({time.perf_counter() - t0:.2f} s)")


def info_cifti(path: str, as_json: bool) -> None:
    """``meshlevel info`` of a dense CIFTI file: kind, maps (a series' step and unit), structures."""

    d = read_cifti(path).describe()
    if as_json:
        click.echo(json.dumps(clean({"file": path, "cifti": d}), indent=2))
        return
    click.echo(f"file: {path}")
    maps = (f"{d['maps']} frames, step {d['step']:g} {d['unit'].lower()}, start {d['start']:g}"
            if d["kind"] == "series" else f"{d['maps']} {d['kind']} map(s)")
    click.echo(f"CIFTI-2 dense {d['kind']}: {maps}, {d['grayordinates']} grayordinates, {d['dtype']}")
    for s in d["structures"]:
        count = (f"{s['count']} of {s['surface_vertices']} surface vertices" if s["model"] == "surface"
                 else f"{s['count']} voxels")
        click.echo(f"  {s['name']}: {s['model']}, {count}")
    if "volume" in d:
        v = d["volume"]
        size = ", ".join(f"{x:g}" for x in v["voxel_size"])
        click.echo(f"volume: grid {'×'.join(map(str, v['shape']))}, voxel {size} mm")
