"""Isotropic and TV flows on level sets (thesis figs. 2.6, 4.1, appendix): projection vs closest point.

Both schemes of the implicit backend on the level set of the unit sphere (from an icosphere with 5
subdivisions), results read back at the vertices:

* heat of f = z + (x² − y²) + 3xyz to t = 0.05 against the exact e^{−2t}z + e^{−6t}(x² − y²) + 3e^{−12t}xyz
  (relative RMS over the vertices), at several grid resolutions;
* TV of the hemisphere indicator (1 for z > 0): both halves are calibrable (their border is a great
  circle), so under u_t = div(∇u/|∇u|) their values move toward each other at the rate perimeter /
  area = 2π / 2π = 1: the exact solution is 1 − t on the north and t on the south until t = 1/2. ε = 0.05
  smooths the corner, so the numbers are read away from the equator (|z| > 0.3); error = the largest
  deviation of the two halves' means from 1 − t and t.

No noise: one run. Rule (tv), stated before the run: holds if the thesis's projected TV scheme's error
against the exact TV solution is smaller than the closest-point scheme's at the finest grid; does not
hold otherwise. The thesis compares its scheme with that of its reference [9], which is not implemented
here: the closest-point scheme stands in as the alternative.
"""

from __future__ import annotations

import os

import numpy as np
from common import BandRun, claim, picture, result

from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.options import GridSpec
from meshlevel.render import Panel

NAME = "implicit-schemes"
SCHEMES = ("closest-point", "projection")
T_HEAT, T_TV = 0.05, 0.2
SEEDED = False
COST = 6.0
RULES = {"tv": ("holds if the thesis's projected TV scheme's error against the exact TV solution is smaller than "
                "the closest-point scheme's at the finest grid; does not hold otherwise.")}


def heat_exact(V: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
    x, y, z = V.T
    return (z + (x * x - y * y) + 3 * x * y * z,
            np.exp(-2 * t) * z + np.exp(-6 * t) * (x * x - y * y) + 3 * np.exp(-12 * t) * x * y * z)


def trial(quick: bool, seed: int | None) -> dict:
    V, F = icosphere(4 if quick else 5)
    f0, fe = heat_exact(V, T_HEAT)
    res_heat = (24, 32) if quick else (24, 32, 48, 64)
    res_tv = (24,) if quick else (24, 32)
    rows, prev = [], {}
    for n in res_heat:
        for s in SCHEMES:
            b = BandRun(V, F, f0, GridSpec(resolution=n), scheme=s)
            u = b.at_vertices(b.step(b.B0, Flow("heat"), T_HEAT))
            err = float(np.linalg.norm(u - fe) / np.linalg.norm(fe))
            order = float(np.log(prev[s][1] / err) / np.log(n / prev[s][0])) if s in prev else float("nan")
            prev[s] = (n, err)
            rows.append([n, s, b.n_band, err, order])
    g0 = (V[:, 2] > 0).astype(np.float64)
    north, south = V[:, 2] > 0.3, V[:, 2] < -0.3
    tv_rows, shown = [], {}
    for n in res_tv:
        for s in SCHEMES:
            b = BandRun(V, F, g0, GridSpec(resolution=n), scheme=s)
            X = b.step(b.B0, Flow("tv", epsilon=0.05), T_TV)
            u = b.at_vertices(X)
            mn, ms = float(u[north].mean()), float(u[south].mean())
            err = max(abs(mn - (1 - T_TV)), abs(ms - T_TV))
            tv_rows.append([n, s, mn, ms, err, int(b.last["fields"]["u"]["integrator"]["steps"])])
            shown[s] = u
    return {"rows": rows, "tv_rows": tv_rows, "res_heat": list(res_heat), "res_tv": list(res_tv),
            "_fields": (V, F, g0, shown)}


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    t = trials[0]
    rows, tv_rows, res_heat, res_tv = t["rows"], t["tv_rows"], t["res_heat"], t["res_tv"]
    V, F, g0, shown = t["_fields"]
    pics = [picture(os.path.join(outdir, "tv_schemes.png"),
                    [Panel(V, F, g0, title="hemisphere indicator")] +
                    [Panel(V, F, shown[s], title=f"TV, {s}, t = {T_TV:g}") for s in SCHEMES],
                    view=(0.0, 10.0), size=(900, 320), vrange=(0.0, 1.0), label="u (exact: 0.8 north, 0.2 south)")]
    last_h = {r[1]: r[3] for r in rows if r[0] == res_heat[-1]}
    last_tv = {r[1]: r[4] for r in tv_rows if r[0] == res_tv[-1]}
    tv_ok = last_tv["projection"] < last_tv["closest-point"]
    verdict = "holds" if tv_ok else "does not hold"
    why = (f"TV error at {res_tv[-1]}³: projection {last_tv['projection']:.3f}, closest point "
           f"{last_tv['closest-point']:.3f}. For heat the closest-point scheme is the more accurate: "
           f"{last_h['closest-point']:.2e} vs {last_h['projection']:.2e} (projection) at {res_heat[-1]}³.")
    headline = (f"On the sphere's level set, the thesis's projection scheme's TV error is {last_tv['projection']:.3f} "
                f"against {last_tv['closest-point']:.3f} for the closest-point scheme; for heat it is the less "
                "accurate.")
    c = claim("tv", quote="For anisotropic (TV) diffusion on level sets, the thesis's normalized projection scheme "
                          "gives better results (appendix, line 2717).",
              rule=RULES["tv"], verdict=verdict, why=why, headline=headline)
    return result(
        NAME, title="Projection against closest point on the sphere's level set",
        thesis="figs. 2.6 and 4.1 (lines 679, 1322); appendix, implicit anisotropic diffusion (line 2717)",
        setup=(f"Unit icosphere ({len(V):,} vertices) → level set at {', '.join(map(str, res_heat))}³ (heat) and "
               f"{', '.join(map(str, res_tv))}³ (TV), band ±5 voxels; heat to t = {T_HEAT:g}, TV ε = 0.05 to "
               f"t = {T_TV:g}; the integrator the library picks for each."),
        claims=[c], columns=["grid", "scheme", "band voxels", "heat error (rel. RMS)", "order"], rows=rows,
        tables=[{"title": f"TV of the hemisphere indicator at t = {T_TV:g} (exact means {1 - T_TV:g} and {T_TV:g})",
                 "columns": ["grid", "scheme", "north mean", "south mean", "error", "steps"],
                 "rows": tv_rows}],
        pictures=pics, seeded=False)
