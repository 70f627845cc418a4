"""Options that travel together, each set validated once where it is built.

TimeSpec
    How long a flow runs and how time is advanced: a time (or a heat FWHM),
    or steps of dt, or until a region's standard deviation falls to a value;
    the integrator, its order and the clamp.
GridSpec
    On which grid a level set is built: a voxel size, a resolution or an
    exact reference grid; the band's half-width; the distance engine, the
    sign method and the memory cap.

Both are frozen: build one (the CLI builds it from its flags), pass it down,
derive a changed copy with :func:`dataclasses.replace` (which validates
again). A bad value raises :class:`meshlevel.errors.ParameterError` naming
the parameter as it is spelled here; the CLI maps that to its flag.

Work that cannot end is refused before it starts: a TimeSpec whose steps
are fixed (``steps``, or a time with ``dt``) may not exceed MAX_STEPS (the
integrator refuses, in turn, a resolved plan whose estimated cost is beyond
hours: meshlevel.integrate); :meth:`GridSpec.grid_for` refuses a grid whose
voxels would not fit in memory (a voxel size far below the mesh's size)
or that has too few voxels across the mesh for a surface to be found in it.

See also: meshlevel.vocabulary (the choices), meshlevel.integrate,
meshlevel.geometry.grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from .errors import DataError, ParameterError
from .geometry.check import check_mesh
from .geometry.grid import AUTO_THIN, THIN_VOXELS, default_max_memory, format_bytes, grid_for_mesh, thin_voxel_size
from .vocabulary import ENGINES, INTEGRATORS, PRECISIONS, SIGN_METHODS

if TYPE_CHECKING:  # pragma: no cover
    from .geometry.grid import Grid


#: Most time steps (or Chebyshev matrix–vector products) one run may take: every step passes over
#: every node at least once, so more cannot end in a working day on any mesh; such a count is a typo
#: or a time far beyond the steady state, not a plan.
MAX_STEPS = 10_000_000

#: Fewest voxel edges along the longest side of a mesh's bounding box: with fewer, a grid's voxel
#: centres can all lie on one side of a closed surface (at one edge across a sphere, every centre is
#: outside it), and no surface is found in the level set.
MIN_VOXELS_ACROSS = 4

#: Bytes per voxel of the dense volumes a level set may be expanded to (ψ as float64 for NIfTI or
#: marching cubes, and the sign fill's bytes): convert.pipeline checks the same before allocating.
DENSE_BYTES_PER_VOXEL = 10


def fwhm_to_time(fwhm: float) -> float:
    """Heat time whose Gaussian has this full width at half maximum: FWHM = 4√(ln2·t).

    u_t = Δu smooths like a Gaussian of variance σ² = 2t, and
    FWHM = 2√(2 ln 2) σ, so t = FWHM² / (16 ln 2).
    """
    if not _finite(fwhm) or fwhm < 0:
        raise ParameterError("fwhm", f"must be a finite number ≥ 0, got {fwhm}")
    t = float(fwhm) * float(fwhm) / (16.0 * math.log(2.0))  # float products overflow to inf, ** raises
    if not math.isfinite(t):
        raise ParameterError("fwhm", f"{fwhm:g} is too large: its time FWHM²/(16 ln 2) is beyond floating point")
    return t


def _count(x: float) -> str:
    """A count for a message: exact below a million, else three digits ('3.2e+11', '> 1e308')."""
    if not math.isfinite(x):
        return "more than 1e308"
    return f"{int(x)}" if x < 1e6 else f"{x:.3g}"


def _power(log10: float) -> str:
    """10**log10 for a message, also beyond floating point: 2.9 → '~794', 900.9 → '~8e+900'."""
    exponent = math.floor(log10)
    if exponent < 6:
        value = 10**log10
        return f"~{value:.0f}" if value >= 100 else f"~{value:.3g}"
    return f"~{10 ** (log10 - exponent):.2g}e+{exponent}"


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (TypeError, ValueError):
        return False


def _choice(name: str, value: str, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise ParameterError(name, f"must be one of {', '.join(choices)}, got {value!r}")


@dataclass(frozen=True, eq=False)
class TimeSpec:
    """How long a flow runs, and how (validated on construction).

    Parameters
    ----------
    time : float ≥ 0, optional
        Total time T in world units² (heat: σ² = 2T).
    fwhm : float ≥ 0, optional
        Heat-equivalent time given as a Gaussian FWHM in world units; excludes ``time``.
    steps : int ≥ 0, optional
        Number of steps: with ``dt``, or with ``time``/``fwhm`` (then dt = T / steps).
    dt : float > 0, optional
        Step size: with ``steps``, or with a time (then steps = ⌈T / dt⌉).
    integrator : one of vocabulary.INTEGRATORS
    order : 1 or 2
        Euler / backward Euler, or SSP-RK2 / BDF2.
    clamp : bool
        Clamp every explicit Euler stage to the neighbourhood min–max.
    until_std : float ≥ 0, optional
        Stop when the standard deviation over ``region`` is ≤ this (a time is then a cap).
    region : (#R,) int array, optional
        Node indices for ``until_std``; required with it, refused without it.
    precision : one of vocabulary.PRECISIONS
        The precision the result is kept in: "float32" (a GIfTI, MGH or curv output, or float32
        data given to meshlevel.smooth_data) lets the chebyshev integrator stop its series at
        float32's rounding unit (integrate.FLOAT32_TOL) instead of integrate.CHEBYSHEV_TOL.

    One of these must say when to stop: a time (or FWHM), steps with dt,
    ``steps=0``, or ``until_std``.

    Examples
    --------
    >>> TimeSpec(fwhm=10).total_time  # doctest: +ELLIPSIS
    9.016...
    >>> TimeSpec(steps=5)
    Traceback (most recent call last):
    ...
    meshlevel.errors.ParameterError: steps needs dt, or a time (time or fwhm) to divide
    """

    time: float | None = None
    fwhm: float | None = None
    steps: int | None = None
    dt: float | None = None
    integrator: str = "auto"
    order: int = 2
    clamp: bool = False
    until_std: float | None = None
    region: np.ndarray | None = None
    precision: str = "float64"

    def __post_init__(self) -> None:
        for name in ("time", "until_std"):
            v = getattr(self, name)
            if v is not None and (not _finite(v) or v < 0):
                raise ParameterError(name, f"must be a finite number ≥ 0, got {v}")
        if self.fwhm is not None:
            fwhm_to_time(self.fwhm)
            if self.time is not None:
                raise ParameterError("time", "and {fwhm} both give the time: give one of them")
        if self.dt is not None and (not _finite(self.dt) or self.dt <= 0):
            raise ParameterError("dt", f"must be a finite number > 0, got {self.dt}")
        if self.steps is not None:
            if isinstance(self.steps, bool) or int(self.steps) != self.steps or self.steps < 0:
                raise ParameterError("steps", f"must be an integer ≥ 0, got {self.steps}")
            object.__setattr__(self, "steps", int(self.steps))
        _choice("integrator", self.integrator, INTEGRATORS)
        _choice("precision", self.precision, PRECISIONS)
        if self.order not in (1, 2):
            raise ParameterError("order", f"must be 1 or 2, got {self.order}")
        if self.region is not None:
            r = np.asarray(self.region)
            if r.ndim != 1 or (r.size and not np.issubdtype(r.dtype, np.integer)):
                raise ParameterError("region", "must be a 1-D array of node indices")
            object.__setattr__(self, "region", r.astype(np.int64, copy=False))
        T = self.total_time
        if self.until_std is not None:
            if self.region is None or self.region.size < 2:
                raise ParameterError("until_std", "needs a {region} of at least two nodes")
            if self.integrator == "chebyshev":
                raise ParameterError("integrator", "chebyshev jumps straight to the final time: "
                                                   "it cannot stop at {until_std}")
        else:
            if self.region is not None:
                raise ParameterError("region", "is read only with {until_std}")
            if T is None:
                if self.steps is None and self.dt is None:
                    raise ParameterError("time", "is needed: give {time} or {fwhm}, {steps} with {dt}, or {until_std} "
                                                 "with a {region}")
                if self.dt is None and self.steps != 0:
                    raise ParameterError("steps", "needs {dt}, or a time ({time} or {fwhm}) to divide")
                if self.steps is None:
                    raise ParameterError("dt", "needs {steps}, or a time ({time} or {fwhm}) to fill")
        if T is not None and self.steps is not None and self.dt is not None \
                and not math.isclose(self.steps * self.dt, T, rel_tol=1e-9):
            raise ParameterError("steps", f"× {{dt}} = {self.steps * self.dt:g} differs from the time {T:g}")
        if self.steps is not None and self.steps > MAX_STEPS:
            raise ParameterError("steps", f"{self.steps} is more than the {MAX_STEPS} steps one run may take (each "
                                          "step passes over every node): use fewer, larger steps")
        if self.steps is None and self.dt is not None and T is not None and T / self.dt > MAX_STEPS:
            raise ParameterError("dt", f"{self.dt:g} divides the time {T:g} into {_count(T / self.dt)} steps, more "
                                       f"than the {MAX_STEPS} steps one run may take (each step passes over every "
                                       "node): use a larger {dt}")

    @property
    def total_time(self) -> float | None:
        """T from ``time`` or ``fwhm``, or steps × dt, or None (``until_std`` without a cap)."""
        if self.fwhm is not None:
            return fwhm_to_time(self.fwhm)
        if self.time is not None:
            return float(self.time)
        if self.steps is not None and self.dt is not None:
            return self.steps * self.dt
        if self.steps == 0:
            return 0.0
        return None

    @property
    def requested_time(self) -> float | None:
        """T as asked for by ``time`` or ``fwhm`` (None when steps × dt or ``until_std`` decide it)."""
        if self.fwhm is not None:
            return fwhm_to_time(self.fwhm)
        return None if self.time is None else float(self.time)

    @property
    def fixed_steps(self) -> bool:
        """Whether the caller fixed the steps or their size (no automatic step choice)."""
        return self.steps is not None or self.dt is not None

    def describe(self) -> dict:
        """The requested values, for reports (not the resolved plan: the integrator reports that)."""
        d = {k: getattr(self, k) for k in ("time", "fwhm", "steps", "dt", "integrator", "order", "clamp",
                                           "until_std", "precision")}
        d["time_total"] = self.total_time
        d["region_size"] = None if self.region is None else int(self.region.size)
        return d


@dataclass(frozen=True, eq=False)
class GridSpec:
    """Where a level set is built (validated on construction).

    Parameters
    ----------
    voxel_size : float > 0 or "auto-thin", optional
        Voxel edge in world units (default: from the mesh, geometry.grid.default_voxel_size);
        "auto-thin": three voxels across the mesh's thinnest part (geometry.grid.thin_voxel_size).
    resolution : int ≥ 2, optional
        Voxels along the longest side instead; excludes ``voxel_size``.
    like : geometry.grid.Grid, optional
        Exactly this grid (shape and affine, e.g. a NIfTI reference); excludes
        ``voxel_size``, ``resolution`` and ``margin``.
    margin : int ≥ 0, optional
        Voxels of margin around the mesh (default: band + 2).
    band : float > 0, optional
        Band half-width in voxels; None lets the caller choose its default
        (:meth:`with_band`): 5 for surfaces, 3 for volume data.
    engine : one of vocabulary.ENGINES
    sign : one of vocabulary.SIGN_METHODS
    max_memory : int > 0, optional
        Bytes a dense volume may take (default: geometry.grid.default_max_memory).

    Examples
    --------
    >>> GridSpec(resolution=64).with_band(5.0).band
    5.0
    """

    voxel_size: float | str | None = None
    resolution: int | None = None
    like: Grid | None = None
    margin: int | None = None
    band: float | None = None
    engine: str = "auto"
    sign: str = "auto"
    max_memory: int | None = None

    def __post_init__(self) -> None:
        if isinstance(self.voxel_size, str):
            if self.voxel_size != "auto-thin":
                raise ParameterError("voxel_size", f"must be a number or auto-thin, got {self.voxel_size!r}")
        elif self.voxel_size is not None and (not _finite(self.voxel_size) or self.voxel_size <= 0):
            raise ParameterError("voxel_size", f"must be a finite number > 0, got {self.voxel_size}")
        if self.resolution is not None and (isinstance(self.resolution, bool) or int(self.resolution) != self.resolution
                                            or self.resolution < 2):
            raise ParameterError("resolution", f"must be an integer ≥ 2, got {self.resolution}")
        if self.voxel_size is not None and self.resolution is not None:
            raise ParameterError("voxel_size", "and {resolution} both fix the voxel: give one of them")
        if self.like is not None:
            for name in ("voxel_size", "resolution", "margin"):
                if getattr(self, name) is not None:
                    raise ParameterError(name, "cannot be combined with a reference grid ({like}): it fixes the grid")
        if self.margin is not None and (int(self.margin) != self.margin or self.margin < 0):
            raise ParameterError("margin", f"must be an integer ≥ 0, got {self.margin}")
        if self.band is not None and (not _finite(self.band) or self.band <= 0):
            raise ParameterError("band", f"must be a finite number > 0, got {self.band}")
        _choice("engine", self.engine, ENGINES)
        _choice("sign", self.sign, SIGN_METHODS)
        if self.max_memory is not None and (not _finite(self.max_memory) or self.max_memory <= 0):
            raise ParameterError("max_memory", f"must be a number of bytes > 0, got {self.max_memory}")

    def with_band(self, default: float) -> GridSpec:
        """This spec with ``band`` set to ``default`` when it was left to the caller."""
        if self.band is not None:
            return self

        return replace(self, band=float(default))

    def grid_for(self, vertices: np.ndarray, faces: np.ndarray, sheet_faces: np.ndarray | None = None) -> Grid:
        """The grid for a mesh (#V by 3 vertices, #F by 3 faces): ``like``, or one chosen around it
        (``sheet_faces``: the faces the default voxel size's thin-feature rule measures, all when None;
        geometry.grid.default_voxel_size).

        Refuses, before the grid is made: a ``resolution`` that leaves fewer than
        MIN_VOXELS_ACROSS voxel edges across the mesh's longest side inside the margins, or a
        ``voxel_size`` above a MIN_VOXELS_ACROSS-th of that side (ParameterError); a grid whose
        dense volume (DENSE_BYTES_PER_VOXEL a voxel) would exceed ``max_memory`` (DataError, with
        the estimate; a voxel size of 1e-300 gives ~1e900 voxels).
        """
        if self.like is not None:
            return self.like
        band = 3.0 if self.band is None else self.band
        v, f = check_mesh(vertices, faces)
        spec = self
        if self.voxel_size == AUTO_THIN:  # measured once: the size check and the grid use the same h
            h, why = thin_voxel_size(v, f)
            spec = replace(self, voxel_size=h)
        try:
            spec.check_size(v, f, band)
        except DataError as err:
            if spec is self:
                raise
            raise DataError(f"--voxel-size auto-thin (voxel {h:.4g}, {THIN_VOXELS:g} across the thinnest part): "
                            f"{err}") from None
        grid = grid_for_mesh(v, f, voxel_size=spec.voxel_size, resolution=self.resolution,
                             margin_voxels=self.margin, band=band, sheet_faces=sheet_faces)
        if spec is not self:
            grid = replace(grid, description=grid.description.replace(f"voxel size {h:.4g} given", why))
        return grid

    def check_size(self, vertices: np.ndarray, faces: np.ndarray, band: float) -> None:
        """Refuse the grid :meth:`grid_for` would make around a checked mesh (see there)."""
        used = np.bincount(faces.ravel(), minlength=len(vertices)) > 0
        if not used.any():
            return  # no triangles: grid_for_mesh says so
        box = vertices[used]
        ext = box.max(axis=0) - box.min(axis=0)
        longest = float(ext.max())
        margin = float(math.ceil(band) + 2 if self.margin is None else self.margin)
        if self.resolution is not None:
            inner = self.resolution - 1 - 2 * margin
            if inner < MIN_VOXELS_ACROSS:
                raise ParameterError("resolution", f"must be at least {_count(2 * margin + 1 + MIN_VOXELS_ACROSS)} "
                                                   f"with a margin of {_count(margin)} voxels ({MIN_VOXELS_ACROSS} "
                                                   "voxels across the mesh inside the margins, so that voxel "
                                                   f"centres lie on both sides of it), got {self.resolution}")
            h = longest / inner if longest > 0 else 1.0
        elif self.voxel_size is not None:
            h = float(self.voxel_size)
            if longest > 0 and h > longest / MIN_VOXELS_ACROSS:
                raise ParameterError("voxel_size", f"{h:g} is too large for a mesh of longest side {longest:.4g}: "
                                                   f"at most {longest / MIN_VOXELS_ACROSS:.4g} "
                                                   f"({MIN_VOXELS_ACROSS} voxels across it, so that voxel centres "
                                                   "lie on both sides of it)")
        else:
            h = math.inf  # chosen from the mesh (bounded in geometry.grid): only the margins count here
        with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
            sides = np.where(ext > 0, ext / h, 0.0) + 1.0 + 2.0 * margin
        if not np.all(np.isfinite(sides)):
            raise ParameterError("voxel_size", f"{h:g} is too small for a mesh of longest side {longest:.4g}: "
                                               "the voxel count is beyond floating point")
        log_voxels = float(np.log10(sides).sum())  # in logs: ~1e900 voxels is not a float
        limit = default_max_memory() if self.max_memory is None else self.max_memory
        if log_voxels + math.log10(DENSE_BYTES_PER_VOXEL) > math.log10(limit):
            shown = "×".join(_count(x) for x in sides)
            gib = log_voxels + math.log10(DENSE_BYTES_PER_VOXEL / 2**30)
            raise DataError(f"the grid {shown} ({_power(log_voxels)} voxels) would need {_power(gib)} GiB (limit "
                            f"{format_bytes(limit)}): use a larger --voxel-size or a thinner --band, or raise "
                            "--max-memory")

    def describe(self) -> dict:
        """The requested values, for reports."""
        d = {k: getattr(self, k) for k in ("voxel_size", "resolution", "margin", "band", "engine", "sign",
                                           "max_memory")}
        d["like"] = None if self.like is None else {"shape": list(self.like.shape),
                                                    "affine": np.asarray(self.like.affine).tolist()}
        return d
