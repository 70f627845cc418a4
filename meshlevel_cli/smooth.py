"""meshlevel smooth: a mesh's fields (on the mesh, on its level set, or both), a level set's band
fields, or volume data along a surface."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from dataclasses import fields as dataclass_fields

import click

from meshlevel.api import MeshSmoothing, smooth_fields
from meshlevel.convert.transfer import format_transfer
from meshlevel.domain import MISSING_CHOICES, OUTSIDE_CHOICES, DomainSpec
from meshlevel.errors import UsageError
from meshlevel.io import is_data_path, is_volume_path, read_surface, stored_precision
from meshlevel.io.levelset import levelset_files, read_levelset, write_levelset
from meshlevel.report import versions, write_report
from meshlevel.route import RouteRequest
from meshlevel.smooth_levelset import smooth_levelset
from meshlevel.snapshots import declare_frames, frame_paths
from meshlevel.vocabulary import ANGLE_UNITS, DEFAULT_VOLUME_BAND
from meshlevel.volume_smooth import smooth_nifti_along_surface

from .cifti import cifti_options, smooth_cifti_input
from .flags import (
    GRID_FLAGS,
    backend_option,
    build_flow,
    build_grid,
    build_timing,
    field_options,
    flow_options,
    grid_options,
    mesh_operator_options,
    quiet_option,
    report_option,
    scheme_option,
    time_options,
)
from .loading import command_plan, field_file_paths, load_surface, read_region, read_roi
from .results import absolute, check_field_output, input_records, say_fields, write_result
from .spelling import given, refuse_unused, spelling
from .talk import Talk

#: Flags read only on the mesh (explicit backend), and only by the mesh paths.
EXPLICIT_ONLY = ("until_std", "region", "operator", "mass", "allow_nonmanifold", "snapshot_every", "snapshot_dir")
MESH_ONLY = ("backend", "operator", "mass", "allow_nonmanifold", "until_std", "region", "angles", "units",
             "snapshot_every", "snapshot_dir", "roi", "missing")


@dataclass(frozen=True)
class Flags:
    """The smooth command's flags the mesh and volume paths read, taken from click once."""

    input: str
    output: str
    fields: tuple[str, ...]
    field_files: tuple[str, ...]
    backend: str
    operator: str
    mass: str
    color_mode: str
    scheme: str | None
    allow_nonmanifold: bool
    surface_path: str | None
    roi: str | None
    missing: str | None
    outside: str
    region: str | None
    angles: tuple[str, ...]
    units: str
    snapshot_every: int | None
    snapshot_dir: str | None

    @classmethod
    def of(cls, ctx: click.Context) -> Flags:
        return cls(**{f.name: ctx.params[f.name] for f in dataclass_fields(cls)})


@click.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path())
@click.argument("output", type=click.Path())
@field_options("smooth")
@flow_options
@time_options
@scheme_option
@mesh_operator_options
@backend_option
@grid_options("5 on surfaces, 3 for volume data")
@click.option("--surface", "surface_path", type=click.Path(), default=None,
              help="Volume data (NIfTI INPUT): smooth its voxels along this surface's level sets (e.g. lh.white).")
@click.option("--roi", type=click.Path(), default=None, metavar="FILE",
              help="Smooth inside this region only (a cortex mask): a FreeSurfer .label, a 0/1 or nonzero map in "
                   "any field format, or vertex indices. The flow runs on the triangles whose corners are all "
                   "inside (nothing flows across the border); vertices outside as --outside says.")
@click.option("--missing", type=click.Choice(MISSING_CHOICES), default=None,
              help="Values that mean no data: nan (NaN in any frame) or zero (zero in every frame). Those "
                   "vertices leave the domain like an --roi's outside and come back as they were.")
@click.option("--outside", type=click.Choice(OUTSIDE_CHOICES), default="keep", show_default=True,
              help="With --surface: voxels outside the band; with --roi or --missing: vertices outside the "
                   "domain (keep their input values, or become zero or NaN).")
@click.option("--allow-nonmanifold", is_flag=True, help="Smooth meshes with non-manifold edges instead of refusing.")
@click.option("--angle", "angles", multiple=True, metavar="NAME",
              help="This field is an angle (e.g. a polar-angle map): smoothed as the unit vector (cos, sin), "
                   "one metric for both under Beltrami, and written back as an angle (repeatable).")
@click.option("--units", type=click.Choice(ANGLE_UNITS), default="radians", show_default=True,
              help="Units of the --angle fields.")
@click.option("--snapshot-every", type=int, default=None, metavar="K",
              help="Write the evolution every K steps as numbered frames into --snapshot-dir (fixed steps: "
                   "--steps with --dt, or a time with one of them; explicit backend).")
@click.option("--snapshot-dir", type=click.Path(), default=None, metavar="DIR",
              help="Existing folder of the frames frame_0000.EXT … (EXT: OUTPUT's); `meshlevel render` turns them "
                   "into a GIF.")
@cifti_options
@report_option
@quiet_option
@click.pass_context
def smooth(ctx, input, output, fields, field_files, flow, beta, epsilon, kappa, pm_kind, coupled, color_mode,
           time_, fwhm, steps, dt, until_std, region, integrator, order, clamp, scheme, operator, mass, backend,
           voxel_size, resolution, band, engine, sign, max_memory, surface_path, roi, missing, outside,
           allow_nonmanifold,
           angles, units, snapshot_every, snapshot_dir, report_path, quiet):
    """Smooth fields of INPUT and write OUTPUT.

    \b
    INPUT is
      a mesh: its per-vertex fields (or --field-file side-cars) are smoothed on the mesh
        (--backend explicit), on its level set (implicit: converted, smoothed, sampled back onto
        the mesh's own vertices, transfer error reported), or both;
      a level set (.npz, .nii, .nii.gz written by `meshlevel convert`): its band fields;
      volume data (NIfTI, 3-D or 4-D) with --surface: smoothed along the surface's level sets on
        the data's own grid, voxels outside the band untouched (--outside);
      a dense CIFTI-2 file (.dtseries.nii, .dscalar.nii) with --left-surface/--right-surface:
        each surface structure on its surface (its vertices only), the subcortical structures in 3-D.

    OUTPUT is a mesh file that carries fields (.ply, .vtk) holding the smoothed fields under their
    names or, by its extension, a data file (.npy .txt .csv .func.gii .shape.gii .mgh, curv) holding
    the one field; for volume inputs a volume of the same kind. A geometry-only OUTPUT (.obj .off
    .stl .surf.gii, FreeSurfer) is refused: the fields would be lost.

    Every flag given is used or refused: --beta alone selects the Beltrami flow, --voxel-size alone
    the level-set (implicit) backend, and a flag the chosen path does not read is a usage error.

    \b
    Examples:
      meshlevel smooth lh.pial lh.sulc.smooth.mgh --field-file lh.sulc --fwhm 10
      meshlevel smooth scan.ply out.ply --field rgb --beta 10 --time 0.5
      meshlevel smooth cortex.ply out.ply --field u --backend implicit --flow tv --time 4
      meshlevel smooth bold.nii.gz bold_s.nii.gz --surface lh.white --fwhm 6
      meshlevel smooth bold.dtseries.nii s.dtseries.nii --left-surface L.surf.gii --right-surface R.surf.gii --fwhm 4
    """
    if smooth_cifti_input(ctx):  # a CIFTI INPUT: smoothed and written (cifti.py); the CIFTI flags refused otherwise
        return

    talk = Talk(quiet)
    t0 = time.perf_counter()
    plan = command_plan([input], field_files, {"--region": region, "--surface": surface_path, "--roi": roi},
                        {"OUTPUT": output, "--report": report_path})
    fl = build_flow(ctx, flow, beta, epsilon, kappa, pm_kind, coupled)
    timing = build_timing(ctx, time_, fwhm, steps, dt, until_std, region, integrator, order, clamp)
    grid = build_grid(voxel_size, resolution, band, engine, sign, max_memory)
    if surface_path is None and roi is None and missing is None:
        refuse_unused(ctx, ["outside"], "smoothing without --surface, --roi or --missing")
    if not angles:
        refuse_unused(ctx, ["units"], "smoothing without --angle (it gives the angles' units)")
    if (snapshot_every is None) != (snapshot_dir is None):
        raise UsageError("--snapshot-every and --snapshot-dir go together")
    flags = Flags.of(ctx)
    with plan.commit_on_success():
        if surface_path or is_volume_path(input):
            rep = _smooth_volume(ctx, flags, plan, fl, timing, grid, talk)
        else:
            rep = _smooth_mesh(ctx, flags, plan, fl, timing, grid, talk)
        if report_path:
            inputs = [input, *field_file_paths(field_files)] + [p for p in (region, surface_path, roi) if p]
            rep.update(command="smooth", inputs=input_records(inputs), output=absolute(output), versions=versions())
            rep.setdefault("timings", {})["wall"] = time.perf_counter() - t0
            write_report(rep, plan.temp(report_path))
    talk.say(f"wrote {output} ({time.perf_counter() - t0:.2f} s)")


def _smooth_mesh(ctx, flags: Flags, plan, fl, timing, grid, talk) -> dict:
    """A mesh's fields along their route (meshlevel.api.smooth_fields); the result's temporary is
    written, not committed. ``ctx``: which flags were given (refuse_unused), never their values."""
    p = flags
    input, output, fields, field_files = p.input, p.output, p.fields, p.field_files
    backend = p.backend
    grid_given = [n for n in (*GRID_FLAGS, "scheme") if given(ctx, n)]
    if backend == "explicit":
        refuse_unused(ctx, [*GRID_FLAGS, "scheme"], "--backend explicit (they set up the level set)")
    elif backend == "implicit":
        refuse_unused(ctx, EXPLICIT_ONLY, "--backend implicit (the level set is smoothed, not the mesh)")
    implicit_by = spelling(ctx, grid_given[0]) if grid_given else None
    if backend == "auto" and implicit_by:
        refuse_unused(ctx, EXPLICIT_ONLY, f"the level-set (implicit) backend that {implicit_by} selects")
    # --allow-nonmanifold widens auto's choice instead of sending it to the mesh
    explicit_given = [n for n in EXPLICIT_ONLY if given(ctx, n) and n != "allow_nonmanifold"]
    # --mass and --clamp, which the cotangent operator's discretization reads, ask for that operator
    pinned = any(given(ctx, n) for n in ("operator", "mass", "clamp"))
    route = RouteRequest(backend, p.operator if pinned else None, p.allow_nonmanifold, implicit_by,
                         spelling(ctx, explicit_given[0]) if explicit_given else None)
    t0 = time.perf_counter()
    surface, added = load_surface(input, field_files)
    t_read = time.perf_counter() - t0
    names = list(fields) if fields else (added or list(surface.fields))
    check_field_output(output, names)
    timing = replace(timing, precision=stored_precision(output))  # the heat series to what the output keeps
    if p.color_mode != "coupled" and given(ctx, "color_mode") and not any(surface.kind(n) == "rgb" for n in names
                                                                           if n in surface.fields):
        raise UsageError("--color-mode applies to colour (rgb) fields, and none is smoothed")
    domain = None
    if p.roi is not None or p.missing is not None:
        domain = DomainSpec(read_roi(p.roi, surface.n_vertices) if p.roi is not None else None, p.missing,
                            p.outside)
    if timing.region is not None:
        timing = replace(timing, region=read_region(p.region, surface.n_vertices))
    smoothing = MeshSmoothing(route, grid, p.scheme or "closest-point", p.mass, p.color_mode,
                              tuple(p.angles), p.units, domain, p.snapshot_every)
    on_frame = _snapshots(p, names, timing, plan) if p.snapshot_every is not None else None
    n_vertices = surface.n_vertices
    out, rep = smooth_fields(surface, names, fl, timing, smoothing, on_frame=on_frame, progress_of=talk.progress,
                             give_input=True)  # the input read here is ours
    del surface
    sides = [rep["explicit"], rep["implicit"]] if rep["backend"] == "both" else [rep]
    for side in sides:
        talk.warn_all(side["warnings"])
        say_fields(talk, side, fl.name)
        if "transfer" in side:
            talk.always(format_transfer(side["transfer"]))  # always: what the passage cost
    for n, d in rep.get("difference", {}).items():
        floor = rep["implicit"]["transfer"]["data"].get(n, {}).get("relative_rms")
        tail = f", max {d['max_abs']:.3g}, r {d['pearson_r']:.6f} (round-trip floor {100 * floor:.3g}%)" \
            if floor is not None else ""
        talk.always(f"{n}: implicit vs explicit relative RMS {100 * d['relative_rmse']:.3g}%{tail}")
    side_note = rep.get("operator_reason")
    talk.say(f"backend: {rep['backend']} ({rep['backend_reason']})"
             + (f"; explicit side: {rep['operator']} ({side_note})" if side_note else ""))
    if "domain" in rep:
        d = rep["domain"]
        rep["domain"]["roi"] = p.roi
        talk.say(f"domain: {d['smoothed_vertices']} of {n_vertices} vertices smoothed ({d['outside']} "
                 "outside" + (f", {d['isolated']} isolated kept" if d["isolated"] else "") + ")")
    t1 = time.perf_counter()
    write_result(out, names, output, plan.temp(output))
    rep.setdefault("timings", {}).update(read=t_read, write=time.perf_counter() - t1)
    return rep


def _snapshots(flags: Flags, names, timing, plan):
    """The frames frame_0000.EXT … of --snapshot-dir (EXT: OUTPUT's), each declared in the plan
    (checked against the inputs) and committed with OUTPUT; returns the callback writing them."""
    folder, every, output = flags.snapshot_dir, flags.snapshot_every, flags.output
    if not os.path.isdir(folder):
        raise UsageError(f"--snapshot-dir '{folder}' is not an existing folder")
    if every < 1:
        raise UsageError(f"--snapshot-every must be ≥ 1, got {every}")
    ext = next((e for e in (".func.gii", ".shape.gii", ".surf.gii", ".nii.gz") if output.lower().endswith(e)),
               os.path.splitext(output)[1])
    frames = frame_paths(folder, timing, every, ext)  # their number refused first (snapshots.MAX_FRAMES)
    declare_frames(plan, "--snapshot-dir frame", frames)  # checked against every path in linear time

    def on_frame(index: int, t: float, s) -> None:
        write_result(s, names, frames[index] if not is_data_path(output) else output, plan.temp(frames[index]))

    return on_frame


def _smooth_volume(ctx, flags: Flags, plan, fl, timing, grid, talk) -> dict:
    """Volume data along a surface, or a level set's band fields; the temporary is written, not committed.
    ``ctx``: which flags were given (refuse_unused), never their values."""
    input, output, surface_path, fields = flags.input, flags.output, flags.surface_path, flags.fields
    scheme, outside = flags.scheme, flags.outside

    if not is_volume_path(output):
        raise UsageError(f"{output}: a volume input is written as a volume (.npz, .nii, .nii.gz)")
    refuse_unused(ctx, MESH_ONLY, "a volume INPUT (they apply to meshes)")
    refuse_unused(ctx, ["field_files"], "a volume INPUT (its fields are in the file)")
    if timing.until_std is not None:
        raise UsageError("--until-std works on meshes only")
    if surface_path:

        refuse_unused(ctx, ["fields", "color_mode"], "volume data along --surface (every voxel is smoothed)")
        refuse_unused(ctx, ["voxel_size", "resolution"], "volume data along --surface (the data's own grid is used)")
        if input.lower().endswith(".npz") or output.lower().endswith(".npz"):
            raise UsageError("--surface smooths NIfTI volume data: INPUT and OUTPUT must be .nii or .nii.gz")
        if scheme == "closest-point":
            raise UsageError("volume data are smoothed along every level set (--scheme projection); "
                             "closest-point would flatten the data across the ribbon")
        surface = read_surface(surface_path)
        rep = smooth_nifti_along_surface(input, plan.temp(output), surface, fl, timing,
                                         grid.with_band(DEFAULT_VOLUME_BAND), outside=outside,
                                         progress=talk.progress("volumes"))
        talk.warn_all(rep["warnings"])
        info = rep["integrator"]
        talk.say(f"{rep['volumes']} volume(s), {rep['band_voxels']} band voxels along {surface_path}: {fl.name}, "
                 f"{info['integrator']}, {info['steps']} steps to t={info['time']:.4g}; "
                 f"{rep['folds'].get('fold_voxels', 0)} fold voxels")
        return rep

    refuse_unused(ctx, GRID_FLAGS, "a level-set INPUT (its grid and band are in the file)")
    ls = read_levelset(input)
    plan.add_siblings(output, levelset_files(output, list(ls.fields)))
    out, rep = smooth_levelset(ls, list(fields), fl, timing, scheme=scheme or "closest-point",
                               color_mode=flags.color_mode, progress=talk.progress("smoothing"))
    talk.warn_all(rep["warnings"])
    say_fields(talk, rep, fl.name)
    write_levelset(out, plan.temp(output))
    return rep
