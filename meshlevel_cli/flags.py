"""Flags shared by several commands, and what they build: a Flow, a TimeSpec, a GridSpec.

Each group of options is one decorator (``time_options``, ``grid_options``, …) so that every command
spells a flag the same way, and each group is turned into the library's validated object in one
function. Two rules hold for every command:

* a flag the user gave is never ignored: :func:`refuse_unused` names any given flag that the chosen
  path does not read (``--mass`` on a level set, ``--beta`` under ``--flow tv``);
* a flow parameter given without ``--flow`` selects its flow (``--beta`` → beltrami, ``--epsilon`` →
  tv, ``--kappa``/``--pm-kind`` → perona-malik); one contradicting ``--flow`` is a usage error.

Library errors that name a parameter (:class:`meshlevel.errors.ParameterError`) are reported with the
flag that set it (:func:`flag_message`), and a library parameter named in the text of any other message
(``allow_nonmanifold``) is spelled as the command's flag (:func:`spell_flags`).
"""

from __future__ import annotations

from collections.abc import Callable

import click

from meshlevel.errors import ParameterError, UsageError
from meshlevel.flows import Flow
from meshlevel.geometry.grid import parse_memory_size
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.vocabulary import (
    BACKENDS,
    COLOR_MODES,
    DEFAULT_BETA,
    DEFAULT_EPSILON,
    DEFAULT_KAPPA,
    DEFAULT_OPERATOR,
    DEFAULT_PM_KIND,
    ENGINES,
    FLOW_PARAMETERS,
    FLOWS,
    HEAT_ONLY_OPERATORS,
    INTEGRATORS,
    MASSES,
    OPERATORS,
    PM_KINDS,
    SCHEMES,
    SIGN_METHODS,
)

from .spelling import given, spelling


def compose(*decorators: Callable) -> Callable:
    def apply(f: Callable) -> Callable:
        for d in reversed(decorators):
            f = d(f)
        return f

    return apply


def field_options(what: str = "smooth") -> Callable:
    return compose(
        click.option("--field", "fields", multiple=True, metavar="NAME",
                     help=f"Field to {what} (repeatable; default: all)."),
        click.option("--field-file", "field_files", multiple=True, metavar="[NAME=]FILE",
                     help="Side-car per-vertex data (.npy .txt .csv .func.gii .shape.gii .label.gii curv .mgh "
                          ".annot); the name defaults to the file's stem."),
    )


flow_options = compose(
    click.option("--flow", type=click.Choice(FLOWS), default="heat", show_default=True,
                 help="The PDE (a flow parameter given alone selects its flow: --beta beltrami, --epsilon tv, "
                      "--kappa perona-malik)."),
    click.option("--beta", type=float, default=DEFAULT_BETA, show_default=True,
                 help="Beltrami aspect ratio β (0: heat; large: L1/TV-like)."),
    click.option("--epsilon", type=float, default=DEFAULT_EPSILON, show_default=True,
                 help="TV regularization ε of |∇u|."),
    click.option("--kappa", type=float, default=DEFAULT_KAPPA, show_default=True,
                 help="Perona–Malik contrast K (field units per world unit)."),
    click.option("--pm-kind", type=click.Choice(PM_KINDS), default=DEFAULT_PM_KIND, show_default=True,
                 help="Perona–Malik conductance exp(−s²/K²) or 1/(1 + s²/K²)."),
    click.option("--coupled/--uncoupled", "coupled", default=None,
                 help="Nonlinear flows on a field of several channels: one metric (Beltrami) or gradient norm (TV, "
                      "Perona–Malik) over all channels, or each channel its own. Default: the frames of a time "
                      "series (a data file of several columns) each their own; a vector's or colour's together."),
    click.option("--color-mode", type=click.Choice(COLOR_MODES), default="coupled", show_default=True,
                 help="RGB fields: coupled channels, or brightness + chromaticity on the sphere."),
)

time_options = compose(
    click.option("--time", "time_", type=float, default=None, help="Total time T (world units²; heat σ² = 2T)."),
    click.option("--fwhm", type=float, default=None,
                 help="Heat-equivalent time as a Gaussian FWHM in world units (mm): FWHM = 4√(ln2·T)."),
    click.option("--steps", type=int, default=None, help="Number of steps (with --dt, or with --time/--fwhm)."),
    click.option("--dt", type=float, default=None,
                 help="Step size (with --steps, or with --time/--fwhm; default: automatic)."),
    click.option("--until-std", type=float, default=None,
                 help="Stop when the std over --region falls to this value (meshes; --time caps it)."),
    click.option("--region", type=click.Path(), default=None, help="Vertex indices (or a 0/1 mask) for --until-std."),
    click.option("--integrator", type=click.Choice(INTEGRATORS), default="auto", show_default=True,
                 help="Time integrator (auto: chebyshev for heat given a time, explicit or semi-implicit otherwise)."),
    click.option("--order", type=click.IntRange(1, 2), default=2, show_default=True,
                 help="1: Euler / backward Euler; 2: SSP-RK2 / BDF2."),
    click.option("--clamp", is_flag=True,
                 help="Clamp explicit updates to the neighbourhood min–max (discrete maximum principle)."),
)

#: The parameters of ``time_options``.
TIME_FLAGS = ("time_", "fwhm", "steps", "dt", "until_std", "region", "integrator", "order", "clamp")


class VoxelSize(click.ParamType):
    """``--voxel-size``: a number, or ``auto-thin`` (three voxels across the mesh's thinnest part)."""

    name = "voxel_size"

    def convert(self, value, param, ctx):
        if isinstance(value, float) or value == "auto-thin":
            return value
        try:
            return float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is neither a number nor auto-thin", param, ctx)

    def get_metavar(self, param, ctx=None) -> str:
        return "H|auto-thin"


def grid_options(default_band: str) -> Callable:
    return compose(
        click.option("--voxel-size", type=VoxelSize(), default=None,
                     help="Voxel edge in world units (default: from the mesh); auto-thin: three voxels across the "
                          "thinnest part, measured from the mesh."),
        click.option("--resolution", type=int, default=None,
                     help="Voxels along the longest side instead of --voxel-size."),
        click.option("--band", type=float, default=None, help=f"Band half-width in voxels (default {default_band})."),
        click.option("--engine", type=click.Choice(ENGINES), default="auto", show_default=True,
                     help="Exact-distance engine: the thesis's triangle scatter (octree, compiled), libigl's AABB tree "
                          "(igl), or embree: igl's closest points with Embree ray-vote signs (auto: by a cost model)."),
        click.option("--sign", type=click.Choice(SIGN_METHODS), default="auto", show_default=True,
                     help="Inside/outside test (auto: by what the mesh check finds)."),
        click.option("--max-memory", default=None, metavar="SIZE", help="Memory allowed for dense volumes, e.g. 16G."),
    )


#: The parameters of ``grid_options``.
GRID_FLAGS = ("voxel_size", "resolution", "band", "engine", "sign", "max_memory")

mesh_operator_options = compose(
    click.option("--operator", type=click.Choice(OPERATORS), default=DEFAULT_OPERATOR, show_default=True,
                 help="Mesh operator: cotangent FEM, the thesis's local quadratic fit (parametric), or the "
                      f"intrinsic-Delaunay Laplacian; {' and '.join(o for o in OPERATORS if o in HEAT_ONLY_OPERATORS)} "
                      "serve heat only. Default under --backend auto: the one the mesh's quality asks for."),
    click.option("--mass", type=click.Choice(MASSES), default="voronoi", show_default=True,
                 help="Lumped mass (cotangent operator)."),
)

backend_option = click.option(
    "--backend", type=click.Choice(BACKENDS), default="auto", show_default=True,
    help="Meshes: on the mesh, on its level set (converted, smoothed, sampled back), or both and their difference "
         "(auto: by the mesh's quality; a level-set option such as --voxel-size selects implicit).")

scheme_option = click.option(
    "--scheme", type=click.Choice(SCHEMES), default=None,
    help="Level-set space discretization: closest-point (default on surfaces) or projection (volume data).")

report_option = click.option("--report", "report_path", type=click.Path(), default=None,
                             help="Write a JSON report here.")
quiet_option = click.option("-q", "--quiet", is_flag=True,
                            help="No messages on stderr (warnings and transfer errors still shown).")


def build_flow(ctx: click.Context, flow: str, beta: float, epsilon: float, kappa: float, pm_kind: str,
               coupled: bool | None):
    """The Flow the flags ask for (module header: parameters select their flow, contradictions refuse)."""

    params = [p for p in FLOW_PARAMETERS if given(ctx, p)]
    implied = sorted({FLOW_PARAMETERS[p] for p in params})
    if len(implied) > 1:
        shown = ", ".join(spelling(ctx, p) for p in params)
        raise UsageError(f"{shown} belong to different flows ({', '.join(implied)}): give one flow's parameters")
    if given(ctx, "flow"):
        for p in params:
            if FLOW_PARAMETERS[p] != flow:
                raise UsageError(f"{spelling(ctx, p)} is a parameter of the {FLOW_PARAMETERS[p]} flow, "
                                 f"not of --flow {flow}")
    elif implied:
        flow = implied[0]
    if coupled is not None and flow == "heat":
        shown = "--coupled" if coupled else "--uncoupled"
        raise UsageError(f"{shown} applies to the nonlinear flows: heat's channels never interact")
    return Flow(flow, beta=beta, epsilon=epsilon, kappa=kappa, pm_kind=pm_kind, coupled=coupled)


def build_timing(ctx: click.Context, time_, fwhm, steps, dt, until_std, region, integrator, order, clamp):
    """The TimeSpec of the time flags, validated before any file is read.

    ``region`` is a path here: the TimeSpec is checked with a stand-in region, and the caller
    replaces it with the vertex indices once the mesh is read (:func:`with_region`).
    """
    import numpy as np

    if given(ctx, "order") and integrator == "chebyshev":
        raise UsageError("--order does not apply to --integrator chebyshev (it is exact in time)")
    if clamp and integrator in ("semi-implicit", "chebyshev"):
        raise UsageError(f"--clamp clamps explicit steps; it does not apply to --integrator {integrator}")
    stand_in = np.arange(2) if region is not None else None
    return TimeSpec(time=time_, fwhm=fwhm, steps=steps, dt=dt, integrator=integrator, order=order, clamp=clamp,
                    until_std=until_std, region=stand_in)


def build_grid(voxel_size, resolution, band, engine, sign, max_memory, like=None, margin=None):
    """The GridSpec of the grid flags (``max_memory`` as typed: '16G')."""

    try:
        limit = parse_memory_size(max_memory) if max_memory is not None else None
    except (UsageError, OverflowError):  # OverflowError: '1e999', a float infinity has no integer of bytes
        raise ParameterError("max_memory", f"must be a finite memory size > 0 such as 500M, 8G or 16GiB, got "
                                           f"{max_memory!r}") from None
    return GridSpec(voxel_size=voxel_size, resolution=resolution, like=like, margin=margin, band=band, engine=engine,
                    sign=sign, max_memory=limit)
