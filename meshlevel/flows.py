"""The PDE family u_t = ψ(u) · div_S(Φ(u) ∇_S u), defined once for both backends.

Each flow maps the gradients at the quadrature points, J of shape
(#Q, 3, C) (C channels), to

* Φ: the conductance, (#Q,) when it is a scalar shared by all channels, or
  (#Q, C, C) when it mixes channels (coupled Beltrami); the flux is J Φ;
* g: the quantity whose one-ring mean gives the prefactor ψ = 1/√mean(g)
  (the metric determinant det G for Beltrami), or None when ψ ≡ 1.

| flow          | Φ                                | ψ          |
|---------------|----------------------------------|------------|
| heat          | 1                                | 1          |
| tv            | 1/√(ε² + Σ_a |∇U^a|²)            | 1          |
| perona-malik  | exp(−s²/K²) or 1/(1 + s²/K²)     | 1          |
| beltrami      | √det G · G⁻¹ (C=1: 1/√(1+β²s²))  | 1/√det G   |

For Beltrami with C channels, with the C×C Gram matrix K = I + β² JᵀJ one
has det G = det K and G⁻¹ J = J K⁻¹ (J's columns are tangent), so
Φ = √det K · K⁻¹: no 3×3 inverse is needed, only a C×C one.

See also: meshlevel.discretization (where Φ and ψ enter), meshlevel.integrate,
meshlevel/_conductance.h (the compiled Φ of the scalar flows).

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006 (the family and its Beltrami member).
P. Perona and J. Malik, "Scale-space and edge detection using anisotropic
diffusion", IEEE PAMI 12(7), 1990.
L. Rudin, S. Osher and E. Fatemi, "Nonlinear total variation based noise
removal algorithms", Physica D 60, 1992.
N. Sochen, R. Kimmel and R. Malladi, "A general framework for low level
vision", IEEE TIP 7(3), 1998 (the Beltrami flow).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernels import load
from .errors import ParameterError
from .vocabulary import DEFAULT_BETA, DEFAULT_EPSILON, DEFAULT_KAPPA, DEFAULT_PM_KIND, FLOWS, PM_KINDS

_gradient = load("meshlevel._gradient")  # the compiled right-hand sides, whose conductance kinds are numbered there

#: Conductance kind of each scalar nonlinear flow for the compiled flow_rhs kernels, keyed by Flow.name (and
#: pm_kind for Perona–Malik): the numbers meshlevel/_conductance.h gives them, read from the compiled module so
#: that they are defined in one place; empty when the kernels are not built.
CONDUCTANCE_KINDS: dict[str, int] = {} if _gradient is None else {
    "tv": _gradient.CONDUCTANCE_TV,
    "perona-malik/exp": _gradient.CONDUCTANCE_PM_EXP,
    "perona-malik/rational": _gradient.CONDUCTANCE_PM_RATIONAL,
    "beltrami": _gradient.CONDUCTANCE_BELTRAMI,
}

#: The range of β, ε and K (β may also be 0): their squares and the squares' inverses stay finite.
PARAMETER_RANGE = (1e-150, 1e150)


def _det_inv(K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Determinants (#Q,) and inverses (C, C, #Q) of small SPD matrices stored planar (C, C, #Q).

    Closed-form cofactors for 2×2 and 3×3 (RGB, tangent vectors), each entry
    one vector operation over all quadrature points: batched LAPACK or einsum
    over (#Q, 3, 3) stacks pay a per-matrix overhead that dominates coupled steps.
    """
    C = K.shape[0]
    if C == 2:
        a, b, d = K[0, 0], K[0, 1], K[1, 1]
        det = a * d - b * b
        return det, np.array([[d, -b], [-b, a]]) / det
    if C == 3:
        cof = np.empty_like(K)
        for i in range(3):  # nine cofactors
            for j in range(3):
                r = [x for x in range(3) if x != i]
                c = [x for x in range(3) if x != j]
                cof[j, i] = (-1) ** (i + j) * (K[r[0], c[0]] * K[r[1], c[1]] - K[r[0], c[1]] * K[r[1], c[0]])
        det = K[0, 0] * cof[0, 0] + K[0, 1] * cof[1, 0] + K[0, 2] * cof[2, 0]
        return det, cof / det
    Kq = np.moveaxis(K, 2, 0)
    return np.linalg.det(Kq), np.moveaxis(np.linalg.inv(Kq), 0, 2)


def _coupled_beltrami(J: np.ndarray, b2: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ (C, C, #Q), det G (#Q,) and the flux (#Q, 3, C) of the coupled Beltrami flow."""
    C = J.shape[2]
    Jp = np.ascontiguousarray(J.transpose(1, 2, 0))  # (3, C, #Q): long vectors per entry
    K = np.empty((C, C, J.shape[0]))
    for a in range(C):
        for b in range(a, C):
            v = b2 * (Jp[0, a] * Jp[0, b] + Jp[1, a] * Jp[1, b] + Jp[2, a] * Jp[2, b])
            if a == b:
                v += 1.0
            K[a, b] = v
            K[b, a] = v
    det, inv = _det_inv(K)
    Phi = np.sqrt(det) * inv
    flux = np.empty_like(Jp)
    for d in range(3):
        for b in range(C):
            flux[d, b] = sum(Jp[d, a] * Phi[a, b] for a in range(C))
    return Phi, det, flux.transpose(2, 0, 1)


@dataclass(frozen=True)
class Flow:
    """One member of the family, with its parameters.

    Parameters
    ----------
    name : one of vocabulary.FLOWS ("heat", "tv", "perona-malik", "beltrami")
    beta : float
        Beltrami's aspect ratio β ≥ 0 (β → 0 is heat, β → ∞ the L1 flow).
    epsilon : float
        TV regularization ε > 0 of |∇u|.
    kappa : float
        Perona–Malik contrast K > 0.
    pm_kind : one of vocabulary.PM_KINDS ("exp", "rational")
    coupled : bool or None
        How a nonlinear flow treats the channels of one field. True: one
        metric (Beltrami) or one gradient norm (TV, Perona–Malik) over all
        channels; False: each channel its own scalar flow; None (default):
        by the field's kind (fields.smooth_by_kind): the frames of a time
        series (kind "frames") each their own, the channels of a vector or a
        colour together. Heat is linear: its channels never interact.
    """

    name: str = "heat"
    beta: float = DEFAULT_BETA
    epsilon: float = DEFAULT_EPSILON
    kappa: float = DEFAULT_KAPPA
    pm_kind: str = DEFAULT_PM_KIND
    coupled: bool | None = None

    def __post_init__(self) -> None:
        if self.name not in FLOWS:
            raise ParameterError("name", f"must be one of {', '.join(FLOWS)}, got {self.name!r}")
        if not np.isfinite(self.beta) or self.beta < 0:
            raise ParameterError("beta", f"must be a finite number ≥ 0, got {self.beta}")
        if not np.isfinite(self.epsilon) or self.epsilon <= 0:
            raise ParameterError("epsilon", f"must be > 0, got {self.epsilon}")
        if not np.isfinite(self.kappa) or self.kappa <= 0:
            raise ParameterError("kappa", f"must be > 0, got {self.kappa}")
        # the flows use β², ε² and 1/K², which must be finite: bounds well inside floating point
        for name, low in (("beta", 0.0), ("epsilon", PARAMETER_RANGE[0]), ("kappa", PARAMETER_RANGE[0])):
            v = float(getattr(self, name))
            if v > PARAMETER_RANGE[1] or (0 < v < low):
                raise ParameterError(name, f"must be between {low:g} and {PARAMETER_RANGE[1]:g} (the flows use its "
                                           f"square), got {v:g}")
        if self.pm_kind not in PM_KINDS:
            raise ParameterError("pm_kind", f"must be one of {', '.join(PM_KINDS)}, got {self.pm_kind!r}")

    @property
    def linear(self) -> bool:
        return self.name == "heat" or (self.name == "beltrami" and self.beta == 0.0)

    @property
    def has_prefactor(self) -> bool:
        return self.name == "beltrami" and self.beta > 0

    @property
    def max_conductance(self) -> float:
        """Bound of Φψ over all data: scales the heat step bound into a stable step."""
        return 1.0 / self.epsilon if self.name == "tv" else 1.0

    def coefficients(self, J: np.ndarray) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Conductance Φ and prefactor quantity g at the quadrature points (module header)."""
        if self.linear:
            return None, None
        s2 = np.einsum("qdc,qdc->q", J, J)  # joint squared norm Σ_a |∇U^a|² (einsum is fast for this one)
        if self.name == "tv":
            return 1.0 / np.sqrt(self.epsilon**2 + s2), None
        if self.name == "perona-malik":
            r = s2 / self.kappa**2
            return (np.exp(-r) if self.pm_kind == "exp" else 1.0 / (1.0 + r)), None
        b2 = self.beta**2
        C = J.shape[2]
        if C == 1 or self.coupled is False:
            if C == 1:
                g = 1.0 + b2 * s2
                return 1.0 / np.sqrt(g), g
            raise AssertionError("uncoupled multi-channel Beltrami is run channel by channel")
        Phi, det, _ = _coupled_beltrami(J, b2)
        return np.moveaxis(Phi, 2, 0), det

    def kernel_code(self) -> tuple[int, float] | None:
        """(kind, param) of this scalar flow for the compiled ``flow_rhs`` (meshlevel/_gradient.c),
        None for linear flows or without the kernels; the kernel evaluates the same Φ and g as
        ``coefficients``, its kinds numbered in meshlevel/_conductance.h (CONDUCTANCE_KINDS)."""
        if self.linear:
            return None
        if self.name == "tv":
            key, param = "tv", self.epsilon**2
        elif self.name == "perona-malik":
            key, param = f"perona-malik/{self.pm_kind}", 1.0 / self.kappa**2
        else:
            key, param = "beltrami", self.beta**2
        kind = CONDUCTANCE_KINDS.get(key)
        return None if kind is None else (kind, param)

    def flux(self, J: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """Φ-weighted gradients (#Q, 3, C) and the prefactor quantity g."""
        if self.has_prefactor and J.shape[2] > 1 and self.coupled is not False:
            _, g, flux = _coupled_beltrami(J, self.beta**2)
            return flux, g
        Phi, g = self.coefficients(J)
        if Phi is None:
            return J, g
        if Phi.ndim == 1:
            return J * Phi[:, None, None], g
        return np.einsum("qda,qab->qdb", J, Phi), g

    def describe(self) -> dict:
        """The flow and the parameters it reads, for reports."""
        d = {"flow": self.name}
        if self.name == "beltrami":
            d["beta"] = self.beta
            d["coupled"] = self.coupled
        elif self.name == "tv":
            d["epsilon"] = self.epsilon
        elif self.name == "perona-malik":
            d["kappa"] = self.kappa
            d["pm_kind"] = self.pm_kind
        return d
