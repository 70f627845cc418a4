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

See also: meshlevel.vocabulary (the choices), meshlevel.integrate,
meshlevel.convert.grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import ParameterError
from .vocabulary import ENGINES, INTEGRATORS, SIGN_METHODS

if TYPE_CHECKING:  # pragma: no cover
    from .convert.grid import Grid


def fwhm_to_time(fwhm: float) -> float:
    """Heat time whose Gaussian has this full width at half maximum: FWHM = 4√(ln2·t).

    u_t = Δu smooths like a Gaussian of variance σ² = 2t, and
    FWHM = 2√(2 ln 2) σ, so t = FWHM² / (16 ln 2).
    """
    if not _finite(fwhm) or fwhm < 0:
        raise ParameterError("fwhm", f"must be a finite number ≥ 0, got {fwhm}")
    return fwhm**2 / (16.0 * math.log(2.0))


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
                                           "until_std")}
        d["time_total"] = self.total_time
        d["region_size"] = None if self.region is None else int(self.region.size)
        return d


@dataclass(frozen=True, eq=False)
class GridSpec:
    """Where a level set is built (validated on construction).

    Parameters
    ----------
    voxel_size : float > 0 or "auto-thin", optional
        Voxel edge in world units (default: from the mesh, convert.grid.default_voxel_size);
        "auto-thin": three voxels across the mesh's thinnest part (convert.grid.thin_voxel_size).
    resolution : int ≥ 2, optional
        Voxels along the longest side instead; excludes ``voxel_size``.
    like : convert.grid.Grid, optional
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
        Bytes a dense volume may take (default: convert.grid.default_max_memory).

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
        from dataclasses import replace

        return replace(self, band=float(default))

    def grid_for(self, vertices: np.ndarray, faces: np.ndarray) -> Grid:
        """The grid for a mesh (#V by 3 vertices, #F by 3 faces): ``like``, or one chosen around it."""
        if self.like is not None:
            return self.like
        from .convert.grid import grid_for_mesh

        return grid_for_mesh(vertices, faces, voxel_size=self.voxel_size, resolution=self.resolution,
                             margin_voxels=self.margin, band=3.0 if self.band is None else self.band)

    def describe(self) -> dict:
        """The requested values, for reports."""
        d = {k: getattr(self, k) for k in ("voxel_size", "resolution", "margin", "band", "engine", "sign",
                                           "max_memory")}
        d["like"] = None if self.like is None else {"shape": list(self.like.shape),
                                                    "affine": np.asarray(self.like.affine).tolist()}
        return d
