import os

# one BLAS thread, as the CLI runs: OpenBLAS threads slow CG's small dot products 20× on 2 busy cores
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np
import pytest


def random_mesh(seed: int = 0, n: int = 12):
    """A perturbed, irregular flat-ish mesh with obtuse triangles and a boundary."""
    from meshlevel.shapes import grid

    rng = np.random.default_rng(seed)
    V, F = grid(n, n, spacing=1.0 / (n - 1), triangulation="symmetric")
    V = V + np.c_[rng.uniform(-0.3, 0.3, (len(V), 2)) / (n - 1), rng.uniform(-0.2, 0.2, len(V))]
    return V, F


def random_sphere(seed: int = 0, k: int = 2):
    from meshlevel.shapes import icosphere

    rng = np.random.default_rng(seed)
    V, F = icosphere(k)
    V = V * rng.uniform(0.8, 1.2, (len(V), 1))
    return V, F


@pytest.fixture
def fsaverage5():
    nilearn = pytest.importorskip("nilearn")
    d = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
    return d


def sphere_field(V):
    x, y, z = V.T
    return z + (x * x - y * y) + 3 * x * y * z


def sphere_exact(V, t):
    x, y, z = V.T
    return np.exp(-2 * t) * z + np.exp(-6 * t) * (x * x - y * y) + 3 * np.exp(-12 * t) * x * y * z
