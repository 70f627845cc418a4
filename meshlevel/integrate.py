"""The one time integrator shared by every flow and both backends.

Given a problem M u_t = −ψ(u) ⊙ K(u) u (see discretization, flows), advance
the data as a :class:`meshlevel.options.TimeSpec` says: to a time T, for N
steps of dt, or until the standard deviation over a region falls to a
threshold.

integrate(problem, U0, timing, *, max_steps, project, progress) -> (U, info)
    resolve_plan (which integrator, how many steps of which size), then
    one stepper per integrator.
resolve_plan(problem, timing, *, chebyshev, max_steps) -> Plan
    The plan alone, from the TimeSpec and the problem's stable step.

Integrators (vocabulary.INTEGRATORS)
------------------------------------
explicit
    Forward Euler with a step that is stable whatever the data:
    dt = 1.8 / (λ̄ · max Φψ), λ̄ ≥ λ_max(M⁻¹K_heat) a Gershgorin bound (never
    an underestimate, so never unstable). ``order=2`` (default) combines two
    Euler steps into the strong-stability-preserving Runge–Kutta method of
    Shu & Osher (Heun): same stable step, same discrete maximum principle as
    Euler, error O(dt²) instead of O(dt). Optional clamp of every Euler stage
    to the one-ring min–max of the data before it (the thesis's discrete
    maximum principle).
semi-implicit
    Lagged diffusivity, unconditionally stable:
    (M/ψ + dt K(ū)) uⁿ⁺¹ = (M/ψ) uⁿ  (order 1, backward Euler), or the
    second-order BDF2 form ((3/2)M/ψ + dt K(ū)) uⁿ⁺¹ = (M/ψ)(2uⁿ − ½uⁿ⁻¹)
    with ū = 2uⁿ − uⁿ⁻¹ (order 2, default; its first step is backward Euler).
    Linear flows factor the matrix once (sparse LU) on meshes of at most
    SPLU_MAX_NODES nodes, where its fill-in stays small; larger meshes,
    band matrices and nonlinear flows solve each step by
    Jacobi-preconditioned CG warm-started from ū.
chebyshev  (linear, symmetric flows: heat on the cotangent operator)
    u(T) = exp(−T M⁻¹K) u₀ exactly in time: the Chebyshev expansion of the
    exponential on [0, λ̄] (coefficients 2(−1)^k e^{−a} I_k(a), a = Tλ̄/2,
    modified Bessel functions by Miller's backward recurrence), truncated
    when the rest (the sum of the dropped coefficients' magnitudes) is below
    1e-12 (CHEBYSHEV_TOL), or below float32's rounding unit 2^-24
    (FLOAT32_TOL) for a result kept in float32 (TimeSpec.precision). Every
    T_k of the mapped operator has norm ≤ 1 in the mass-weighted norm, so the
    dropped terms move the result by at most the tolerance times ‖u₀‖ there;
    in float32 that is no more than the rounding of the stored values
    (2^-24 |u|) adds. It needs ≈ √(2a·28) matrix–vector products
    where Euler-type steps need ≈ a, and every mode, noise included, is
    damped exactly as the heat equation says.
auto
    chebyshev for heat given a time; otherwise :func:`auto_stepper`: explicit
    when it needs at most AUTO_EXPLICIT_MAX_STEPS steps (and, where the
    semi-implicit step count is known, at most EXPLICIT_STEP_RATIO times as
    many), else semi-implicit. The one rule: the level-set backend applies
    it too.

A Chebyshev series that diverges (the operator's spectrum leaves [0, λ̄]:
the data grow) is not an answer: integrate falls back by itself to the
semi-implicit integrator (``Problem.fallback_steps`` steps), with a warning
in ``info["warnings"]``.

Work that cannot end is refused before it starts: resolve_plan estimates
the run's cost from the step count and the problem's size (STEP_COST, lower
bounds of what one step costs) and raises ParameterError naming the
parameter that asked for it when the estimate exceeds MAX_ESTIMATED_HOURS.

What the result must satisfy, for the caller's check
(meshlevel.result_check): ``info["monotone"]`` says whether the scheme as
run has a discrete maximum principle (Problem.monotone), ``info["tolerance"]``
the integrator's own error relative to the data's largest magnitude, and
for heat on an operator that conserves ∫u dA (Problem.conserving)
``info["mass"]`` the integral before and after with its tolerance.

Why order 2 by default: a time T must mean the solution at T. One
backward-Euler step of heat to t = 0.05 on the unit sphere is 4 % off; 64
BDF2 steps or the stable SSP-RK2 steps are within 0.01 %.

See also: meshlevel.options (TimeSpec), meshlevel.discretization,
meshlevel.flows.

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006 (explicit steps, discrete maximum principle).
C.-W. Shu and S. Osher, "Efficient implementation of essentially
non-oscillatory shock-capturing schemes", J. Comput. Phys. 77, 1988.
H. Tal-Ezer and R. Kosloff, "An accurate and efficient scheme for
propagating the time dependent Schrödinger equation", J. Chem. Phys. 81,
1984 (the Chebyshev series of the exponential).
C. R. Vogel and M. E. Oman, "Iterative methods for total variation
denoising", SIAM J. Sci. Comput. 17, 1996 (lagged diffusivity).
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from ._kernels import load
from .discretization import Discretization
from .errors import DataError, ParameterError
from .flows import Flow
from .options import TimeSpec

_gradient = load("meshlevel._gradient")  # the fused Chebyshev term (meshlevel/_gradient.c); numpy's otherwise

SAFETY = 0.9  # fraction of the Euler stability limit 2/λ
#: auto_stepper's rule: explicit steps while they are at most this many, and at most this many
#: times the semi-implicit steps where those are known (each re-extension of the Closest Point
#: Method adds its interpolation error: many more of them than semi-implicit steps cost accuracy)
AUTO_EXPLICIT_MAX_STEPS = 2000
EXPLICIT_STEP_RATIO = 4
DEFAULT_IMPLICIT_STEPS = 64
CHEBYSHEV_TOL = 1e-12
#: The series tolerance for a result kept in float32 (TimeSpec.precision "float32"): float32's unit roundoff.
FLOAT32_TOL = 2.0 ** -24
SPLU_MAX_NODES = 40_000  # sparse LU above this: fill-in grows faster than CG's cost
CG_RTOL = 1e-10  # relative residual of every CG solve
#: A run estimated to take longer than this is refused before it starts (resolve_plan).
MAX_ESTIMATED_HOURS = 2.0
#: (seconds per step, seconds per step per node and channel): deliberately low bounds of what one
#: step (explicit: per Euler stage; chebyshev: per series term) costs, so that a refused run is one
#: that would take at least the estimate.
STEP_COST = {"explicit": (2e-5, 1e-8), "semi-implicit": (5e-5, 5e-8), "chebyshev": (5e-6, 5e-9)}
#: An off-diagonal stiffness entry above this fraction of the largest diagonal one is positive: the
#: operator is then no M-matrix and the scheme has no discrete maximum principle (Problem.monotone).
OFFDIAG_TOL = 1e-9


@dataclass
class Problem:
    """A flow on a discretization, or a fixed linear operator (u_t = L u).

    Give either ``disc`` and ``flow``, or ``linear`` (a sparse #N by #N
    matrix approximating the Laplace–Beltrami operator, e.g. the parametric
    one; heat only). ``symmetric=True`` says that ``linear`` is −M⁻¹K with K
    symmetric positive semidefinite and M a non-negative diagonal (the
    intrinsic-Delaunay and point-cloud Laplacians): its spectrum is then real
    and ≤ 0, and the chebyshev integrator applies. The parametric operator is
    not of that form. ``mass`` (#N,), with a symmetric ``linear``, is that M:
    heat then conserves Σ M u (Problem.conserving), which integrate reports.
    """

    disc: Discretization | None = None
    flow: Flow | None = None
    linear: object = None
    symmetric: bool = False
    mass: np.ndarray | None = None

    def __post_init__(self) -> None:
        self._lam = None  # λ̄, computed once (lambda_bound)
        self._Kcsr = None  # the heat stiffness as scipy CSR, assembled once (heat_stiffness)
        self._rates = False  # (largest diagonal rate, M-matrix?), computed once (rate_bounds)

    def heat_stiffness(self, solve: bool = False):
        """K of a linear flow (heat conductance), assembled once.

        solve : False when only products K @ U are needed: the backend's
            numpy-only operator (``Discretization.heat``, the mesh's cotangent
            matrix) when it has one, so that heat on a mesh never imports
            scipy.sparse; otherwise, and with True (a factorization or CG
            needs it), scipy CSR. Band discretizations have no numpy-only
            operator: COO → CSR summation is cheaper there than sorting
            the numpy assembly's keys.
        """
        heat = self.disc.heat
        if not solve and heat is not None:
            return heat
        if self._Kcsr is None:
            self._Kcsr = heat.tocsr() if heat is not None else self.disc.stiffness()
        return self._Kcsr

    @property
    def symmetric_linear(self) -> bool:
        """Whether u_t = −M⁻¹K u with K symmetric and fixed (heat on a discretization, or a
        ``linear`` operator declared ``symmetric``)."""
        return self.symmetric if self.linear is not None else self.flow.linear

    def chebyshev_form(self) -> tuple[Callable[[np.ndarray], np.ndarray], float] | None:
        """(B, λ̄) with u_t = −B u and the spectrum of B within [0, λ̄] (up to small imaginary
        parts), for the chebyshev integrator; None when the flow has no such linear form."""
        if not self.symmetric_linear:
            return None
        if self.linear is not None:
            A = self.linear
            return fused_series_operator((lambda V: -(A @ V)), A, None), self.lambda_bound()
        K = self.heat_stiffness()
        m = self.disc.mass[:, None]
        return fused_series_operator((lambda V: (K @ V) / m), K, self.disc.mass), self.lambda_bound()

    @property
    def n_nodes(self) -> int:
        """Number of unknowns per channel (#N)."""
        return self.disc.n_nodes if self.disc is not None else self.linear.shape[0]

    @property
    def is_linear(self) -> bool:
        """Whether the right-hand side is linear in u (heat, or a fixed operator)."""
        return self.linear is not None or self.flow.linear

    def rhs(self, U: np.ndarray) -> np.ndarray:
        """u_t at the (#N, C) data U."""
        if self.linear is not None:
            return self.linear @ U
        if self.flow.linear:
            return -(self.heat_stiffness() @ U) / self.disc.mass[:, None]
        code = self.flow.kernel_code() if U.shape[1] == 1 else None
        if code is not None:
            out = self.disc.flow_rhs(code, U)
            if out is not None:
                return out
        J = self.disc.gradient(U)
        flux, g = self.flow.flux(J)
        out = -self.disc.divergence(flux) / self.disc.mass[:, None]
        if g is not None:
            out /= np.sqrt(self.disc.to_nodes(g))[:, None]
        return out

    def lambda_bound(self) -> float:
        """Upper bound of the spectral radius of the linearized operator at Φψ ≡ 1, computed once
        (by :meth:`compute_lambda_bound`)."""
        if self._lam is None:
            self._lam = self.compute_lambda_bound()
        return self._lam

    def compute_lambda_bound(self) -> float:
        """The bound of :meth:`lambda_bound` itself, not cached: a problem with an operator of its own
        (the closest-point problem's Laplacian) overrides this."""
        if self.linear is not None:
            return float(np.max(abs(self.linear) @ np.ones(self.n_nodes)))
        if self.flow.linear:
            return self.disc.lambda_max_bound(self.heat_stiffness())
        return self.disc.lambda_max_bound()

    def dt_stable(self) -> float:
        """The explicit Euler step that is stable whatever the data: SAFETY · 2 / (λ̄ · max Φψ)."""
        bound = self.lambda_bound() * (1.0 if self.flow is None else self.flow.max_conductance)
        return SAFETY * 2.0 / bound if bound > 0 else math.inf

    def rate_bounds(self) -> tuple[float, bool]:
        """(a, mmatrix) of the heat operator u_t = −A u as assembled: a = max_i A_ii (the largest
        diagonal rate), and whether A's off-diagonal entries are all ≤ 0 up to OFFDIAG_TOL (an
        M-matrix: Delaunay cotangent weights, the intrinsic-Delaunay and flat band operators). For a
        nonlinear flow, whether every quadrature point's own stiffness has that sign pattern (a mesh
        without obtuse angles): then K(Φ) is an M-matrix for every conductance Φ ≥ 0. Computed once.
        """
        if self._rates is False:
            self._rates = self._compute_rates()
        return self._rates

    def _compute_rates(self) -> tuple[float, bool]:
        if self.linear is not None:
            r, c, v = _coo(self.linear)
            off = r != c
            d = -v[~off]
            scale = float(np.abs(v).max()) if v.size else 0.0
            return (float(d.max()) if d.size else 0.0), not bool(np.any(v[off] < -OFFDIAG_TOL * scale))
        disc = self.disc
        r, c, v = _coo(self.heat_stiffness())
        off = r != c
        diag = np.bincount(r[~off], weights=v[~off], minlength=disc.n_nodes)
        a = float(np.max(diag / disc.mass)) if diag.size else 0.0
        scale = float(np.abs(diag).max()) if diag.size else 0.0
        if self.flow.linear:
            return a, not bool(np.any(v[off] > OFFDIAG_TOL * scale))
        if disc.iterative and "local_stiffness" not in disc.__dict__:
            return a, False  # a band's stencils: not worth their memory for a check (no claim made)
        g = disc.grad
        k = g.shape[2]
        for i in range(k):
            gi2 = np.einsum("qd,qd->q", g[:, :, i], g[:, :, i])
            for j in range(i + 1, k):
                e = np.einsum("qd,qd->q", g[:, :, i], g[:, :, j])
                gj2 = np.einsum("qd,qd->q", g[:, :, j], g[:, :, j])
                if np.any(e > OFFDIAG_TOL * np.maximum(gi2, gj2)):
                    return a, False
        return a, True

    def monotone(self, plan: Plan, channels: int = 1) -> bool:
        """Whether the scheme ``plan`` describes has a discrete maximum principle on this problem:
        every channel's result lies within that channel's initial range (for vectors: the norm).

        True for an M-matrix (:meth:`rate_bounds`) with a scalar conductance, advanced by the
        chebyshev series (e^{−tA} is then non-negative with rows summing to one: up to the series
        tolerance), by backward Euler (order 1: (M + dt K)⁻¹ M is non-negative), or by explicit
        stages whose coefficients stay non-negative (dt · max Φψ · max A_ii ≤ 1, SSP-RK2 being a
        convex combination of them); and for the clamped explicit integrator whatever the operator.
        False for BDF2 (its two-step combination 2uⁿ − ½uⁿ⁻¹ overshoots when a few large steps meet
        a sharp peak), coupled multi-channel Beltrami (its conductance mixes channels) and the
        parametric operator's kind.
        """
        if plan.integrator == "explicit" and plan.clamp:
            return True
        if plan.integrator == "semi-implicit" and plan.order == 2:
            return False
        flow = self.flow
        if (flow is not None and flow.name == "beltrami" and flow.coupled is not False and channels > 1
                and not flow.linear):
            return False
        if self.linear is not None and not self.symmetric:
            return False
        a, mmatrix = self.rate_bounds()
        if not mmatrix:
            return False
        if plan.integrator == "explicit":
            phi = 1.0 if flow is None else flow.max_conductance
            return plan.dt * phi * a <= 1.0 + 1e-12
        return True

    @property
    def conserving(self) -> bool:
        """Whether heat conserves Σ_i m_i u_i (∫u dA) on this operator: a symmetric stiffness with rows
        summing to zero (cotangent and band operators, natural boundary: closed or open), or a
        symmetric ``linear`` operator given with its ``mass``."""
        if self.linear is not None:
            return self.symmetric and self.mass is not None
        return self.flow.linear

    def mass_weights(self) -> np.ndarray:
        """The (#N,) weights m of the conserved Σ m u (see :attr:`conserving`)."""
        return self.mass if self.linear is not None else self.disc.mass

    def fallback_steps(self, time: float) -> int:
        """Semi-implicit steps to take to ``time`` when a Chebyshev series diverged (integrate)."""
        return DEFAULT_IMPLICIT_STEPS

    def system(self, Ubar: np.ndarray, channels: int):
        """(mass weights (#N,), K) at the lagged data: (M/ψ) u_t = −K u.

        For coupled multi-channel flows K is the C#N block matrix (channel-major).
        """
        if self.linear is not None:
            return np.ones(self.n_nodes), -self.linear
        if self.flow.linear:
            return self.disc.mass, self.heat_stiffness(solve=True)
        J = self.disc.gradient(Ubar)
        Phi, g = self.flow.coefficients(J)
        m = self.disc.mass if g is None else self.disc.mass * np.sqrt(self.disc.to_nodes(g))
        return m, self.disc.stiffness(Phi, channels, reuse_pattern=True)


def _clamp(U: np.ndarray, Unew: np.ndarray, nb) -> np.ndarray:
    vals = U[nb.indices]
    starts = nb.indptr[:-1]
    lo = np.minimum.reduceat(vals, starts, axis=0)
    hi = np.maximum.reduceat(vals, starts, axis=0)
    return np.clip(Unew, lo, hi)


def _region_std(U: np.ndarray, region: np.ndarray) -> float:
    R = U[region]
    return float(np.sqrt(np.mean(np.sum((R - R.mean(axis=0)) ** 2, axis=1))))


def _coo(A) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, values) of a CooOperator or a scipy sparse matrix."""
    if hasattr(A, "rows") and hasattr(A, "vals"):
        return np.asarray(A.rows), np.asarray(A.cols), np.asarray(A.vals)
    C = A.tocoo()
    return C.row.astype(np.int64), C.col.astype(np.int64), C.data


def refuse_long_run(problem: Problem, integrator: str, count: float, channels: int, timing: TimeSpec,
                    what: str = "steps") -> float:
    """The estimated seconds of ``count`` steps (or series terms, ``what``) of ``integrator``; raises
    ParameterError, naming the parameter that asked for them, when the estimate exceeds
    MAX_ESTIMATED_HOURS (STEP_COST: lower bounds, so the run would take at least that long)."""
    fixed, per = STEP_COST[integrator]
    stages = timing.order if integrator == "explicit" else 1
    seconds = float(count) * stages * (fixed + per * problem.n_nodes * max(1, channels))
    if not seconds <= MAX_ESTIMATED_HOURS * 3600.0:  # also inf and NaN
        if timing.steps is not None:
            name, value = "steps", f"{timing.steps:d}"
        elif timing.dt is not None:
            name, value = "dt", f"{timing.dt:g}"
        else:
            name = "fwhm" if timing.fwhm is not None else "time"
            value = f"{getattr(timing, name):g}"
        if integrator != "semi-implicit":
            hint = ("{integrator} semi-implicit (unconditionally stable: "
                    f"{DEFAULT_IMPLICIT_STEPS} steps by default) or a shorter time")
        else:
            hint = "fewer {steps}" if timing.steps is not None else "a shorter time, or fix the count with {steps}"
        raise ParameterError(
            name, f"{value} asks for {count:.3g} {integrator} {what} on {problem.n_nodes} nodes: estimated at least "
                  f"{seconds / 3600.0:.3g} hours, more than the {MAX_ESTIMATED_HOURS:g} hours a run may be "
                  f"estimated at; use {hint}")
    return seconds


@dataclass(frozen=True, eq=False)
class Plan:
    """How :func:`integrate` advances the data, resolved once (:func:`resolve_plan`).

    Attributes
    ----------
    integrator : "explicit", "semi-implicit" or "chebyshev" (never "auto")
    order : 1 or 2
    dt : float
        Step size; chebyshev: the whole time.
    nmax : int
        Steps to take; with ``until_std`` the most steps allowed.
    time : float or None
        The total time, None for ``until_std`` without a cap.
    clamp : bool
        Clamp every explicit Euler stage (explicit integrator only).
    until_std : float or None
    region : (#R,) int64 or None
    dt_stable : float
        The problem's stable explicit step.
    """

    integrator: str
    order: int
    dt: float
    nmax: int
    time: float | None
    clamp: bool
    until_std: float | None
    region: np.ndarray | None
    dt_stable: float


def auto_stepper(explicit_steps: float, semi_implicit_steps: float | None = None) -> str:
    """"explicit" or "semi-implicit": the stepper ``auto`` takes for a run of ``explicit_steps``
    stable explicit steps (or ``semi_implicit_steps`` semi-implicit ones, when the caller knows
    them), by the module header's rule.

    >>> auto_stepper(500), auto_stepper(5000), auto_stepper(500, 100)
    ('explicit', 'semi-implicit', 'semi-implicit')
    """
    ok = explicit_steps <= AUTO_EXPLICIT_MAX_STEPS and (
        semi_implicit_steps is None or explicit_steps <= EXPLICIT_STEP_RATIO * semi_implicit_steps)
    return "explicit" if ok else "semi-implicit"


def resolve_plan(problem: Problem, timing: TimeSpec, *, chebyshev: bool, max_steps: int = 1_000_000,
                 channels: int = 1) -> Plan:
    """The integrator, step size and number of steps for ``timing`` on ``problem``.

    Parameters
    ----------
    problem : Problem
    timing : TimeSpec
    chebyshev : whether the problem has a Chebyshev form (Problem.chebyshev_form)
    max_steps : the most steps ``until_std`` may take without a time
    channels : the data's channels (for the cost estimate)

    Returns
    -------
    Plan

    Raises ParameterError (``integrator``) for chebyshev without a linear form,
    (``dt``) for an explicit step above the stable one, and (naming the
    parameter that asked for them) for steps estimated to take longer than
    MAX_ESTIMATED_HOURS (refuse_long_run).
    """
    integrator = timing.integrator
    if integrator == "chebyshev" and not chebyshev:
        raise ParameterError("integrator", "chebyshev solves linear heat only")
    dt_stable = problem.dt_stable()
    T, dt, steps, until_std = timing.total_time, timing.dt, timing.steps, timing.until_std
    if integrator == "auto":
        if chebyshev and until_std is None and not timing.fixed_steps:
            integrator = "chebyshev"
        elif dt is not None and dt > dt_stable:
            integrator = "semi-implicit"
        elif until_std is not None:
            integrator = "explicit"
        else:
            integrator = auto_stepper(T / dt_stable)
    if integrator == "explicit" and dt is not None and dt > dt_stable * (1 + 1e-12) and problem.linear is None:
        raise ParameterError("dt", f"{dt:g} is unstable for the explicit integrator (stable up to {dt_stable:.4g}); "
                                   "use a smaller {dt} or the semi-implicit {integrator}")
    if until_std is None:
        if steps is None:
            if dt is not None:
                n = T / dt
            elif integrator == "explicit":
                n = T / dt_stable
            else:
                n = DEFAULT_IMPLICIT_STEPS
            if integrator != "chebyshev":  # before ceil: T / dt may be inf
                refuse_long_run(problem, integrator, n, channels, timing)
            steps = max(1, math.ceil(n - 1e-9)) if dt is not None else max(1, math.ceil(n))
        elif integrator != "chebyshev":
            refuse_long_run(problem, integrator, steps, channels, timing)
        dt = T / steps if steps > 0 else 0.0
        nmax = steps
    else:
        if dt is None:
            dt = dt_stable if integrator == "explicit" else 10 * dt_stable
        nmax = max_steps if T is None else max(1, math.ceil(min(T / dt, 1e18) - 1e-9))
    return Plan(integrator=integrator, order=timing.order, dt=dt, nmax=nmax, time=T,
                clamp=bool(timing.clamp and integrator == "explicit"), until_std=until_std, region=timing.region,
                dt_stable=dt_stable)


def integrate(
    problem: Problem,
    U0: np.ndarray,
    timing: TimeSpec,
    *,
    max_steps: int = 1_000_000,
    project: Callable[[np.ndarray], np.ndarray] | None = None,
    progress: Callable[[float], None] | None = None,
) -> tuple[np.ndarray, dict]:
    """Advance U0 under the problem's flow as ``timing`` says.

    Parameters
    ----------
    problem : Problem
    U0 : (#N,) or (#N, C) float
    timing : TimeSpec
        Time (or FWHM), steps and dt, integrator, order, clamp, until_std
        with its region (node indices); see the module header.
    max_steps : the most steps ``until_std`` may take when no time caps it
    project : applied to U after every step (e.g. renormalize chromaticity,
        or the closest-point re-extension)
    progress : called with the fraction done

    Returns
    -------
    U : same shape as U0
    info : dict — integrator, order, dt, steps, time, dt_stable_explicit,
        lambda_max_bound, clamp, solver statistics, seconds

    Examples
    --------
    >>> from meshlevel.explicit.discretization import mesh_discretization
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> U, info = integrate(Problem(mesh_discretization(V, F), Flow("heat")), V[:, 2], TimeSpec(time=0.1))
    >>> info["integrator"], bool(abs(U - math.exp(-0.2) * V[:, 2]).max() < 0.01)
    ('chebyshev', True)
    """
    t0 = _time.perf_counter()
    squeeze = U0.ndim == 1
    U = np.array(U0, dtype=np.float64).reshape(U0.shape[0], -1)
    cheb = problem.chebyshev_form()
    plan = resolve_plan(problem, timing, chebyshev=cheb is not None, max_steps=max_steps, channels=U.shape[1])
    if plan.integrator == "chebyshev":
        refuse_long_run(problem, "chebyshev", chebyshev_terms(cheb[1], plan.time,
                                                              series_tolerance(cheb[0], timing.precision)),
                        U.shape[1], timing, what="series terms")
    info: dict = {
        "integrator": plan.integrator,
        "order": plan.order,
        "dt": plan.dt,
        "dt_stable_explicit": plan.dt_stable,
        "lambda_max_bound": problem.lambda_bound(),
        "clamp": plan.clamp,
    }
    conserve = problem.conserving and project is None and not plan.clamp
    if conserve:
        m = problem.mass_weights()
        mass_before = m @ U
    if plan.until_std is not None:
        info["std_start"] = _region_std(U, plan.region)
    done, dt, cg_iters = 0, plan.dt, 0
    tolerance = 0.0  # the integrator's own error, relative to the data's largest magnitude
    U_start = U
    if plan.integrator == "chebyshev":
        U, extra = _chebyshev_run(U, plan, cheb, project, problem.monotone(plan, U.shape[1]),
                                  series_tolerance(cheb[0], timing.precision))
        if extra is None:
            # the series diverged (the data grew: the spectrum left [0, λ̄]); backward-Euler type
            # steps are stable for every spectrum in the right half-plane
            steps = problem.fallback_steps(plan.time)
            refuse_long_run(problem, "semi-implicit", steps, U.shape[1], timing)
            plan = replace(plan, integrator="semi-implicit", dt=plan.time / steps, nmax=steps)
            info.update(integrator="semi-implicit", dt=plan.dt, warnings=[
                f"the Chebyshev heat series diverged (operator spectrum outside [0, {cheb[1]:.4g}]): "
                f"smoothed with the semi-implicit integrator instead ({steps} steps)"])
            U, done, cg_iters = _semi_implicit_run(problem, U_start, plan, project, progress)
        else:
            info.update(extra)
            tolerance = float(extra["tolerance"])
            done, dt = 1, plan.time
    elif plan.nmax > 0 and plan.dt > 0:
        if plan.integrator == "explicit":
            U, done = _explicit_run(problem, U, plan, project, progress)
        else:
            U, done, cg_iters = _semi_implicit_run(problem, U, plan, project, progress)
    dt = plan.dt if plan.integrator != "chebyshev" else dt
    if plan.integrator == "semi-implicit" and (cg_iters or not problem.is_linear):
        # CG leaves a residual of CG_RTOL per solve: its error, summed over the steps, bounded by the
        # condition number 1 + dt λ̄ of the system (a bound; measured errors are far below it)
        tolerance = min(1.0, CG_RTOL * done * (1.0 + dt * problem.lambda_bound()))
    if plan.until_std is not None:
        info["std_end"] = _region_std(U, plan.region)
        if info["std_end"] > plan.until_std:
            raise DataError(
                f"the standard deviation over the region is still {info['std_end']:.4g} > {plan.until_std:g} "
                f"after {done} steps (t = {done * dt:.4g}); raise the time or check the region"
            )
    if not np.all(np.isfinite(U)):
        raise DataError("the flow produced non-finite values (unstable step?); try the semi-implicit integrator")
    info.update(steps=int(done), time=float(done * dt), seconds=_time.perf_counter() - t0,
                monotone=problem.monotone(plan, U.shape[1]), tolerance=tolerance)
    if conserve:
        mass_after = m @ U
        # Σ m u changes by round-off per step, by the series tail (chebyshev) and, per CG solve, by at
        # most √N times its residual (1ᵀ r ≤ √N ‖r‖₂ ≤ √N CG_RTOL ‖M u‖₂)
        eps_steps = 64 * np.finfo(float).eps * (done + 1)
        cg = CG_RTOL * done * math.sqrt(problem.n_nodes) if cg_iters else 0.0
        info["mass"] = {"before": mass_before.tolist(), "after": mass_after.tolist(),
                        "scale": (m @ np.abs(U_start)).tolist(),
                        "tolerance": float(eps_steps + cg + tolerance)}
    if plan.integrator == "semi-implicit" and not problem.is_linear:
        info["cg_iterations"] = int(cg_iters)
    return (U[:, 0] if squeeze else U), info


def chebyshev_terms(lam: float, T: float, tol: float = CHEBYSHEV_TOL) -> float:
    """How many terms the Chebyshev series of exp(−T B) on [0, λ̄] takes (an upper estimate, float:
    inf for a time whose series could never be summed); what :func:`chebyshev_exp` allocates."""
    a = 0.5 * T * lam
    if not math.isfinite(a):
        return math.inf
    return math.sqrt(2.0 * max(a, 1.0) * (math.log(1.0 / tol) + 10.0)) + 60.0


def series_tolerance(B, precision: str = "float64") -> float:
    """Where the Chebyshev series of ``B`` stops (relative to the data's largest magnitude): the operator's
    own ``tolerance`` when it states one, else CHEBYSHEV_TOL; at least FLOAT32_TOL for a result kept in
    float32 (``precision``, TimeSpec.precision)."""
    tol = float(getattr(B, "tolerance", CHEBYSHEV_TOL))
    return max(tol, FLOAT32_TOL) if precision == "float32" else tol


def _chebyshev_run(U: np.ndarray, plan: Plan, cheb, project, monotone: bool,
                   tol: float) -> tuple[np.ndarray, dict | None]:
    """exp(−T B) U in one series summed to ``tol``, then ``project`` once; (U, None) for a diverged series.

    Diverged: a non-finite result, one whose largest magnitude exceeds twice the data's (heat
    cannot double it: the spectrum of B left the interval and some mode grew), or, on an operator
    with a maximum principle (``monotone``), one outside the data's range by more than the series'
    tolerance and round-off (a mode outside [0, λ̄] is then never damped as heat damps it)."""
    B, lam = cheb
    scale = float(np.abs(U).max()) if U.size else 0.0
    V, terms = chebyshev_exp(B, lam, U, plan.time, tol)
    if not np.all(np.isfinite(V)) or (V.size and np.abs(V).max() > 2.0 * scale + 1e-300):
        return U, None
    if monotone and V.size:
        lo, hi = U.min(axis=0), U.max(axis=0)
        slack = 1e-6 * (hi - lo) + (tol + 1e-13) * scale
        if np.any(V.max(axis=0) > hi + slack) or np.any(V.min(axis=0) < lo - slack):
            return U, None
    if project is not None:
        V = project(V)
    return V, {"dt": plan.time, "chebyshev_terms": terms, "tolerance": tol, "lambda_max_bound": lam}


def _explicit_run(problem: Problem, U: np.ndarray, plan: Plan, project, progress) -> tuple[np.ndarray, int]:
    """Forward Euler (order 1) or SSP-RK2 (order 2) steps, optionally clamped; returns (U, steps done)."""
    nb = problem.disc.neighbors if (plan.clamp and problem.disc is not None) else None
    dt, nmax = plan.dt, plan.nmax

    def euler(V: np.ndarray) -> np.ndarray:
        W = V + dt * problem.rhs(V)
        return _clamp(V, W, nb) if nb is not None else W

    done = 0
    for done in range(1, nmax + 1):
        if plan.order == 1:
            U = euler(U)
        else:
            U = 0.5 * (U + euler(euler(U)))
        if project is not None:
            U = project(U)
        if progress is not None and done % 10 == 0:
            progress(done / nmax)
        if plan.until_std is not None and _region_std(U, plan.region) <= plan.until_std:
            break
    return U, done


def _semi_implicit_run(problem: Problem, U: np.ndarray, plan: Plan, project, progress) -> tuple[np.ndarray, int, int]:
    """Backward Euler (order 1) or BDF2 (order 2) steps; returns (U, steps done, CG iterations)."""
    import scipy.sparse as sp
    import scipy.sparse.linalg as spla

    n, C = U.shape
    dt, nmax = plan.dt, plan.nmax
    flow = problem.flow
    coupled = flow is not None and flow.name == "beltrami" and flow.coupled is not False and C > 1 and not flow.linear
    Uprev = None
    factors: dict = {}
    cg_total = 0
    done = 0
    for done in range(1, nmax + 1):
        bdf2 = plan.order == 2 and Uprev is not None
        a, rhs_old = (1.5, 2.0 * U - 0.5 * Uprev) if bdf2 else (1.0, U)
        Ubar = 2.0 * U - Uprev if bdf2 else U
        if problem.is_linear:
            if a not in factors:
                m, K = problem.system(U, 1)
                A = (sp.diags(a * m) + dt * K).tocsr()
                # sparse LU fills in badly on large meshes and on band (3-D) matrices: CG there
                direct = problem.linear is not None or (n <= SPLU_MAX_NODES and not problem.disc.iterative)
                factors[a] = (m, A, spla.splu(A.tocsc()) if direct else None)
            m, A, lu = factors[a]
            if lu is not None:
                Unew = lu.solve(m[:, None] * rhs_old)
            else:
                Unew = np.empty_like(U)
                for c in range(C):
                    Unew[:, c], it = _cg(A, m * rhs_old[:, c], Ubar[:, c])
                    cg_total += it
        else:
            m, K = problem.system(Ubar, C)
            if coupled:
                mm = np.tile(m, C)
                A = (sp.diags(a * mm) + dt * K).tocsr()
                b = mm * rhs_old.T.ravel()
                x, it = _cg(A, b, Ubar.T.ravel())
                cg_total += it
                Unew = x.reshape(C, n).T
            else:
                A = (sp.diags(a * m) + dt * K).tocsr()
                Unew = np.empty_like(U)
                for c in range(C):  # a few channels, one matrix
                    Unew[:, c], it = _cg(A, m * rhs_old[:, c], Ubar[:, c])
                    cg_total += it
        Uprev, U = U, Unew
        if project is not None:
            U = project(U)
        if progress is not None:
            progress(done / nmax)
        if plan.until_std is not None and _region_std(U, plan.region) <= plan.until_std:
            break
    return U, done, cg_total


def _cg(A, b, x0):
    import scipy.sparse.linalg as spla

    d = A.diagonal()
    Minv = spla.LinearOperator(A.shape, matvec=lambda r: r / d, dtype=np.float64)
    count = [0]

    def cb(_):
        count[0] += 1

    x, status = spla.cg(A, b, x0=x0, rtol=CG_RTOL, atol=0.0, maxiter=5000, M=Minv, callback=cb)
    if status != 0:
        x = spla.spsolve(A.tocsc(), b)
    return x, count[0]


def _scaled_bessel_i(a: float, tol: float) -> np.ndarray:
    """e^{−a} I_k(a) for k = 0..N, N the first index where the tail is below tol.

    Miller's backward recurrence I_{k−1} = (2k/a) I_k + I_{k+1}, normalized by
    e^{a} = I_0 + 2 Σ_{k≥1} I_k; stable for every a > 0, no special functions.
    """
    n_start = int(np.sqrt(2.0 * max(a, 1.0) * (np.log(1.0 / tol) + 10.0)) + 30 + (a < 50) * 30)  # chebyshev_terms
    b = np.zeros(n_start + 2)
    b[n_start] = 1e-300
    for k in range(n_start, 0, -1):  # scalar recurrence over series terms, not data
        b[k - 1] = (2.0 * k / a) * b[k] + b[k + 1]
        if b[k - 1] > 1e250:
            b[k - 1 :] *= 1e-250
    total = b[0] + 2.0 * b[1:].sum()
    ive = b[: n_start + 1] / total
    tail = 2.0 * np.cumsum(ive[::-1])[::-1]  # Σ_{j≥k} 2 e^{−a} I_j
    N = int(np.argmax(tail < tol)) if np.any(tail < tol) else n_start
    return ive[: max(N, 1) + 1]


class FusedSeriesOperator:
    """B as a callable (``B(V)``) with the fused Chebyshev term chebyshev_exp looks for
    (``recurrence``): the compiled csr_chebyshev_step over a CSR matrix A with B V = (A V) / denom."""

    def __init__(self, apply: Callable[[np.ndarray], np.ndarray], csr: tuple, denom: np.ndarray) -> None:
        self.apply, self.csr, self.denom = apply, csr, denom

    def __call__(self, V: np.ndarray) -> np.ndarray:
        return self.apply(V)

    def recurrence(self, v: np.ndarray, v_prev: np.ndarray, out: np.ndarray, ck: float, alpha: float) -> None:
        """v_prev ← 2 ((alpha B v) − v) − v_prev and out += ck v_prev, in place, in one pass."""
        indptr, cols, vals = self.csr
        C = 1 if v.ndim == 1 else v.shape[1]
        _gradient.csr_chebyshev_step(indptr, cols, vals, self.denom, v, v_prev, out, C, alpha, ck)


def fused_series_operator(apply: Callable[[np.ndarray], np.ndarray], A, mass: np.ndarray | None):
    """``apply`` (B V = −A V when ``mass`` is None, else (A V) / mass), with the fused Chebyshev term when
    the compiled kernel is loaded and A is a numpy-only CSR-backed operator (discretization.CooOperator);
    ``apply`` itself otherwise."""
    if _gradient is None or not hasattr(A, "csr_arrays"):
        return apply
    denom = np.full(A.shape[0], -1.0) if mass is None else np.ascontiguousarray(mass, dtype=np.float64)
    return FusedSeriesOperator(apply, A.csr_arrays, denom)


def chebyshev_exp(B: Callable[[np.ndarray], np.ndarray], lam: float, U: np.ndarray, T: float,
                  tol: float | None = None) -> tuple[np.ndarray, int]:
    """exp(−T B) U by the Chebyshev series on [0, λ̄] (see the module header), truncated where the rest is
    below ``tol`` (default: :func:`series_tolerance` of B) times the data's largest magnitude.

    B : callable V ↦ B V, the spectrum of B in [0, λ̄] (a nonsymmetric B whose
    eigenvalues have small imaginary parts works too: the series of the entire
    function e^z converges on the thin ellipse around the interval; the
    closest-point operator of implicit.closest_point is one).
    Returns (exp(−T B) U, number of products with B).
    """
    if T == 0:
        return U.copy(), 0
    a = 0.5 * T * lam
    c = _scaled_bessel_i(a, series_tolerance(B) if tol is None else tol)
    c[1:] *= 2.0 * (-1.0) ** np.arange(1, c.size)

    def y(V: np.ndarray) -> np.ndarray:  # the spectrum [0, λ̄] mapped onto [−1, 1]
        return (2.0 / lam) * B(V) - V

    # B.recurrence(v, v_prev, out, c_k, 2/λ̄), when given, fuses v_prev ← 2 y(v) − v_prev and
    # out += c_k v_prev into one pass (a compiled kernel for the closest-point operator)
    fused = getattr(B, "recurrence", None)
    v_prev, v = np.array(U, dtype=np.float64, order="C"), np.ascontiguousarray(y(U))
    out = c[0] * U + c[1] * v if c.size > 1 else c[0] * U
    for k in range(2, c.size):
        if fused is not None:
            fused(v, v_prev, out, float(c[k]), 2.0 / lam)
            v_prev, v = v, v_prev
        else:
            v_prev, v = v, 2.0 * y(v) - v_prev
            out += c[k] * v
    return out, int(c.size - 1)
