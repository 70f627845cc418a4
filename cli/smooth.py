"""meshlevel smooth: a mesh's fields (on the mesh, on its level set, or both), a level set's band
fields, or volume data along a surface."""

from __future__ import annotations

import time
from dataclasses import replace

import click

from meshlevel.domain import MISSING_CHOICES, OUTSIDE_CHOICES
from meshlevel.vocabulary import ANGLE_UNITS, DEFAULT_BAND, DEFAULT_VOLUME_BAND

from .cifti import cifti_options, smooth_cifti_input
from .flags import (
    GRID_FLAGS,
    backend_option,
    build_flow,
    build_grid,
    build_timing,
    field_options,
    flow_options,
    given,
    grid_options,
    mesh_operator_options,
    quiet_option,
    refuse_unused,
    report_option,
    scheme_option,
    spelling,
    time_options,
)
from .loading import command_plan, field_file_paths, load_surface, read_region, read_roi
from .results import absolute, check_field_output, input_records, say_fields, write_result
from .talk import Talk

#: Flags read only on the mesh (explicit backend), and only by the mesh paths.
EXPLICIT_ONLY = ("until_std", "region", "operator", "mass", "allow_nonmanifold", "snapshot_every", "snapshot_dir")
MESH_ONLY = ("backend", "operator", "mass", "allow_nonmanifold", "until_std", "region", "angles", "units",
             "snapshot_every", "snapshot_dir", "roi", "missing")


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
    the implicit backend, and a flag the chosen path does not read is a usage error.

    \b
    Examples:
      meshlevel smooth lh.pial lh.sulc.smooth.mgh --field-file lh.sulc --fwhm 10
      meshlevel smooth scan.ply out.ply --field rgb --beta 10 --time 0.5
      meshlevel smooth cortex.ply out.ply --field u --backend implicit --flow tv --time 4
      meshlevel smooth bold.nii.gz bold_s.nii.gz --surface lh.white --fwhm 6
      meshlevel smooth bold.dtseries.nii s.dtseries.nii --left-surface L.surf.gii --right-surface R.surf.gii --fwhm 4
    """
    if smooth_cifti_input(ctx):  # a CIFTI INPUT: smoothed and written (cli/cifti.py); the CIFTI flags refused otherwise
        return
    from meshlevel.errors import UsageError
    from meshlevel.io import is_volume_path
    from meshlevel.report import versions, write_report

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
    with plan.commit_on_success():
        if surface_path or is_volume_path(input):
            rep = _smooth_volume(ctx, input, output, plan, fl, timing, grid, talk)
        else:
            rep = _smooth_mesh(ctx, input, output, plan, fields, field_files, fl, timing, grid, talk)
        if report_path:
            inputs = [input, *field_file_paths(field_files)] + [p for p in (region, surface_path, roi) if p]
            rep.update(command="smooth", inputs=input_records(inputs), output=absolute(output), versions=versions())
            rep.setdefault("timings", {})["wall"] = time.perf_counter() - t0
            write_report(rep, plan.temp(report_path))
    talk.say(f"wrote {output} ({time.perf_counter() - t0:.2f} s)")


def _smooth_mesh(ctx, input, output, plan, fields, field_files, fl, timing, grid, talk) -> dict:
    """A mesh's fields on the chosen backend(s); the result's temporary is written, not committed."""
    from meshlevel.errors import UsageError

    p = ctx.params
    backend, why = p["backend"], "asked for"
    grid_given = [n for n in (*GRID_FLAGS, "scheme") if given(ctx, n)]
    if backend == "explicit":
        refuse_unused(ctx, [*GRID_FLAGS, "scheme"], "--backend explicit (they set up the level set)")
    elif backend == "implicit":
        refuse_unused(ctx, EXPLICIT_ONLY, "--backend implicit (the level set is smoothed, not the mesh)")
    if backend == "auto" and grid_given:
        backend, why = "implicit", f"{spelling(ctx, grid_given[0])} given"
        refuse_unused(ctx, EXPLICIT_ONLY, f"the implicit backend that {spelling(ctx, grid_given[0])} selects")
    # --allow-nonmanifold widens auto's choice (choose_route) instead of sending it to the mesh
    explicit_given = [n for n in EXPLICIT_ONLY if given(ctx, n) and n != "allow_nonmanifold"]
    # auto picks the mesh operator whenever it smooths on the mesh, unless --operator names one (or
    # --mass or --clamp, which the cotangent operator's discretization reads, ask for it)
    auto_operator = backend in ("auto", "both") and not any(given(ctx, n) for n in ("operator", "mass", "clamp"))
    if backend == "auto" and explicit_given:
        backend, why = "explicit", f"{spelling(ctx, explicit_given[0])} given"
    t0 = time.perf_counter()
    surface, added = load_surface(input, field_files)
    t_read = time.perf_counter() - t0
    names = list(fields) if fields else (added or list(surface.fields))
    check_field_output(output, names)
    if p["color_mode"] != "coupled" and given(ctx, "color_mode") and not any(surface.kind(n) == "rgb" for n in names
                                                                           if n in surface.fields):
        raise UsageError("--color-mode applies to colour (rgb) fields, and none is smoothed")
    full, domain = surface, None
    if p["roi"] is not None or p["missing"] is not None:
        surface, domain = _restrict(ctx, surface, names, talk)
    if timing.region is not None:
        timing = replace(timing, region=read_region(p["region"], surface.n_vertices))
    from meshlevel.geometry.corners import corner_geometry
    from meshlevel.geometry.merge_vertices import merge_surface_vertices

    # the route is chosen for the mesh the operators will see: duplicated vertices merged (the library merges
    # them again, and gives the results back at every input vertex)
    whole, merged_into, _ = merge_surface_vertices(surface)
    geometry = corner_geometry(whole.vertices, whole.faces) if whole.n_faces else None
    quality = operator_why = None
    operator = p["operator"]
    if backend == "auto" or auto_operator:
        from meshlevel.backend_choice import choose_route, explicit_operator, mesh_quality

        tables: dict = {}
        quality = mesh_quality(whole.vertices, whole.faces, geometry, tables)
        geometry = tables or geometry   # the edge table too, for the operators
        route_operator = None
        if backend == "auto":
            backend, route_operator, why = choose_route(quality, p["allow_nonmanifold"], fl.linear)
        elif backend in ("explicit", "both"):  # auto sent to the mesh by a mesh-only flag, or both's mesh side
            route_operator, operator_why = explicit_operator(quality, fl.linear)
            if backend == "explicit":
                why += f"; {operator_why}"
        if auto_operator and route_operator not in (None, "point-cloud"):
            operator = route_operator  # the operator the mesh's quality asks for
    if merged_into is not None:
        geometry = None  # the merged mesh's tables: the library builds its own after merging
    from meshlevel.backend_choice import check_backend

    check_backend(backend, surface.n_faces)
    if backend != "explicit" and timing.until_std is not None:
        raise UsageError("--until-std works on the mesh only (--backend explicit)")
    if backend == "implicit" and given(ctx, "operator"):
        raise UsageError("--operator applies to the explicit backend only")
    results = {}
    angles = list(p["angles"])
    missing = [a for a in angles if a not in names]
    if missing:
        raise UsageError(f"--angle {missing[0]}: not among the smoothed fields ({', '.join(names)})")
    if p["snapshot_every"] is not None and backend != "explicit":
        raise UsageError("--snapshot-every writes the mesh's evolution: it needs --backend explicit")
    if backend in ("explicit", "both"):
        options = dict(operator=operator, mass=p["mass"], color_mode=p["color_mode"],
                       allow_nonmanifold=p["allow_nonmanifold"], geometry=geometry,
                       progress=talk.progress("smoothing"))
        if p["snapshot_every"] is not None:
            out_e, rep_e = _snapshots(surface, names, fl, timing, angles, output, plan, options)
        elif angles:
            from meshlevel.angles import smooth_angles

            out_e, rep_e = smooth_angles(surface, angles, fl, timing, units=p["units"],
                                         others=[n for n in names if n not in angles], **options)
        else:
            from meshlevel.smooth import smooth_surface

            out_e, rep_e = smooth_surface(surface, names, fl, timing, **options)
        talk.warn_all(rep_e["warnings"])
        say_fields(talk, rep_e, fl.name)
        results["explicit"] = (out_e, rep_e)
    if backend in ("implicit", "both"):
        from meshlevel.chain import smooth_surface_implicit
        from meshlevel.convert.transfer import format_transfer

        implicit_options = dict(scheme=p["scheme"] or "closest-point", color_mode=p["color_mode"],
                                progress=talk.progress("smoothing on the level set"))
        if angles:
            from meshlevel.angles import smooth_angles

            def on_level_set(s, fields, flow, timing, **kw):
                return smooth_surface_implicit(s, fields, flow, timing, grid.with_band(DEFAULT_BAND), **kw)

            out_i, rep_i = smooth_angles(surface, angles, fl, timing, units=p["units"],
                                         others=[n for n in names if n not in angles], smoother=on_level_set,
                                         **implicit_options)
        else:
            out_i, rep_i = smooth_surface_implicit(surface, names, fl, timing, grid.with_band(DEFAULT_BAND),
                                                   **implicit_options)
        talk.warn_all(rep_i["warnings"])
        say_fields(talk, rep_i, fl.name)
        talk.always(format_transfer(rep_i["transfer"]))  # always: what the passage cost
        results["implicit"] = (out_i, rep_i)
    rep: dict = {"backend": backend, "backend_reason": why, "operator": operator if backend != "implicit" else None}
    if operator_why is not None and backend == "both":
        rep["operator_reason"] = operator_why  # both's mesh side: the operator auto would take
    if quality is not None:
        rep["mesh_quality"] = quality
    if backend == "both":
        from meshlevel.compare import compare_fields

        rep["explicit"], rep["implicit"] = results["explicit"][1], results["implicit"][1]
        rep["difference"] = {n: compare_fields(results["explicit"][0].fields[n], results["implicit"][0].fields[n])
                             for n in names}
        for n, d in rep["difference"].items():
            floor = rep["implicit"]["transfer"]["data"].get(n, {}).get("relative_rms")
            tail = f", max {d['max_abs']:.3g}, r {d['pearson_r']:.6f} (round-trip floor {100 * floor:.3g}%)" \
                if floor is not None else ""
            talk.always(f"{n}: implicit vs explicit relative RMS {100 * d['relative_rmse']:.3g}%{tail}")
        out = results["explicit"][0]  # the file holds the explicit result; the report has both
    else:
        out, sub = results[backend]
        rep.update(sub)
    talk.say(f"backend: {backend} ({why})" + (f"; explicit side: {operator} ({operator_why})"
                                              if backend == "both" and operator_why else ""))
    if domain is not None:
        out = domain.extend(out, full, names, p["outside"])
        rep["domain"] = {"roi": p["roi"], "missing": p["missing"], "outside_values": p["outside"], **domain.describe()}
        if backend in ("implicit", "both"):
            rep["domain"]["level_set"] = ("built from the domain's triangles: ψ = 0 closes the domain's border with "
                                          "a film (winding number ½), whose band carries the border's values")
    t1 = time.perf_counter()
    write_result(out, names, output, plan.temp(output))
    rep.setdefault("timings", {}).update(read=t_read, write=time.perf_counter() - t1)
    return rep


def _restrict(ctx, surface, names, talk):
    """The sub-surface --roi and --missing leave (meshlevel.domain.restrict) and its Domain."""
    from meshlevel.domain import DomainSpec, restrict
    from meshlevel.errors import DataError, UsageError

    p = ctx.params
    if p["region"] is not None:
        raise UsageError("--region (for --until-std) and --roi/--missing cannot be combined: give --until-std's "
                         "region inside the domain by smoothing the sub-mesh itself")
    if p["snapshot_every"] is not None:
        raise UsageError("--snapshot-every writes the whole mesh's evolution: not with --roi or --missing")
    spec = DomainSpec(read_roi(p["roi"], surface.n_vertices) if p["roi"] is not None else None, p["missing"],
                      p["outside"])
    if spec.roi is not None and not spec.roi.any():
        raise DataError(f"--roi {p['roi']} selects no vertex")
    inside = spec.inside(surface, [n for n in names if n in surface.fields])
    if not inside.any():
        raise DataError(f"--missing {p['missing']}: no vertex {'of the --roi ' if p['roi'] else ''}has data")
    sub, domain = restrict(surface, inside)
    d = domain.describe()
    talk.say(f"domain: {d['smoothed_vertices']} of {surface.n_vertices} vertices smoothed ({d['outside']} outside"
             + (f", {d['isolated']} isolated kept" if d["isolated"] else "") + ")")
    return sub, domain


def _snapshots(surface, names, fl, timing, angles, output, plan, options):
    """Smooth on the mesh writing frame_0000.EXT … into --snapshot-dir (EXT: OUTPUT's), each frame
    declared in the plan (checked against the inputs) and committed with OUTPUT."""
    import os

    from meshlevel.errors import UsageError
    from meshlevel.io import is_data_path
    from meshlevel.snapshots import declare_frames, frame_paths, smooth_snapshots

    p = click.get_current_context().params
    folder, every = p["snapshot_dir"], p["snapshot_every"]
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

    return smooth_snapshots(surface, names, fl, timing, every, on_frame, angles=angles, units=p["units"], **options)


def _smooth_volume(ctx, input, output, plan, fl, timing, grid, talk) -> dict:
    """Volume data along a surface, or a level set's band fields; the temporary is written, not committed.

    --surface, --field, --scheme and --outside are read from ``ctx.params``."""
    surface_path, fields = ctx.params["surface_path"], ctx.params["fields"]
    scheme, outside = ctx.params["scheme"], ctx.params["outside"]
    from meshlevel.errors import UsageError
    from meshlevel.io import is_volume_path

    if not is_volume_path(output):
        raise UsageError(f"{output}: a volume input is written as a volume (.npz, .nii, .nii.gz)")
    refuse_unused(ctx, MESH_ONLY, "a volume INPUT (they apply to meshes)")
    refuse_unused(ctx, ["field_files"], "a volume INPUT (its fields are in the file)")
    if timing.until_std is not None:
        raise UsageError("--until-std works on meshes only")
    if surface_path:
        from meshlevel.io import read_surface
        from meshlevel.volume_smooth import smooth_nifti_along_surface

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
    from meshlevel.io.levelset import levelset_files, read_levelset, write_levelset
    from meshlevel.smooth_levelset import smooth_levelset

    refuse_unused(ctx, GRID_FLAGS, "a level-set INPUT (its grid and band are in the file)")
    ls = read_levelset(input)
    plan.add_siblings(output, levelset_files(output, list(ls.fields)))
    out, rep = smooth_levelset(ls, list(fields), fl, timing, scheme=scheme or "closest-point",
                               color_mode=ctx.params["color_mode"], progress=talk.progress("smoothing"))
    talk.warn_all(rep["warnings"])
    say_fields(talk, rep, fl.name)
    write_levelset(out, plan.temp(output))
    return rep
