"""Pictures: ``meshlevel render`` of a 164k-vertex mesh, whole process, against the ≤ 3 s target.

Case and target:

* ``render ico7``: icosphere(7) (163,842 vertices, 327,680 faces) with a smooth field, one 800×600
  panel with its colour bar, written as PNG: at most 3 s for the whole command (interpreter start,
  imports, reading the PLY, drawing, writing). No baseline: the target is absolute.

Timings are whole processes, best (and median) of N repeats after one warm-up.
"""

from __future__ import annotations

import os

import _common as C

TARGET_S = 3.0


def prepare(work: str) -> str:
    """Write ico7.ply (unit sphere, field u = x + sin 5z) into ``work``."""
    import numpy as np

    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    V, F = icosphere(7)
    path = os.path.join(work, "ico7.ply")
    write_surface(Surface(V, F, {"u": V[:, 0] + np.sin(5 * V[:, 2])}), path)
    return path


def run(repeats: int = C.REPEATS) -> list[dict]:
    work = C.work_dir("render")
    mesh = prepare(work)
    out = os.path.join(work, "ico7.png")
    cmd = [C.meshlevel_exe(), "render", mesh, out, "--field", "u", "-q"]
    t = C.time_interleaved({"ours": cmd}, repeats)["ours"]
    return [C.result("render ico7 (163,842 vertices, 800x600 PNG)", what="meshlevel render, whole process",
                     ours=t, target=f"≤ {TARGET_S:g} s", passed=t.best <= TARGET_S,
                     notes=f"PNG {os.path.getsize(out)} bytes")]


if __name__ == "__main__":  # pragma: no cover
    import sys

    for rec in run(int(sys.argv[1]) if len(sys.argv) > 1 else C.REPEATS):
        print(rec)
