"""The commands: smooth, info, noise, compare."""

from __future__ import annotations

import json
import os
import time

import click

from .main import Talk, main

FLOW_CHOICES = ["heat", "tv", "perona-malik", "beltrami"]
_DATA_SUFFIXES = (".func.gii", ".shape.gii", ".label.gii", ".gii.gz", ".gii", ".npy", ".txt", ".csv", ".mgh", ".mgz", ".gz")


def _field_name_from_path(path: str) -> str:
    base = os.path.basename(path)
    for suf in _DATA_SUFFIXES:
        if base.lower().endswith(suf):
            base = base[: -len(suf)]
            break
    return base or "field"


def _load(path: str, field_files: tuple[str, ...], talk: Talk):
    """Read the mesh and attach side-car fields (NAME=FILE or FILE)."""
    from meshlevel.io import read_field, read_surface

    surface = read_surface(path)
    added = []
    for spec in field_files:
        name, sep, fpath = spec.partition("=")
        if not sep or os.path.exists(spec):
            name, fpath = _field_name_from_path(spec), spec
        values = read_field(fpath, n_vertices=surface.n_vertices)
        surface.add_field(name, values)
        added.append(name)
    return surface, added


def _region(path: str | None, n: int):
    if path is None:
        return None
    import numpy as np

    from meshlevel.errors import DataError
    from meshlevel.io import read_field

    r = np.asarray(read_field(path)).ravel()
    if r.size == n and np.isin(r, (0, 1)).all() and n > 2:
        return np.flatnonzero(r)
    if not np.all(r == np.round(r)):
        raise DataError(f"--region {path}: expected vertex indices (integers) or a 0/1 mask of {n} values")
    return r.astype(np.int64)


def _write_result(surface, names: list[str], output: str) -> None:
    from meshlevel.errors import UsageError
    from meshlevel.io import is_data_path, write_field, write_surface

    if is_data_path(output):
        if len(names) != 1:
            raise UsageError(f"{output} is a data file and holds one field; {len(names)} were smoothed "
                             f"({', '.join(names)}): pick one with --field or write a mesh file")
        write_field(surface.fields[names[0]], output)
    else:
        write_surface(surface, output)


def _check_output(output: str, inputs: list[str]) -> None:
    from meshlevel.errors import UsageError

    folder = os.path.dirname(os.path.abspath(output))
    if not os.path.isdir(folder):
        raise UsageError(f"output folder '{folder}' does not exist")
    for p in inputs:
        if os.path.exists(p) and os.path.exists(output) and os.path.samefile(p, output):
            raise UsageError(f"output {output} would overwrite the input; inputs are never modified")


TIME_SCHEMES = ["auto", "explicit", "semi-implicit", "chebyshev"]
SPACE_SCHEMES = ["closest-point", "projection"]


@main.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path(dir_okay=False))
@click.argument("output", type=click.Path(dir_okay=False))
@click.option("--field", "fields", multiple=True, metavar="NAME", help="Field to smooth (repeatable; default: all).")
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE",
              help="Side-car per-vertex data (.npy .txt .csv .func.gii .shape.gii curv .mgh); name defaults to the file stem.")
@click.option("--flow", type=click.Choice(FLOW_CHOICES), default="heat", show_default=True, help="The PDE.")
@click.option("--beta", type=float, default=1.0, show_default=True, help="Beltrami aspect ratio β (0: heat; large: L1/TV-like).")
@click.option("--epsilon", type=float, default=1e-2, show_default=True, help="TV regularization ε of |∇u|.")
@click.option("--kappa", type=float, default=1.0, show_default=True, help="Perona–Malik contrast K (field units per world unit).")
@click.option("--pm-kind", type=click.Choice(["exp", "rational"]), default="exp", show_default=True, help="Perona–Malik conductance.")
@click.option("--uncoupled", is_flag=True, help="Multi-channel Beltrami channel by channel instead of one metric.")
@click.option("--color-mode", type=click.Choice(["coupled", "chromaticity"]), default="coupled", show_default=True,
              help="RGB fields: coupled channels, or brightness + chromaticity on the sphere.")
@click.option("--time", "time_", type=float, default=None, help="Total time T (world units²; heat σ² = 2T).")
@click.option("--fwhm", type=float, default=None, help="Heat-equivalent time as a Gaussian FWHM in world units (mm): FWHM = 4√(ln2·T).")
@click.option("--steps", type=int, default=None, help="Number of steps (with --dt, or with --time).")
@click.option("--dt", type=float, default=None, help="Step size (default: automatic; explicit stable or accurate implicit).")
@click.option("--until-std", type=float, default=None, help="Stop when the std over --region falls to this value (meshes).")
@click.option("--region", type=click.Path(dir_okay=False), default=None, help="Vertex indices (or 0/1 mask) for --until-std.")
@click.option("--integrator", type=click.Choice(TIME_SCHEMES), default="auto", show_default=True,
              help="Time integrator (auto: chebyshev for heat on meshes, explicit or semi-implicit otherwise).")
@click.option("--scheme", type=click.Choice(SPACE_SCHEMES + TIME_SCHEMES[1:]), default=None,
              help="Level-set scheme: closest-point (default on surfaces) or projection (default for volumes). "
                   "explicit/semi-implicit/chebyshev are accepted as aliases of --integrator.")
@click.option("--order", type=click.IntRange(1, 2), default=2, show_default=True,
              help="1: Euler / backward Euler; 2: SSP-RK2 / BDF2.")
@click.option("--clamp", is_flag=True, help="Clamp explicit updates to the one-ring min–max (discrete maximum principle).")
@click.option("--operator", type=click.Choice(["cotan", "parametric"]), default="cotan", show_default=True,
              help="Mesh operator: cotangent FEM, or the thesis's local quadratic fit (heat only).")
@click.option("--mass", type=click.Choice(["voronoi", "barycentric"]), default="voronoi", show_default=True, help="Lumped mass.")
@click.option("--backend", type=click.Choice(["auto", "explicit", "implicit", "both"]), default="auto", show_default=True,
              help="Meshes: on the mesh, on its level set (converted, smoothed, sampled back), or both and their difference.")
@click.option("--voxel-size", type=float, default=None, help="Implicit backend: voxel edge (default: from the mesh).")
@click.option("--resolution", type=int, default=None, help="Implicit backend: voxels along the longest side.")
@click.option("--band", type=float, default=None, help="Band half-width in voxels (default 5 on surfaces, 3 for volumes).")
@click.option("--engine", type=click.Choice(["auto", "octree", "igl", "embree"]), default="auto", show_default=True, help="Distance engine.")
@click.option("--sign", type=click.Choice(["auto", "pseudonormal", "winding", "rays", "floodfill"]), default="auto",
              show_default=True, help="Inside/outside test.")
@click.option("--max-memory", default=None, metavar="SIZE", help="Memory allowed for dense volumes, e.g. 16G.")
@click.option("--surface", "surface_path", type=click.Path(dir_okay=False), default=None,
              help="Volume data (NIfTI INPUT): smooth its voxels along this surface's level sets (e.g. lh.white).")
@click.option("--outside", type=click.Choice(["keep", "zero", "nan"]), default="keep", show_default=True,
              help="With --surface: what happens to voxels outside the band.")
@click.option("--allow-nonmanifold", is_flag=True, help="Smooth meshes with non-manifold edges instead of refusing.")
@click.option("--report", "report_path", type=click.Path(dir_okay=False), default=None, help="Write a JSON report here.")
@click.option("-q", "--quiet", is_flag=True, help="No messages on stderr (warnings and transfer errors still shown).")
def smooth(input, output, fields, field_files, flow, beta, epsilon, kappa, pm_kind, uncoupled, color_mode,
           time_, fwhm, steps, dt, until_std, region, integrator, scheme, order, clamp, operator, mass, backend,
           voxel_size, resolution, band, engine, sign, max_memory, surface_path, outside, allow_nonmanifold,
           report_path, quiet):
    """Smooth fields of INPUT and write OUTPUT.

    
    INPUT is
      a mesh: its per-vertex fields (or --field-file side-cars) are smoothed on the mesh
        (--backend explicit), on its level set (implicit: converted, smoothed, sampled back onto
        the mesh's own vertices, transfer error reported), or both;
      a level set (.npz, .nii, .nii.gz written by `meshlevel convert`): its band fields;
      volume data (NIfTI, 3-D or 4-D) with --surface: smoothed along the surface's level sets on
        the data's own grid, voxels outside the band untouched (--outside).

    OUTPUT is a mesh file carrying the smoothed fields under their names or, by its extension, a
    data file (.npy .txt .csv .func.gii .shape.gii .mgh, curv) holding the one field; for volume
    inputs a volume of the same kind.

    \b
    Examples:
      meshlevel smooth lh.pial lh.sulc.smooth.mgh --field-file lh.sulc --fwhm 10
      meshlevel smooth scan.ply out.ply --field rgb --flow beltrami --beta 10 --time 0.5
      meshlevel smooth cortex.ply out.ply --field u --backend implicit --flow tv --time 4
      meshlevel smooth bold.nii.gz bold_s.nii.gz --surface lh.white --fwhm 6
    """
    from meshlevel.errors import UsageError
    from meshlevel.flows import Flow
    from meshlevel.io._paths import is_volume_path
    from meshlevel.report import input_record, versions, write_report

    talk = Talk(quiet)
    t0 = time.perf_counter()
    if scheme in TIME_SCHEMES:  # older spelling: --scheme for the time integrator
        integrator, scheme = scheme, None
    _check_output(output, [input, *field_files] + ([surface_path] if surface_path else []))
    if report_path:
        _check_output(report_path, [input])
    fl = Flow(flow, beta=beta, epsilon=epsilon, kappa=kappa, pm_kind=pm_kind, coupled=not uncoupled)
    from meshlevel.convert.grid import parse_memory_size

    limit = parse_memory_size(max_memory) if max_memory else None
    inputs = [input, *[s.partition("=")[2] or s for s in field_files]]
    if surface_path or is_volume_path(input):
        if until_std is not None:
            raise UsageError("--until-std works on meshes only")
        rep = _smooth_volume_input(input, output, surface_path, fields, fl, time_, fwhm, steps, dt, integrator, scheme,
                                   order, clamp, band, engine, sign, limit, outside, color_mode, talk)
        if surface_path:
            inputs.append(surface_path)
    else:
        rep = _smooth_mesh_input(input, output, fields, field_files, fl, time_, fwhm, steps, dt, until_std, region,
                                 integrator, scheme, order, clamp, operator, mass, backend, voxel_size, resolution,
                                 band, engine, sign, limit, color_mode, allow_nonmanifold, talk)
    if report_path:
        rep.update(command="smooth", inputs=[input_record(p) for p in inputs], output=os.path.abspath(output),
                   versions=versions())
        rep.setdefault("timings", {})["wall"] = time.perf_counter() - t0
        write_report(rep, report_path)
    talk.say(f"wrote {output} ({time.perf_counter() - t0:.2f} s)")


def _say_fields(talk, rep, flow_name):
    for name, f in rep["fields"].items():
        info = f["integrator"]
        info = info.get("brightness", info)
        talk.say(f"{name}: {flow_name}, {info['scheme']} order {info['order']}, {info['steps']} steps of dt={info['dt']:.4g} "
                 f"to t={info['time']:.4g}; std {f['before']['std']:.4g} -> {f['after']['std']:.4g}")


def _smooth_mesh_input(input, output, fields, field_files, fl, time_, fwhm, steps, dt, until_std, region, integrator,
                       scheme, order, clamp, operator, mass, backend, voxel_size, resolution, band, engine, sign, limit,
                       color_mode, allow_nonmanifold, talk):
    from meshlevel.errors import UsageError
    from meshlevel.smooth import smooth_surface

    t0 = time.perf_counter()
    surface, added = _load(input, field_files, talk)
    t_read = time.perf_counter() - t0
    names = list(fields) if fields else (added or list(surface.fields))
    reg = _region(region, surface.n_vertices)
    why = "asked for"
    from meshlevel.explicit.massmatrix import corner_geometry

    geometry = corner_geometry(surface.vertices, surface.faces) if surface.n_faces else None
    if backend == "auto":
        if any(x is not None for x in (voxel_size, resolution, band)) or scheme in SPACE_SCHEMES:
            backend, why = "implicit", "level-set options given"
        else:
            from meshlevel.chain import choose_backend, mesh_quality

            backend, why = choose_backend(mesh_quality(surface.vertices, surface.faces, geometry))
    if backend != "explicit" and (until_std is not None or operator != "cotan"):
        raise UsageError("--until-std and --operator apply to the explicit backend only")
    results = {}
    if backend in ("explicit", "both"):
        out_e, rep_e = smooth_surface(surface, names, fl, time=time_, fwhm=fwhm, steps=steps, dt=dt, scheme=integrator,
                                      order=order, operator=operator, mass=mass, clamp=clamp, until_std=until_std,
                                      region=reg, color_mode=color_mode, allow_nonmanifold=allow_nonmanifold,
                                      geometry=geometry, progress=talk.progress("smoothing"))
        for w in rep_e["warnings"]:
            talk.warn(w)
        _say_fields(talk, rep_e, fl.name)
        results["explicit"] = (out_e, rep_e)
    if backend in ("implicit", "both"):
        from meshlevel.chain import smooth_surface_implicit
        from meshlevel.convert.transfer import format_transfer

        out_i, rep_i = smooth_surface_implicit(
            surface, names, fl, voxel_size=voxel_size, resolution=resolution, band=5.0 if band is None else band,
            engine=engine, sign=sign, max_memory=limit, scheme=scheme or "closest-point", time=time_, fwhm=fwhm,
            steps=steps, dt=dt, integrator=integrator, order=order, color_mode=color_mode,
            progress=talk.progress("smoothing on the level set"))
        for w in rep_i["warnings"]:
            talk.warn(w)
        _say_fields(talk, rep_i, fl.name)
        click.echo(format_transfer(rep_i["transfer"]), err=True)  # always: what the passage cost
        results["implicit"] = (out_i, rep_i)
    rep = {"backend": backend, "backend_reason": why}
    if backend == "both":
        from meshlevel.compare import compare_fields

        rep["explicit"], rep["implicit"] = results["explicit"][1], results["implicit"][1]
        rep["difference"] = {n: compare_fields(results["explicit"][0].fields[n], results["implicit"][0].fields[n])
                             for n in names}
        for n, d in rep["difference"].items():
            floor = rep["implicit"]["transfer"]["data"].get(n, {}).get("relative_rms")
            click.echo(f"{n}: implicit vs explicit relative RMS {100 * d['relative_rmse']:.3g}%, max {d['max_abs']:.3g}, "
                       f"r {d['pearson_r']:.6f} (round-trip floor {100 * floor:.3g}%)" if floor is not None else
                       f"{n}: implicit vs explicit relative RMS {100 * d['relative_rmse']:.3g}%", err=True)
        out = results["explicit"][0]  # the file holds the explicit result; the report has both
    else:
        out, sub = results[backend]
        rep.update(sub)
    talk.say(f"backend: {backend} ({why})")
    t1 = time.perf_counter()
    _write_result(out, names, output)
    rep.setdefault("timings", {}).update(read=t_read, write=time.perf_counter() - t1)
    return rep


def _smooth_volume_input(input, output, surface_path, fields, fl, time_, fwhm, steps, dt, integrator, scheme, order,
                         clamp, band, engine, sign, limit, outside, color_mode, talk):
    from meshlevel.errors import UsageError
    from meshlevel.io._paths import is_volume_path

    if not is_volume_path(output):
        raise UsageError(f"{output}: a volume input is written as a volume (.npz, .nii, .nii.gz)")
    if surface_path:
        from meshlevel.io import read_surface
        from meshlevel.volume_smooth import smooth_nifti_along_surface

        if input.lower().endswith(".npz") or output.lower().endswith(".npz"):
            raise UsageError("--surface smooths NIfTI volume data: INPUT and OUTPUT must be .nii or .nii.gz")
        if scheme == "closest-point":
            raise UsageError("volume data are smoothed along every level set (--scheme projection); "
                             "closest-point would flatten the data across the ribbon")
        surface = read_surface(surface_path)
        rep = smooth_nifti_along_surface(input, output, surface, fl, band=3.0 if band is None else band, time=time_,
                                         fwhm=fwhm, steps=steps, dt=dt, integrator=integrator, outside=outside,
                                         engine=engine, sign=sign, max_memory=limit,
                                         progress=talk.progress("volumes"))
        for w in rep["warnings"]:
            talk.warn(w)
        info = rep["integrator"]
        talk.say(f"{rep['volumes']} volume(s), {rep['band_voxels']} band voxels along {surface_path}: {fl.name}, "
                 f"{info['scheme']}, {info['steps']} steps to t={info['time']:.4g}; "
                 f"{rep['folds'].get('fold_voxels', 0)} fold voxels")
        return rep
    from meshlevel.io.levelset import read_levelset, write_levelset
    from meshlevel.smooth_levelset import smooth_levelset

    ls = read_levelset(input)
    out, rep = smooth_levelset(ls, list(fields), fl, scheme=scheme or "closest-point", time=time_, fwhm=fwhm,
                               steps=steps, dt=dt, integrator=integrator, order=order, clamp=clamp,
                               color_mode=color_mode, progress=talk.progress("smoothing"))
    for w in rep["warnings"]:
        talk.warn(w)
    _say_fields(talk, rep, fl.name)
    write_levelset(out, output)
    return rep


@main.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path(dir_okay=False))
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE", help="Side-car per-vertex data to check.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
def info(input, field_files, as_json):
    """Describe a mesh: counts, components, Euler characteristic and genus, boundary loops,
    non-manifold edges, degenerate and needle triangles, edge lengths, fields and their ranges.
    Or a level set (.npz, .nii, .nii.gz): grid, band, ψ, |∇ψ|, fields."""
    from meshlevel.diagnostics import format_report, mesh_report
    from meshlevel.io._paths import is_volume_path
    from meshlevel.smooth import field_stats

    import numpy as np

    if is_volume_path(input):
        _info_levelset(input, as_json)
        return
    surface, _ = _load(input, field_files, Talk(True))
    rep = mesh_report(surface.vertices, surface.faces)
    fields = {}
    for name, v in surface.fields.items():
        st = field_stats(v)
        st["kind"] = surface.kind(name)
        st["nonfinite"] = int(np.count_nonzero(~np.isfinite(v)))
        fields[name] = st
    if as_json:
        from meshlevel.report import _clean

        click.echo(json.dumps(_clean({"file": input, "mesh": rep, "fields": fields}), indent=2))
        return
    click.echo(f"file: {input}")
    click.echo(format_report(rep))
    if fields:
        click.echo("fields:")
        for name, st in fields.items():
            extra = f", {st['nonfinite']} non-finite" if st["nonfinite"] else ""
            click.echo(f"  {name}: {st['kind']}, {st['channels']} channel(s), range [{st['min']:.6g}, {st['max']:.6g}], "
                       f"mean {st['mean']:.6g}, std {st['std']:.6g}{extra}")
    else:
        click.echo("fields: none")


def _info_levelset(path: str, as_json: bool) -> None:
    """`meshlevel info` of a level set: grid, band, ψ, fields."""
    import numpy as np

    from meshlevel.io.levelset import read_levelset
    from meshlevel.report import _clean
    from meshlevel.smooth import field_stats
    from meshlevel.smooth_levelset import check_distance

    ls = read_levelset(path)
    psi_b = ls.psi.reshape(-1)[ls.band_index]
    rep = {"file": path, "grid": list(ls.shape), "voxel_size": ls.spacing.tolist(), "affine": ls.affine.tolist(),
           "band_half_width": ls.band, "band_voxels": ls.n_band, "psi_band_range": [float(psi_b.min()), float(psi_b.max())],
           "closest_triangles": ls.closest_face is not None,
           "fields": {n: dict(field_stats(v), kind=ls.kind(n)) for n, v in ls.fields.items()}}
    try:
        rep["distance_check"] = check_distance(ls)
    except Exception as err:  # report, do not fail: info describes what is there
        rep["distance_check"] = {"error": str(err)}
    if as_json:
        click.echo(json.dumps(_clean(rep), indent=2))
        return
    click.echo(f"file: {path}\nlevel set: grid {'×'.join(map(str, ls.shape))}, voxel {', '.join(f'{x:.4g}' for x in ls.spacing)}, "
               f"band ±{ls.band:g} voxels ({ls.n_band} voxels, {100 * ls.n_band / np.prod(ls.shape):.2f}% of the box)")
    click.echo(f"ψ in the band: {psi_b.min():.4g} .. {psi_b.max():.4g}; closest-triangle table: "
               f"{'yes' if rep['closest_triangles'] else 'no'}")
    dc = rep["distance_check"]
    click.echo(f"|∇ψ|: median {dc['grad_norm_median']:.4g}, 5–95% {dc['grad_norm_p5']:.3g}–{dc['grad_norm_p95']:.3g}"
               if "grad_norm_median" in dc else f"|∇ψ|: {dc['error']}")
    click.echo("fields:" if ls.fields else "fields: none")
    for n, st in rep["fields"].items():
        click.echo(f"  {n}: {st['kind']}, {st['channels']} channel(s), range [{st['min']:.6g}, {st['max']:.6g}], std {st['std']:.6g}")


@main.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path(dir_okay=False))
@click.argument("output", type=click.Path(dir_okay=False))
@click.option("--field", "field", required=True, metavar="NAME", help="Field to add noise to.")
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE", help="Side-car per-vertex data.")
@click.option("--sigma", type=float, required=True, help="Noise standard deviation (field units).")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (same seed, same noise).")
@click.option("-q", "--quiet", is_flag=True)
def noise(input, output, field, field_files, sigma, seed, quiet):
    """Add reproducible Gaussian noise to a field of INPUT; write OUTPUT (mesh or data file)."""
    from meshlevel.errors import UsageError
    from meshlevel.noise import add_noise

    talk = Talk(quiet)
    _check_output(output, [input, *field_files])
    surface, _ = _load(input, field_files, talk)
    if field not in surface.fields:
        raise UsageError(f"no field '{field}' in the input (fields: {', '.join(surface.fields) or 'none'})")
    surface.fields[field] = add_noise(surface.fields[field], sigma, seed)
    if surface.kind(field) == "rgb":
        import numpy as np

        surface.fields[field] = np.clip(surface.fields[field], 0, 1)
    _write_result(surface, [field], output)
    talk.say(f"wrote {output}: '{field}' + N(0, {sigma:g}²), seed {seed}")


@main.command(context_settings={"max_content_width": 100})
@click.argument("a", type=click.Path(dir_okay=False))
@click.argument("b", type=click.Path(dir_okay=False))
@click.option("--field", default=None, metavar="NAME", help="Field to compare (default: the only common one).")
@click.option("--field-b", default=None, metavar="NAME", help="Its name in B if different.")
@click.option("--mesh", default=None, type=click.Path(dir_okay=False), help="Mesh for data-file inputs (area weights).")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of lines.")
def compare(a, b, field, field_b, mesh, as_json):
    """Compare a field of A with B (meshes or data files on the same vertices):
    RMSE, max error, relative RMSE, PSNR (peak = range of A), Pearson r. A is the reference."""
    from meshlevel.compare import compare_fields
    from meshlevel.errors import DataError, UsageError
    from meshlevel.io import is_data_path, read_field, read_surface

    def values(path, name):
        if is_data_path(path):
            return read_field(path), None
        s = read_surface(path)
        if name is None:
            if len(s.fields) != 1:
                raise UsageError(f"{path} has fields {', '.join(s.fields) or 'none'}: pick one with --field")
            name = next(iter(s.fields))
        if name not in s.fields:
            raise UsageError(f"no field '{name}' in {path} (fields: {', '.join(s.fields) or 'none'})")
        return s.fields[name], s

    if field is None and not is_data_path(a) and not is_data_path(b):
        fa, fb = read_surface(a).fields, read_surface(b).fields
        common = [k for k in fa if k in fb]
        if len(common) != 1:
            raise UsageError(f"fields in common: {', '.join(common) or 'none'}: pick one with --field")
        field = common[0]
    va, sa = values(a, field)
    vb, sb = values(b, field_b or field)
    if va.shape[0] != vb.shape[0]:
        raise DataError(f"{a} has {va.shape[0]} values and {b} has {vb.shape[0]}: not the same vertices")
    weights = None
    geo = sa or sb or (read_surface(mesh) if mesh else None)
    if geo is not None and geo.n_vertices == va.shape[0]:
        from meshlevel.explicit.massmatrix import massmatrix

        weights = massmatrix(geo.vertices, geo.faces, "voronoi")
    res = compare_fields(va, vb, weights)
    res["area_weighted"] = weights is not None
    if as_json:
        from meshlevel.report import _clean

        click.echo(json.dumps(_clean(res), indent=2))
    else:
        for k in ("rmse", "max_abs", "relative_rmse", "psnr", "pearson_r"):
            click.echo(f"{k}\t{res[k]:.6g}")
