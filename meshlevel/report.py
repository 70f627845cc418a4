"""Run reports: what a Makefile or a batch job needs to trust a result.

input_record(path) -> dict(path, bytes, sha256)
versions() -> dict of library versions
clean(x) -> the same data as plain JSON types
write_report(report, path) -> atomic JSON write (never half-written), with the "schema" key first

Every report carries ``"schema": REPORT_SCHEMA``, the version of its layout, described by
``docs/report.schema.json`` (JSON Schema draft 2020-12). A change that removes or retypes a key
gives a new version; added keys do not.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import platform
import sys

import numpy as np

from .io import atomic_output
from .version import __version__

#: The version of the reports' layout (docs/report.schema.json).
REPORT_SCHEMA = "meshlevel-report/1"


def input_record(path: str) -> dict:
    """Path, size and SHA-256 of an input file (streamed: no size limit)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return {"path": os.path.abspath(path), "bytes": os.path.getsize(path), "sha256": h.hexdigest()}


def versions() -> dict:
    """Versions of Python, meshlevel and the numerical libraries actually loaded."""
    out = dict(installed_versions())
    out["loaded"] = sorted(m for m in ("scipy", "nibabel", "skimage", "trimesh", "embreex", "igl") if m in sys.modules)
    return out


@functools.lru_cache(maxsize=1)
def installed_versions() -> tuple:
    """(name, version) of Python, meshlevel, numpy and the installed numerical libraries, read once
    per process (package metadata: nothing is imported to ask; a batch worker asks for every item)."""
    from importlib import metadata

    out = [("meshlevel", __version__), ("python", platform.python_version()), ("numpy", np.__version__)]
    for dist in ("scipy", "nibabel", "scikit-image", "trimesh", "embreex", "libigl", "click"):
        try:
            out.append((dist, metadata.version(dist)))
        except metadata.PackageNotFoundError:
            pass
    return tuple(out)


def clean(x):
    """``x`` with numpy scalars and arrays as Python numbers and lists, for JSON.

    Dict keys become strings, tuples lists; non-finite floats become the
    strings "nan", "inf", "-inf" (JSON has no such numbers).

    Examples
    --------
    >>> clean({1: np.float32(0.5), "a": (np.int64(2), float("nan"))})
    {'1': 0.5, 'a': [2, 'nan']}
    """
    if isinstance(x, dict):
        return {str(k): clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [clean(v) for v in x]
    if isinstance(x, np.ndarray):
        return clean(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating, float)):
        x = float(x)
        return x if math.isfinite(x) else str(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    return x


def write_report(report: dict, path: str) -> None:
    """Write ``report`` as JSON (non-finite numbers as strings), atomically, with the schema version first."""
    report = {"schema": REPORT_SCHEMA, **{k: v for k, v in report.items() if k != "schema"}}
    with atomic_output(path) as tmp, open(tmp, "w") as f:
        json.dump(clean(report), f, indent=2, sort_keys=False)
        f.write("\n")
