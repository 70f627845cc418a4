"""meshlevel compare: how far a field of B is from the same field of A."""

from __future__ import annotations

import json

import click

from meshlevel.compare import compare_fields
from meshlevel.errors import DataError, UsageError
from meshlevel.explicit.massmatrix import massmatrix
from meshlevel.io import is_data_path, read_field, read_surface
from meshlevel.report import clean


@click.command(context_settings={"max_content_width": 100})
@click.argument("a", type=click.Path())
@click.argument("b", type=click.Path())
@click.option("--field", default=None, metavar="NAME", help="Field to compare (default: the only common one).")
@click.option("--field-b", default=None, metavar="NAME", help="Its name in B if different.")
@click.option("--mesh", default=None, type=click.Path(),
              help="Mesh for area weights when both A and B are data files.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON instead of lines.")
def compare(a, b, field, field_b, mesh, as_json):
    """Compare a field of A with B (meshes or data files on the same vertices):
    RMSE, max error, relative RMSE, PSNR (peak = range of A), Pearson r. A is the reference.
    Area-weighted when a mesh is at hand (A, B or --mesh)."""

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

    if mesh is not None and not (is_data_path(a) and is_data_path(b)):
        raise UsageError("--mesh gives the area weights of two data files; A or B is a mesh already")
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
    if geo is not None:
        if geo.n_vertices != va.shape[0]:
            raise DataError(f"the mesh has {geo.n_vertices} vertices and the fields {va.shape[0]} values")

        weights = massmatrix(geo.vertices, geo.faces, "voronoi")
    res = compare_fields(va, vb, weights)
    res["area_weighted"] = weights is not None
    if as_json:
        click.echo(json.dumps(clean(res), indent=2))
    else:
        for k in ("rmse", "max_abs", "relative_rmse", "psnr", "pearson_r"):
            click.echo(f"{k}\t{res[k]:.6g}")
