"""Noisy vector field on a sphere (thesis fig. 6.1): angular error against time.

Data are 3-vectors per vertex (the thesis's vector images in R³). Two clean fields: a constant one
(1, 0, 0) everywhere (fig. 6.1) and a two-region one, (1, 0, 0) on the northern hemisphere and
(0, 1, 0) on the southern (to see what each flow does at an edge). Noise: each component plus
Gaussian noise of std 0.5 (mean angular error ≈ 30°). Flows act on the three channels (heat channel
by channel, Beltrami through one metric, TV with one joint gradient norm). Error: the mean angle (°)
between smoothed and clean vectors, over all vertices and within two rings of the edge.
"""

from __future__ import annotations

import os

import numpy as np
from common import geometric_times, mean_edge, picture, result, smooth_mesh, sweep
from metrics import angle_deg, edge_vertices, ring_mask

from meshlevel.flows import Flow
from meshlevel.render import Panel
from meshlevel.shapes import icosphere

NAME = "vectors"


def run(quick: bool, outdir: str) -> dict:
    V, F = icosphere(3 if quick else 4)
    V = V / mean_edge(V, F)
    n = len(V)
    const = np.tile([1.0, 0.0, 0.0], (n, 1))
    two = np.where((V[:, 2] > 0)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    edge = ring_mask(F, n, edge_vertices(F, two, 0.5), 2)
    rng = np.random.default_rng(0)
    noise = rng.normal(0.0, 0.5, (n, 3))
    times = geometric_times(30.0, 5 if quick else 9, ratio=300.0)
    flows = [("heat", Flow("heat")), ("Beltrami β = 1", Flow("beltrami", beta=1.0)),
             ("Beltrami β = 10", Flow("beltrami", beta=10.0)), ("TV ε = 0.01", Flow("tv", epsilon=0.01))]
    rows, series, last = [], {}, {}
    for fname, clean in (("constant", const), ("two regions", two)):
        noisy = clean + noise
        a0 = angle_deg(noisy, clean)
        rows.append([fname, "noisy", 0.0, float(a0.mean()), float(a0[edge].mean())])
        for label, flow in flows:
            def measure(U, c=clean):
                a = angle_deg(U, c)
                return {"mean": float(a.mean()), "edge": float(a[edge].mean())}
            rs, fs = sweep(lambda U, dt, fl=flow: smooth_mesh(V, F, U, fl, dt, kind="vector"), noisy, times, measure)
            series[(fname, label)] = rs
            best = min(rs, key=lambda r: r["mean"])
            rows.append([fname, label, best["time"], best["mean"], best["edge"]])
            last[(fname, label)] = fs[best["time"]]
    t_table = {"title": "mean angular error (°) against time, constant field",
               "columns": ["t"] + [lab for lab, _ in flows],
               "rows": [[t] + [series[("constant", lab)][i]["mean"] for lab, _ in flows] for i, t in enumerate(times)]}
    view = (0.0, 10.0)
    panels = [Panel(V, F, angle_deg(two + noise, two), title="noisy (two regions)")] + [
        Panel(V, F, angle_deg(last[("two regions", lab)], two), title=lab) for lab in ("heat", "Beltrami β = 10")]
    pics = [picture(os.path.join(outdir, "vectors.png"), panels, view=view, size=(960, 340), vrange=(0.0, 60.0),
                    cmap="magma", label="angular error (°) at each flow's best time")]
    heat = [r["mean"] for r in series[("constant", "heat")]]
    a_noisy = rows[0][3]
    mono = all(b <= a + 1e-9 for a, b in zip(heat, heat[1:]))
    ok = mono and heat[-1] < a_noisy / 4
    by = {(r[0], r[1]): r for r in rows}
    why = (f"Rule: holds if heat's mean angular error on the constant field falls monotonically with time to "
           f"under a quarter of the noise's ({a_noisy:.1f}° → {heat[-1]:.2f}° at t = {times[-1]:g}; monotone: "
           f"{'yes' if mono else 'no'}). On the two-region field the best edge errors are heat "
           f"{by[('two regions', 'heat')][4]:.1f}°, Beltrami β = 10 {by[('two regions', 'Beltrami β = 10')][4]:.1f}°, "
           f"TV {by[('two regions', 'TV ε = 0.01')][4]:.1f}°.")
    return result(
        NAME, title="A noisy vector field on a sphere",
        thesis="§6.1, fig. 6.1 (line 2084)",
        setup=(f"Icosphere ({n:,} vertices) scaled to mean edge 1; vectors (1, 0, 0), or (1, 0, 0) / (0, 1, 0) by "
               f"hemisphere; noise N(0, 0.5²) per component; each flow measured at {len(times)} times from "
               f"{times[0]:.2g} to {times[-1]:g}; the table gives each flow's best time."),
        claim="Isotropic regularization of the vector channels recovers the constant vector image (fig. 6.1).",
        columns=["field", "flow", "best t", "mean angle (°)", "within 2 rings of the edge (°)"], rows=rows,
        tables=[t_table], verdict="holds" if ok else "does not hold", why=why, pictures=pics)
