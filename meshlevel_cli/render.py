"""`meshlevel render`: pictures of fields on surfaces (PNG), a strip of panels, or an animated GIF."""

from __future__ import annotations

import os

import click

from meshlevel import render as rd
from meshlevel.convert.extract import extract_surface
from meshlevel.errors import ParameterError, UsageError
from meshlevel.io import is_volume_path, read_field, read_surface
from meshlevel.io.levelset import read_levelset
from meshlevel.vocabulary import ANGLE_UNITS, RENDER_VIEWS

from .loading import command_plan, parse_field_file
from .spelling import flag_of
from .talk import Talk

#: The library's parameter names and the flags that set them.
FLAGS = {"size": "--size", "vrange": "--range", "cmap": "--cmap", "view": "--view", "fps": "--fps",
         "columns": "--columns"}


def parse_pair(text: str | None, sep: str, what: str, kind=float):
    """'A<sep>B' as two numbers, or None; a UsageError naming the option otherwise."""

    if text is None:
        return None
    parts = text.lower().split(sep)
    try:
        if len(parts) != 2:
            raise ValueError
        return kind(parts[0]), kind(parts[1])
    except ValueError:
        raise UsageError(f"{what} must be two numbers as A{sep}B, got '{text}'") from None


def read_input(path: str, field_files: tuple[str, ...]):
    """A mesh with its fields and the named side-car fields, or a level set's marching-cubes surface."""

    if is_volume_path(path):

        ls = read_levelset(path)
        surface = extract_surface(ls, fields=list(ls.fields))
        surface.source = path
    else:
        surface = read_surface(path)
    for spec in field_files:
        name, fpath = parse_field_file(spec)
        surface.add_field(name, read_field(fpath, n_vertices=surface.n_vertices))
    return surface


@click.command("render", context_settings={"max_content_width": 100})
@click.argument("paths", nargs=-1, required=True, metavar="INPUT... OUT")
@click.option("--field", "fields", multiple=True, metavar="NAME", help="Field to draw (repeatable with --grid).")
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE",
              help="Side-car per-vertex data to draw (.npy .txt .csv .func.gii .shape.gii curv .mgh).")
@click.option("--view", default="lateral", show_default=True, metavar="|".join(RENDER_VIEWS) + "|AZ,EL",
              help="Camera: a named view (RAS axes; lateral by the mesh's side of x = 0) "
                   "or azimuth,elevation in degrees.")
@click.option("--cmap", default=None, metavar="NAME",
              help="matplotlib colour map (default viridis; twilight for angles).")
@click.option("--range", "vrange", default=None, metavar="LO,HI", help="Colour range (default: min,max of all panels).")
@click.option("--size", default="800x600", show_default=True, metavar="WxH", help="Picture size in pixels.")
@click.option("--grid", is_flag=True, help="Several fields or inputs side by side, one view and one range.")
@click.option("--columns", type=int, default=None, metavar="N", help="With --grid: panels per row (default: one row).")
@click.option("--title", "titles", multiple=True, metavar="TEXT", help="Panel titles in order (default: field names).")
@click.option("--angle", "angles", multiple=True, metavar="NAME", help="This field is an angle: cyclic colour map.")
@click.option("--units", type=click.Choice(ANGLE_UNITS), default="radians", show_default=True,
              help="Units of --angle fields.")
@click.option("--label", default="", help="Colour bar label.")
@click.option("--no-shading", is_flag=True, help="The colour map's colours unshaded.")
@click.option("--fps", type=float, default=4.0, show_default=True, help="Frames per second of an OUT.gif.")
@click.option("-q", "--quiet", is_flag=True, help="No messages on stderr.")
def render(paths, fields, field_files, view, cmap, vrange, size, grid, columns, titles, angles, units, label,
           no_shading, fps, quiet):
    """Draw fields of INPUT (meshes, or level sets through their marching-cubes surface) into OUT; an INPUT
    without fields is drawn as bare geometry (shaded grey, no colour bar).

    \b
    OUT.png: one panel, or with --grid one panel per field and input, side by side.
    OUT.gif: every panel is a frame of an animation (one range), e.g. the
             numbered frames `smooth --snapshot-every` writes.
    """

    talk = Talk(quiet)
    if len(paths) < 2:
        raise UsageError("render needs INPUT... and OUT")
    *inputs, out = paths
    plan = command_plan(inputs, field_files, writes={"OUT": out})
    gif = out.lower().endswith(".gif")
    if not (gif or out.lower().endswith(".png")):
        raise UsageError(f"OUT must be a .png or .gif file, got {out}")
    rd.check_renderer()
    size_wh = parse_pair(size, "x", "--size", int)
    rng = parse_pair(vrange, ",", "--range")
    cam = view if view in RENDER_VIEWS else parse_pair(view, ",", "--view")

    panels, drawn = [], set()
    for path in inputs:
        surface = read_input(path, field_files)
        names = list(dict.fromkeys([*fields, *(parse_field_file(s)[0] for s in field_files)])) or list(surface.fields)
        if not names:  # no field given and none carried: the bare geometry, shaded
            panels.append(rd.panel_of_geometry(surface, "" if len(inputs) == 1 else os.path.basename(path)))
            continue
        drawn.update(names)
        for name in names:
            kind = "angle" if name in angles else None
            title = name if len(inputs) == 1 else f"{os.path.basename(path)}: {name}"
            panels.append(rd.panel_from_surface(surface, name, kind=kind, title=title, units=units))
    unknown = [a for a in angles if a not in drawn]
    if unknown:
        raise UsageError(f"--angle {unknown[0]}: no such field is drawn ({', '.join(sorted(drawn))})")
    if titles:
        if len(titles) != len(panels):
            raise UsageError(f"{len(titles)} --title for {len(panels)} panels")
        for p, t in zip(panels, titles):
            p.title = t
    if all(p.kind == "geometry" for p in panels):
        for flag, value in (("--range", vrange), ("--cmap", cmap), ("--label", label)):
            if value:
                raise UsageError(f"{flag} colours a field, and no field is drawn (bare geometry)")
    if len(panels) > 1 and not (grid or gif):
        raise UsageError(f"{len(panels)} panels ({', '.join(p.title for p in panels)}): pick one with --field, "
                         "or put them side by side with --grid")
    options = {"view": cam, "cmap": cmap, "vrange": rng, "size": size_wh, "shading": not no_shading, "label": label,
               "columns": columns}
    try:
        if gif:  # before any frame is drawn: the frame rate and the frames' memory
            rd.check_gif(len(panels), size_wh, fps)
        with plan.commit_on_success():
            _draw(panels, plan.temp(out), gif, fps, options)
    except ParameterError as err:
        raise UsageError(err.named(lambda n: FLAGS.get(n, flag_of(n)))) from None

    rng_drawn = rd.value_range(panels, rng)
    talk.say(f"wrote {out}: {len(panels)} {'frames' if gif else 'panel(s)'}, "
             + ("bare geometry (no field)" if all(p.kind == "geometry" for p in panels) else f"range {rng_drawn}"))


def _draw(panels, target: str, gif: bool, fps: float, options: dict) -> None:
    """Write the panels to ``target``: one PNG, or a GIF of one frame per panel (one range)."""

    if gif:
        options["vrange"] = rd.value_range(panels, options["vrange"])
        frames = [rd.render_image([p], **options)[0] for p in panels]
        rd.write_gif(target, frames, fps=fps)
    else:
        rd.render_png(target, panels, **options)
