"""Noisy vector field on a sphere (thesis fig. 6.1): the angular error of heat against its prediction.

Data are 3-vectors per vertex (the thesis's vector images in R³). Two clean fields: a constant one
(1, 0, 0) everywhere (fig. 6.1) and a two-region one, (1, 0, 0) on the northern hemisphere and
(0, 1, 0) on the southern (to see what each flow does at an edge). Noise: each component plus Gaussian
noise of std σ = 0.5. Flows act on the three channels (heat channel by channel, Beltrami through one
metric, TV with one joint gradient norm; the nonlinear flows with the library's own step choice).

That heat's error on the constant field falls with time cannot fail: heat averages zero-mean noise. What
can fail is how fast. Continuous heat on a sphere of radius R turns white noise of variance σ² per vertex
(vertex area a) into noise of variance s² = σ² a K_{2t}(x, x) per component, with the heat kernel's
diagonal K_{2t}(x, x) = Σ_l (2l + 1) exp(−2 l(l + 1) t / R²) / (4πR²) (→ 1 / (8πt) on a plane); the angle
to (1, 0, 0) is then Rayleigh-distributed, its mean s √(π/2) (small angles). The discrete flow must follow
that, once the kernel spans a few edges, if its operator and mass are right (the thesis's operator, 2/3
of ours, would run at 2/3 of the time and miss it by √(3/2)).

Rule (rate), stated before the run: holds if, at every time t ≥ 3 of the series (the kernel's std at least
2.4 edges), the prediction lies inside the interval of heat's mean angular error on the constant field
(mean ± std over the seeds) and the mean is within 10 % of the prediction; does not hold otherwise.
"""

from __future__ import annotations

import math
import os

import numpy as np
from common import claim, geometric_times, mean_edge, picture, pm, result, smooth_mesh, stat
from metrics import angle_deg, edge_vertices, ring_mask

from meshlevel.explicit.massmatrix import massmatrix
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.render import Panel

NAME = "vectors"
SEEDED = True
COST = 2.0
SIGMA = 0.5
T_MIN = 3.0
RULES = {"rate": (
    "holds if, at every time t ≥ 3 of the series (the kernel's std at least 2.4 edges), the prediction lies inside "
    "the interval of heat's mean angular error on the constant field (mean ± std over the seeds) and the mean is "
    "within 10 % of the prediction; does not hold otherwise.")}
FLOWS = (("heat", Flow("heat")), ("Beltrami β = 1", Flow("beltrami", beta=1.0)),
         ("Beltrami β = 10", Flow("beltrami", beta=10.0)), ("TV ε = 0.01", Flow("tv", epsilon=0.01)))


def sphere(quick: bool) -> tuple[np.ndarray, np.ndarray]:
    V, F = icosphere(3 if quick else 4)
    return V / mean_edge(V, F), F


def times(quick: bool) -> list[float]:
    return geometric_times(30.0, 5 if quick else 9, ratio=300.0)


def predicted_angle_deg(t: float, area: float, radius: float, sigma: float = SIGMA) -> float:
    """Mean angle (°) of (1, 0, 0) + heat-smoothed white noise at time t on a sphere (see the module docstring)."""
    ell = np.arange(0, 400)
    k = float(np.sum((2 * ell + 1) * np.exp(-2.0 * ell * (ell + 1) * t / radius**2)) / (4 * math.pi * radius**2))
    return math.degrees(sigma * math.sqrt(area * k) * math.sqrt(math.pi / 2))


def trial(quick: bool, seed: int | None) -> dict:
    V, F = sphere(quick)
    n = len(V)
    const = np.tile([1.0, 0.0, 0.0], (n, 1))
    two = np.where((V[:, 2] > 0)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    edge = ring_mask(F, n, edge_vertices(F, two, 0.5), 2)
    noise = np.random.default_rng(seed).normal(0.0, SIGMA, (n, 3))
    out: dict = {"series": {}, "noisy": {}}
    last = {}
    for fname, clean in (("constant", const), ("two regions", two)):
        noisy = clean + noise
        a0 = angle_deg(noisy, clean)
        out["noisy"][fname] = [float(a0.mean()), float(a0[edge].mean())]
        for label, flow in FLOWS:
            U, t, series = noisy, 0.0, []
            for T in times(quick):
                U = smooth_mesh(V, F, U, flow, T - t, kind="vector", auto=True)
                t = T
                a = angle_deg(U, clean)
                series.append([float(a.mean()), float(a[edge].mean())])
                if fname == "two regions" and seed == 0:  # every time, for the picture at the best one
                    last.setdefault(label, []).append(U)
            out["series"][f"{fname}|{label}"] = series
    if seed == 0:
        out["_fields"] = (V, F, two, noise, last)
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    V, F, two, noise, last = trials[0]["_fields"]
    ts = times(quick)
    R = float(np.linalg.norm(V, axis=1).mean())
    area = float(massmatrix(V, F, "voronoi").mean())
    rows = []
    best_t = {}
    for fname in ("constant", "two regions"):
        rows.append([fname, "noisy", 0.0, stat([t["noisy"][fname][0] for t in trials]),
                     stat([t["noisy"][fname][1] for t in trials])])
        for label, _ in FLOWS:
            means = np.array([[s[0] for s in t["series"][f"{fname}|{label}"]] for t in trials]).mean(axis=0)
            i = int(np.argmin(means))
            best_t[(fname, label)] = i
            rows.append([fname, label, ts[i], stat([t["series"][f"{fname}|{label}"][i][0] for t in trials]),
                         stat([t["series"][f"{fname}|{label}"][i][1] for t in trials])])
    heat = [stat([t["series"]["constant|heat"][i][0] for t in trials]) for i in range(len(ts))]
    pred = [predicted_angle_deg(t, area, R) for t in ts]
    t_table = {"title": "heat on the constant field: mean angular error (°) against the prediction",
               "columns": ["t", "measured", "predicted", "measured / predicted"] + [lab for lab, _ in FLOWS[1:]],
               "rows": [[t, heat[i], pred[i], {**heat[i], "mean": heat[i]["mean"] / pred[i],
                                               "std": heat[i]["std"] / pred[i]}]
                        + [stat([tr["series"][f"constant|{lab}"][i][0] for tr in trials]) for lab, _ in FLOWS[1:]]
                        for i, t in enumerate(ts)]}
    checked = [(t, r[3]) for t, r in zip(ts, t_table["rows"]) if t >= T_MIN]
    inside = [abs(x["mean"] - 1) <= x["std"] and abs(x["mean"] - 1) <= 0.1 for _, x in checked]
    verdict = "holds" if all(inside) else "does not hold"
    why = (f"Measured / predicted at t ≥ {T_MIN:g}: " + ", ".join(f"{pm(x)} (t = {t:.3g})" for t, x in checked)
           + f"; sphere radius {R:.1f}, mean vertex area {area:.3f}. On the two-region field (best time of each "
           "flow, within two rings of the edge): "
           + ", ".join(f"{r[1]} {pm(r[4])}°" for r in rows if r[0] == "two regions" and r[1] != "noisy") + ".")
    worst = max((abs(x["mean"] - 1) for _, x in checked), default=float("nan"))
    headline = (f"On a sphere, heat's angular error on a noisy constant vector field "
                f"{'follows' if verdict == 'holds' else 'does not follow'} the continuous heat kernel's prediction "
                f"(within {100 * worst:.0f} % at t ≥ {T_MIN:g}).")
    c = claim("rate", quote="Isotropic regularization of the vector channels recovers the constant vector image "
                            "(fig. 6.1).", rule=RULES["rate"], verdict=verdict, why=why, headline=headline)
    panels = [Panel(V, F, angle_deg(two + noise, two), title="noisy (two regions)")] + [
        Panel(V, F, angle_deg(last[lab][best_t[("two regions", lab)]], two), title=f"{lab}, t = "
              f"{ts[best_t[('two regions', lab)]]:.2g}") for lab in ("heat", "Beltrami β = 10", "TV ε = 0.01")]
    pics = [picture(os.path.join(outdir, "vectors.png"), panels, view=(0.0, 10.0), size=(1200, 340),
                    vrange=(0.0, 60.0), cmap="magma", label="angular error (°) at each flow's best time (seed 0)")]
    return result(
        NAME, title="A noisy vector field on a sphere",
        thesis="§6.1, fig. 6.1 (line 2084)",
        setup=(f"Icosphere ({len(V):,} vertices) scaled to mean edge 1; vectors (1, 0, 0), or (1, 0, 0) / (0, 1, 0) by "
               f"hemisphere; noise N(0, {SIGMA:g}²) per component; each flow measured at {len(ts)} times from "
               f"{ts[0]:.2g} to {ts[-1]:g}; the first table gives each flow's best time (of the mean over seeds)."),
        claims=[c], columns=["field", "flow", "best t", "mean angle (°)", "within 2 rings of the edge (°)"],
        rows=rows, tables=[t_table], pictures=pics)
