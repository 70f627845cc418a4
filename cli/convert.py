"""meshlevel convert: mesh ⇄ level set, with the transfer error."""

from __future__ import annotations

import os
import threading
import time

import click

from .commands import _check_output, _load
from .main import Talk, main


def _like_grid(path: str):
    from meshlevel.convert.grid import grid_like
    from meshlevel.errors import DataError, UsageError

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


@main.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path(dir_okay=False))
@click.argument("output", type=click.Path(dir_okay=False))
@click.option("--field", "fields", multiple=True, metavar="NAME", help="Field to carry (repeatable; default: all).")
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE", help="Side-car per-vertex data.")
@click.option("--voxel-size", type=float, default=None, help="Voxel edge in world units (default: from the mesh's edges).")
@click.option("--resolution", type=int, default=None, help="Voxels along the longest side instead of --voxel-size.")
@click.option("--like", "like", type=click.Path(dir_okay=False), default=None,
              help="Use exactly this NIfTI volume's grid and affine (e.g. the fMRI's).")
@click.option("--margin", type=int, default=None, help="Voxels of margin around the mesh (default: band + 2).")
@click.option("--band", type=float, default=5.0, show_default=True, help="Band half-width in voxels.")
@click.option("--engine", type=click.Choice(["auto", "octree", "igl", "embree"]), default="auto", show_default=True,
              help="Exact-distance engine: the thesis's triangle scatter (octree, compiled), libigl's AABB tree "
                   "(igl), or embree: igl's closest points with Embree ray-vote signs (auto: by a cost model).")
@click.option("--sign", type=click.Choice(["auto", "pseudonormal", "winding", "rays", "floodfill"]), default="auto",
              show_default=True, help="Inside/outside test (auto: by what the mesh check finds).")
@click.option("--max-memory", default=None, metavar="SIZE", help="Memory allowed for dense volumes, e.g. 16G.")
@click.option("--level", type=float, default=0.0, show_default=True, help="Volume → mesh: the iso-level of ψ.")
@click.option("--interp", type=click.Choice(["linear", "cubic"]), default="linear", show_default=True,
              help="Volume → mesh: field interpolation at the new vertices.")
@click.option("--onto", type=click.Path(dir_okay=False), default=None,
              help="Volume → mesh: sample the fields at this mesh's vertices instead of extracting a new mesh.")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), default=None, help="Write a JSON report here.")
@click.option("-q", "--quiet", is_flag=True, help="Only warnings and the transfer error on stderr.")
def convert(input, output, fields, field_files, voxel_size, resolution, like, margin, band, engine, sign, max_memory,
            level, interp, onto, report_path, quiet):
    """Convert a mesh with per-vertex fields into a narrow-band level set (OUTPUT .npz, .nii, .nii.gz),
    or a level set back into a mesh (OUTPUT any mesh format), and report the transfer error.

    \b
    Examples:
      meshlevel convert lh.white lh.white.npz --field-file lh.thickness --resolution 256
      meshlevel convert cortex.ply ribbon.nii.gz --like bold.nii.gz --band 3
      meshlevel convert smoothed.npz back.ply --onto cortex.ply
    """
    from meshlevel.convert.grid import grid_for_mesh, parse_memory_size
    from meshlevel.errors import UsageError
    from meshlevel.io import write_surface
    from meshlevel.io._paths import is_volume_path
    from meshlevel.io.levelset import read_levelset, write_levelset
    from meshlevel.report import input_record, versions, write_report

    talk = Talk(quiet)
    t0 = time.perf_counter()
    _check_output(output, [input, *field_files])
    if report_path:
        _check_output(report_path, [input])
    limit = parse_memory_size(max_memory) if max_memory else None
    # the hash of the input (50-100 ms for a level set) and the versions go only into --report
    rep: dict = {"command": "convert", "versions": versions() if report_path else None}
    if is_volume_path(input):
        if is_volume_path(output):
            raise UsageError("both INPUT and OUTPUT are volumes: convert goes mesh ⇄ level set")
        from meshlevel.convert.pipeline import levelset_to_mesh

        ls = read_levelset(input)
        target = None
        if onto:
            from meshlevel.io import read_surface

            target = read_surface(onto)
        surf = levelset_to_mesh(ls, level=level, interp=interp, onto=target, fields=list(fields) or None)
        write_surface(surf, output)
        from meshlevel.diagnostics import topology

        mr = dict(topology(surf.vertices, surf.faces), n_vertices=surf.n_vertices, n_faces=surf.n_faces)
        rep.update(direction="levelset_to_mesh", inputs=[input_record(input)] if report_path else [], output=os.path.abspath(output),
                   mesh=mr,
                   level=level, interp=interp, onto=onto)
        talk.say(f"{input} -> {output}: {mr['n_vertices']} vertices, {mr['n_faces']} faces, "
                 f"{mr['components']} component(s), χ = {mr['euler_characteristic']}; fields {', '.join(surf.fields) or 'none'}")
    else:
        if not is_volume_path(output):
            raise UsageError(f"{output}: a level set is written as .npz, .nii or .nii.gz")
        from meshlevel.convert.pipeline import levelset_to_mesh, mesh_to_levelset
        from meshlevel.convert.transfer import format_transfer, transfer_error

        surface, added = _load(input, field_files, talk)
        names = list(fields) if fields else (added or list(surface.fields))
        if like:
            if voxel_size or resolution:
                raise UsageError("--like fixes the grid: do not combine it with --voxel-size or --resolution")
            grid = _like_grid(like)
        else:
            grid = grid_for_mesh(surface.vertices, surface.faces, voxel_size=voxel_size, resolution=resolution,
                                 margin_voxels=margin, band=band)
        ls, crep = mesh_to_levelset(surface, names, grid, band=band, engine=engine, sign=sign, max_memory=limit)
        # the file is written while the transfer error is measured: the write is I/O and CRC (no GIL),
        # the checks are numpy and compiled kernels, and the second core is otherwise idle
        written: dict = {}

        def write() -> None:
            t = time.perf_counter()
            try:
                write_levelset(ls, output)
            except BaseException as err:  # re-raised below, in the main thread
                written["error"] = err
            written["seconds"] = time.perf_counter() - t

        writer = threading.Thread(target=write, name="write-levelset")
        writer.start()
        t1 = time.perf_counter()
        try:
            tr = transfer_error(surface, ls, None, names, before=crep["mesh_topology"], extract=True)
        finally:
            writer.join()
        t_transfer = time.perf_counter() - t1
        if "error" in written:
            raise written["error"]
        t_write = written["seconds"]
        for w in tr["warnings"]:
            talk.warn(w)
        g = crep["grid"]
        talk.say(f"{input} -> {output}: grid {'×'.join(map(str, g['shape']))}, voxel {max(g['voxel_size']):.4g}, "
                 f"band ±{band:g} voxels ({crep['band']['voxels']} voxels), distances {crep['distance_engine']}, "
                 f"sign {crep['sign']['method']} ({crep['sign']['why']})")
        click.echo(format_transfer(tr), err=True)  # always: what the passage cost
        crep["timings"].update(write=t_write, transfer=t_transfer, write_concurrent_with_transfer=True)
        rep.update(direction="mesh_to_levelset", inputs=[input_record(p) for p in [input, *[s.partition('=')[2] or s for s in field_files]]] if report_path else [],
                   output=os.path.abspath(output), like=like, conversion=crep, transfer=tr)
    rep["wall_seconds"] = time.perf_counter() - t0
    if report_path:
        write_report(rep, report_path)
