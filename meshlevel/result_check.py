"""The check every smoothing result passes before it is returned (and so before anything is written).

check_result(before, after, info, route, *, name, kind, nodes) -> dict
    Finite; within the input's range (per channel; for vector fields the
    norm; chromaticity: unit rows); for heat on an operator that conserves
    it, ∫u dA unchanged. Outside tolerance: :class:`ResultError` (a
    DataError, exit 1) naming the route that produced it and the routes to
    try instead. Returns what was checked, for the report.
Route(backend, operator, integrator, suggestions)
    The route a result came from, as the messages name it.

Why a maximum principle: heat, total variation, Perona–Malik and Beltrami
all obey one (Φ ≥ 0, no source): the solution never leaves the range of
its initial data. A result outside it by more than the scheme's own error
is a bug or an instability, never an output.

Tolerance, per channel of range R (max − min of the input) and largest
magnitude S:

    ROUNDOFF · R  +  (integrator tolerance + 100 ε (steps + 1)) · S  [+ GUARD · R]

* ROUNDOFF · R with ROUNDOFF = 1e-6: the input itself may come from a
  float32 file (7 significant digits); nothing honest is that far off on a
  scheme with a discrete maximum principle, and every instability passes it
  within a few steps (it grows geometrically).
* the integrator's stated tolerance (info["tolerance"]: the Chebyshev
  series' tail, 1e-12 on meshes and 1e-6 on the closest-point scheme; the
  CG residuals summed over the steps) and the round-off of the steps, both
  relative to S (they scale with the data, not with their spread).
* GUARD · R (GUARD = 1, one range beyond either end) only where the scheme
  as run has no discrete maximum principle (info["monotone"] False,
  integrate.Problem.monotone): cotangent weights that are negative
  (non-Delaunay meshes), the tricubic Lagrange interpolation of the
  closest-point scheme and of its read-back, BDF2. Those overshoot honestly
  near sharp data (by a fraction of the range: tests/test_result_check.py
  prints how much), so a round-off tolerance would refuse correct results; an
  instability still crosses one range within a few of its steps.

Mass: for heat with integrate's ``info["mass"]`` (an operator whose stiffness
is symmetric with rows summing to zero: cotangent, intrinsic Delaunay, band
operators; natural boundary, so open meshes too), |Σ m u(T) − Σ m u(0)|
must stay within (info["mass"]["tolerance"] + MASS_ROUNDOFF) · Σ m |u(0)|:
the integrator's share (round-off per step, series tail, CG residuals) and
the sums' own rounding (MASS_ROUNDOFF = 1e-9: a float64 sum of 10⁶ terms
rounds at most 10⁶ ε ≈ 2e-10 of Σ m |u|).

See also: meshlevel.integrate (monotone, tolerance, mass), meshlevel.smooth,
meshlevel.smooth_levelset, meshlevel.chain, meshlevel.volume_smooth.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import DataError

__all__ = ["GUARD", "MASS_ROUNDOFF", "ROUNDOFF", "UNIT_TOL", "ResultError", "Route", "check_result"]

ROUNDOFF = 1e-6
GUARD = 1.0
MASS_ROUNDOFF = 1e-9
UNIT_TOL = 1e-9  # chromaticity rows are renormalized after every step: unit to round-off


@dataclass(frozen=True)
class Route:
    """The route a result came from: backend, operator (meshes) or scheme (level sets), integrator,
    and what to try instead when its result fails the check (CLI flags, as the messages say them)."""

    backend: str
    operator: str
    integrator: str
    suggestions: tuple[str, ...] = ()

    def describe(self) -> str:
        what = "scheme" if self.backend == "implicit" else "operator"
        return f"backend {self.backend}, {what} {self.operator}, integrator {self.integrator}"


class ResultError(DataError):
    """A result that fails the check (exit 1): the message names the route and what to try instead.

    ``with_suggestion(text)`` returns the same error with one more route to try (a caller that knows
    of a route the callee cannot, e.g. the chain's mesh backend)."""

    def __init__(self, problem: str, route: Route, verdict: str = "failed") -> None:
        self.problem, self.route, self.verdict = problem, route, verdict
        tries = [s for s in route.suggestions if s]
        super().__init__(f"{problem}: the route ({route.describe()}) {verdict}"
                         + (f"; try {' or '.join(tries)}" if tries else ""))

    def with_suggestion(self, text: str) -> ResultError:
        r = self.route
        return ResultError(self.problem, Route(r.backend, r.operator, r.integrator, (*r.suggestions, text)),
                           self.verdict)


def _steps(info: dict) -> int:
    return int(info.get("steps", 0) or 0) + int(info.get("chebyshev_terms", 0) or 0)


def check_result(before: np.ndarray, after: np.ndarray, info: dict, route: Route, *, name: str,
                 kind: str = "scalar", nodes: str = "vertices") -> dict:
    """Refuse (ResultError) a result the flow could not have produced; see the module header.

    Parameters
    ----------
    before, after : (#N,) or (#N, C) float, the data given to the integrator and its result
    info : integrate's info dict (monotone, tolerance, steps, mass); {} for a result that did not
        come from one integrate call (a read-back), which is then checked as non-monotone
    route : Route, for the message
    name : the field's name, for the message
    kind : "scalar" (per channel), "vector" (the norm) or "unit" (rows of norm 1: chromaticity)
    nodes : what the rows are ("vertices", "band voxels"), for the message

    Returns
    -------
    dict : what was checked (excess over the range, tolerance, monotone, mass change), for reports
    """
    B = np.asarray(before, dtype=np.float64).reshape(before.shape[0], -1)
    A = np.asarray(after, dtype=np.float64).reshape(after.shape[0], -1)
    n = A.shape[0]
    bad = ~np.all(np.isfinite(A), axis=1)
    if bad.any():
        raise ResultError(f"the smoothed field '{name}' has NaN or inf values at {int(bad.sum())} of {n} {nodes}",
                          route, "is unstable on this input")
    out: dict = {"monotone": bool(info.get("monotone", False))}
    if n == 0:
        return out
    if kind == "unit":
        dev = float(np.abs(np.linalg.norm(A, axis=1) - 1.0).max())
        out["unit_deviation"] = dev
        if dev > UNIT_TOL:
            raise ResultError(f"the smoothed chromaticity of '{name}' is off the unit sphere by {dev:.3g}", route)
        return out
    if kind == "vector" and A.shape[1] > 1:
        B, A = np.linalg.norm(B, axis=1, keepdims=True), np.linalg.norm(A, axis=1, keepdims=True)
        lo, hi = np.zeros(1), B.max(axis=0)
        what = f"the norm of the smoothed field '{name}' exceeds the input's largest norm {hi[0]:.4g}"
    else:
        lo, hi = B.min(axis=0), B.max(axis=0)
        what = None
    R = hi - lo
    S = float(np.abs(B).max())
    rel = float(info.get("tolerance", 0.0)) + 100 * np.finfo(float).eps * (_steps(info) + 1)
    tol = ROUNDOFF * R + rel * S + (0.0 if out["monotone"] else GUARD * R)
    over = np.maximum(A.max(axis=0) - hi, lo - A.min(axis=0))
    out["range_excess"] = max(0.0, float(np.max(np.where(R > 0, over / np.where(R > 0, R, 1.0), over))))
    out["tolerance"] = float(np.max(np.where(R > 0, tol / np.where(R > 0, R, 1.0), tol)))
    worst = int(np.argmax(over - tol))
    if over[worst] > tol[worst]:
        count = int(np.count_nonzero((A[:, worst] > hi[worst] + tol[worst]) | (A[:, worst] < lo[worst] - tol[worst])))
        channel = f" (channel {worst})" if A.shape[1] > 1 and what is None else ""
        span = f"{over[worst] / R[worst]:.3g} times the range" if R[worst] > 0 else "a constant input"
        head = what or (f"the smoothed field '{name}'{channel} leaves the input's range "
                        f"[{lo[worst]:.4g}, {hi[worst]:.4g}]")
        why = ("has a discrete maximum principle: an instability or a bug" if out["monotone"]
               else "is unstable on this input (beyond any overshoot of its scheme)")
        raise ResultError(f"{head} by {over[worst]:.3g} ({span}; allowed {tol[worst]:.3g}) at {count} of {n} "
                          f"{nodes}", route, why)
    mass = info.get("mass")
    if mass is not None:
        m0, m1, sc = (np.asarray(mass[k], dtype=np.float64) for k in ("before", "after", "scale"))
        allowed = (float(mass["tolerance"]) + MASS_ROUNDOFF) * sc
        change = np.abs(m1 - m0)
        out["mass_change"] = float(np.max(np.where(sc > 0, change / np.where(sc > 0, sc, 1.0), change)))
        worst = int(np.argmax(change - allowed))
        if change[worst] > allowed[worst]:
            share = allowed[worst] / max(sc[worst], 1e-300)
            raise ResultError(f"heat changed the integral of '{name}' from {m0[worst]:.6g} to {m1[worst]:.6g} "
                              f"(by {out['mass_change']:.3g} of ∫|u| dA; allowed {share:.3g}), which this operator "
                              "conserves", route)
    return out
