"""`meshlevel gradient` and `meshlevel vfs`: intrinsic gradients and the visual field sign."""

from __future__ import annotations

import os

import click

from meshlevel.errors import UsageError
from meshlevel.io import is_data_path, read_field, write_field, write_surface
from meshlevel.options import TimeSpec
from meshlevel.retinotopy import vertex_gradient, visual_field_sign_maps
from meshlevel.vocabulary import (
    ANGLE_UNITS,
    DEFAULT_BETA,
    DEFAULT_EPSILON,
    DEFAULT_KAPPA,
    DEFAULT_PM_KIND,
    ECCENTRICITY_UNITS,
    FLOWS,
    INTEGRATORS,
    VFS_SMOOTHING,
)

from .flags import build_flow
from .loading import command_plan, load_surface, parse_field_file
from .spelling import given
from .talk import Talk


def field_or_file(surface, spec: str, option: str) -> str:
    """The name of a field of the mesh, or of a data file's values attached under the file's stem."""

    if spec in surface.fields:
        return spec
    if os.path.exists(spec):
        name, fpath = parse_field_file(spec)
        surface.add_field(name, read_field(fpath, n_vertices=surface.n_vertices))
        return name
    raise UsageError(f"{option} {spec}: no such field in the mesh (fields: {', '.join(surface.fields) or 'none'}) "
                     "and no such file")


def write_vertex_data(surface, name: str, values, output: str, target: str) -> None:
    """One per-vertex result: alone in a data file, or as a field of a copy of the mesh."""

    if is_data_path(output):
        write_field(values, target)
    else:
        out = surface.copy()
        out.add_field(name, values, "vector" if getattr(values, "ndim", 1) == 2 else "scalar")
        write_surface(out, target)


@click.command("gradient", context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path())
@click.argument("output", type=click.Path())
@click.option("--field", required=True, metavar="NAME|FILE",
              help="The field to differentiate (a field or a data file).")
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE", help="Side-car per-vertex data.")
@click.option("--angle", is_flag=True,
              help="The field is an angle or a phase (polar angle, phase-encoded eccentricity): differentiated from "
                   "wrapped differences (no jump at the wrap).")
@click.option("--units", type=click.Choice(ANGLE_UNITS), default="radians", show_default=True,
              help="Units of an angle.")
@click.option("-q", "--quiet", is_flag=True, help="No messages on stderr.")
def gradient(input, output, field, field_files, angle, units, quiet):
    """The intrinsic gradient per vertex (#V by 3, tangent to the surface) of a field of INPUT.

    OUTPUT is a data file (.npy .txt .csv .func.gii ...) of three columns, or a mesh file carrying
    the field NAME_gradient.
    """

    talk = Talk(quiet)
    plan = command_plan([input], field_files, {"--field": field if os.path.exists(field) else None},
                        {"OUTPUT": output})
    with plan.commit_on_success():
        surface, _ = load_surface(input, field_files)
        name = field_or_file(surface, field, "--field")
        g = vertex_gradient(surface.vertices, surface.faces, surface.fields[name], angle=angle, units=units)
        write_vertex_data(surface, f"{name}_gradient", g, output, plan.temp(output))
    norm = (g**2).sum(axis=1) ** 0.5
    talk.say(f"wrote {output}: |∇{name}| mean {norm.mean():.4g}, max {norm.max():.4g}")


def timing_and_flow(ctx, flow, beta, epsilon, kappa, time_, fwhm, steps, dt, integrator):
    """(Flow, TimeSpec) from the smoothing options, or (None, None) when no time was given."""

    if time_ is None and fwhm is None and steps is None and dt is None:
        flow_flags = [n for n in ("flow", "beta", "epsilon", "kappa", "integrator") if given(ctx, n)]
        if flow_flags:
            raise UsageError(f"--{flow_flags[0]} smooths: it needs --time, --fwhm or --steps with --dt")
        return None, None
    timing = TimeSpec(time=time_, fwhm=fwhm, steps=steps, dt=dt, integrator=integrator)
    return build_flow(ctx, flow, beta, epsilon, kappa, DEFAULT_PM_KIND, None), timing


@click.command("vfs", context_settings={"max_content_width": 100})
@click.argument("mesh", type=click.Path())
@click.argument("output", type=click.Path())
@click.option("--polar-angle", "polar", required=True, metavar="NAME|FILE", help="Polar-angle map (an angle).")
@click.option("--eccentricity", "ecc", required=True, metavar="NAME|FILE",
              help="Eccentricity map (a visual angle, or a ring stimulus's phase: --eccentricity-units).")
@click.option("--polar-angle-units", "--units", "units", type=click.Choice(ANGLE_UNITS), default="radians",
              show_default=True, help="Units of the polar angle (always an angle).")
@click.option("--eccentricity-units", "ecc_units", type=click.Choice(ECCENTRICITY_UNITS), default="degrees",
              show_default=True,
              help="What the eccentricity map holds: a visual angle in degrees or radians (a number, smoothed as one), "
                   "or a phase (phase: radians, phase-degrees: degrees) of phase-encoded retinotopy, smoothed as a "
                   "unit vector and differentiated from wrapped differences like the polar angle.")
@click.option("--flow", type=click.Choice(FLOWS), default="heat", show_default=True,
              help="Smoothing flow (a parameter given alone selects its flow).")
@click.option("--beta", type=float, default=DEFAULT_BETA, show_default=True, help="Beltrami β (selects beltrami).")
@click.option("--epsilon", type=float, default=DEFAULT_EPSILON, show_default=True, help="TV ε (selects tv).")
@click.option("--kappa", type=float, default=DEFAULT_KAPPA, show_default=True,
              help="Perona–Malik K (selects perona-malik).")
@click.option("--time", "time_", type=float, default=None, help="Smoothing time (world units²).")
@click.option("--fwhm", type=float, default=None, help="Smoothing time as a heat FWHM (world units).")
@click.option("--steps", type=int, default=None, help="Number of steps (with --dt or --time).")
@click.option("--dt", type=float, default=None, help="Step size.")
@click.option("--integrator", type=click.Choice(INTEGRATORS), default="auto", show_default=True,
              help="Time integrator.")
@click.option("--smooth", "smoothing", type=click.Choice(VFS_SMOOTHING), default="phases", show_default=True,
              help="Smooth the phase maps (as angles) or the two gradient fields (as tangent vectors).")
@click.option("-q", "--quiet", is_flag=True, help="No messages on stderr.")
@click.pass_context
def vfs(ctx, mesh, output, polar, ecc, units, ecc_units, flow, beta, epsilon, kappa, time_, fwhm, steps, dt, integrator,
        smoothing, quiet):
    """The visual field sign per vertex: sin of the angle from ∇eccentricity to ∇polar-angle about the
    outward normal (its sign is sign det(∇ρ, ∇θ, n)).

    Without smoothing options, from the raw maps. OUTPUT: a data file holding the one field, or a
    mesh file carrying the field "vfs".

    \b
    Examples:
      meshlevel vfs lh.white lh.vfs.mgh --polar-angle lh.polar.mgh --eccentricity lh.ecc.mgh
      meshlevel vfs lh.white lh.vfs.mgh --polar-angle lh.polar.mgh --eccentricity lh.ecc.mgh --fwhm 7
      meshlevel vfs lh.white vfs.npy --polar-angle pa.npy --eccentricity ecc.npy --smooth gradients --time 1
      meshlevel vfs lh.white vfs.npy --polar-angle wedge.npy --eccentricity ring.npy --eccentricity-units phase --fwhm 7
    """

    talk = Talk(quiet)
    plan = command_plan([mesh], (), {"--polar-angle": polar if os.path.exists(polar) else None,
                                     "--eccentricity": ecc if os.path.exists(ecc) else None}, {"OUTPUT": output})
    fl, timing = timing_and_flow(ctx, flow, beta, epsilon, kappa, time_, fwhm, steps, dt, integrator)
    if fl is None and given(ctx, "smoothing"):
        raise UsageError("--smooth chooses what is smoothed: it needs --time, --fwhm or --steps with --dt")
    with plan.commit_on_success():
        surface, _ = load_surface(mesh, ())
        p = field_or_file(surface, polar, "--polar-angle")
        e = field_or_file(surface, ecc, "--eccentricity")
        sign, _ = visual_field_sign_maps(surface, p, e, flow=fl, timing=timing, smoothing=smoothing, units=units,
                                         eccentricity_units=ecc_units)
        write_vertex_data(surface, "vfs", sign, output, plan.temp(output))
    how = "raw maps" if fl is None else f"{smoothing} smoothed with {fl.name}"
    how += "; eccentricity as a phase" if ecc_units.startswith("phase") else "; eccentricity as a number"
    talk.say(f"wrote {output}: visual field sign ({how}); {100 * float((sign > 0).mean()):.1f}% positive, "
             f"{100 * float((sign < 0).mean()):.1f}% negative")
