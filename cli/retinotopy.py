"""`meshlevel gradient` and `meshlevel vfs`: intrinsic gradients and the visual field sign."""

from __future__ import annotations

import os

import click

from meshlevel.vocabulary import ANGLE_UNITS, FLOWS, INTEGRATORS, VFS_SMOOTHING

from .main import Talk, main
from .render import field_file_name


def load_surface(path: str, field_files: tuple[str, ...]):
    """The mesh with its fields and the named side-car fields."""
    from meshlevel.io import read_field, read_surface

    surface = read_surface(path)
    for spec in field_files:
        name, fpath = field_file_name(spec)
        surface.add_field(name, read_field(fpath, n_vertices=surface.n_vertices))
    return surface


def field_or_file(surface, spec: str, option: str) -> str:
    """The name of a field of the mesh, or of a data file's values attached under the file's stem."""
    from meshlevel.errors import UsageError
    from meshlevel.io import read_field

    if spec in surface.fields:
        return spec
    if os.path.exists(spec):
        name, fpath = field_file_name(spec)
        surface.add_field(name, read_field(fpath, n_vertices=surface.n_vertices))
        return name
    raise UsageError(f"{option} {spec}: no such field in the mesh (fields: {', '.join(surface.fields) or 'none'}) "
                     "and no such file")


def write_vertex_data(surface, name: str, values, output: str) -> None:
    """One per-vertex result: alone in a data file, or as a field of a copy of the mesh."""
    from meshlevel.io import is_data_path, write_field, write_surface

    if is_data_path(output):
        write_field(values, output)
    else:
        out = surface.copy()
        out.add_field(name, values, "vector" if getattr(values, "ndim", 1) == 2 else "scalar")
        write_surface(out, output)


@main.command("gradient")
@click.argument("input", type=click.Path(dir_okay=False))
@click.argument("output", type=click.Path(dir_okay=False))
@click.option("--field", required=True, metavar="NAME|FILE", help="The field to differentiate (a field or a data file).")
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE", help="Side-car per-vertex data.")
@click.option("--angle", is_flag=True, help="The field is an angle: differentiated as one (no jump at the wrap).")
@click.option("--units", type=click.Choice(ANGLE_UNITS), default="radians", show_default=True, help="Units of an angle.")
@click.option("-q", "--quiet", is_flag=True, help="No messages on stderr.")
def gradient(input, output, field, field_files, angle, units, quiet):
    """The intrinsic gradient per vertex (#V by 3, tangent to the surface) of a field of INPUT.

    OUTPUT is a data file (.npy .txt .csv .func.gii ...) of three columns, or a mesh file carrying
    the field NAME_gradient.
    """
    from meshlevel.retinotopy import vertex_gradient

    talk = Talk(quiet)
    surface = load_surface(input, field_files)
    name = field_or_file(surface, field, "--field")
    g = vertex_gradient(surface.vertices, surface.faces, surface.fields[name], angle=angle, units=units)
    write_vertex_data(surface, f"{name}_gradient", g, output)
    norm = (g**2).sum(axis=1) ** 0.5
    talk.say(f"wrote {output}: |∇{name}| mean {norm.mean():.4g}, max {norm.max():.4g}")


def timing_and_flow(flow, beta, epsilon, kappa, time_, fwhm, steps, dt, integrator):
    """(Flow, TimeSpec) from the smoothing options, or (None, None) when no time was given."""
    from meshlevel.errors import ParameterError, UsageError
    from meshlevel.flows import Flow
    from meshlevel.options import TimeSpec

    if time_ is None and fwhm is None and steps is None and dt is None:
        if flow is not None or beta is not None or epsilon is not None or kappa is not None:
            raise UsageError("smoothing options need --time, --fwhm or --steps with --dt")
        return None, None
    flags = {"time": "--time", "fwhm": "--fwhm", "steps": "--steps", "dt": "--dt", "integrator": "--integrator"}
    try:
        timing = TimeSpec(time=time_, fwhm=fwhm, steps=steps, dt=dt, integrator=integrator)
    except ParameterError as err:
        raise UsageError(err.named(flags.get(err.parameter, err.parameter))) from None
    name = flow or ("beltrami" if beta is not None else "tv" if epsilon is not None
                    else "perona-malik" if kappa is not None else "heat")
    kw = {k: v for k, v in (("beta", beta), ("epsilon", epsilon), ("kappa", kappa)) if v is not None}
    return Flow(name, **kw), timing


@main.command("vfs")
@click.argument("mesh", type=click.Path(dir_okay=False))
@click.argument("output", type=click.Path(dir_okay=False))
@click.option("--polar-angle", "polar", required=True, metavar="NAME|FILE", help="Polar-angle map (an angle).")
@click.option("--eccentricity", "ecc", required=True, metavar="NAME|FILE", help="Eccentricity map.")
@click.option("--units", type=click.Choice(ANGLE_UNITS), default="radians", show_default=True,
              help="Units of the polar angle.")
@click.option("--flow", type=click.Choice(FLOWS), default=None, help="Smoothing flow (default heat when a time is given).")
@click.option("--beta", type=float, default=None, help="Beltrami β (selects beltrami).")
@click.option("--epsilon", type=float, default=None, help="TV ε (selects tv).")
@click.option("--kappa", type=float, default=None, help="Perona–Malik K (selects perona-malik).")
@click.option("--time", "time_", type=float, default=None, help="Smoothing time (world units²).")
@click.option("--fwhm", type=float, default=None, help="Smoothing time as a heat FWHM (world units).")
@click.option("--steps", type=int, default=None, help="Number of steps (with --dt or --time).")
@click.option("--dt", type=float, default=None, help="Step size.")
@click.option("--integrator", type=click.Choice(INTEGRATORS), default="auto", show_default=True, help="Time integrator.")
@click.option("--smooth", "smoothing", type=click.Choice(VFS_SMOOTHING), default="phases", show_default=True,
              help="Smooth the phase maps (as angles) or the two gradient fields (as tangent vectors).")
@click.option("-q", "--quiet", is_flag=True, help="No messages on stderr.")
def vfs(mesh, output, polar, ecc, units, flow, beta, epsilon, kappa, time_, fwhm, steps, dt, integrator, smoothing,
        quiet):
    """The visual field sign per vertex: sin of the angle from ∇eccentricity to ∇polar-angle about the
    outward normal (its sign is sign det(∇ρ, ∇θ, n)).

    Without smoothing options, from the raw maps. OUTPUT: a data file holding the one field, or a
    mesh file carrying the field "vfs".

    \b
    Examples:
      meshlevel vfs lh.white lh.vfs.mgh --polar-angle lh.polar.mgh --eccentricity lh.ecc.mgh
      meshlevel vfs lh.white lh.vfs.mgh --polar-angle lh.polar.mgh --eccentricity lh.ecc.mgh --fwhm 7
      meshlevel vfs lh.white vfs.npy --polar-angle pa.npy --eccentricity ecc.npy --smooth gradients --time 1
    """
    from meshlevel.retinotopy import visual_field_sign_maps

    talk = Talk(quiet)
    fl, timing = timing_and_flow(flow, beta, epsilon, kappa, time_, fwhm, steps, dt, integrator)
    surface = load_surface(mesh, ())
    p = field_or_file(surface, polar, "--polar-angle")
    e = field_or_file(surface, ecc, "--eccentricity")
    sign, _ = visual_field_sign_maps(surface, p, e, flow=fl, timing=timing, smoothing=smoothing, units=units)
    write_vertex_data(surface, "vfs", sign, output)
    how = "raw maps" if fl is None else f"{smoothing} smoothed with {fl.name}"
    talk.say(f"wrote {output}: visual field sign ({how}); {100 * float((sign > 0).mean()):.1f}% positive, "
             f"{100 * float((sign < 0).mean()):.1f}% negative")
