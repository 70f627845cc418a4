"""meshlevel convert: mesh ⇄ level set, with the transfer error."""

from __future__ import annotations

import os
import threading
import time

import click

from meshlevel.convert.pipeline import levelset_to_mesh, mesh_to_levelset
from meshlevel.convert.transfer import format_transfer, transfer_error
from meshlevel.errors import DataError, UsageError
from meshlevel.geometry.grid import default_max_memory, format_bytes, grid_like
from meshlevel.geometry.topology import topology
from meshlevel.io import carries_fields, is_data_path, is_volume_path, read_surface, write_surface
from meshlevel.io.levelset import levelset_files, read_levelset, write_levelset
from meshlevel.report import versions, write_report
from meshlevel.threads import held_signals
from meshlevel.vocabulary import DEFAULT_BAND

from .flags import build_grid, field_options, grid_options, quiet_option, report_option
from .loading import command_plan, field_file_paths, load_surface
from .results import absolute, check_writable, input_records
from .spelling import refuse_unused
from .talk import Talk

TO_LEVELSET = ("field_files", "voxel_size", "resolution", "like", "margin", "band", "engine", "sign", "max_memory")
TO_MESH = ("level", "interp", "onto")


def like_grid(path: str):
    """The exact grid (shape, affine) of a NIfTI reference volume, for ``--like``."""

    if not os.path.exists(path):
        raise UsageError(f"no such file: {path}")
    try:
        import nibabel as nib

        img = nib.load(path)
        shape = img.shape[:3]
        affine = img.affine
    except Exception as err:  # nibabel raises many kinds for a bad file
        raise DataError(f"--like {path}: cannot read it as a NIfTI volume ({type(err).__name__})") from None
    if len(shape) < 3:
        raise DataError(f"--like {path}: a reference grid must be 3-D, got shape {img.shape}")
    return grid_like(affine, shape)


@click.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path())
@click.argument("output", type=click.Path())
@field_options("carry")
@grid_options("5")
@click.option("--like", "like", type=click.Path(), default=None,
              help="Use exactly this NIfTI volume's grid and affine (e.g. the fMRI's).")
@click.option("--margin", type=int, default=None, help="Voxels of margin around the mesh (default: band + 2).")
@click.option("--level", type=float, default=0.0, show_default=True, help="Volume → mesh: the iso-level of ψ.")
@click.option("--interp", type=click.Choice(["linear", "cubic"]), default="linear", show_default=True,
              help="Volume → mesh: field interpolation at the new vertices.")
@click.option("--onto", type=click.Path(), default=None,
              help="Volume → mesh: sample the fields at this mesh's vertices instead of extracting a new mesh.")
@report_option
@quiet_option
@click.pass_context
def convert(ctx, input, output, fields, field_files, voxel_size, resolution, band, engine, sign, max_memory, like,
            margin, level, interp, onto, report_path, quiet):
    """Convert a mesh with per-vertex fields into a narrow-band level set (OUTPUT .npz, .nii, .nii.gz),
    or a level set back into a mesh (OUTPUT any mesh format), and report the transfer error.

    \b
    Examples:
      meshlevel convert lh.white lh.white.npz --field-file lh.thickness --resolution 256
      meshlevel convert cortex.ply ribbon.nii.gz --like bold.nii.gz --band 3
      meshlevel convert smoothed.npz back.ply --onto cortex.ply
    """
    import math

    talk = Talk(quiet)
    t0 = time.perf_counter()
    if not math.isfinite(level):
        raise UsageError(f"--level must be a finite number, got {level}")
    plan = command_plan([input], field_files, {"--like": like, "--onto": onto},
                        {"OUTPUT": output, "--report": report_path})
    rep: dict = {"command": "convert", "versions": versions() if report_path else None}
    with talk.held(), plan.commit_on_success():  # the summary and the transfer error once OUTPUT is written
        if is_volume_path(input):
            if is_volume_path(output):
                raise UsageError("both INPUT and OUTPUT are volumes: convert goes mesh ⇄ level set")
            refuse_unused(ctx, TO_LEVELSET, "a level-set INPUT (it converts to a mesh)")
            if onto:
                refuse_unused(ctx, ["level"], "--onto (the fields are sampled at its vertices, nothing is extracted)")
            rep.update(_to_mesh(input, output, plan, fields, level, interp, onto, talk))
            rep["inputs"] = input_records([input, *([onto] if onto else [])]) if report_path else []
        else:
            if not is_volume_path(output):
                raise UsageError(f"{output}: a level set is written as .npz, .nii or .nii.gz")
            refuse_unused(ctx, TO_MESH, "a mesh INPUT (it converts to a level set)")
            grid = build_grid(voxel_size, resolution, band, engine, sign, max_memory,
                              like=like_grid(like) if like else None, margin=margin).with_band(DEFAULT_BAND)
            rep.update(_to_levelset(input, output, plan, fields, field_files, grid, talk))
            rep["like"] = like
            rep["inputs"] = input_records([input, *field_file_paths(field_files), *([like] if like else [])]) \
                if report_path else []
        rep["output"] = absolute(output)
        rep["wall_seconds"] = time.perf_counter() - t0
        if report_path:
            write_report(rep, plan.temp(report_path))


def _to_mesh(input, output, plan, fields, level, interp, onto, talk) -> dict:
    if is_data_path(output):
        raise UsageError(f"{output} names a data file: a level set converts to a mesh (.ply .vtk .obj .off .stl "
                         f".surf.gii, FreeSurfer)")
    check_writable(output)
    ls = read_levelset(input)
    if fields and not carries_fields(output):
        raise UsageError(f"{output} stores geometry only, so the fields {', '.join(fields)} asked for with --field "
                         f"would be lost; write a .ply or .vtk mesh")
    target = read_surface(onto) if onto else None
    surf = levelset_to_mesh(ls, level=level, interp=interp, onto=target, fields=list(fields) or None)
    if surf.fields and not carries_fields(output):
        talk.warn(f"{output} stores geometry only: the level set's fields ({', '.join(surf.fields)}) are not "
                  "written (a .ply or .vtk OUTPUT keeps them)")
    write_surface(surf, plan.temp(output))
    mr = dict(topology(surf.vertices, surf.faces), n_vertices=surf.n_vertices, n_faces=surf.n_faces)
    talk.say(f"{input} -> {output}: {mr['n_vertices']} vertices, {mr['n_faces']} faces, "
             f"{mr['components']} component(s), χ = {mr['euler_characteristic']}; "
             f"fields {', '.join(surf.fields) or 'none'}")
    return {"direction": "levelset_to_mesh", "mesh": mr, "level": level, "interp": interp, "onto": onto}


def _to_levelset(input, output, plan, fields, field_files, grid, talk) -> dict:
    surface, added = load_surface(input, field_files)
    names = list(fields) if fields else (added or list(surface.fields))
    plan.add_siblings(output, levelset_files(output, names))
    ls, crep = mesh_to_levelset(surface, names, grid, progress=talk.progress("converting"))
    # the file is written on a second thread while the transfer error is measured (I/O and CRCs release
    # the GIL); it writes a temporary only: the commit, after the transfer error, is the plan's
    written: dict = {}
    target = plan.temp(output)

    def write() -> None:
        t = time.perf_counter()
        try:
            write_levelset(ls, target)
        except BaseException as err:  # re-raised below, in the main thread
            written["error"] = err
        written["seconds"] = time.perf_counter() - t

    writer = threading.Thread(target=write, name="write-levelset", daemon=True)
    plan.wait_for(writer)
    with held_signals():  # a signal during start() would leave the thread unable to run
        writer.start()
    t1 = time.perf_counter()
    tr = transfer_error(surface, ls, None, names, before=crep["mesh_topology"], extract=True)
    t_transfer = time.perf_counter() - t1
    writer.join()
    if "error" in written:
        raise written["error"]
    talk.warn_all(([crep["sign"]["warning"]] if "warning" in crep["sign"] else []) + tr["warnings"])
    g = crep["grid"]
    if grid.voxel_size == "auto-thin":
        talk.say(_memory_line(crep, grid.max_memory))
    merged = crep["merged_vertices"]["vertices"]
    talk.say(f"{input} -> {output}: grid {'×'.join(map(str, g['shape']))}, voxel {max(g['voxel_size']):.4g}, "
             f"band ±{grid.band:g} voxels ({crep['band']['voxels']} voxels), distances {crep['distance_engine']}, "
             f"sign {crep['sign']['method']} ({crep['sign']['why']})"
             + (f"; {merged} coincident vertices merged" if merged else ""))
    talk.always(format_transfer(tr))  # always: what the passage cost
    crep["timings"].update(write=written["seconds"], transfer=t_transfer, write_concurrent_with_transfer=True)
    return {"direction": "mesh_to_levelset", "conversion": crep, "transfer": tr}


def _memory_line(crep: dict, max_memory) -> str:
    """What ``--voxel-size auto-thin`` chose and what it costs (the grid's reason, dense bytes, band bytes)."""

    g = crep["grid"]
    limit = default_max_memory() if max_memory is None else int(max_memory)
    why = crep["grid_description"].split(", ", 1)[-1]
    return (f"{why}; memory: dense volumes {format_bytes(10 * g['voxels'])} (limit {format_bytes(limit)}), "
            f"band {crep['band']['voxels']} voxels")
