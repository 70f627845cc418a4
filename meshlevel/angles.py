"""Angle fields (phases): to and from unit vectors, and smoothing them as unit vectors.

to_unit_vectors(theta, units) -> #V by 2 (cos θ, sin θ)
from_unit_vectors(xy, units, positive) -> (#V,) θ = atan2(y, x)
smooth_angles(surface, angles, flow, timing, ...) -> (Surface, report)

An angle is a point of the circle, not a number: the mean of 359° and 1° is
0°, not 180°. Smoothing an angle field therefore smooths the 2-channel field
(cos θ, sin θ) with the ordinary machinery of :mod:`meshlevel.smooth` — the
coupled Beltrami flow uses one metric for both channels, so an edge in the
phase map is one edge — and reads the angle back with atan2. The length of
the smoothed vector (≤ 1 for heat, a mean of unit vectors) measures how well
the phases around a vertex agree; the report gives its statistics.

See also: meshlevel.smooth, meshlevel.retinotopy (gradients of angles).

Known bugs: where the smoothed vector is (near) zero — phases spread evenly
round the circle — the angle read back is arbitrary (atan2(0, 0) = 0).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from .errors import ParameterError, UsageError
from .flows import Flow
from .geometry.surface import Surface
from .options import TimeSpec
from .smooth import smooth_surface
from .vocabulary import ANGLE_UNITS


def check_units(units: str) -> None:
    if units not in ANGLE_UNITS:
        raise ParameterError("units", f"must be one of {', '.join(ANGLE_UNITS)}, got {units!r}")


def to_unit_vectors(theta: np.ndarray, units: str = "radians") -> np.ndarray:
    """(cos θ, sin θ) as a #V by 2 array; θ (#V,) in radians or degrees.

    Examples
    --------
    >>> to_unit_vectors(np.array([0.0, 90.0]), "degrees").round(12)
    array([[1., 0.],
           [0., 1.]])
    """
    check_units(units)
    a = np.asarray(theta, dtype=np.float64)
    if a.ndim != 1:
        raise ParameterError("theta", f"must be one angle per vertex (#V,), got shape {a.shape}")
    if units == "degrees":
        a = np.radians(a)
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def from_unit_vectors(xy: np.ndarray, units: str = "radians", positive: bool = False) -> np.ndarray:
    """The angle atan2(y, x) of #V by 2 vectors (any length), in (−π, π], or [0, 2π) if ``positive``.

    Examples
    --------
    >>> from_unit_vectors(np.array([[-1.0, 1e-9], [-1.0, -1e-9]]), "degrees").round(3)
    array([ 180., -180.])
    """
    check_units(units)
    xy = np.asarray(xy, dtype=np.float64)
    a = np.arctan2(xy[:, 1], xy[:, 0])
    if positive:
        a = np.mod(a, 2 * math.pi)
        a[a >= 2 * math.pi] = 0.0  # mod can round −tiny up to 2π
    return np.degrees(a) if units == "degrees" else a


def wrap(delta: np.ndarray, units: str = "radians") -> np.ndarray:
    """Angle differences brought into [−π, π) (or [−180, 180)): the shortest way round."""
    check_units(units)
    half = 180.0 if units == "degrees" else math.pi
    return np.mod(np.asarray(delta, dtype=np.float64) + half, 2 * half) - half


def smooth_angles(surface: Surface, angles: Sequence[str], flow: Flow, timing: TimeSpec, *,
                  units: str = "radians", others: Sequence[str] = (),
                  smoother: Callable[..., tuple[Surface, dict]] | None = None,
                  **options) -> tuple[Surface, dict]:
    """Smooth angle fields of a surface as unit vectors (cos θ, sin θ), other fields as they are.

    Parameters
    ----------
    surface : Surface
        #V vertices; ``angles`` name (#V,) fields of it.
    angles : names of the angle fields (each its own 2-channel field)
    flow : Flow
        Beltrami on the 2 channels is coupled (one metric) unless the flow says otherwise.
    timing : TimeSpec
    units : {"radians", "degrees"}
        Units of the angle fields; the result is in the same units, in
        (−π, π] — or [0, 2π) when the field had no negative value.
    others : names of further (non-angle) fields smoothed in the same call
    smoother : the smoothing call, ``(surface, fields, flow, timing, **options)`` (default
        :func:`meshlevel.smooth.smooth_surface`)
    options : passed to the smoother

    Returns
    -------
    out : Surface, a copy with the named fields smoothed
    report : the smoother's report, plus ``report["angles"][name]`` with
        ``units`` and the statistics of the smoothed vectors' length
        (``resultant_min``, ``resultant_mean``: 1 where the phases agree)

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> s = Surface(V, F, {"phase": np.where(V[:, 0] > 0, 3.1, -3.1)})
    >>> out, _ = smooth_angles(s, ["phase"], Flow("heat"), TimeSpec(time=0.05))
    >>> bool(np.abs(out.fields["phase"]).min() > 3.0)
    True

    References
    ----------
    .. [1] N. I. Fisher, *Statistical Analysis of Circular Data*, Cambridge
       University Press, 1993, §2.2 (the mean direction and resultant length).
    """
    check_units(units)
    angles = list(angles)
    if not angles:
        raise UsageError("no angle field named")
    work = surface.copy()
    positive = {}
    for name in angles:
        if name not in surface.fields:
            raise UsageError(f"no field '{name}' in the input (fields: {', '.join(surface.fields) or 'none'})")
        theta = surface.fields[name]
        positive[name] = bool(np.nanmin(theta) >= 0) if theta.size else False
        work.fields[name] = to_unit_vectors(theta, units)
        work.kinds[name] = "vector"
    if smoother is None:
        smoother = smooth_surface
    out, report = smoother(work, angles + [n for n in others if n not in angles], flow, timing, **options)
    stats = {}
    for name in angles:
        xy = out.fields[name]
        r = np.hypot(xy[:, 0], xy[:, 1])
        out.fields[name] = from_unit_vectors(xy, units, positive[name])
        out.kinds.pop(name, None)
        if name in surface.kinds:
            out.kinds[name] = surface.kinds[name]
        stats[name] = {"units": units, "resultant_min": float(r.min()), "resultant_mean": float(r.mean())}
    report["angles"] = stats
    return out, report
