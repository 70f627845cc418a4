"""Run reports: what a Makefile or a batch job needs to trust a result.

input_record(path) -> dict(path, bytes, sha256)
versions() -> dict of library versions
write_report(report, path) -> atomic JSON write (never half-written)
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
import sys

import numpy as np


def input_record(path: str) -> dict:
    """Path, size and SHA-256 of an input file (streamed: no size limit)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return {"path": os.path.abspath(path), "bytes": os.path.getsize(path), "sha256": h.hexdigest()}


def versions() -> dict:
    """Versions of Python, meshlevel and the numerical libraries actually loaded."""
    from importlib import metadata

    from . import __version__

    out = {"meshlevel": __version__, "python": platform.python_version(), "numpy": np.__version__}
    # installed versions from package metadata: no import (scipy alone would cost 0.2 s)
    for dist in ("scipy", "nibabel", "scikit-image", "trimesh", "embreex", "libigl", "click"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            pass
    out["loaded"] = sorted(m for m in ("scipy", "nibabel", "skimage", "trimesh", "embreex", "igl") if m in sys.modules)
    return out


def _clean(x):
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return _clean(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else str(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def write_report(report: dict, path: str) -> None:
    """Write ``report`` as JSON (non-finite numbers as strings), atomically."""
    from .io import atomic_output

    with atomic_output(path) as tmp, open(tmp, "w") as f:
        json.dump(_clean(report), f, indent=2, sort_keys=False)
        f.write("\n")
