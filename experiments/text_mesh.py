"""A mesh with a text image (thesis fig. 3.3): isotropic, TV, Perona–Malik and Beltrami on the explicit backend.

The thesis paints the Japanese word for peace on a Stanford mesh; here scikit-image's ``text``
(printed text on an uneven background) is painted on a wavy sheet z = A sin(x/λ₁) cos(y/λ₂), one
vertex per pixel (the picture downsampled), with a gentle ramp (0 → 60 across) added so that
staircasing can be seen, and noise σ = 40. The flows run on the mesh (explicit cotangent backend), each
stopped at equal noise (std of u − clean = 10 away from the letters' edges, solved for) and at its best
PSNR.

Rule (middle-beta), stated before the run: Beltrami β = 0.1 against heat and TV, by the interval rule over
the seeds: (a) its PSNR is above heat's and TV's, (b) its edge error is below heat's, (c) its staircasing
is below TV's; each criterion is met only if it is met both at equal noise and at each flow's best time,
ties if it ties at either and fails at neither; holds if all three are met, ties if all tie, does not
hold if none is met, partly holds otherwise.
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
from torus import RULES as TORUS_RULES
from verdicts import middle_beta_claim

from meshlevel.geometry.shapes import grid
from meshlevel.render import Panel

NAME = "text-mesh"
SEEDED = True
COST = 4.0
TARGET = 10.0
MIDDLE, HEAT, TV = "Beltrami β = 0.1", "heat", "TV ε = 1"
RULES = {"middle-beta": TORUS_RULES["middle-beta"]}


def sizes(quick: bool) -> tuple[float, int]:
    """(scale of the 448×172 picture, times per sweep)."""
    return (0.2, 4) if quick else (0.35, 7)


def text_surface(scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]:
    img = transform.rescale(data.text().astype(np.float64), scale, anti_aliasing=True, preserve_range=True)
    ny, nx = img.shape
    V, F = grid(nx, ny, 1.0, "symmetric")
    x, y = V[:, 0], V[:, 1]
    V[:, 2] = 0.08 * nx * np.sin(x / (0.12 * nx)) * np.cos(y / (0.25 * ny))
    # rows of the image run down, the grid's y up
    clean = 0.75 * img[::-1].reshape(-1) + 60.0 * x / x.max()
    return V, F, clean, (nx, ny)


def flows(kappa: float = 1.0) -> list:
    return standard_flows(6.0, (0.1, 1.0), cap=15.0, t_tv=90.0, kappa=kappa)


def trial(quick: bool, seed: int | None) -> dict:
    scale, n_times = sizes(quick)
    V, F, clean, (nx, ny) = text_surface(scale)
    masks = image_masks(F, clean, flat_max=4.0, ramp_min=4.0)
    noisy = add_noise(clean, seed=seed)
    kappa = gradient_quantile(V, F, noisy)
    out = denoise_trial(lambda U, fl, dt: smooth_mesh(V, F, U, fl, dt), lambda U: U, noisy, clean, F, flows(kappa),
                        masks, TARGET, n_times, keep_fields=seed == 0)
    out["kappa"] = kappa
    out["n_vertices"], out["size"] = len(V), [nx, ny]
    out["mask_sizes"] = {k: int(v.sum()) for k, v in masks.items()}
    if seed == 0:
        out["_fields"]["clean"] = (clean, clean)
        out["_mesh"] = (V, F)
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    scale, n_times = sizes(quick)
    labels = [f[0] for f in flows()]
    rows = denoise_table(trials, labels)
    V, F = trials[0]["_mesh"]
    fields = trials[0]["_fields"]
    show = ["clean", "noisy", HEAT, MIDDLE, TV, labels[-1]]
    panels = [Panel(V, F, np.clip(fields[k][1] if fields[k][1] is not None else fields[k][0], 0, 255), title=k)
              for k in show]
    pics = [picture(os.path.join(outdir, "text_mesh.png"), panels, view=(0.0, 90.0), columns=2,
                    size=(1000, 720), cmap="gray", vrange=(0, 255), label="0–255, at equal noise (seed 0)")]
    stats = {lab: denoise_stats(trials, lab) for lab in labels}
    c = middle_beta_claim(stats, MIDDLE, HEAT, TV, RULES["middle-beta"], "on the text mesh",
                          quote="Isotropic regularization blurs the text, anisotropic (TV-like) regularization "
                                "staircases, Beltrami in between keeps it (fig. 3.3 caption).")
    nx, ny = trials[0]["size"]
    m = trials[0]["mask_sizes"]
    return result(
        NAME, title="Text on a mesh: heat blurs, TV staircases, Beltrami in between",
        thesis="fig. 3.3 (lines 1268–1282)",
        setup=(f"scikit-image `text` at {nx}×{ny} (scaled), ×0.75 plus a ramp 0→60 across, on a wavy sheet mesh "
               f"({trials[0]['n_vertices']:,} vertices, spacing 1); noise σ = 40; explicit cotangent backend; each "
               f"flow measured at {n_times} geometric times (heat to t = 6, Beltrami to 6·min(1 + (40β)², 15), TV "
               f"to 90, Perona–Malik to 90), equal noise at std {TARGET:g} of u − clean on the {m['flat']:,} vertices "
               f"far from the letters; edge error on {m['edge']:,}, staircasing on {m['ramp']:,}."),
        conventions="The thesis's mesh Beltrami writes 1/√(1 + β|∇I|²): its β is our β²; our β = 0.1 is its 0.01.",
        claims=[c], columns=DENOISE_COLUMNS, rows=rows, pictures=pics,
        numbers={"n_vertices": trials[0]["n_vertices"], "target_flat_std": TARGET})
