"""The few pieces every backend hands to the shared integrator.

A backend describes its geometry as q quadrature points (mesh faces, or band
voxels), each with a gradient stencil: the gradient there is
``∇u_q = Σ_k grad[q, :, k] · u[cols[q, k]]``. With a quadrature weight w_q
(face area, voxel |N|) and a lumped mass per node, every flow reads

    M u_t = − ψ ⊙ Dᵀ W D u,   W = diag(w_q Φ_q)

with Φ_q the flow's conductance (a scalar, or a C×C channel-mixing matrix
for the coupled Beltrami flow) and ψ its prefactor, evaluated per node from
the quadrature points around it through ``avg``.

See also: meshlevel.explicit.discretization (mesh faces),
meshlevel.flows (Φ and ψ), meshlevel.integrate.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._kernels import load

_gradient = load("meshlevel._gradient")  # compiled D and Dᵀ W (meshlevel/_gradient.c); the CSR products otherwise


@dataclass
class Discretization:
    """Gradient stencils, quadrature weights and lumped mass.

    Attributes
    ----------
    cols : (#Q, K) int64
        Nodes each quadrature point's gradient reads (pad with any valid node
        and a zero stencil weight).
    grad : (#Q, 3, K) float64
        Stencil weights: ambient gradient at q = grad[q] @ u[cols[q]].
    weights : (#Q,) float64
        Quadrature weights (areas).
    mass : (#N,) float64
        Lumped mass per node.
    avg : sparse (#N, #Q) or None
        Rows sum to one: how a node averages quadrature values (its one-ring);
        None means quadrature points are the nodes themselves. May be given
        as a zero-argument callable that builds it when first needed.
    neighbors : sparse (#N, #N) or None
        Pattern of each node's closed neighbourhood, for the max–min clamp
        (or a callable building it).
    """

    cols: np.ndarray
    grad: np.ndarray
    weights: np.ndarray
    mass: np.ndarray
    avg: object = None
    neighbors: object = None
    iterative: bool = False  # solve systems by CG: sparse LU fills in badly on band (3-D) matrices
    _D: object = field(default=None, repr=False)
    _DT: object = field(default=None, repr=False)
    _pattern: dict = field(default_factory=dict, repr=False)

    @property
    def n_nodes(self) -> int:
        return int(self.mass.shape[0])

    @property
    def n_quad(self) -> int:
        return int(self.cols.shape[0])

    @property
    def D(self):
        """The gradient as a sparse 3#Q by #N matrix (row 3q+d)."""
        if self._D is None:
            import scipy.sparse as sp

            q, k = self.cols.shape
            # every row has exactly K entries: build CSR directly, no COO sort
            indptr = np.arange(0, 3 * q * k + 1, k, dtype=np.int64)
            cols = np.repeat(self.cols, 3, axis=0).ravel()
            self._D = sp.csr_matrix((self.grad.reshape(-1), cols, indptr), shape=(3 * q, self.n_nodes))
            self._DT = self._D.T  # CSC view: its matvec needs no transposed copy
        return self._D

    def _kernel_ready(self) -> bool:
        if _gradient is None:
            return False
        if "kernel" not in self._pattern:
            self.cols = np.ascontiguousarray(self.cols, dtype=np.int64)
            self.grad = np.ascontiguousarray(self.grad, dtype=np.float64)
            self.weights = np.ascontiguousarray(self.weights, dtype=np.float64)
            self._pattern["kernel"] = True
        return True

    def gradient(self, U: np.ndarray) -> np.ndarray:
        """(#Q, 3, C) gradients of the (#N, C) data U."""
        if U.shape[1] == 1 and self._kernel_ready():
            V = np.ascontiguousarray(U, dtype=np.float64)
            out = np.empty((self.n_quad, 3, V.shape[1]))
            _gradient.gradient(self.cols, self.grad, V, out, self.cols.shape[1], V.shape[1])
            return out
        return (self.D @ U).reshape(self.n_quad, 3, U.shape[1])

    def divergence(self, flux: np.ndarray) -> np.ndarray:
        """Dᵀ (w ⊙ flux) for a (#Q, 3, C) flux: (#N, C), the weak divergence (sign: stiffness)."""
        if self._kernel_ready():
            F = np.ascontiguousarray(flux, dtype=np.float64)
            out = np.empty((self.n_nodes, F.shape[2]))
            _gradient.divergence(self.cols, self.grad, self.weights, F, out, self.cols.shape[1], F.shape[2])
            return out
        self.D
        wf = flux * self.weights[:, None, None]
        return self._DT @ wf.reshape(3 * self.n_quad, flux.shape[2])

    def flow_rhs(self, code: tuple[int, float], U: np.ndarray) -> np.ndarray | None:
        """u_t of a scalar (#N, 1) U under the flow with ``Flow.kernel_code()`` ``code``, in one
        compiled pass (gradient, conductance, divergence, mass, prefactor); None without the kernel."""
        if U.shape[1] != 1 or not self._kernel_ready():
            return None
        kind, param = code
        at_nodes = self.avg is None
        V = np.ascontiguousarray(U, dtype=np.float64)
        scratch = self._pattern.get("scratch")
        if scratch is None:  # reused across steps: fresh pages cost more than the pass itself
            scratch = self._pattern["scratch"] = np.empty((self.n_quad, 3))
            self._pattern["g"] = np.empty(self.n_quad)
            self._pattern["mass64"] = np.ascontiguousarray(self.mass, dtype=np.float64)
        g = self._pattern["g"]
        out = np.empty((self.n_nodes, 1))
        _gradient.flow_rhs(self.cols, self.grad, self.weights, self._pattern["mass64"], V, scratch, g, out,
                           self.cols.shape[1], kind, float(param), int(at_nodes))
        if kind == 4 and not at_nodes:
            out /= np.sqrt(self.to_nodes(g))[:, None]
        return out

    def __getattribute__(self, name: str):
        value = object.__getattribute__(self, name)
        if name in ("avg", "neighbors", "grad") and callable(value):
            # built on first use: the heat path needs neither, nor the scipy import they cost
            value = value()
            object.__setattr__(self, name, value)
        return value

    def to_nodes(self, values: np.ndarray) -> np.ndarray:
        """Average a per-quadrature-point quantity onto the nodes."""
        return values if self.avg is None else self.avg @ values

    def stiffness_operator(self) -> "CooOperator":
        """K = Dᵀ diag(w) D as a numpy-only operator (duplicates summed), for matrix–vector products.

        scipy.sparse costs 0.19 s to import, more than a whole heat run on
        fsaverage5; this operator's products are slower (≈ 5×) but the heat
        schemes need few of them.
        """
        if "heat" in self._pattern:  # a backend that assembled it from its own formula (mesh cotangents)
            return self._pattern["heat"]
        q, k = self.cols.shape
        n = self.n_nodes
        E = self._local()
        wE = (self.weights[:, None, None] * E).ravel()
        r = np.broadcast_to(self.cols[:, :, None], (q, k, k)).ravel()
        c = np.broadcast_to(self.cols[:, None, :], (q, k, k)).ravel()
        uniq, inv = np.unique(r * n + c, return_inverse=True)
        vals = np.bincount(inv, weights=wE, minlength=uniq.size)
        return CooOperator(uniq // n, uniq % n, vals, n)

    # -- assembled stiffness Dᵀ diag(w c) D, with the sparsity pattern cached --
    def _local(self):
        if "E" not in self._pattern:
            # E_q = G_qᵀ G_q: the stencil's own K×K stiffness, computed once
            # (entry by entry: einsum over tiny trailing axes is several times slower)
            q, _, k = self.grad.shape
            E = np.empty((q, k, k))
            g = [self.grad[:, :, a] for a in range(k)]
            for a in range(k):
                for b in range(a, k):
                    E[:, a, b] = E[:, b, a] = (g[a] * g[b]).sum(axis=1)
            self._pattern["E"] = E
        return self._pattern["E"]

    def _index(self, channels: int):
        key = ("idx", channels)
        if key not in self._pattern:
            q, k = self.cols.shape
            n = self.n_nodes
            r = np.broadcast_to(self.cols[:, :, None], (q, k, k))
            c = np.broadcast_to(self.cols[:, None, :], (q, k, k))
            if channels == 1:
                keys = (r.astype(np.int64) * n + c).ravel()
            else:
                a = np.arange(channels)
                R = a[None, :, None, None, None] * n + r[:, None, None, :, :]
                Cc = a[None, None, :, None, None] * n + c[:, None, None, :, :]
                keys = (R.astype(np.int64) * (channels * n) + Cc).ravel()
            uniq, inv = np.unique(keys, return_inverse=True)
            size = channels * n
            rows = uniq // size
            indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=size))])
            self._pattern[key] = (inv, (uniq % size).astype(np.int64), indptr, size)
        return self._pattern[key]

    def stiffness(self, coeff: np.ndarray | None = None, channels: int = 1):
        """Assemble K = Dᵀ diag(w · coeff) D.

        coeff : None (≡ 1), (#Q,) scalar conductance, or (#Q, C, C) channel
        mixing (then K is the C#N square block matrix, unknowns ordered
        channel-major: index a·#N + i).
        """
        import scipy.sparse as sp

        E = self._local()
        wc = self.weights if coeff is None else self.weights * (coeff if coeff.ndim == 1 else 1.0)
        if coeff is not None and coeff.ndim == 3:
            channels = coeff.shape[1]
            vals = (self.weights[:, None, None, None, None] * coeff[:, :, :, None, None]) * E[:, None, None, :, :]
        else:
            channels = 1
            vals = wc[:, None, None] * E
        calls = self._pattern.get(("calls", channels), 0) + 1
        self._pattern[("calls", channels)] = calls
        if calls == 1:
            # one-off assembly (heat): COO summation is cheaper than building the pattern
            q, k = self.cols.shape
            n = self.n_nodes
            r = np.broadcast_to(self.cols[:, :, None], (q, k, k))
            c = np.broadcast_to(self.cols[:, None, :], (q, k, k))
            if channels > 1:
                a = np.arange(channels)[None, :, None, None, None] * n
                r = np.broadcast_to(a + r[:, None, None], vals.shape)
                c = np.broadcast_to(np.arange(channels)[None, None, :, None, None] * n + c[:, None, None], vals.shape)
            size = channels * n
            return sp.csr_matrix((vals.ravel(), (r.ravel(), c.ravel())), shape=(size, size))
        # repeated assembly (lagged diffusivity): cache the pattern, then only bincount
        inv, cols, indptr, size = self._index(channels)
        data = np.bincount(inv, weights=vals.ravel(), minlength=cols.shape[0])
        return sp.csr_matrix((data, cols, indptr), shape=(size, size))

    def lambda_max_bound(self, K: "CooOperator | None" = None) -> float:
        """Upper bound of the largest eigenvalue of M⁻¹ K (heat conductance).

        Gershgorin on M^-½ K M^-½: with the assembled K when given (tighter),
        else each |K_ij| bounded by the sum over quadrature points of
        |w_q E_q| (triangle inequality, no assembly). Never below λ_max.
        """
        s = 1.0 / np.sqrt(self.mass)
        if K is not None:
            if hasattr(K, "indptr"):  # scipy CSR
                return float(np.max(s * (abs(K) @ s)))
            return float(np.max(s * np.bincount(K.rows, weights=np.abs(K.vals) * s[K.cols], minlength=self.n_nodes)))
        if "E" not in self._pattern and self._kernel_ready():
            row = np.empty(self.n_nodes)
            _gradient.gershgorin_rows(self.cols, self.grad, self.weights, np.ascontiguousarray(s), row,
                                      self.cols.shape[1])
            return float(np.max(s * row))
        E = self._local()
        contrib = self.weights[:, None] * np.einsum("qkl,ql->qk", np.abs(E), s[self.cols])
        row = np.bincount(self.cols.ravel(), weights=contrib.ravel(), minlength=self.n_nodes)
        return float(np.max(s * row))


@dataclass
class CooOperator:
    """A square sparse matrix in summed COO form with numpy-only products."""

    rows: np.ndarray
    cols: np.ndarray
    vals: np.ndarray
    n: int

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n, self.n)

    def _csr(self):
        """(indptr, cols, vals) with rows sorted, built once, for the compiled product."""
        csr = self.__dict__.get("_csr_arrays")
        if csr is None:
            rows, cols, vals = self.rows, self.cols, self.vals
            if rows.size and np.any(rows[1:] < rows[:-1]):
                order = np.argsort(rows, kind="stable")
                rows, cols, vals = rows[order], cols[order], vals[order]
            indptr = np.zeros(self.n + 1, dtype=np.int64)
            np.cumsum(np.bincount(rows, minlength=self.n), out=indptr[1:])
            csr = (indptr, np.ascontiguousarray(cols, dtype=np.int64), np.ascontiguousarray(vals, dtype=np.float64))
            self.__dict__["_csr_arrays"] = csr
        return csr

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        if _gradient is not None and x.ndim in (1, 2) and x.shape[0] == self.n:
            indptr, cols, vals = self._csr()
            X = np.ascontiguousarray(x, dtype=np.float64)
            out = np.empty(X.shape)
            _gradient.csr_matvec(indptr, cols, vals, X, out, 1 if X.ndim == 1 else X.shape[1])
            return out
        if x.ndim == 1:
            return np.bincount(self.rows, weights=self.vals * x[self.cols], minlength=self.n)
        prod = self.vals[:, None] * x[self.cols]
        return np.stack([np.bincount(self.rows, weights=prod[:, j], minlength=self.n) for j in range(x.shape[1])], axis=1)

    def tocsr(self):
        import scipy.sparse as sp

        return sp.csr_matrix((self.vals, (self.rows, self.cols)), shape=self.shape)
