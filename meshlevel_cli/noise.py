"""meshlevel noise: reproducible Gaussian noise on a field."""

from __future__ import annotations

import click

from meshlevel.errors import UsageError
from meshlevel.noise import add_noise

from .loading import command_plan, load_surface
from .results import check_field_output, write_result
from .talk import Talk


@click.command(context_settings={"max_content_width": 100})
@click.argument("input", type=click.Path())
@click.argument("output", type=click.Path())
@click.option("--field", "field", required=True, metavar="NAME", help="Field to add noise to.")
@click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE", help="Side-car per-vertex data.")
@click.option("--sigma", type=float, required=True, help="Noise standard deviation (field units).")
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed (same seed, same noise).")
@click.option("-q", "--quiet", is_flag=True)
def noise(input, output, field, field_files, sigma, seed, quiet):
    """Add reproducible Gaussian noise to a field of INPUT; write OUTPUT (mesh or data file).

    Colour (rgb) fields are clipped to [0, 1] after the noise."""
    import numpy as np

    talk = Talk(quiet)
    if seed < 0:  # numpy's generators take seeds ≥ 0
        raise UsageError(f"--seed must be an integer ≥ 0, got {seed}")
    plan = command_plan([input], field_files, writes={"OUTPUT": output})
    check_field_output(output, [field], "noisy")
    with plan.commit_on_success():
        surface, _ = load_surface(input, field_files)
        if field not in surface.fields:
            raise UsageError(f"no field '{field}' in the input (fields: {', '.join(surface.fields) or 'none'})")
        surface.fields[field] = add_noise(surface.fields[field], sigma, seed)
        if surface.kind(field) == "rgb":
            surface.fields[field] = np.clip(surface.fields[field], 0, 1)
        write_result(surface, [field], output, plan.temp(output))
    talk.say(f"wrote {output}: '{field}' + N(0, {sigma:g}²), seed {seed}")
