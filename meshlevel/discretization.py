"""The few pieces every backend hands to the shared integrator.

A backend describes its geometry as q quadrature points (mesh faces, or band
voxels), each with a gradient stencil: the gradient there is
``∇u_q = Σ_k grad[q, :, k] · u[cols[q, k]]``. With a quadrature weight w_q
(face area, voxel |N|) and a lumped mass per node, every flow reads

    M u_t = − ψ ⊙ Dᵀ W D u,   W = diag(w_q Φ_q)

with Φ_q the flow's conductance (a scalar, or a C×C channel-mixing matrix
for the coupled Beltrami flow) and ψ its prefactor, evaluated per node from
the quadrature points around it through ``avg``.

Discretization(cols, grad, weights, mass, avg=None, neighbors=None, *, iterative=False, heat=None)
    ``grad``, ``avg`` and ``neighbors`` may be given as zero-argument
    callables: each is built the first time it is read, so that the heat
    path builds neither the gradients nor the one-ring matrices (nor
    imports scipy.sparse, which they need).
CooOperator(rows, cols, vals, n)
    A square sparse matrix with numpy-only products (heat on a mesh needs
    no scipy).

See also: meshlevel.explicit.discretization (mesh faces),
meshlevel.flows (Φ and ψ), meshlevel.integrate.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ._kernels import load

_gradient = load("meshlevel._gradient")  # compiled D and Dᵀ W (meshlevel/_gradient.c); the CSR products otherwise

class Discretization:
    """Gradient stencils, quadrature weights and lumped mass.

    Parameters
    ----------
    cols : (#Q, K) int
        Nodes each quadrature point's gradient reads (pad with any valid node
        and a zero stencil weight).
    grad : (#Q, 3, K) float, or a callable returning it
        Stencil weights: ambient gradient at q = grad[q] @ u[cols[q]].
    weights : (#Q,) float
        Quadrature weights (areas).
    mass : (#N,) float
        Lumped mass per node.
    avg : sparse (#N, #Q), None, or a callable returning it
        Rows sum to one: how a node averages quadrature values (its one-ring);
        None means quadrature points are the nodes themselves.
    neighbors : sparse (#N, #N), None, or a callable returning it
        Pattern of each node's closed neighbourhood, for the max–min clamp.
    iterative : bool
        Solve systems by CG: sparse LU fills in badly on band (3-D) matrices.
    heat : CooOperator, optional
        The heat stiffness Dᵀ diag(w) D when the backend assembles it from
        its own closed formula (mesh cotangents); :meth:`stiffness_operator`
        returns it instead of assembling.

    Builders are called once, on first read; ``cols``, ``grad``,
    ``weights`` and ``mass`` are stored C-contiguous (int64, float64), the
    layout the compiled kernels read.
    """

    def __init__(self, cols: np.ndarray, grad, weights: np.ndarray, mass: np.ndarray, avg=None, neighbors=None,
                 *, iterative: bool = False, heat: CooOperator | None = None) -> None:
        self.cols = np.ascontiguousarray(cols, dtype=np.int64)
        self.weights = np.ascontiguousarray(weights, dtype=np.float64)
        self.mass = np.ascontiguousarray(mass, dtype=np.float64)
        self.iterative = bool(iterative)
        self.heat = heat
        self._grad = grad if callable(grad) else np.ascontiguousarray(grad, dtype=np.float64)
        self._avg = avg
        self._neighbors = neighbors
        # sparsity patterns of the repeated assembly, per number of channels (stiffness(reuse_pattern=True))
        self._patterns: dict[int, tuple] = {}

    def __repr__(self) -> str:
        return f"Discretization(n_nodes={self.n_nodes}, n_quad={self.n_quad}, stencil={self.cols.shape[1]})"

    @property
    def grad(self) -> np.ndarray:
        """(#Q, 3, K) float64 stencil weights (built on first read when given as a builder)."""
        if callable(self._grad):
            self._grad = np.ascontiguousarray(self._grad(), dtype=np.float64)
        return self._grad

    @property
    def avg(self):
        """Sparse (#N, #Q) node average of quadrature values, or None (built on first read)."""
        if callable(self._avg):
            self._avg = self._avg()
        return self._avg

    @property
    def neighbors(self):
        """Sparse (#N, #N) closed-neighbourhood pattern, or None (built on first read)."""
        if callable(self._neighbors):
            self._neighbors = self._neighbors()
        return self._neighbors

    @property
    def at_nodes(self) -> bool:
        """Whether the quadrature points are the nodes (no average), read without building ``avg``."""
        return self._avg is None

    @property
    def n_nodes(self) -> int:
        return int(self.mass.shape[0])

    @property
    def n_quad(self) -> int:
        return int(self.cols.shape[0])

    @cached_property
    def D(self):
        """The gradient as a sparse 3#Q by #N matrix (row 3q+d), CSR."""
        import scipy.sparse as sp

        q, k = self.cols.shape
        # every row has exactly K entries: build CSR directly, no COO sort
        indptr = np.arange(0, 3 * q * k + 1, k, dtype=np.int64)
        cols = np.repeat(self.cols, 3, axis=0).ravel()
        return sp.csr_matrix((self.grad.reshape(-1), cols, indptr), shape=(3 * q, self.n_nodes))

    @cached_property
    def DT(self):
        """Dᵀ as the CSC view of :attr:`D`: its products need no transposed copy."""
        return self.D.T

    @cached_property
    def local_stiffness(self) -> np.ndarray:
        """(#Q, K, K) E_q = G_qᵀ G_q, each stencil's own stiffness (computed once).

        Entry by entry over the tiny trailing axes, where an einsum is slower.
        """
        grad = self.grad
        q, _, k = grad.shape
        E = np.empty((q, k, k))
        g = [grad[:, :, a] for a in range(k)]
        for a in range(k):
            for b in range(a, k):
                E[:, a, b] = E[:, b, a] = (g[a] * g[b]).sum(axis=1)
        return E

    @cached_property
    def _flow_buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """(#Q, 3) gradients and (#Q,) metric scratch of flow_rhs, reused across steps.

        Fresh pages on every step would cost more than the compiled pass itself.
        """
        return np.empty((self.n_quad, 3)), np.empty(self.n_quad)

    def gradient(self, U: np.ndarray) -> np.ndarray:
        """(#Q, 3, C) gradients of the (#N, C) data U."""
        if U.shape[1] == 1 and _gradient is not None:
            V = np.ascontiguousarray(U, dtype=np.float64)
            out = np.empty((self.n_quad, 3, V.shape[1]))
            _gradient.gradient(self.cols, self.grad, V, out, self.cols.shape[1], V.shape[1])
            return out
        return (self.D @ U).reshape(self.n_quad, 3, U.shape[1])

    def divergence(self, flux: np.ndarray) -> np.ndarray:
        """Dᵀ (w ⊙ flux) for a (#Q, 3, C) flux: (#N, C), the weak divergence (sign: stiffness)."""
        if _gradient is not None:
            F = np.ascontiguousarray(flux, dtype=np.float64)
            out = np.empty((self.n_nodes, F.shape[2]))
            _gradient.divergence(self.cols, self.grad, self.weights, F, out, self.cols.shape[1], F.shape[2])
            return out
        wf = flux * self.weights[:, None, None]
        return self.DT @ wf.reshape(3 * self.n_quad, flux.shape[2])

    def flow_rhs(self, code: tuple[int, float], U: np.ndarray) -> np.ndarray | None:
        """u_t of a scalar (#N, 1) U under the flow with ``Flow.kernel_code()`` ``code``, in one
        compiled pass (gradient, conductance, divergence, mass, prefactor); None without the kernel."""
        if U.shape[1] != 1 or _gradient is None:
            return None
        kind, param = code
        at_nodes = self.at_nodes
        V = np.ascontiguousarray(U, dtype=np.float64)
        scratch, g = self._flow_buffers
        out = np.empty((self.n_nodes, 1))
        _gradient.flow_rhs(self.cols, self.grad, self.weights, self.mass, V, scratch, g, out,
                           self.cols.shape[1], kind, float(param), int(at_nodes))
        if kind == _gradient.CONDUCTANCE_BELTRAMI and not at_nodes:
            out /= np.sqrt(self.to_nodes(g))[:, None]
        return out

    def to_nodes(self, values: np.ndarray) -> np.ndarray:
        """Average a per-quadrature-point quantity onto the nodes."""
        return values if self.avg is None else self.avg @ values

    def stiffness_operator(self) -> CooOperator:
        """K = Dᵀ diag(w) D as a numpy-only operator (duplicates summed), for matrix–vector products.

        The backend's own ``heat`` when it gave one, else assembled from the
        stencils. Its products need no scipy.sparse, so heat on a mesh runs
        without importing it.
        """
        if self.heat is not None:
            return self.heat
        q, k = self.cols.shape
        n = self.n_nodes
        E = self.local_stiffness
        wE = (self.weights[:, None, None] * E).ravel()
        r = np.broadcast_to(self.cols[:, :, None], (q, k, k)).ravel()
        c = np.broadcast_to(self.cols[:, None, :], (q, k, k)).ravel()
        uniq, inv = np.unique(r * n + c, return_inverse=True)
        vals = np.bincount(inv, weights=wE, minlength=uniq.size)
        return CooOperator(uniq // n, uniq % n, vals, n)

    def _assembly_pattern(self, channels: int) -> tuple:
        """(inverse map, columns, indptr, size) of the assembled K's sparsity, built once per channel count."""
        hit = self._patterns.get(channels)
        if hit is not None:
            return hit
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
        hit = self._patterns[channels] = (inv, (uniq % size).astype(np.int64), indptr, size)
        return hit

    def stiffness(self, coeff: np.ndarray | None = None, channels: int = 1, *, reuse_pattern: bool = False):
        """Assemble K = Dᵀ diag(w · coeff) D as a scipy CSR matrix.

        coeff : None (≡ 1), (#Q,) scalar conductance, or (#Q, C, C) channel
            mixing (then K is the C#N square block matrix, unknowns ordered
            channel-major: index a·#N + i).
        reuse_pattern : the caller assembles again with other coefficients
            (lagged diffusivity): the sparsity pattern is built once and
            kept, and each assembly is one bincount. A one-off assembly
            (heat) sums COO triplets instead, cheaper than building the
            pattern.
        """
        import scipy.sparse as sp

        E = self.local_stiffness
        if coeff is not None and coeff.ndim == 3:
            channels = coeff.shape[1]
            vals = (self.weights[:, None, None, None, None] * coeff[:, :, :, None, None]) * E[:, None, None, :, :]
        else:
            channels = 1
            wc = self.weights if coeff is None else self.weights * coeff
            vals = wc[:, None, None] * E
        if not reuse_pattern:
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
        inv, cols, indptr, size = self._assembly_pattern(channels)
        data = np.bincount(inv, weights=vals.ravel(), minlength=cols.shape[0])
        return sp.csr_matrix((data, cols, indptr), shape=(size, size))

    def lambda_max_bound(self, K: CooOperator | None = None) -> float:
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
        if "local_stiffness" not in self.__dict__ and _gradient is not None:
            # the compiled row sums, without building the local stiffnesses
            row = np.empty(self.n_nodes)
            _gradient.gershgorin_rows(self.cols, self.grad, self.weights, np.ascontiguousarray(s), row,
                                      self.cols.shape[1])
            return float(np.max(s * row))
        E = self.local_stiffness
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

    @cached_property
    def csr_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(indptr, cols, vals) with rows sorted (stably), built once, for the compiled product."""
        rows, cols, vals = self.rows, self.cols, self.vals
        if rows.size and np.any(rows[1:] < rows[:-1]):
            order = np.argsort(rows, kind="stable")
            rows, cols, vals = rows[order], cols[order], vals[order]
        indptr = np.zeros(self.n + 1, dtype=np.int64)
        np.cumsum(np.bincount(rows, minlength=self.n), out=indptr[1:])
        return indptr, np.ascontiguousarray(cols, dtype=np.int64), np.ascontiguousarray(vals, dtype=np.float64)

    def __matmul__(self, x: np.ndarray) -> np.ndarray:
        if _gradient is not None and x.ndim in (1, 2) and x.shape[0] == self.n:
            indptr, cols, vals = self.csr_arrays
            X = np.ascontiguousarray(x, dtype=np.float64)
            out = np.empty(X.shape)
            _gradient.csr_matvec(indptr, cols, vals, X, out, 1 if X.ndim == 1 else X.shape[1])
            return out
        if x.ndim == 1:
            return np.bincount(self.rows, weights=self.vals * x[self.cols], minlength=self.n)
        prod = self.vals[:, None] * x[self.cols]
        return np.stack([np.bincount(self.rows, weights=prod[:, j], minlength=self.n) for j in range(x.shape[1])],
                        axis=1)

    def tocsr(self):
        import scipy.sparse as sp

        return sp.csr_matrix((self.vals, (self.rows, self.cols)), shape=self.shape)
