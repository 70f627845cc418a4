"""“Ella” (thesis fig. 4.5): a photograph on a quadratic surface, β ∈ {0, 0.01, 0.1, 1}, TV and Perona–Malik.

The thesis's photograph is not available; scikit-image's ``camera`` stands in. It is painted on the
paraboloid z = a(x² + y²), one vertex per pixel (the picture downsampled), noise σ = 40, and the flows
run on the mesh (explicit backend), each stopped at equal noise (std of u − clean = 10 where the clean
picture is flat, solved for) and at its best PSNR. β = 0 is heat. The thesis's timing (20 iterations on
140³ voxels) is set beside ours in `timings`.

The thesis's words: "anisotropic regularization treat[s] some noise as part of the image discontinuities
(the points under the left eye, for example). The intermediate regularization with β = 0.1 gives a better
result." Noise kept as features is measured as speckles: the share of the flat region where
|u − clean| > 3 × 10.

Rule (middle-beta), stated before the run: Beltrami β = 0.1 against TV, by the interval rule over the
seeds: (a) its PSNR is above TV's, (b) its speckle share is below TV's; each criterion is met only if it
is met both at equal noise and at each flow's best time, ties if it ties at either and fails at neither;
holds if both are met, ties if both tie, does not hold if neither is met, partly holds otherwise.
"""

from __future__ import annotations

import os

import numpy as np
from common import (
    DENOISE_COLUMNS,
    add_noise,
    denoise_stats,
    denoise_table,
    denoise_trial,
    gradient_quantile,
    image_masks,
    picture,
    result,
    smooth_mesh,
    standard_flows,
)
from skimage import data, transform
from verdicts import criteria_claim, pair_criterion

from meshlevel.geometry.shapes import grid
from meshlevel.render import Panel

NAME = "ella"
SEEDED = True
COST = 4.0
TARGET = 10.0
A_CURV = 0.004
MIDDLE, HEAT, TV = "Beltrami β = 0.1", "β = 0 (heat)", "TV ε = 1"
RULES = {"middle-beta": (
    "Beltrami β = 0.1 against TV, by the interval rule over the seeds: (a) its PSNR is above TV's, (b) its speckle "
    "share is below TV's; each criterion is met only if it is met both at equal noise and at each flow's best time, "
    "ties if it ties at either and fails at neither; holds if both are met, ties if both tie, does not hold if "
    "neither is met, partly holds otherwise.")}


def sizes(quick: bool) -> tuple[int, int]:
    """(pixels across, times per sweep)."""
    return (48, 4) if quick else (112, 7)


def paraboloid_image(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    img = transform.resize(data.camera().astype(np.float64), (n, n), anti_aliasing=True, preserve_range=True)
    V, F = grid(n, n, 1.0, "symmetric")
    x, y = V[:, 0] - (n - 1) / 2, V[:, 1] - (n - 1) / 2
    V[:, 2] = A_CURV * 140.0 / n * (x * x + y * y)
    return V, F, img[::-1].reshape(-1)


def flows(kappa: float = 1.0) -> list:
    f = standard_flows(4.0, (0.01, 0.1, 1.0), cap=15.0, t_tv=60.0, kappa=kappa)
    return [(HEAT, f[0][1], f[0][2])] + f[1:]


def trial(quick: bool, seed: int | None) -> dict:
    n, n_times = sizes(quick)
    V, F, clean = paraboloid_image(n)
    masks = image_masks(F, clean, flat_max=2.0, ramp_min=2.0)
    noisy = add_noise(clean, seed=seed)
    kappa = gradient_quantile(V, F, noisy)
    out = denoise_trial(lambda U, fl, dt: smooth_mesh(V, F, U, fl, dt), lambda U: U, noisy, clean, F, flows(kappa),
                        masks, TARGET, n_times, keep_fields=seed == 0)
    out["kappa"] = kappa
    out["n_vertices"] = len(V)
    out["mask_sizes"] = {k: int(v.sum()) for k, v in masks.items()}
    if seed == 0:
        out["_fields"]["clean"] = (clean, clean)
        out["_mesh"] = (V, F)
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    n, n_times = sizes(quick)
    labels = [f[0] for f in flows()]
    rows = denoise_table(trials, labels)
    V, F = trials[0]["_mesh"]
    fields = trials[0]["_fields"]
    show = ["clean", "noisy", HEAT, "Beltrami β = 0.01", MIDDLE, "Beltrami β = 1", TV, labels[-1]]
    panels = [Panel(V, F, np.clip(fields[k][1] if fields[k][1] is not None else fields[k][0], 0, 255), title=k)
              for k in show]
    pics = [picture(os.path.join(outdir, "ella.png"), panels, view=(0.0, 90.0), columns=4, size=(1000, 560),
                    cmap="gray", vrange=(0, 255), label="0–255, at equal noise (seed 0)")]
    stats = {lab: denoise_stats(trials, lab) for lab in labels}
    crits = [pair_criterion(stats, MIDDLE, [TV], "psnr", "a"), pair_criterion(stats, MIDDLE, [TV], "speckle", "b")]
    h = stats[HEAT]["equal"]
    extra = (f" For scale, heat at equal noise: PSNR {h['psnr']['mean']:.2f} dB, speckles "
             f"{100 * h['speckle']['mean']:.2f} %." if h else "")
    c = criteria_claim("middle-beta", crits, stats, "β = 0.1", "on the photograph", RULES["middle-beta"],
                       quote="On a strongly noised photograph the intermediate β = 0.1 gives a better result than "
                             "TV-like anisotropic regularization, which keeps some noise as edges (line 1542).",
                       extra=extra)
    m = trials[0]["mask_sizes"]
    return result(
        NAME, title="A photograph on a paraboloid: which β?",
        thesis="fig. 4.5, lines 1540–1560 (“β = 0.1 gives a better result”)",
        setup=(f"`camera` at {n}×{n} on z = a(x² + y²) (a = {A_CURV * 140 / n:.4f} per pixel, the same shape as "
               f"a 140-pixel one with a = {A_CURV}), {trials[0]['n_vertices']:,} vertices; noise σ = 40; explicit "
               f"backend; each flow measured at {n_times} geometric times (heat to 4, Beltrami to "
               f"4·min(1 + (40β)², 15), TV and Perona–Malik to 60), equal noise at std {TARGET:g} of u − clean on "
               f"the {m['flat']:,} vertices where the picture is flat; edge error on {m['edge']:,}, staircasing on "
               f"{m['ramp']:,} (its smooth slopes)."),
        conventions="The thesis's Ella is implicit: its β is ours (metric I + β²∇U∇Uᵀ).",
        claims=[c], columns=DENOISE_COLUMNS, rows=rows, pictures=pics,
        numbers={"n_vertices": trials[0]["n_vertices"], "target_flat_std": TARGET})
