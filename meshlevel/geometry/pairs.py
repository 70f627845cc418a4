"""Pairs of points closer than a distance, without a k-d tree for few points.

close_pairs(points, r) -> (#P, 2) int64
    Every pair (i, j), i < j, of rows of ``points`` (#N by 3) at Euclidean distance ≤ r, as
    scipy.spatial.cKDTree.query_pairs finds them (in another order). Up to PAIRWISE_MAX points every
    pair is compared with numpy, in slabs of rows: no scipy import for the few hundred points of a
    mesh's border (a cortex mask's cut); more points go to the k-d tree.
"""

from __future__ import annotations

import numpy as np

#: Points up to which close_pairs compares every pair with numpy instead of building a k-d tree.
PAIRWISE_MAX = 2048
#: Distances close_pairs computes at a time (a slab of rows by every point).
_SLAB = 1 << 18


def close_pairs(points: np.ndarray, r: float) -> np.ndarray:
    """(#P, 2) int64: the pairs i < j of rows of ``points`` (#N by 3) at distance ≤ ``r``."""
    p = np.asarray(points, dtype=np.float64)
    n = len(p)
    if n > PAIRWISE_MAX:
        from scipy.spatial import cKDTree

        return np.asarray(cKDTree(p).query_pairs(r=r, output_type="ndarray"), dtype=np.int64).reshape(-1, 2)
    rows = max(1, _SLAB // max(1, n))
    found = [np.zeros((0, 2), dtype=np.int64)]
    for a in range(0, n, rows):
        d2 = np.sum((p[a:a + rows, None, :] - p[None, :, :]) ** 2, axis=2)
        i, j = np.nonzero(d2 <= r * r)
        i = i + a
        found.append(np.stack([i[i < j], j[i < j]], 1).astype(np.int64))
    return np.concatenate(found)
