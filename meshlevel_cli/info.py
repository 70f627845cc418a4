"""meshlevel info: what a mesh or a level set holds, and what is wrong with it."""

from __future__ import annotations

import json
from typing import Any

import click

from meshlevel.fields import field_stats
from meshlevel.geometry.quality import mesh_report
from meshlevel.geometry.self_intersection import describe_self_intersections
from meshlevel.io import is_volume_path
from meshlevel.io.cifti import is_cifti_name
from meshlevel.io.levelset import read_levelset
from meshlevel.report import clean
from meshlevel.smooth_levelset import check_distance

from .cifti import info_cifti
from .loading import load_surface
from .spelling import refuse_unused


@click.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path())
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE",
              help="Side-car per-vertex data to check.")
@click.option("--json", "as_json", is_flag=True, help="Print the report as JSON.")
@click.pass_context
def info(ctx, input, field_files, as_json):
    """Describe a mesh: counts, components, Euler characteristic and genus, boundary loops,
    non-manifold edges, degenerate and needle triangles, edge lengths, fields and their ranges.
    Or a level set (.npz, .nii, .nii.gz): grid, band, ψ, |∇ψ|, fields. Or a dense CIFTI-2 file
    (.dtseries.nii, .dscalar.nii, .dlabel.nii): structures, vertex and voxel counts, maps, units."""
    import numpy as np

    if is_cifti_name(input):
        refuse_unused(ctx, ["field_files"], "a CIFTI file (its maps are in the file)")
        info_cifti(input, as_json)
        return
    if is_volume_path(input):
        refuse_unused(ctx, ["field_files"], "a level set (its fields are in the file)")
        _info_levelset(input, as_json)
        return
    surface, _ = load_surface(input, field_files)
    rep = mesh_report(surface.vertices, surface.faces)
    fields = {}
    for name, v in surface.fields.items():
        st = field_stats(v)
        st["kind"] = surface.kind(name)
        st["nonfinite"] = int(np.count_nonzero(~np.isfinite(v)))
        if name in surface.headers:
            st["header"] = surface.headers[name].describe()  # intents, file metadata, TR: what the output keeps
        fields[name] = st
    if as_json:
        click.echo(json.dumps(clean({"file": input, "mesh": rep, "fields": fields}), indent=2))
        return
    click.echo(f"file: {input}")
    click.echo(format_report(rep))
    if fields:
        click.echo("fields:")
        for name, st in fields.items():
            extra = f", {st['nonfinite']} non-finite" if st["nonfinite"] else ""
            count = (f"{st['channels']} frames" if st["kind"] == "frames"
                     else f"{st['kind']}, {st['channels']} channel(s)")
            click.echo(f"  {name}: {count}, range [{st['min']:.6g}, "
                       f"{st['max']:.6g}], mean {st['mean']:.6g}, std {st['std']:.6g}{extra}")
    else:
        click.echo("fields: none")


def _info_levelset(path: str, as_json: bool) -> None:
    """`meshlevel info` of a level set: grid, band, ψ, fields."""
    import numpy as np

    ls = read_levelset(path)
    psi_b = ls.psi_band
    rep = {"file": path, "grid": list(ls.shape), "voxel_size": ls.spacing.tolist(), "affine": ls.affine.tolist(),
           "band_half_width": ls.band, "band_voxels": ls.n_band,
           "psi_band_range": [float(psi_b.min()), float(psi_b.max())],
           "closest_triangles": ls.closest_face is not None,
           "fields": {n: dict(field_stats(v), kind=ls.kind(n)) for n, v in ls.fields.items()}}
    try:
        rep["distance_check"] = check_distance(ls)
    except Exception as err:  # report, do not fail: info describes what is there
        rep["distance_check"] = {"error": str(err)}
    if as_json:
        click.echo(json.dumps(clean(rep), indent=2))
        return
    click.echo(f"file: {path}\nlevel set: grid {'×'.join(map(str, ls.shape))}, voxel "
               f"{', '.join(f'{x:.4g}' for x in ls.spacing)}, band ±{ls.band:g} voxels ({ls.n_band} voxels, "
               f"{100 * ls.n_band / np.prod(ls.shape):.2f}% of the box)")
    click.echo(f"ψ in the band: {psi_b.min():.4g} .. {psi_b.max():.4g}; closest-triangle table: "
               f"{'yes' if rep['closest_triangles'] else 'no'}")
    dc = rep["distance_check"]
    click.echo(f"|∇ψ|: median {dc['grad_norm_median']:.4g}, 5–95% {dc['grad_norm_p5']:.3g}–{dc['grad_norm_p95']:.3g}"
               if "grad_norm_median" in dc else f"|∇ψ|: {dc['error']}")
    click.echo("fields:" if ls.fields else "fields: none")
    for n, st in rep["fields"].items():
        click.echo(f"  {n}: {st['kind']}, {st['channels']} channel(s), range [{st['min']:.6g}, {st['max']:.6g}], "
                   f"std {st['std']:.6g}")


def _plural(k: int, word: str, plural: str | None = None) -> str:
    return f"{k} {word}" if k == 1 else f"{k} {plural or word + 's'}"


def format_report(report: dict[str, Any]) -> str:
    """A compact multi-line summary of meshlevel.geometry.quality.mesh_report's dict (``meshlevel info``)."""
    r = report
    if r["n_faces"] == 0 and r["n_vertices"] > 0:
        return (f"point cloud: {r['n_vertices']} points, no faces (smoothed with the point-cloud Laplacian; "
                "the level-set backend needs triangles)")
    lines = [
        f"mesh: {r['n_vertices']} vertices, {r['n_faces']} faces, {r['n_edges']} edges"
        + (f" ({_plural(r['isolated_vertices'], 'isolated vertex', 'isolated vertices')})"
           if r["isolated_vertices"] else "")
    ]
    topo = [_plural(r["components"], "component"), f"Euler characteristic {r['euler_characteristic']}"]
    if r["genus"] is not None:
        topo.append(f"genus {r['genus']}")
    topo.append("closed" if r["closed"] else
                f"{_plural(r['boundary_loops'], 'boundary loop')} ({r['boundary_edges']} edges)")
    topo.append("manifold" if r["manifold"] else "NON-MANIFOLD")
    if r["orientable"] is not None:
        topo.append("orientable" if r["orientable"] else "NON-ORIENTABLE")
    lines.append("topology: " + ", ".join(topo))

    problems = []
    for key, word, plural in [
        ("nonmanifold_edges", "non-manifold edge", None),
        ("nonmanifold_vertices", "non-manifold vertex", "non-manifold vertices"),
        ("inconsistent_edges", "inconsistently oriented edge", None),
        ("duplicate_faces", "duplicate face", None),
        ("degenerate_faces", "degenerate face", None),
        ("needle_faces", "needle face", None),
        ("inverted_faces", "inverted (folded-over) face", None),
        ("t_junctions", "T-junction (hanging vertex)", "T-junctions (hanging vertices)"),
        ("crack_edges", "crack edge (boundary lying on boundary)", "crack edges (boundary lying on boundary)"),
        ("crack_loops", "boundary loop that is a crack", "boundary loops that are cracks"),
    ]:
        if r.get(key):
            problems.append(_plural(r[key], word, plural))
    lines.append("defects: " + (", ".join(problems) if problems else "none"))
    if "self_intersections" in r:  # when self_intersections() was asked for
        lines.append("self-intersections: " + describe_self_intersections(r))

    el = r["edge_length"]
    if el is not None:
        lines.append(
            f"edge length: min {el['min']:.4g}, median {el['median']:.4g}, mean {el['mean']:.4g}, "
            f"max {el['max']:.4g} (std {el['std']:.3g})"
        )
    if r["area"] is not None:
        obtuse = r["obtuse_fraction"]
        lines.append(
            f"faces: total area {r['area']['total']:.6g}, min area {r['area']['min']:.3g}"
            + ("" if obtuse is None else f", {100 * obtuse:.1f}% obtuse")
            + ("" if r.get("max_angle_deg") is None else f", largest angle {r['max_angle_deg']:.1f} deg")
        )
    if r.get("nondelaunay_fraction") is not None:
        lines.append(f"cotangent weights: {r['nondelaunay_edges']} negative "
                     f"({100 * r['nondelaunay_fraction']:.2f}% of edges non-Delaunay)")
    if r["bbox"] is not None:
        lo = ", ".join(f"{x:.4g}" for x in r["bbox"]["min"])
        hi = ", ".join(f"{x:.4g}" for x in r["bbox"]["max"])
        lines.append(f"bounding box: [{lo}] to [{hi}]")
    return "\n".join(lines)
