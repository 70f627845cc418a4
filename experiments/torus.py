"""Torus on a level set (thesis fig. 4.4): Beltrami for several β against heat, TV and Perona–Malik, measured.

A torus mesh carries an image with both edges and ramps: one half of the tube is four constant blocks
(60 / 200), the other a periodic ramp 60 → 200 → 60 around the ring. Noise σ = 40 is added to the level
set's band (the implicit backend: the image lives on the voxels, as in the thesis); every flow runs on the
band by the closest-point scheme and is read back at the mesh's vertices for the measures. Each flow is
stopped at equal noise (flat-region std of u − clean = 8, solved for) and at its best PSNR.

Rule (middle-beta), stated before the run: Beltrami β = 0.1 against heat and TV, by the interval rule over
the seeds: (a) its PSNR is above heat's and TV's, (b) its edge error is below heat's, (c) its
staircasing is below TV's; each criterion is met only if it is met both at equal noise and at each flow's
best time, ties if it ties at either and fails at neither; holds if all three are met, ties if all tie,
does not hold if none is met, partly holds otherwise.
"""

from __future__ import annotations

import os

import numpy as np
from common import (
    DENOISE_COLUMNS,
    BandRun,
    add_noise,
    denoise_stats,
    denoise_table,
    denoise_trial,
    gradient_quantile,
    mean_edge,
    picture,
    result,
    standard_flows,
)
from metrics import edge_rmse, edge_vertices, psnr, ring_mask
from verdicts import middle_beta_claim

from meshlevel.geometry.shapes import torus
from meshlevel.options import GridSpec
from meshlevel.render import Panel

NAME = "torus"
SEEDED = True
COST = 10.0
TARGET = 8.0
MIDDLE, HEAT, TV = "Beltrami β = 0.1", "heat", "TV ε = 1"
RULES = {"middle-beta": (
    "Beltrami β = 0.1 against heat and TV, by the interval rule over the seeds: (a) its PSNR is above heat's and "
    "TV's, (b) its edge error is below heat's, (c) its staircasing is below TV's; each criterion is met only if "
    "it is met both at equal noise and at each flow's best time, ties if it ties at either and fails at neither; "
    "holds if all three are met, ties if all tie, does not hold if none is met, partly holds otherwise.")}


def sizes(quick: bool) -> tuple[int, int, float, int]:
    """(n_major, n_minor, voxel, times per sweep)."""
    return (100, 32, 2.0, 4) if quick else (200, 64, 1.0, 8)


def torus_image(n_major: int, n_minor: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(V, F) scaled to mean edge 1, the clean image (#V,), and the (u, v) ∈ [0, 1)² of each vertex."""
    V, F = torus(1.0, 0.4, n_major, n_minor)
    V = V / mean_edge(V, F)
    u = np.repeat(np.arange(n_major) / n_major, n_minor)
    v = np.tile(np.arange(n_minor) / n_minor, n_major)
    blocks = np.where(np.floor(4 * u) % 2 == 0, 60.0, 200.0)
    tri = 1.0 - np.abs(2.0 * ((2 * u) % 1.0) - 1.0)  # 0 → 1 → 0 twice around the ring
    ramp = 60.0 + 140.0 * tri
    clean = np.where(v < 0.5, blocks, ramp)
    return V, F, clean, np.stack([u, v], axis=1)


def masks_for(F: np.ndarray, clean: np.ndarray, uv: np.ndarray) -> dict:
    n = len(clean)
    edges = edge_vertices(F, clean, 30.0)
    near = ring_mask(F, n, edges, 4)
    u, v = uv.T
    peak = np.abs(((2 * u) % 1.0) - 0.5)  # distance in (2u) from the ramp's kinks at 0 and 0.5
    return {"edge": ring_mask(F, n, edges, 2),
            "flat": (v < 0.5) & (clean == 60.0) & ~near,
            "ramp": (v >= 0.5) & ~near & (np.minimum(peak, 0.5 - peak) > 0.06)}


def flows(kappa: float = 1.0) -> list:
    return standard_flows(10.0, (0.1, 1.0), cap=6.0, t_tv=60.0, kappa=kappa)


def trial(quick: bool, seed: int | None) -> dict:
    n_major, n_minor, h, n_times = sizes(quick)
    V, F, clean, uv = torus_image(n_major, n_minor)
    masks = masks_for(F, clean, uv)
    band = BandRun(V, F, clean, GridSpec(voxel_size=h))
    noisy = add_noise(band.B0, seed=seed)
    kappa = gradient_quantile(V, F, band.at_vertices(noisy))
    out = denoise_trial(band.step, band.at_vertices, noisy, clean, F, flows(kappa), masks, TARGET, n_times,
                        keep_fields=seed == 0)
    out["kappa"] = kappa
    floor = band.at_vertices(band.B0)
    out["floor"] = {"psnr": psnr(floor, clean), "edge": edge_rmse(floor, clean, masks["edge"])}
    out["n_band"], out["n_vertices"] = band.n_band, len(V)
    if seed == 0:
        out["_fields"]["clean"] = (clean, clean)
        out["_mesh"] = (V, F)
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    n_major, n_minor, h, n_times = sizes(quick)
    labels = [f[0] for f in flows()]
    rows = denoise_table(trials, labels)
    fl = trials[0]["floor"]
    nan = float("nan")
    rows.insert(0, ["clean, mesh → band → vertices", 0.0, fl["psnr"], fl["edge"], nan, 0.0, nan, fl["psnr"],
                    fl["edge"], nan, nan])
    V, F = trials[0]["_mesh"]
    fields = trials[0]["_fields"]
    names = ["clean", "noisy", "heat", MIDDLE, "Beltrami β = 1", TV, labels[-1]]
    vals = {k: (fields[k][1] if fields[k][1] is not None else fields[k][0]) for k in names}
    pics = [picture(os.path.join(outdir, "torus.png"),
                    [Panel(V, F, np.clip(vals[k], 0, 255), title=k) for k in names], vrange=(0, 255),
                    view=(30.0, 12.0), columns=4, size=(1000, 520), label="0–255, at equal noise (seed 0)")]
    stats = {lab: denoise_stats(trials, lab) for lab in labels}
    c = middle_beta_claim(stats, MIDDLE, HEAT, TV, RULES["middle-beta"], "on the torus",
                          quote="An intermediate β (0.1) removes the noise like isotropic smoothing while keeping "
                                "the edges, without TV's staircasing (thesis abstract, line 80; fig. 4.4).")
    return result(
        NAME, title="Beltrami on a torus level set: β between heat and TV",
        thesis="fig. 4.4, lines 1538–1554",
        setup=(f"Torus R = 1, r = 0.4 meshed {n_major}×{n_minor} ({trials[0]['n_vertices']:,} vertices; the thesis's "
               f"has 12,500 pixels), scaled to mean edge 1; level set at voxel {h:g}, band ±5 "
               f"({trials[0]['n_band']:,} voxels); image: blocks 60/200 on half the tube, a 60→200→60 ramp on the "
               f"other; noise σ = 40 on the band; closest-point scheme; each "
               f"flow measured at {n_times} geometric times from t_max/300 to its t_max (heat 10, Beltrami "
               "10·min(1 + (40β)², 6), TV and Perona–Malik 60), equal noise at flat std "
               f"{TARGET:g}; the first row is the clean image's round trip through the band (the implicit route's "
               "floor)."),
        conventions=("β is the implicit thesis β (metric I + β²∇U∇Uᵀ) = ours; the thesis's 20 iterations of dt/β "
                     "with a factor β are 20 of our steps of dt (timed in `timings`)."),
        claims=[c], columns=DENOISE_COLUMNS, rows=rows, pictures=pics,
        numbers={"n_vertices": trials[0]["n_vertices"], "n_band": trials[0]["n_band"], "target_flat_std": TARGET})
