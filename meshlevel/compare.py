"""Agreement between two fields on the same vertices.

compare_fields(a, b, weights=None) -> dict(rmse, max_abs, relative_rmse, psnr, pearson_r)
"""

from __future__ import annotations

import math

import numpy as np

from .errors import DataError


def compare_fields(a: np.ndarray, b: np.ndarray, weights: np.ndarray | None = None) -> dict:
    """Error of ``b`` against the reference ``a``.

    Parameters
    ----------
    a, b : (#V,) or (#V, C) float, same shape
    weights : (#V,) optional (e.g. vertex areas) for area-weighted RMSE

    Returns
    -------
    dict with rmse, max_abs, relative_rmse (rmse / rms(a)), psnr (dB, peak =
    range of a), pearson_r (over all channels flattened)
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.shape != b.shape:
        raise DataError(f"fields differ in shape: {a.shape} vs {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise DataError("a field has NaN or inf values")
    A = a.reshape(a.shape[0], -1)
    B = b.reshape(b.shape[0], -1)
    w = np.ones(A.shape[0]) if weights is None else np.asarray(weights, dtype=np.float64)
    d2 = ((A - B) ** 2).sum(axis=1)
    rmse = math.sqrt(float((w * d2).sum() / (w.sum() * A.shape[1])))
    rms_a = math.sqrt(float((w * (A**2).sum(axis=1)).sum() / (w.sum() * A.shape[1])))
    peak = float(A.max() - A.min())
    fa, fb = A.ravel() - A.mean(), B.ravel() - B.mean()
    den = math.sqrt(float((fa**2).sum() * (fb**2).sum()))
    return {
        "rmse": rmse,
        "max_abs": float(np.abs(A - B).max()) if A.size else 0.0,
        "relative_rmse": rmse / rms_a if rms_a > 0 else math.inf,
        "psnr": 20 * math.log10(peak / rmse) if rmse > 0 and peak > 0 else math.inf,
        "pearson_r": float((fa * fb).sum() / den) if den > 0 else float("nan"),
    }
