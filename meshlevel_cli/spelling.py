"""How the command line spells the library's parameters: flags in messages, whether a flag was given.

Light on purpose (click and meshlevel.errors only): the command group reads it for every failure,
before and without any command module.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

import click
from click.core import ParameterSource

from meshlevel.errors import UsageError

#: Library parameter names whose flag is not ``--`` + the name with dashes.
_FLAG_OF = {"fields": "--field", "like": "--like", "name": "--flow", "coupled": "--coupled",
            "grid": "--like", "time_": "--time", "every": "--snapshot-every", "vrange": "--range",
            "theta": "--angle", "smoothing": "--smooth"}


def flag_of(parameter: str) -> str:
    """The flag that sets a library parameter (``voxel_size`` → ``--voxel-size``)."""
    return _FLAG_OF.get(parameter, "--" + parameter.replace("_", "-"))


def command_flags(command: click.Command | None) -> dict[str, str]:
    """Parameter name → flag of a command's options (its longest spelling: ``smoothing`` → ``--smooth``)."""
    if command is None:
        return {}
    return {p.name: max(p.opts, key=len) for p in command.params
            if isinstance(p, click.Option) and p.name and p.opts}


def flag_message(err, command: click.Command | None = None) -> str:
    """A ParameterError's message naming the flag instead of the library parameter (the flag of
    ``command`` when it has an option of that name, else :func:`flag_of`'s)."""
    flags = command_flags(command)
    return spell_flags(err.named(lambda n: flags.get(n) or flag_of(n)), command)


def spell_flags(text: str, command: click.Command | None) -> str:
    """``text`` with every library parameter name of two or more words that is an option of
    ``command`` (``allow_nonmanifold``, ``until_std``) spelled as its flag (``--allow-nonmanifold``).
    One-word names (``time``, ``band``) are ordinary words and stay; so does a name inside a path
    or another word (``my_voxel_size.ply``)."""
    flags = {n: f for n, f in command_flags(command).items() if "_" in n.strip("_")}
    if not flags:
        return text
    pattern = r"(?<![\w/.\-])(" + "|".join(map(re.escape, sorted(flags, key=len, reverse=True))) + r")(?![\w/\-])"
    return re.sub(pattern, lambda m: flags[m.group(1)], text)


def given(ctx: click.Context, name: str) -> bool:
    """Whether the user set the parameter ``name`` (on the command line or by environment)."""
    src = ctx.get_parameter_source(name)
    return src in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT)


def spelling(ctx: click.Context, name: str) -> str:
    """How the command spells the parameter ``name`` (its longest option string)."""
    for p in ctx.command.params:
        if p.name == name:
            return max(p.opts, key=len) if p.opts else name.upper()
    return flag_of(name)


def refuse_unused(ctx: click.Context, names: Iterable[str], where: str) -> None:
    """UsageError for the first of ``names`` the user gave: it would be ignored ``where``."""

    for name in names:
        if given(ctx, name):
            raise UsageError(f"{spelling(ctx, name)} does not apply to {where}")
