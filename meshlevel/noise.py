"""Reproducible Gaussian noise for experiments.

add_noise(values, sigma, seed) -> noisy copy, same shape.
"""

from __future__ import annotations

import numpy as np

from .errors import ParameterError


def add_noise(values: np.ndarray, sigma: float, seed: int = 0) -> np.ndarray:
    """Return ``values`` plus i.i.d. N(0, σ²) noise drawn from PCG64(seed).

    Parameters
    ----------
    values : (#V,) or (#V, C) float
    sigma : standard deviation ≥ 0, in the field's units
    seed : the same seed gives the same noise on every machine

    Examples
    --------
    >>> a = add_noise(np.zeros(3), 1.0, seed=1); b = add_noise(np.zeros(3), 1.0, seed=1)
    >>> bool((a == b).all())
    True
    """
    if not np.isfinite(sigma) or sigma < 0:
        raise ParameterError("sigma", f"must be a finite number ≥ 0, got {sigma}")
    rng = np.random.Generator(np.random.PCG64(seed))
    v = np.asarray(values, dtype=np.float64)
    return v + sigma * rng.standard_normal(v.shape)
