"""Close pairs of points without a k-d tree for few points, against scipy's k-d tree."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import meshlevel.geometry.merge_vertices as MV
import meshlevel.geometry.pairs as P
from meshlevel.geometry.pairs import close_pairs


def _as_set(pairs):
    return {tuple(map(int, p)) for p in pairs}


@pytest.mark.parametrize("n", [0, 1, 7, 300, 2048])
def test_close_pairs_are_the_k_d_trees(n):
    # clustered points (exact and near duplicates, a lattice) at radii that link none, some and many
    rng = np.random.default_rng(n)
    pts = rng.integers(0, 5, (n, 3)).astype(float) * 0.01 + rng.normal(0, 1e-4, (n, 3))
    for r in (1e-6, 3e-4, 0.0105):
        got = close_pairs(pts, r)
        assert got.dtype == np.int64 and got.shape[1:] == (2,) and np.all(got[:, 0] < got[:, 1])
        ref = cKDTree(pts).query_pairs(r=r, output_type="ndarray") if n else np.zeros((0, 2))
        assert _as_set(got) == _as_set(ref) and len(got) == len(ref), (n, r)


def test_tolerance_groups_without_the_tree_are_the_trees(monkeypatch):
    # the smallest index of every group of linked points: the same by numpy's pairs and label spreading as by
    # the k-d tree and scipy's connected components (chains of links included)
    rng = np.random.default_rng(3)
    for trial in range(10):
        pts = np.cumsum(rng.normal(0, 1e-3, (400, 3)), axis=0) if trial % 2 else \
            rng.integers(0, 6, (400, 3)).astype(float) * 0.01
        tol = float(rng.choice([1e-5, 1.5e-3, 0.011]))
        few = MV._tolerance_groups(pts, tol)
        monkeypatch.setattr(MV, "PAIRWISE_MAX", 0)
        monkeypatch.setattr(P, "PAIRWISE_MAX", 0)
        many = MV._tolerance_groups(pts, tol)
        monkeypatch.undo()
        assert np.array_equal(few, many), (trial, tol)
        assert np.all(few <= np.arange(len(pts)))
