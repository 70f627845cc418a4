"""Error measures for the experiments: each function's docstring is its definition.

psnr(u, clean)                      peak signal-to-noise ratio in dB (peak 255)
mesh_edges(faces)                   the unique edges, #E by 2
ring_mask(faces, n, seeds, rings)   vertices within ``rings`` edges of the seeds
edge_vertices(faces, clean, jump)   vertices with a neighbour across a true edge
edge_rmse(u, clean, mask)           RMS error on a vertex mask (the edge-keeping measure)
flat_std(u, mask)                   standard deviation on a flat region (the stopping rule)
plateau_fraction(u, clean, ...)     share of ramp edges flattened
plateau_excess(u, clean, ...)       that share beyond what the residual noise alone gives (staircasing)
speckle_share(u, clean, mask, ...)  share of nodes whose residual is an outlier (noise kept as features)
tv_excess(u, clean, ...)            total variation on a ramp over the clean one, minus 1
angle_deg(a, b)                     angle between rows of two arrays, degrees
chroma_angle_deg(rgb, clean)        angle between colour vectors, degrees

Everything is per vertex (or per band voxel) and unweighted: every node
counts once. Inputs are numpy arrays; no loops over nodes.

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006, §7.2.2 (stopping at a fixed noise level in a flat region).
T. Chan, A. Marquina and P. Mulet, "High-order total variation-based image
restoration", SIAM J. Sci. Comput. 22(2), 2000 (staircasing of TV on ramps).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

PEAK = 255.0


def psnr(u: np.ndarray, clean: np.ndarray, peak: float = PEAK, mask: np.ndarray | None = None) -> float:
    """PSNR = 10 log10(peak² / mean((u − clean)²)) in dB, over all nodes or a boolean mask.

    ``u`` and ``clean`` are (#V,) or (#V, C); channels are averaged into one mean square error.
    """
    d = np.asarray(u, dtype=np.float64) - np.asarray(clean, dtype=np.float64)
    if mask is not None:
        d = d[mask]
    mse = float(np.mean(d * d))
    return float("inf") if mse == 0 else float(10.0 * np.log10(peak * peak / mse))


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """The unique undirected edges (#E by 2, i < j) of a triangle mesh (#F by 3)."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def adjacency(faces: np.ndarray, n: int) -> sp.csr_matrix:
    """The n by n 0/1 vertex adjacency of the mesh's edges (no diagonal)."""
    e = mesh_edges(faces)
    a = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return (a + a.T).tocsr()


def ring_mask(faces: np.ndarray, n: int, seeds: np.ndarray, rings: int = 2) -> np.ndarray:
    """Boolean (#V,): the seed vertices and every vertex within ``rings`` edges of one."""
    a = adjacency(faces, n)
    m = np.asarray(seeds, dtype=bool).astype(np.float64)
    for _ in range(int(rings)):
        m = m + a @ m
    return m > 0


def edge_vertices(faces: np.ndarray, clean: np.ndarray, jump: float) -> np.ndarray:
    """Boolean (#V,): both ends of every mesh edge across which ``clean`` jumps by more than ``jump``.

    For multi-channel ``clean`` (#V by C) the jump is the Euclidean norm of the difference.
    """
    c = np.asarray(clean, dtype=np.float64).reshape(len(clean), -1)
    e = mesh_edges(faces)
    big = np.linalg.norm(c[e[:, 0]] - c[e[:, 1]], axis=1) > jump
    m = np.zeros(len(c), dtype=bool)
    m[e[big].ravel()] = True
    return m


def edge_rmse(u: np.ndarray, clean: np.ndarray, mask: np.ndarray) -> float:
    """RMS of u − clean over the masked nodes (the edge measure: mask = two rings around the true edges)."""
    d = (np.asarray(u, dtype=np.float64) - np.asarray(clean, dtype=np.float64))[mask]
    return float(np.sqrt(np.mean(d * d)))


def flat_std(u: np.ndarray, mask: np.ndarray) -> float:
    """Standard deviation of u over the masked nodes (pass u − clean where the clean data are not constant).

    The stopping rule of §7.2.2 reads it in a region where the clean data are constant; there the std
    of u and of u − clean are the same.
    """
    return float(np.std(np.asarray(u, dtype=np.float64)[mask]))


def _ramp_differences(u, clean, faces, region):
    e = mesh_edges(faces)
    inside = region[e[:, 0]] & region[e[:, 1]]
    e = e[inside]
    return np.abs(u[e[:, 0]] - u[e[:, 1]]), np.abs(clean[e[:, 0]] - clean[e[:, 1]])


def plateau_fraction(u: np.ndarray, clean: np.ndarray, faces: np.ndarray, region: np.ndarray,
                     flat: float = 0.2) -> float:
    """Staircasing as flattening: the share of the ramp's edges (both ends in ``region``, where the clean
    data are a smooth ramp) whose difference |u_i − u_j| is below ``flat`` times the clean difference.

    The clean ramp scores 0; a staircase scores its steps' flat share (TV's plateaus are exactly flat);
    residual noise scores little (a random difference is rarely that small).
    """
    du, dc = _ramp_differences(np.asarray(u, float), np.asarray(clean, float), faces, region)
    keep = dc > 0
    return float(np.mean(du[keep] < flat * dc[keep]))


def plateau_excess(u: np.ndarray, clean: np.ndarray, faces: np.ndarray, region: np.ndarray,
                   flat: float = 0.2) -> float:
    """Staircasing alone: :func:`plateau_fraction` minus the share that residual noise alone would flatten.

    On a ramp edge the difference is du = dc + n, n the difference of the residuals u − clean at its ends.
    If n were Gaussian with the robust spread s of du − dc over the ramp's edges (1.4826 × the median
    absolute deviation, blind to the few large jumps of a staircase), the edge would count as flat with
    probability P(|dc + n| < flat·dc) = Φ(−(1 − flat)·dc/s) − Φ(−(1 + flat)·dc/s). The excess is the
    observed share minus the mean of that probability: ≈ 0 for the noisy ramp and for a linear smoothing
    of it (residual noise of any spread, a ramp kept a ramp), > 0 for flat steps (a staircase's du − dc is
    −dc on its plateaus, so its MAD is small and its expected share near 0), < 0 never by much.
    """
    from scipy.special import ndtr

    u = np.asarray(u, dtype=np.float64)
    c = np.asarray(clean, dtype=np.float64)
    e = mesh_edges(faces)
    e = e[region[e[:, 0]] & region[e[:, 1]]]
    dc_signed = c[e[:, 0]] - c[e[:, 1]]
    du, dc = np.abs(u[e[:, 0]] - u[e[:, 1]]), np.abs(dc_signed)
    keep = dc > 0
    n = (u[e[:, 0]] - u[e[:, 1]] - dc_signed)[keep]  # the residuals' difference along each edge
    s = 1.4826 * float(np.median(np.abs(n - np.median(n))))
    observed = float(np.mean(du[keep] < flat * dc[keep]))
    if s == 0:
        return observed
    a = dc[keep] / s
    return observed - float(np.mean(ndtr(-(1 - flat) * a) - ndtr(-(1 + flat) * a)))


def speckle_share(u: np.ndarray, clean: np.ndarray, mask: np.ndarray, threshold: float) -> float:
    """Share of the masked nodes where |u − clean| > ``threshold``: noise kept as features ("speckles").

    With threshold = 3 × the flat-region noise std left at the stopping time, a Gaussian residual gives
    0.27 %; an edge-keeping flow that freezes strong noise peaks as small plateaus (TV) gives more.
    """
    d = np.abs(np.asarray(u, dtype=np.float64) - np.asarray(clean, dtype=np.float64))[mask]
    if d.ndim > 1:
        d = np.linalg.norm(d, axis=1)
    return float(np.mean(d > threshold))


def tv_excess(u: np.ndarray, clean: np.ndarray, faces: np.ndarray, region: np.ndarray) -> float:
    """Staircasing as total variation: Σ|u_i − u_j| / Σ|clean_i − clean_j| − 1 over the ramp's edges.

    0 for the clean ramp; residual noise and the jumps of a staircase both raise it (a monotone staircase
    alone has no TV excess along a line, but on a mesh its steps are not aligned with the edges).
    """
    du, dc = _ramp_differences(np.asarray(u, float), np.asarray(clean, float), faces, region)
    return float(du.sum() / dc.sum() - 1.0)


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Per row, the angle in degrees between the vectors a_i and b_i (#N by D each); NaN for a zero vector."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.einsum("ij,ij->i", a, b) / (na * nb)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def chroma_angle_deg(rgb: np.ndarray, clean: np.ndarray) -> float:
    """Mean angle (degrees) between the RGB vectors of u and of the clean image: the chromaticity error.

    Brightness (the vector's length) does not enter; see :func:`brightness_rmse`.
    """
    return float(np.nanmean(angle_deg(rgb, clean)))


def brightness_rmse(rgb: np.ndarray, clean: np.ndarray) -> float:
    """RMS difference of the brightness |RGB| (Euclidean norm of the three channels)."""
    d = np.linalg.norm(np.asarray(rgb, float), axis=1) - np.linalg.norm(np.asarray(clean, float), axis=1)
    return float(np.sqrt(np.mean(d * d)))
