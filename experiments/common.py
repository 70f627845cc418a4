"""What the experiments share: images on surfaces, flows run to a stopping rule, statistics over seeds, verdicts.

image_on_uv(image, uv)               sample a 2-D image at (#V, 2) coordinates in [0, 1)²
smooth_mesh(V, F, U, flow, time)     the explicit backend (meshlevel.smooth.smooth_surface)
smooth_implicit(V, F, U, flow, time, grid)   the implicit backend (mesh → level set → vertices)
BandRun(V, F, U, grid)               a level set built once, flows stepped on its band
run_flow(step, U0, measure, ...)     a flow to a geometric series of times, its best time and its
                                     equal-noise time (solved for by bisection)
denoise_trial(...), denoise_table(...)   one seed's denoising numbers; the table over seeds
stat(values), compare(a, b)          mean ± std over seeds; the interval rule (better, worse, tie)
criteria_verdict(outcomes)           a claim's verdict from its criteria's outcomes
picture(path, panels, ...)           meshlevel.render's PNG, checked to stay ≤ 300 kB
result(...), claim(...)              what every experiment's summarize returns to run.py

Times are in world units² (heat: σ² = 2t), with meshes scaled so that their mean edge is 1 (a pixel) and
images on the 0–255 scale: the thesis's units, in which its β values are given.

Stopping rules. *Best*: the time of a flow's highest PSNR (an oracle), found on a geometric series of
times and refined by one step to the vertex of the parabola through the best time and its two
neighbours in log t. *Equal noise* (the thesis's rule, §7.2.2): the time at which the standard deviation
of u − clean over a region where the clean image is flat falls to a common target, solved for by
bisection in log t between the two series times that bracket it (each trial restarted from the lower
one's state), to within 1 % of the target; the level reached is reported.

The interval rule. A number measured over seeds is its mean ± its standard deviation over the seeds. A is
better than B when the two intervals do not overlap (A's worst end is beyond B's best end); otherwise
they tie, whatever their means.
"""

from __future__ import annotations

import math
import os
import time as _time
from collections.abc import Callable, Sequence

import numpy as np
from scipy import ndimage

from meshlevel.flows import Flow
from meshlevel.geometry.surface import Surface
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.render import Panel, render_png

MAX_PNG_BYTES = 300_000
NOISE_SIGMA = 40.0
BISECTION_TOLERANCE = 0.01  # the equal-noise time is solved to |std − target| ≤ 1 % of the target
BISECTION_STEPS = 8
VERDICTS = ("holds", "partly holds", "ties", "does not hold", "cannot be tested here")


# ---------------------------------------------------------------- data


def image_on_uv(image: np.ndarray, uv: np.ndarray, wrap: bool = False) -> np.ndarray:
    """Bilinear samples of a 2-D image (rows × cols) at uv in [0, 1]² (u along columns, v down the rows)."""
    img = np.asarray(image, dtype=np.float64)
    rows = uv[:, 1] * (img.shape[0] - (0 if wrap else 1))
    cols = uv[:, 0] * (img.shape[1] - (0 if wrap else 1))
    return ndimage.map_coordinates(img, [rows, cols], order=1, mode="grid-wrap" if wrap else "nearest")


def add_noise(U: np.ndarray, sigma: float = NOISE_SIGMA, seed: int = 0) -> np.ndarray:
    """U plus Gaussian noise of std ``sigma`` (numpy's default_rng(seed); not clipped, as in the thesis)."""
    return U + np.random.default_rng(seed).normal(0.0, sigma, np.shape(U))


def mean_edge(V: np.ndarray, F: np.ndarray) -> float:
    """Mean length of the mesh's edges (each face's three sides, shared edges counted twice)."""
    e = np.concatenate([V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 1]], V[F[:, 0]] - V[F[:, 2]]])
    return float(np.linalg.norm(e, axis=1).mean())


def timing_for(flow: Flow, time: float, auto: bool = False) -> TimeSpec:
    """The TimeSpec of one chunk: heat in one exact (Chebyshev) solve; other flows by explicit steps at the stable
    step size.

    Explicit steps of (nearly) one size make a run's result independent of how its time is cut into chunks
    (up to the last, shorter step of each chunk); the library's automatic choice is not for long runs, where
    the semi-implicit integrator takes a fixed number of steps per call. ``auto``: the library's choice
    (for flows whose stable step is too small to step explicitly, e.g. TV with a tiny ε).
    """
    if flow.linear or auto:
        return TimeSpec(time=time)
    return TimeSpec(time=time, integrator="explicit")


def smooth_mesh(V: np.ndarray, F: np.ndarray, U: np.ndarray, flow: Flow, time: float,
                operator: str = "cotan", color_mode: str = "coupled", kind: str | None = None,
                auto: bool = False) -> np.ndarray:
    """U (#V,) or (#V, C) smoothed on the mesh for ``time`` by the explicit backend (steps: see timing_for)."""
    from meshlevel.smooth import smooth_surface

    if time <= 0:
        return np.array(U, dtype=np.float64)
    s = Surface(V, F)
    s.add_field("u", U, kind=kind)
    out, _ = smooth_surface(s, ["u"], flow, timing_for(flow, time, auto), operator=operator,
                            color_mode=color_mode)
    return out.fields["u"].reshape(np.shape(U))


def smooth_implicit(V: np.ndarray, F: np.ndarray, U: np.ndarray, flow: Flow, time: float, grid: GridSpec,
                    scheme: str = "closest-point", color_mode: str = "coupled",
                    kind: str | None = None) -> np.ndarray:
    """U smoothed on the mesh's level set for ``time`` (closest-point or projection scheme), read at the vertices."""
    from meshlevel.chain import smooth_surface_implicit

    s = Surface(V, F)
    s.add_field("u", U, kind=kind)
    out, _ = smooth_surface_implicit(s, ["u"], flow, TimeSpec(time=time), grid, scheme=scheme,
                                     color_mode=color_mode)
    return out.fields["u"].reshape(np.shape(U))


class BandRun:
    """A mesh's level set built once, a flow stepped on its band, values read back at the mesh's vertices.

    ``BandRun(V, F, U, grid)`` converts (meshlevel.convert.pipeline.mesh_to_levelset, the field
    carried into the band by closest-point extension); ``step(B, flow, dt)`` smooths band values B
    (#B,) or (#B, C) for dt (meshlevel.smooth_levelset.smooth_levelset, steps: see timing_for);
    ``at_vertices(B)`` samples them at the vertices with
    the tricubic interpolation the closest-point scheme uses.
    """

    def __init__(self, V: np.ndarray, F: np.ndarray, U: np.ndarray, grid: GridSpec, kind: str | None = None,
                 scheme: str = "closest-point", color_mode: str = "coupled") -> None:
        from meshlevel.convert.pipeline import mesh_to_levelset
        from meshlevel.implicit.closest_point import interpolation_matrix

        self.V, self.F, self.scheme, self.color_mode, self.kind = V, F, scheme, color_mode, kind
        s = Surface(V, F)
        s.add_field("u", U, kind=kind)
        clock = Clock()
        self.ls, self.report = mesh_to_levelset(s, ["u"], grid.with_band(5.0))
        self.convert_seconds = clock()
        self.W = interpolation_matrix(self.ls, V, order=3)
        self.B0 = self.ls.fields["u"]
        self.last: dict = {}

    @property
    def n_band(self) -> int:
        return int(self.ls.n_band)

    def step(self, B: np.ndarray, flow: Flow, dt: float, timing: TimeSpec | None = None) -> np.ndarray:
        from meshlevel.smooth_levelset import smooth_levelset

        if timing is None and dt <= 0:
            return np.array(B, dtype=np.float64)
        self.ls.fields["u"] = B
        if self.kind:
            self.ls.kinds["u"] = self.kind
        out, self.last = smooth_levelset(self.ls, ["u"], flow, timing or timing_for(flow, dt),
                                         scheme=self.scheme, color_mode=self.color_mode, vertices=self.V,
                                         faces=self.F)
        return out.fields["u"]

    def at_vertices(self, B: np.ndarray) -> np.ndarray:
        return self.W @ B


# ---------------------------------------------------------------- statistics over seeds


def stat(values: Sequence[float]) -> dict:
    """{"mean", "std", "n", "values"}: the sample standard deviation (ddof 1; 0 for one value). NaNs are kept
    out of mean and std and counted in "missing"."""
    v = np.asarray([float(x) for x in values], dtype=np.float64)
    ok = v[np.isfinite(v)]
    n = int(ok.size)
    mean = float(ok.mean()) if n else float("nan")
    std = float(ok.std(ddof=1)) if n > 1 else 0.0
    return {"mean": mean, "std": std, "n": n, "missing": int(v.size - n), "values": [float(x) for x in v]}


def is_stat(x) -> bool:
    return isinstance(x, dict) and "mean" in x and "std" in x


def mean_of(x) -> float:
    return float(x["mean"]) if is_stat(x) else float(x)


def spread_of(x) -> float:
    return float(x["std"]) if is_stat(x) else 0.0


def compare(a, b, higher_is_better: bool = True) -> str:
    """"better", "worse" or "tie": A against B by the interval rule (mean ± std; plain numbers have no spread).

    A missing value (NaN) loses against a present one; two missing tie.
    """
    ma, mb = mean_of(a), mean_of(b)
    if ma != ma or mb != mb:
        return "tie" if (ma != ma and mb != mb) else ("worse" if ma != ma else "better")
    sa, sb = spread_of(a), spread_of(b)
    sign = 1.0 if higher_is_better else -1.0
    if sign * (ma - mb) > sa + sb:
        return "better"
    if sign * (mb - ma) > sa + sb:
        return "worse"
    return "tie"


def decimals_for(std: float) -> int:
    """Decimal places that print ``std`` to two significant digits (0 for std ≥ 10)."""
    if not (std > 0 and math.isfinite(std)):
        return -1
    return max(0, 1 - int(math.floor(math.log10(std))))


def pm(x, unit: str = "") -> str:
    """"mean ± std" at the precision of the std (two significant digits), or a plain number to 4 digits."""
    if not is_stat(x):
        return fmt_number(float(x)) + unit
    m, s = x["mean"], x["std"]
    if m != m:
        return "–"
    d = decimals_for(s)
    if d < 0 or x["n"] < 2:
        return fmt_number(m) + unit
    if abs(m) >= 1e5 or (d > 5 and abs(m) < 1e-3):
        return f"{m:.2e} ± {s:.1e}{unit}"
    return f"{m:.{d}f} ± {s:.{d}f}{unit}"


def fmt_number(x: float) -> str:
    """Floats to 4 significant digits (scientific outside 1e-3..1e5), NaN as an en dash."""
    if x != x:
        return "–"
    if x == 0 or 1e-3 <= abs(x) < 1e5:
        return f"{x:.4g}"
    return f"{x:.2e}"


def stat_rows(trials: Sequence[list[list]]) -> list[list]:
    """Per-seed tables (same shape; text cells equal) merged into one: numeric cells become stat()s."""
    out = []
    for cells in zip(*trials):
        row = []
        for vals in zip(*cells):
            if isinstance(vals[0], (int, float)) and not isinstance(vals[0], bool):
                row.append(stat(vals) if len(vals) > 1 else vals[0])
            else:
                row.append(vals[0])
        out.append(row)
    return out


# ---------------------------------------------------------------- stopping rules


def geometric_times(t_max: float, n: int, ratio: float = 300.0) -> list[float]:
    """n times from t_max / ratio to t_max, evenly spaced in log."""
    return [float(x) for x in np.geomspace(t_max / ratio, t_max, n)]


def run_flow(step: Callable[[np.ndarray, float], np.ndarray], U0: np.ndarray, measure: Callable[[np.ndarray], dict],
             times: Sequence[float], target: float | None, key: str = "flat_std", best_key: str = "psnr") -> dict:
    """A flow run to increasing ``times`` (each chunk from the previous state), then its two stopping times.

    ``step(U, dt)`` advances U by dt (autonomous flows: chained chunks give the solution at the
    cumulative times); ``measure(U)`` returns a dict of numbers. Returns {"sweep": the measures at the
    times (each with "time"), "best": the measure at the best time (largest ``best_key``, refined by a
    parabola in log t), "best_U", "best_at_end" (the best was the last time tried), "equal": the measure
    at the time where ``key`` reaches ``target`` (solved by bisection; None if the last time is still
    above it), "equal_U", "bisection_steps"}.
    """
    states = [(0.0, np.array(U0, dtype=np.float64), measure(U0))]
    U, t = states[0][1], 0.0
    for T in times:
        U = step(U, T - t)
        t = float(T)
        states.append((t, U, measure(U)))
    for s in states:
        s[2]["time"] = s[0]
    sweep = [s[2] for s in states[1:]]
    k = max(range(1, len(states)), key=lambda i: states[i][2][best_key])
    best_t, best_U, best_m = states[k]
    if 1 < k < len(states) - 1:  # the parabola's vertex in log t through the best time and its neighbours
        x = np.log([states[k - 1][0], states[k][0], states[k + 1][0]])
        y = np.array([states[k - 1][2][best_key], best_m[best_key], states[k + 1][2][best_key]])
        c2, c1, _ = np.polyfit(x, y, 2)
        if c2 < 0:
            tv = float(np.exp(-c1 / (2 * c2)))
            j = k - 1 if tv < best_t else k
            if states[j][0] < tv < states[j + 1][0] and not math.isclose(tv, best_t, rel_tol=1e-3):
                Uv = step(states[j][1], tv - states[j][0])
                mv = measure(Uv)
                mv["time"] = tv
                if mv[best_key] > best_m[best_key]:
                    best_t, best_U, best_m = tv, Uv, mv
    out = {"sweep": sweep, "best": best_m, "best_U": best_U, "best_at_end": k == len(states) - 1,
           "equal": None, "equal_U": None, "bisection_steps": 0}
    if target is None:
        return out
    if states[0][2][key] <= target:
        out["equal"], out["equal_U"] = dict(states[0][2]), states[0][1]
        return out
    j = next((i for i in range(1, len(states)) if states[i][2][key] <= target), None)
    if j is None:
        return out
    lo, hi = states[j - 1], states[j]
    best = min((lo, hi), key=lambda s: abs(s[2][key] - target))
    n = 0
    while abs(best[2][key] - target) > BISECTION_TOLERANCE * target and n < BISECTION_STEPS:
        n += 1
        t_lo, t_hi = max(lo[0], times[0] * 1e-3), hi[0]
        # secant in (log t, log std), kept inside the middle 80 % of the bracket; bisection in log t otherwise
        a, b = math.log(t_lo), math.log(t_hi)
        fa, fb = math.log(max(lo[2][key], 1e-300)), math.log(max(hi[2][key], 1e-300))
        g = math.log(target)
        x = a + (g - fa) * (b - a) / (fb - fa) if fb != fa else 0.5 * (a + b)
        x = min(max(x, a + 0.1 * (b - a)), b - 0.1 * (b - a)) if n % 3 else 0.5 * (a + b)
        tm = math.exp(x)
        Um = step(lo[1], tm - lo[0])
        mm = measure(Um)
        mm["time"] = tm
        mid = (tm, Um, mm)
        if mm[key] > target:
            lo = mid
        else:
            hi = mid
        if abs(mm[key] - target) < abs(best[2][key] - target):
            best = mid
    out["equal"], out["equal_U"], out["bisection_steps"] = best[2], best[1], n
    return out


# ---------------------------------------------------------------- denoising


def image_masks(F: np.ndarray, clean: np.ndarray, jump: float = 30.0, far: int = 4, flat_max: float = 2.0,
                ramp_min: float = 2.0, curvature: float = 0.1) -> dict:
    """Masks for denoise_trial from the clean image alone: "edge" (two rings around mesh edges where it jumps by
    more than ``jump``), and among the vertices more than ``far`` rings from any such edge, "flat" (the clean
    image changes by less than ``flat_max`` along every incident edge: the noise is read there, off u − clean)
    and "ramp" (its largest change along an incident edge is between ``ramp_min`` and ``jump``, and it is
    nearly linear there: |c_i − mean of its neighbours| ≤ ``curvature`` × that change). A ramp must be
    linear for the staircasing measure: a smoothing flattens a curved slope (over-smoothing) but not a
    linear one, except by steps."""
    from metrics import adjacency, edge_vertices, mesh_edges, ring_mask

    n = len(clean)
    e = edge_vertices(F, clean, jump)
    smooth = ~ring_mask(F, n, e, far)
    E = mesh_edges(F)
    c = np.asarray(clean, dtype=np.float64)
    d = np.abs(c[E[:, 0]] - c[E[:, 1]])
    dmax = np.zeros(n)
    np.maximum.at(dmax, E[:, 0], d)
    np.maximum.at(dmax, E[:, 1], d)
    A = adjacency(F, n)
    deg = np.asarray(A.sum(axis=1)).ravel()
    second = np.abs(c - (A @ c) / np.maximum(deg, 1))
    return {"edge": ring_mask(F, n, e, 2), "flat": smooth & (dmax < flat_max),
            "ramp": smooth & (dmax >= ramp_min) & (dmax < jump) & (second <= curvature * dmax)}


def gradient_quantile(V: np.ndarray, F: np.ndarray, u: np.ndarray, q: float = 0.9) -> float:
    """The q-quantile of the per-face gradient norms of u (#V,): Perona and Malik's choice of K (after Canny's
    noise estimate: 90 % of the gradient histogram)."""
    from meshlevel.explicit.gradient import local_gradients

    G, areas = local_gradients(V, F)
    g = np.einsum("fdi,fi->fd", G, np.asarray(u, dtype=np.float64)[F])
    ok = areas > 0
    return float(np.quantile(np.linalg.norm(g[ok], axis=1), q))


def denoise_measure(read: Callable[[np.ndarray], np.ndarray], clean_v: np.ndarray, faces: np.ndarray, masks: dict,
                    target: float) -> Callable[[np.ndarray], dict]:
    """measure(X) for run_flow: PSNR, edge RMSE, flat std (of u − clean on "flat"), staircasing (plateau excess
    on "ramp"), speckles (share of "flat" with |u − clean| > 3 × target)."""
    from metrics import edge_rmse, flat_std, plateau_excess, psnr, speckle_share

    def measure(X):
        u = read(X)
        return {"psnr": psnr(u, clean_v), "edge": edge_rmse(u, clean_v, masks["edge"]),
                "flat_std": flat_std(u - clean_v, masks["flat"]),
                "stair": plateau_excess(u, clean_v, faces, masks["ramp"]) if "ramp" in masks else float("nan"),
                "speckle": speckle_share(u, clean_v, masks["flat"], 3.0 * target)}
    return measure


def denoise_trial(step: Callable[[np.ndarray, Flow, float], np.ndarray], read: Callable[[np.ndarray], np.ndarray],
                  noisy: np.ndarray, clean_v: np.ndarray, faces: np.ndarray, flows: Sequence[tuple],
                  masks: dict, target: float, n_times: int, keep_fields: bool = False) -> dict:
    """One seed of a denoising experiment: for each (label, flow, t_max), run_flow's best and equal-noise measures.

    ``step(X, flow, dt)`` advances the data X (vertex or band values) and ``read(X)`` gives them at the
    vertices, where they are measured against ``clean_v``. Returns {"noisy": measure, label: {"best", "equal",
    "best_at_end"}} and, with ``keep_fields``, "_fields": label → (u at the best time, u at equal noise or None).
    """
    measure = denoise_measure(read, clean_v, faces, masks, target)
    out: dict = {"noisy": measure(noisy)}
    fields = {"noisy": (read(noisy), read(noisy))}
    for label, flow, t_max in flows:
        r = run_flow(lambda X, dt, fl=flow: step(X, fl, dt), noisy, measure, geometric_times(t_max, n_times), target)
        out[label] = {"best": r["best"], "equal": r["equal"], "best_at_end": r["best_at_end"],
                      "bisection_steps": r["bisection_steps"]}
        fields[label] = (read(r["best_U"]), None if r["equal_U"] is None else read(r["equal_U"]))
    if keep_fields:
        out["_fields"] = fields
    return out


DENOISE_COLUMNS = ["flow", "best t", "PSNR (dB)", "edge RMSE", "staircasing", "equal-noise t", "flat std reached",
                   "PSNR (dB)", "edge RMSE", "staircasing", "speckles (%)"]


def denoise_stats(trials: Sequence[dict], label: str) -> dict:
    """{"best": {key: stat}, "equal": {key: stat} or None (some seed never reached the target), "reached": n}."""
    nan = float("nan")
    keys = ("time", "psnr", "edge", "flat_std", "stair", "speckle")
    best = {k: stat([t[label]["best"][k] for t in trials]) for k in keys}
    eq = [t[label]["equal"] for t in trials]
    reached = sum(e is not None for e in eq)
    equal = {k: stat([e[k] if e is not None else nan for e in eq]) for k in keys} if reached == len(trials) else None
    return {"best": best, "equal": equal, "reached": reached,
            "best_at_end": sum(bool(t[label]["best_at_end"]) for t in trials)}


def denoise_table(trials: Sequence[dict], labels: Sequence[str]) -> list[list]:
    """Rows of DENOISE_COLUMNS over the seeds: the noisy data, then each flow (equal-noise cells "–" when a seed
    never reached the target within its times)."""
    nan = float("nan")
    n0 = {k: stat([t["noisy"][k] for t in trials]) for k in ("psnr", "edge", "flat_std", "stair", "speckle")}
    rows = [["noisy", 0.0, n0["psnr"], n0["edge"], n0["stair"], 0.0, n0["flat_std"], n0["psnr"], n0["edge"],
             n0["stair"], pct(n0["speckle"])]]
    for label in labels:
        s = denoise_stats(trials, label)
        b, e = s["best"], s["equal"]
        row = [label, b["time"], b["psnr"], b["edge"], b["stair"]]
        row += ([e["time"], e["flat_std"], e["psnr"], e["edge"], e["stair"], pct(e["speckle"])] if e else
                [nan] * 6)
        rows.append(row)
    return rows


def pct(x: dict) -> dict:
    """A stat of shares as percentages."""
    return {**x, "mean": 100 * x["mean"], "std": 100 * x["std"], "values": [100 * v for v in x["values"]]}


PM_LABEL = "Perona–Malik"


def standard_flows(t_heat: float, betas: Sequence[float], g: float = NOISE_SIGMA, cap: float = 6.0,
                   t_tv: float | None = None, kappa: float | None = None) -> list[tuple[str, Flow, float]]:
    """(label, flow, t_max): heat to t_heat, Beltrami β to t_heat·min(1 + (gβ)², cap) (Beltrami slows by about
    1 + β²|∇u|² where the noise's gradient is g), TV ε = 1 to ``t_tv`` (default cap·t_heat), and with a
    ``kappa``, Perona–Malik (exponential, K = kappa) to cap·t_heat."""
    flows = [("heat", Flow("heat"), t_heat)]
    flows += [(f"Beltrami β = {b:g}", Flow("beltrami", beta=b), t_heat * min(1 + (g * b) ** 2, cap)) for b in betas]
    flows.append(("TV ε = 1", Flow("tv", epsilon=1.0), t_tv or cap * t_heat))
    if kappa is not None:
        flows.append((PM_LABEL, Flow("perona-malik", kappa=kappa), cap * t_heat))
    return flows


# ---------------------------------------------------------------- verdicts


OUTCOME = {"better": "met", "worse": "not met", "tie": "tie"}


def criteria_verdict(outcomes: Sequence[str]) -> str:
    """A claim's verdict from its criteria's outcomes ("met", "tie", "not met"): "holds" if all are met,
    "ties" if all tie, "does not hold" if none is met, "partly holds" otherwise."""
    o = list(outcomes)
    if all(x == "met" for x in o):
        return "holds"
    if all(x == "tie" for x in o):
        return "ties"
    if not any(x == "met" for x in o):
        return "does not hold"
    return "partly holds"


def claim(key: str, *, quote: str, rule: str, verdict: str, why: str, headline: str = "") -> dict:
    """One claim of the thesis, tested: ``quote`` (the claim, quoted or paraphrased with its place), ``rule``
    (as stated beforehand in the experiment's docstring), ``verdict`` (one of VERDICTS), ``why`` (the
    numbers the rule was applied to) and ``headline`` (one sentence for the summaries)."""
    assert verdict in VERDICTS, verdict
    return {"key": key, "quote": quote, "rule": rule, "verdict": verdict, "why": why, "headline": headline}


def result(name: str, *, title: str, thesis: str, setup: str, claims: Sequence[dict], columns: Sequence[str],
           rows: Sequence[Sequence], pictures: Sequence[str] = (), conventions: str = "", numbers: dict | None = None,
           tables: Sequence[dict] = (), seeded: bool = True) -> dict:
    """The record run.py writes (results.json, table.md) and summarizes in experiments/README.md.

    The experiment's verdict is its first claim's. Extra tables are dicts with "title", "columns", "rows".
    Cells are strings, numbers or stat() dicts (printed mean ± std).
    """
    return {"name": name, "title": title, "thesis": thesis, "setup": setup, "conventions": conventions,
            "claims": list(claims), "verdict": claims[0]["verdict"], "columns": list(columns),
            "rows": [list(r) for r in rows], "tables": list(tables), "pictures": list(pictures),
            "numbers": numbers or {}, "seeded": seeded}


def outcome_text(name: str, a, b, higher_is_better: bool = True, unit: str = "") -> tuple[str, str]:
    """(outcome, "name: A vs B (outcome)") by the interval rule, the numbers as mean ± std."""
    o = OUTCOME[compare(a, b, higher_is_better)]
    return o, f"{name}: {pm(a, unit)} vs {pm(b, unit)} ({o})"


# ---------------------------------------------------------------- pictures and clocks


def picture(path: str, panels: Sequence[Panel], **options) -> str:
    """Render panels to a PNG with meshlevel.render (size 300 px high per row unless given); returns the name.

    A file over MAX_PNG_BYTES (the repository keeps its pictures small) is drawn again 15 % smaller,
    up to six times; then RuntimeError.
    """
    options.setdefault("size", (min(300 * len(panels), 1500), 320))
    for _ in range(6):  # the size scaled down until the file fits
        render_png(path, panels, **options)
        n = os.path.getsize(path)
        if n <= MAX_PNG_BYTES:
            return os.path.basename(path)
        w, h = options["size"]
        options["size"] = (int(w * 0.85), int(h * 0.85))
    raise RuntimeError(f"{path} is {n} bytes, over {MAX_PNG_BYTES}")


class Clock:
    """Wall-clock seconds since construction (perf_counter)."""

    def __init__(self) -> None:
        self.t0 = _time.perf_counter()

    def __call__(self) -> float:
        return _time.perf_counter() - self.t0
