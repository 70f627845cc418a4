"""Beltrami on a curve (thesis fig. 4.3, §4.2.1): data on a circle, against a known solution, then denoised.

The thesis derives the Beltrami flow of scalar data on a curve (its eq. 4.8: u_t = (1/√g) ∂_s(u_s / √g),
g = 1 + β² u_s² in arc length s, up to its time factor β) and shows noisy data on curves smoothed for
several β. The library smooths surfaces: data on a circle of radius R are put on a cylinder over it (the
circle × a short segment, data constant along the axis), where the surface flow is exactly the curve's,
since no gradient has an axial part (explicit backend, cotangent operator).

Known solutions. Heat: u0 = 100 sin θ + 50 sin 3θ has u(t) = 100 e^{−t/R²} sin θ + 50 e^{−9t/R²} sin 3θ.
Beltrami (β = 0.1, 0.3): the 1-D equation solved independently by the method of lines on 3,200 points of
the circle (second-order fluxes, scipy's BDF to a relative tolerance of 1e-10), halving whose spacing
changes it by less than the errors measured here. Each is run on the cylinder at 100, 200 and 400 points
round the circle (spacings 4, 2, 1; R = 200/π) to t = 200; error: the RMS over the circle relative to the
solution's. And β → 0: the difference between Beltrami and heat should fall as β².

Denoising (fig. 4.3): two blocks, 60 and 200, on half the circle and a ramp 60 → 200 → 60 on the other half, at 400
points (spacing 1), noise σ = 15 (the thesis's for its figs. 4.3 a–b), heat, Beltrami β = 0.01, 0.1, 1
and TV, each stopped at equal noise (std of u − clean = 3 on the blocks at 60, solved for) and at its best
PSNR.

Rule (limits), stated before the run: holds if (i) the cylinder's heat and Beltrami errors against their
known solutions converge at an order above 1.5 at the finest pair of spacings, and (ii) the Beltrami–heat
difference falls as β² (the fitted exponent within 2 ± 0.2); partly holds if one of the two; does not hold
if neither.

Rule (middle-beta), stated before the run: Beltrami β = 0.1 against heat and TV, by the interval rule over
the seeds: (a) its PSNR is above heat's and TV's, (b) its edge error is below heat's, (c) its staircasing
is below TV's; each criterion is met only if it is met both at equal noise and at each flow's best time,
ties if it ties at either and fails at neither; holds if all three are met, ties if all tie, does not
hold if none is met, partly holds otherwise.
"""

from __future__ import annotations

import math
import os

import numpy as np
import scipy.sparse as sp
from common import (
    DENOISE_COLUMNS,
    claim,
    denoise_stats,
    denoise_table,
    denoise_trial,
    result,
    smooth_mesh,
    standard_flows,
)
from metrics import edge_vertices, ring_mask
from scipy.integrate import solve_ivp
from torus import RULES as TORUS_RULES
from verdicts import middle_beta_claim

from meshlevel.flows import Flow

NAME = "curves"
SEEDED = True
COST = 1.0
R = 200.0 / math.pi  # circumference 400
T_KNOWN = 200.0
SIGMA, TARGET = 15.0, 3.0
RULES = {
    "limits": ("holds if (i) the cylinder's heat and Beltrami errors against their known solutions converge at an "
               "order above 1.5 at the finest pair of spacings, and (ii) the Beltrami–heat difference falls as β² (the "
               "fitted exponent within 2 ± 0.2); partly holds if one of the two; does not hold if neither."),
    "middle-beta": TORUS_RULES["middle-beta"]}
MIDDLE, HEAT, TV = "Beltrami β = 0.1", "heat", "TV ε = 1"


def cylinder(n: int, rings: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The circle of radius R at n points × ``rings`` rings spaced like the points: (V, F, θ of each vertex).

    Vertex i + n·j is at angle θ_i = 2πi/n on ring j; each quad is cut along alternating diagonals.
    """
    h = 2 * math.pi * R / n
    th = 2 * math.pi * np.arange(n) / n
    V = np.concatenate([np.stack([R * np.cos(th), R * np.sin(th), np.full(n, j * h)], axis=1) for j in range(rings)])
    i = np.arange(n)
    faces = []
    for j in range(rings - 1):
        a, b, c, d = i + n * j, (i + 1) % n + n * j, (i + 1) % n + n * (j + 1), i + n * (j + 1)
        even = (i + j) % 2 == 0
        faces += [np.stack([a, b, c], 1)[even], np.stack([a, c, d], 1)[even],
                  np.stack([a, b, d], 1)[~even], np.stack([b, c, d], 1)[~even]]
    return V, np.concatenate(faces), np.tile(th, rings)


def u_smooth(th: np.ndarray) -> np.ndarray:
    return 100 * np.sin(th) + 50 * np.sin(3 * th)


def heat_exact(th: np.ndarray, t: float) -> np.ndarray:
    return 100 * math.exp(-t / R**2) * np.sin(th) + 50 * math.exp(-9 * t / R**2) * np.sin(3 * th)


def beltrami_1d(u0: np.ndarray, beta: float, t: float) -> np.ndarray:
    """u_t = (1/√g) ∂_s(u_s/√g), g = 1 + β² u_s², on the circle (periodic, n points of u0), by the method of lines."""
    n = len(u0)
    h = 2 * math.pi * R / n

    def rhs(_, u):
        d = (np.roll(u, -1) - u) / h  # at the midpoints i + 1/2
        w = d / np.sqrt(1 + beta**2 * d * d)
        gi = 1 + beta**2 * (0.5 * (d + np.roll(d, 1))) ** 2
        return (w - np.roll(w, 1)) / (h * np.sqrt(gi))
    i = np.arange(n)
    pattern = sp.coo_matrix((np.ones(3 * n), (np.tile(i, 3), np.concatenate([i, (i + 1) % n, (i - 1) % n]))),
                            shape=(n, n)).tocsr()
    sol = solve_ivp(rhs, (0.0, t), u0, method="BDF", rtol=1e-10, atol=1e-8, jac_sparsity=pattern)
    return sol.y[:, -1]


def reference(beta: float, n_ref: int = 3200) -> np.ndarray:
    th = 2 * math.pi * np.arange(n_ref) / n_ref
    return beltrami_1d(u_smooth(th), beta, T_KNOWN)


def rel_rms(u: np.ndarray, exact: np.ndarray) -> float:
    return float(np.sqrt(np.mean((u - exact) ** 2) / np.mean(exact**2)))


def known(quick: bool) -> dict:
    """The deterministic part: convergence against the known solutions, and the β → 0 limit."""
    ns = (50, 100, 200) if quick else (100, 200, 400)
    n_ref = 1600 if quick else 3200
    refs = {b: reference(b, n_ref) for b in (0.1, 0.3)}
    ref_half = {b: beltrami_1d(u_smooth(2 * math.pi * np.arange(n_ref // 2) / (n_ref // 2)), b, T_KNOWN)
                for b in (0.1, 0.3)}
    ref_check = {b: rel_rms(refs[b][::2], ref_half[b]) for b in refs}
    rows = []
    for n in ns:
        V, F, th = cylinder(n)
        u0 = u_smooth(th)
        ring = slice(0, n)
        err = {"heat": rel_rms(smooth_mesh(V, F, u0, Flow("heat"), T_KNOWN)[ring], heat_exact(th[ring], T_KNOWN))}
        for b, ref in refs.items():
            u = smooth_mesh(V, F, u0, Flow("beltrami", beta=b), T_KNOWN)[ring]
            err[f"Beltrami β = {b:g}"] = rel_rms(u, ref[:: n_ref // n])
        rows.append((n, 2 * math.pi * R / n, err))
    V, F, th = cylinder(ns[-1])
    u0 = u_smooth(th)
    uh = smooth_mesh(V, F, u0, Flow("heat"), T_KNOWN)
    betas = (0.0025, 0.005, 0.01, 0.02, 0.04)
    lim = [rel_rms(smooth_mesh(V, F, u0, Flow("beltrami", beta=b), T_KNOWN), uh) for b in betas]
    slope = float(np.polyfit(np.log(betas), np.log(lim), 1)[0])
    return {"rows": [[n, h, e] for n, h, e in rows], "limit_betas": list(betas), "limit": lim, "slope": slope,
            "reference_check": ref_check}


def masks(F: np.ndarray, clean: np.ndarray, th: np.ndarray) -> dict:
    n = len(clean)
    edges = edge_vertices(F, clean, 30.0)
    near = ring_mask(F, n, edges, 15)
    u = th / (2 * math.pi)
    kink = np.minimum(np.abs(u - 0.5), np.minimum(np.abs(u - 0.75), np.abs(u - 1.0)))
    return {"edge": ring_mask(F, n, edges, 2), "flat": (u < 0.5) & (clean == 60.0) & ~near,
            "ramp": (u >= 0.5) & (kink > 0.03)}


def noisy_signal(n: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    V, F, th = cylinder(n)
    u = th / (2 * math.pi)
    blocks = np.where(u < 0.25, 60.0, 200.0)
    v = 2.0 * (u - 0.5)  # 0 → 1 over the second half
    clean = np.where(u < 0.5, blocks, 60.0 + 140.0 * (1.0 - np.abs(2.0 * v - 1.0)))
    return V, F, th, clean


def flows() -> list:
    return standard_flows(100.0, (0.01, 0.1, 1.0), g=SIGMA * math.sqrt(2), cap=15.0, t_tv=1000.0)


def trial(quick: bool, seed: int | None) -> dict:
    out = {"known": known(quick)} if seed == 0 else {}
    V, F, th, clean = noisy_signal()
    n = len(th) // 3
    m = masks(F, clean, th)
    noise = np.random.default_rng(seed).normal(0.0, SIGMA, n)
    noisy = clean + np.tile(noise, 3)  # the curve's noise, the same on every ring of the cylinder
    res = denoise_trial(lambda U, fl, dt: smooth_mesh(V, F, U, fl, dt), lambda U: U, noisy, clean, F, flows(), m,
                        TARGET, 4 if quick else 7, keep_fields=seed == 0)
    out.update(res)
    if seed == 0:
        out["_fields"]["clean"] = (clean, clean)
        out["_curve"] = (th[:n], clean[:n])
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    k = trials[0]["known"]
    names = list(k["rows"][0][2])
    rows_k = []
    for i, (n, h, e) in enumerate(k["rows"]):
        row = [n, h]
        for name in names:
            order = math.log2(k["rows"][i - 1][2][name] / e[name]) if i else float("nan")
            row += [e[name], order]
        rows_k.append(row)
    cols_k = ["points", "spacing"]
    for name in names:
        cols_k += [f"{name} error", "order"]
    orders = {name: rows_k[-1][3 + 2 * j] for j, name in enumerate(names)}
    conv = all(o > 1.5 for o in orders.values())
    lim_ok = abs(k["slope"] - 2.0) <= 0.2
    v1 = "holds" if conv and lim_ok else ("does not hold" if not (conv or lim_ok) else "partly holds")
    why1 = ("Orders at the finest pair: " + ", ".join(f"{n} {o:.2f}" for n, o in orders.items())
            + "; β → 0: |Beltrami − heat| / |heat| = " + ", ".join(
                f"{d:.2e} (β = {b:g})" for b, d in zip(k["limit_betas"], k["limit"]))
            + f", fitted exponent {k['slope']:.3f}. The references: halving their spacing changes them by "
            + ", ".join(f"{v:.1e} (β = {b})" for b, v in k["reference_check"].items()) + ".")
    c1 = claim("limits", quote="The Beltrami flow on an implicit curve (eq. 4.8) acts as linear diffusion in the limit "
                               "β → 0 (line 1548; fig. 4.3).", rule=RULES["limits"], verdict=v1, why=why1,
               headline=(f"On a circle, the surface Beltrami flow converges to the thesis's curve flow (order "
                         f"{min(orders.values()):.2f}) and to heat as β² (exponent {k['slope']:.2f})."))
    labels = [f[0] for f in flows()]
    rows = denoise_table(trials, labels)
    stats = {lab: denoise_stats(trials, lab) for lab in labels}
    c2 = middle_beta_claim(stats, MIDDLE, HEAT, TV, RULES["middle-beta"], "on a noisy curve",
                           quote="Beltrami regularization of noisy data on curves: β between the isotropic and the "
                                 "edge-preserving limits (fig. 4.3).")
    th, clean = trials[0]["_curve"]
    n = len(th)
    fields = trials[0]["_fields"]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 5.5), sharex=True, sharey=True)
    for ax, lab in zip(axes.ravel(), ["noisy", HEAT, "Beltrami β = 0.01", MIDDLE, "Beltrami β = 1", TV]):
        u = fields[lab][1] if fields[lab][1] is not None else fields[lab][0]
        ax.plot(th, fields["noisy"][0][:n], color="0.75", lw=0.6, label="noisy")
        ax.plot(th, clean, color="tab:red", lw=1.0, label="clean")
        ax.plot(th, u[:n], color="tab:blue", lw=1.0, label="smoothed")
        ax.set_title(lab + ("" if lab == "noisy" else ", equal noise" if fields[lab][1] is not None else
                            ", best time (never at equal noise)"), fontsize=9)
    axes[0, 0].legend(fontsize=7, loc="upper right")
    for ax in axes[1]:
        ax.set_xlabel("θ (rad)")
    fig.tight_layout()
    path = os.path.join(outdir, "curves.png")
    fig.savefig(path, dpi=80)
    plt.close(fig)
    pics = [os.path.basename(path)]
    return result(
        NAME, title="Beltrami on a circle: the curve flow, its limits, and denoising",
        thesis="§4.2.1, eq. 4.8 (lines 1317–1443), fig. 4.3 (lines 1536, 1551)",
        setup=(f"A circle of radius 200/π (circumference 400) as a cylinder of three rings, data constant along the "
               f"axis; explicit cotangent backend. Known solutions to t = {T_KNOWN:g}: heat (exact) and Beltrami β = "
               f"0.1, 0.3 (1-D method of lines). Denoising: 400 points, two blocks (60, 200) and a ramp, noise σ = "
               f"{SIGMA:g}, equal "
               f"noise at std {TARGET:g}, flows to heat 100, Beltrami 100·min(1 + (21β)², 15), TV 1000; "
               f"Perona–Malik left out here (it is in torus, text-mesh and ella)."),
        conventions="The thesis's eq. 4.8 carries a factor β (its time is ours divided by β).",
        claims=[c2, c1], columns=DENOISE_COLUMNS, rows=rows,
        tables=[{"title": f"known solutions at t = {T_KNOWN:g}: relative RMS error on the circle", "columns": cols_k,
                 "rows": rows_k},
                {"title": "β → 0: Beltrami against heat", "columns": ["β", "|Beltrami − heat| / |heat|"],
                 "rows": [[b, d] for b, d in zip(k["limit_betas"], k["limit"])]}],
        pictures=pics, numbers={"slope": k["slope"], "orders": orders})
