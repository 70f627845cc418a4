"""Torus on a level set (thesis fig. 4.4): Beltrami for several β against heat and TV, measured.

A torus mesh (≈ the thesis's 12,500 image samples) carries an image with both edges and ramps: one half
of the tube is four constant blocks (60 / 200), the other a periodic ramp 60 → 200 → 60 around the
ring. Noise σ = 40 is added to the level set's band (the implicit backend: the image lives on the
voxels, as in the thesis); every flow runs on the band by the closest-point scheme and is read back at
the mesh's vertices for the measures.
"""

from __future__ import annotations

import os

import numpy as np
from common import (
    DENOISE_COLUMNS,
    BandRun,
    Clock,
    add_noise,
    denoise_rows,
    mean_edge,
    middle_beta_verdict,
    picture,
    result,
)
from metrics import edge_rmse, edge_vertices, plateau_fraction, psnr, ring_mask, tv_excess

from meshlevel.flows import Flow
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.render import Panel
from meshlevel.shapes import torus

NAME = "torus"
THESIS_SECONDS = 2.0  # line 1538: "less than 2 seconds for 20 iterations" (12,500 pixels)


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


def run(quick: bool, outdir: str) -> dict:
    n_major, n_minor, h = (100, 32, 2.0) if quick else (200, 64, 1.0)
    V, F, clean, uv = torus_image(n_major, n_minor)
    masks = masks_for(F, clean, uv)
    clock = Clock()
    band = BandRun(V, F, clean, GridSpec(voxel_size=h))
    noisy = add_noise(band.B0)
    g = 40.0  # the noise's gradient scale per unit length: β·g ≈ 1 separates heat-like from TV-like
    betas = (0.01, 0.1, 1.0)
    flows = [("heat", Flow("heat"), 10.0)]
    flows += [(f"Beltrami β = {b:g}", Flow("beltrami", beta=b), 10.0 * min(1 + (b * g) ** 2, 6.0)) for b in betas]
    flows += [("TV ε = 1", Flow("tv", epsilon=1.0), 60.0)]
    target = 8.0
    rows, fields = denoise_rows(band.step, band.at_vertices, noisy, clean, F, flows, masks, target,
                                4 if quick else 8)
    floor = band.at_vertices(band.B0)
    rows.insert(0, ["clean, mesh → band → vertices", 0.0, psnr(floor, clean), edge_rmse(floor, clean, masks["edge"]),
                    plateau_fraction(floor, clean, F, masks["ramp"]), tv_excess(floor, clean, F, masks["ramp"]),
                    0.0, psnr(floor, clean), edge_rmse(floor, clean, masks["edge"]),
                    plateau_fraction(floor, clean, F, masks["ramp"])])
    sweep_seconds = clock()
    # the thesis's figure: 20 explicit Beltrami iterations on the band
    t20 = Clock()
    band.step(noisy, Flow("beltrami", beta=0.1), 0.0, TimeSpec(steps=20, dt=0.1 * h * h, integrator="explicit"))
    seconds20 = t20()
    names = ["clean", "noisy", "heat", "Beltrami β = 0.1", "Beltrami β = 1", "TV ε = 1"]
    vals = {"clean": clean, "noisy": fields["noisy"][0]}
    for k in names[2:]:
        vals[k] = fields[k][1] if fields[k][1] is not None else fields[k][0]
    pics = [picture(os.path.join(outdir, "torus.png"),
                    [Panel(V, F, np.clip(vals[k], 0, 255), title=k) for k in names], vrange=(0, 255),
                    view=(30.0, 12.0), columns=3, size=(900, 560), label="0–255, at equal noise")]
    verdict, why = middle_beta_verdict(rows, "Beltrami β = 0.1", "heat", "TV ε = 1",
                                       f"flat-region std ≤ {target:g}")
    why += (" "
           f"Time: 20 explicit Beltrami iterations on {band.n_band:,} band voxels took {seconds20:.2f} s "
           f"(thesis: < {THESIS_SECONDS:g} s on its 12,500-pixel image, unknown band size); the level set "
           f"took {band.convert_seconds:.1f} s to build.")
    return result(
        NAME, title="Beltrami on a torus level set: β between heat and TV",
        thesis="fig. 4.4, lines 1538 and 1554 (“less than 2 seconds for 20 iterations”)",
        setup=(f"Torus R = 1, r = 0.4 meshed {n_major}×{n_minor} ({len(V):,} vertices), scaled to mean edge 1; "
               f"level set at voxel {h:g}, band ±5 ({band.n_band:,} voxels); image: blocks 60/200 on half the "
               "tube, a 60→200→60 ramp on the other; noise σ = 40 on the band; closest-point scheme; each "
               f"flow measured at {4 if quick else 8} geometric times from t_max/300 to its t_max "
               "(heat 10, Beltrami 10·min(1 + (40β)², 6), TV 60); the first row is the clean image's round "
               "trip through the band (the implicit route's floor)."),
        conventions=("β is the implicit thesis β (metric I + β²∇U∇Uᵀ) = ours; the thesis's 20 iterations "
                     "of dt/β with a factor β are 20 of our steps of dt."),
        claim="An intermediate β (0.1) removes the noise like isotropic smoothing while keeping the edges, "
              "without TV's staircasing (thesis abstract, line 80; fig. 4.4).",
        columns=DENOISE_COLUMNS, rows=rows, verdict=verdict, why=why, pictures=pics,
        numbers={"n_vertices": len(V), "n_band": band.n_band, "seconds_20_iterations": seconds20,
                 "thesis_seconds_20_iterations": THESIS_SECONDS, "convert_seconds": band.convert_seconds,
                 "sweep_seconds": sweep_seconds, "target_flat_std": target})
