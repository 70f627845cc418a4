"""Colour on surfaces (thesis §6.2, figs. 6.3–6.6): channel by channel, coupled, or brightness + chromaticity.

Two RGB images (in [0, 1]): horizontal slabs of six colours on a sphere (fig. 6.5) and scikit-image's
``astronaut`` on a paraboloid (fig. 6.6's flower on a quadratic surface), meshes scaled to mean edge 1;
noise σ = 40/255 per channel, clipped to [0, 1]; each model smoothed on the mesh (explicit backend). The
thesis runs §6.2.2 on level sets; the mesh is used here because on the level set the coupled Beltrami flow
at this β is unreliable (known defect: with the closest-point scheme its result changes with the step size
and turns non-finite with small steps; the projection scheme reaches the noise target too slowly to be
compared). The colour models:

* channel by channel: each of R, G, B smoothed as its own scalar image (the "naive approach" of fig. 6.3);
* coupled: one vector image (TV: one gradient norm for the three channels; Beltrami: one metric);
* brightness + chromaticity (§6.2.2): |RGB| smoothed as a scalar, RGB/|RGB| as a map into the unit sphere
  S², renormalized after every step — the projected scheme of the harmonic-map flow, eq. 6.8, with p = 2
  for heat and p = 1 for TV (ε-regularized). Every step is explicit so that the projection follows each
  one (a single exact heat solve would project once, at the end).

For heat the channel-by-channel and coupled models are the same flow (heat is linear): an identity. Each
model is stopped at equal noise: the std of u − clean, pooled over the channels, falls to a target on
the flattest 15 % of the clean image (solved for): 8/255 on the slabs, 14/255 on the astronaut, whose
flattest parts are not flat (heat's std there bottoms out near 13/255 before the blur takes over).
Measures: PSNR (0–255), the mean chroma angle between RGB vectors (°) and the brightness
RMSE (0–255).

Rule (coupled), stated before the run: for TV and for Beltrami, on each image, the coupled model's chroma
angle error is below the channel-by-channel model's, by the interval rule over the seeds at equal noise;
holds if all four comparisons are met, ties if all tie, does not hold if none is met, partly holds
otherwise.

Rule (chromaticity), stated before the run: on each image, the brightness + chromaticity model's chroma
angle error is below the coupled model's for heat (p = 2) and for TV (p = 1), by the interval rule over the
seeds at equal noise; holds if all four comparisons are met, ties if all tie, does not hold if none is
met, partly holds otherwise.
"""

from __future__ import annotations

import os

import numpy as np
from common import (
    add_noise,
    claim,
    criteria_verdict,
    geometric_times,
    mean_edge,
    outcome_text,
    picture,
    result,
    run_flow,
    stat,
)
from metrics import brightness_rmse, chroma_angle_deg, psnr
from skimage import data, transform

from meshlevel.flows import Flow
from meshlevel.geometry.shapes import grid, icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.options import TimeSpec
from meshlevel.render import Panel

NAME = "colour"
SEEDED = True
COST = 8.0
BETA_255, EPS_255 = 0.1, 1.0  # the thesis's scale (0–255); on [0, 1] colours β is 255 times larger, ε smaller
TARGETS = {"sphere slabs": 8.0 / 255.0, "astronaut on a paraboloid": 14.0 / 255.0}
RULES = {
    "coupled": ("for TV and for Beltrami, on each image, the coupled model's chroma angle error is below the "
                "channel-by-channel model's, by the interval rule over the seeds at equal noise; holds if all four "
                "comparisons are met, ties if all tie, does not hold if none is met, partly holds otherwise."),
    "chromaticity": ("on each image, the brightness + chromaticity model's chroma angle error is below the coupled "
                     "model's for heat (p = 2) and for TV (p = 1), by the interval rule over the seeds at equal "
                     "noise; holds if all four comparisons are met, ties if all tie, does not hold if none is met, "
                     "partly holds otherwise.")}
SLABS = np.array([[0.9, 0.2, 0.2], [0.9, 0.8, 0.2], [0.2, 0.7, 0.3], [0.2, 0.6, 0.9], [0.5, 0.3, 0.8],
                  [0.9, 0.5, 0.7]])
BETA, EPS = BETA_255 * 255.0, EPS_255 / 255.0
B_LABEL = f"Beltrami β = {BETA_255:g} (0–255)"
T_LABEL = f"TV ε = {EPS_255:g} (0–255)"
#: (flow label, model, flow, t_max)
MODELS = (("heat", "coupled", Flow("heat"), 3.0),
          ("heat", "chromaticity", Flow("heat"), 3.0),
          (T_LABEL, "channels", Flow("tv", epsilon=EPS), 1.5),
          (T_LABEL, "coupled", Flow("tv", epsilon=EPS), 1.5),
          (T_LABEL, "chromaticity", Flow("tv", epsilon=EPS), 1.5),
          (B_LABEL, "channels", Flow("beltrami", beta=BETA), 300.0),
          (B_LABEL, "coupled", Flow("beltrami", beta=BETA), 300.0),
          (B_LABEL, "chromaticity", Flow("beltrami", beta=BETA), 300.0))
MODEL_WORDS = {"channels": "channel by channel", "coupled": "coupled",
               "chromaticity": "brightness + chromaticity (S²)"}


def sphere_slabs(sub: int):
    V, F = icosphere(sub)
    k = np.minimum(((V[:, 2] + 1) / 2 * len(SLABS)).astype(int), len(SLABS) - 1)
    V = V / mean_edge(V, F)
    return V, F, SLABS[k]


def astronaut_quadric(n: int):
    img = transform.resize(data.astronaut().astype(np.float64) / 255.0, (n, n, 3), anti_aliasing=True)
    V, F = grid(n, n, 1.0, "symmetric")
    x, y = V[:, 0] - (n - 1) / 2, V[:, 1] - (n - 1) / 2
    V[:, 2] = 0.56 / n * (x * x + y * y)
    return V, F, np.clip(img[::-1].reshape(-1, 3), 0.0, 1.0)


def cases(quick: bool) -> list:
    return [("sphere slabs", sphere_slabs(3 if quick else 4)),
            ("astronaut on a paraboloid", astronaut_quadric(32 if quick else 48))]


def flat_mask(F: np.ndarray, clean: np.ndarray, share: float = 0.15) -> np.ndarray:
    """The flattest ``share`` of the vertices: those whose largest colour change (norm of RGB) to any vertex
    within two rings is smallest — the slabs' insides; the astronaut's smoothest patches."""
    from metrics import adjacency, mesh_edges

    E = mesh_edges(F)
    d = np.linalg.norm(clean[E[:, 0]] - clean[E[:, 1]], axis=1)
    m = np.zeros(len(clean))
    np.maximum.at(m, E[:, 0], d)
    np.maximum.at(m, E[:, 1], d)
    A = adjacency(F, len(clean)).tocsr()
    for _ in range(2):  # the largest change within two rings
        m = np.maximum(m, np.asarray(A.multiply(m[None, :]).max(axis=1).todense()).ravel())
    return m <= np.quantile(m, share)


def stepper(V: np.ndarray, F: np.ndarray, model: str):
    """step(X, flow, dt) for a colour model on the mesh (X #V by 3 in [0, 1])."""
    from meshlevel.smooth import smooth_surface

    def run(X, flow, dt, kind, mode):
        s = Surface(V, F)
        s.add_field("u", X, kind=kind)
        explicit = mode == "chromaticity" or not flow.linear  # the projection after every step
        out, _ = smooth_surface(s, ["u"], flow, TimeSpec(time=dt, integrator="explicit") if explicit
                                else TimeSpec(time=dt), color_mode=mode)
        return out.fields["u"]

    def step(X, flow, dt):
        if dt <= 0:
            return np.array(X, dtype=np.float64)
        if model == "channels":
            return np.clip(np.stack([run(X[:, c], flow, dt, None, "coupled") for c in range(3)], axis=1), 0, 1)
        return run(X, flow, dt, "rgb", model)
    return step


def colour_measure(clean: np.ndarray, flat: np.ndarray):
    """measure(u) for run_flow: PSNR, chroma angle, brightness RMSE, and the pooled std of u − clean on ``flat``."""
    def measure(X):
        u = np.clip(X, 0, 1)
        d = (u - clean)[flat]
        return {"psnr": psnr(255 * u, 255 * clean), "chroma": chroma_angle_deg(u, clean),
                "brightness": 255 * brightness_rmse(u, clean),
                "flat_std": float(np.sqrt(np.mean((d - d.mean(0)) ** 2)))}
    return measure


def trial(quick: bool, seed: int | None) -> dict:
    out: dict = {}
    fields: dict = {}
    for cname, (V, F, clean) in cases(quick):
        noisy = np.clip(add_noise(clean, 40.0 / 255.0, seed=seed), 0.0, 1.0)
        flat = flat_mask(F, clean)
        measure = colour_measure(clean, flat)
        rec = {"noisy": measure(noisy), "n_flat": int(flat.sum())}
        if seed == 0:
            fields[(cname, "noisy")] = noisy
        for label, model, flow, t_max in MODELS:
            st = stepper(V, F, model)
            r = run_flow(lambda X, dt, fl=flow, st=st: st(X, fl, dt), noisy, measure,
                         geometric_times(t_max, 3 if quick else 5, ratio=100.0), TARGETS[cname])
            rec[f"{label}|{model}"] = {"equal": r["equal"], "best": r["best"]}
            if seed == 0:
                X = r["equal_U"] if r["equal_U"] is not None else r["best_U"]
                fields[(cname, label, model)] = np.clip(X, 0, 1)
        out[cname] = rec
    if seed == 0:
        out["_fields"] = fields
    return out


def cell(trials: list[dict], cname: str, key: str, stop: str, name: str):
    vals = []
    for t in trials:
        m = t[cname][key][stop] if key != "noisy" else t[cname][key]
        vals.append(m[name] if m is not None else float("nan"))
    return stat(vals)


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    nan = float("nan")
    rows = []
    for cname, _ in cases(quick):
        for key, lab in (("noisy", "noisy"),):
            rows.append([cname, lab, "–", 0.0] + [cell(trials, cname, key, "", n) for n in
                                                  ("flat_std", "psnr", "chroma", "brightness")])
        for label, model, _, _ in MODELS:
            k = f"{label}|{model}"
            reached = all(t[cname][k]["equal"] is not None for t in trials)
            rows.append([cname, label, MODEL_WORDS[model]] + ([cell(trials, cname, k, "equal", n) for n in
                        ("time", "flat_std", "psnr", "chroma", "brightness")] if reached else [nan] * 5))
    rows = [[r[0], r[1], r[2], r[3]] + [{**x, "mean": 255 * x["mean"], "std": 255 * x["std"]}
                                        if i == 0 and isinstance(x, dict) else x for i, x in enumerate(r[4:5])]
            + r[5:] for r in rows]
    by = {(r[0], r[1], r[2]): r for r in rows}
    ch = 6  # the chroma column

    def comp(cname, label, a, b):
        return outcome_text(f"{cname}, {label}: {MODEL_WORDS[a]} vs {MODEL_WORDS[b]}",
                            by[(cname, label, MODEL_WORDS[a])][ch], by[(cname, label, MODEL_WORDS[b])][ch],
                            higher_is_better=False, unit="°")
    names = [c for c, _ in cases(quick)]
    cc = [comp(c, lab, "coupled", "channels") for c in names for lab in (T_LABEL, B_LABEL)]
    hc = [comp(c, lab, "chromaticity", "coupled") for c in names for lab in ("heat", T_LABEL)]
    claims = []
    for key, comps, quote, what in (
            ("coupled", cc, "Smoothing each channel separately blends the colours; a vector (coupled) regularization "
                            "does not (§6.2, fig. 6.3).", "coupled against channel by channel"),
            ("chromaticity", hc, "Smoothing brightness and chromaticity (on the unit sphere: harmonic maps, eq. 6.8, "
                                 "p = 2 and p = 1) keeps the colours better (§6.2.2, figs. 6.4–6.6).",
             "brightness + chromaticity against coupled")):
        v = criteria_verdict([o for o, _ in comps])
        met = sum(o == "met" for o, _ in comps)
        tied = sum(o == "tie" for o, _ in comps)
        headline = (f"In colour, {what}: the chroma error is lower in {met} of {len(comps)} comparisons"
                    + (f", level in {tied}" if tied else "") + f", higher in {len(comps) - met - tied}.")
        claims.append(claim(key, quote=quote, rule=RULES[key], verdict=v, why="; ".join(t for _, t in comps) + ".",
                            headline=headline))
    claims[0]["why"] += (" Heat is linear: channel by channel and coupled are the same flow (an identity), so heat "
                         "is not among these comparisons.")
    fields = trials[0]["_fields"]
    pics = []
    for i, (cname, (V, F, clean)) in enumerate(cases(quick)):
        panels = [Panel(V, F, clean, kind="rgb", title="clean"), Panel(V, F, fields[(cname, "noisy")], kind="rgb",
                                                                       title="noisy")]
        short = {"channels": "channels", "coupled": "coupled", "chromaticity": "S²"}
        panels += [Panel(V, F, fields[(cname, lab, m)], kind="rgb", title=f"{lab.split(' ε')[0]}, {short[m]}")
                   for lab, m in ((T_LABEL, "channels"), (T_LABEL, "coupled"), (T_LABEL, "chromaticity"),
                                  ("heat", "chromaticity"))]
        pics.append(picture(os.path.join(outdir, f"colour_{i}.png"), panels, size=(1200, 600), columns=3,
                            view=(30.0, 20.0) if i == 0 else (0.0, 90.0)))
    return result(
        NAME, title="Colour images on surfaces: channel by channel, coupled, brightness + chromaticity",
        thesis="§6.2, figs. 6.3–6.6 (lines 2136–2278)",
        setup=("Six colour slabs on an icosphere (2,562 vertices) and `astronaut` at 48×48 on a paraboloid, meshes "
               "scaled to mean edge 1; noise σ = 40/255 per channel, clipped to [0, 1]; explicit backend, every step "
               "explicit; each model stopped at equal noise (pooled std of u − clean 8/255 and 14/255 on the "
               "flattest 15 %). Times are on the [0, 1] scale (TV's are 1/255 of the 0–255 scale's)."),
        conventions=(f"Colours are in [0, 1]: the thesis's β = {BETA_255:g} on 0–255 is our β = {BETA:g}, TV ε = "
                     f"{EPS_255:g} on 0–255 is ε = 1/255. The same flow smooths brightness and chromaticity."),
        claims=claims,
        columns=["image", "flow", "colour model", "equal-noise t", "flat std reached (0–255)", "PSNR (dB)",
                 "chroma angle (°)", "brightness RMSE"],
        rows=rows, pictures=pics)
