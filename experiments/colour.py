"""Colour on level sets (thesis figs. 6.4–6.6): coupled Beltrami against brightness + chromaticity.

Two RGB images (in [0, 1]): horizontal slabs of six colours on a sphere (fig. 6.5) and scikit-image's
``astronaut`` on a paraboloid (fig. 6.6's flower on a quadratic surface). Noise σ = 40/255 per channel.
Each image goes to the level set of its mesh (voxel 1 = mean edge), is smoothed on the band by heat
and by Beltrami, either coupled (one metric for the three channels) or as brightness |RGB| plus
chromaticity RGB/|RGB| (the thesis's §6.2.2 model, renormalized to the unit sphere after every
step), and is read back at the vertices. Measures: PSNR (on 0–255), the mean chroma angle between
RGB vectors (°) and the brightness RMSE (on 0–255), at each flow's best-PSNR time.
"""

from __future__ import annotations

import os

import numpy as np
from common import BandRun, add_noise, mean_edge, picture, result
from metrics import brightness_rmse, chroma_angle_deg, psnr
from skimage import data, transform

from meshlevel.flows import Flow
from meshlevel.options import GridSpec
from meshlevel.render import Panel
from meshlevel.shapes import grid, icosphere

NAME = "colour"
BETA_255 = 0.1  # the thesis's scale (0–255); on [0, 1] colours β is 255 times larger
SLABS = np.array([[0.9, 0.2, 0.2], [0.9, 0.8, 0.2], [0.2, 0.7, 0.3], [0.2, 0.6, 0.9], [0.5, 0.3, 0.8],
                  [0.9, 0.5, 0.7]])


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


def run(quick: bool, outdir: str) -> dict:
    cases = [("sphere slabs", sphere_slabs(3 if quick else 4)), ("astronaut on a paraboloid",
                                                                   astronaut_quadric(40 if quick else 80))]
    beta = BETA_255 * 255.0
    flows = [("heat", Flow("heat"), (0.15, 0.5, 1.5) if quick else (0.03, 0.1, 0.3, 1.0, 3.0)),
             (f"Beltrami β = {BETA_255:g} (0–255)", Flow("beltrami", beta=beta),
              (1.0, 3.0, 10.0) if quick else (0.3, 1.0, 3.0, 10.0, 30.0))]
    rows, shown = [], {}
    for cname, (V, F, clean) in cases:
        noisy_v = None
        for mode in ("coupled", "chromaticity"):
            band = BandRun(V, F, clean, GridSpec(voxel_size=1.0), kind="rgb", color_mode=mode)
            noisy = np.clip(add_noise(band.B0, 40.0 / 255.0), 0.0, 1.0)
            if noisy_v is None:
                noisy_v = np.clip(band.at_vertices(noisy), 0, 1)
                floor = np.clip(band.at_vertices(band.B0), 0, 1)
                rows.append([cname, "noisy", "–", 0.0, psnr(255 * noisy_v, 255 * clean),
                             chroma_angle_deg(noisy_v, clean), 255 * brightness_rmse(noisy_v, clean)])
                rows.append([cname, "clean, round trip through the band", "–", 0.0, psnr(255 * floor, 255 * clean),
                             chroma_angle_deg(floor, clean), 255 * brightness_rmse(floor, clean)])
                shown[(cname, "noisy")] = noisy_v
            for label, flow, times in flows:
                X, t, best = noisy, 0.0, None
                for T in times:
                    X = band.step(X, flow, T - t)
                    t = T
                    u = np.clip(band.at_vertices(X), 0, 1)
                    p = psnr(255 * u, 255 * clean)
                    if best is None or p > best[1]:
                        best = (T, p, u)
                T, p, u = best
                rows.append([cname, label, mode, T, p, chroma_angle_deg(u, clean), 255 * brightness_rmse(u, clean)])
                shown[(cname, label, mode)] = u
    pics = []
    for i, (cname, (V, F, clean)) in enumerate(cases):
        bl = f"Beltrami β = {BETA_255:g} (0–255)"
        panels = [Panel(V, F, clean, kind="rgb", title="clean"), Panel(V, F, shown[(cname, "noisy")], kind="rgb",
                                                                       title="noisy"),
                  Panel(V, F, shown[(cname, bl, "coupled")], kind="rgb", title="Beltrami, coupled"),
                  Panel(V, F, shown[(cname, bl, "chromaticity")], kind="rgb", title="Beltrami, chromaticity")]
        pics.append(picture(os.path.join(outdir, f"colour_{i}.png"), panels, size=(1100, 300),
                            view=(30.0, 20.0) if i == 0 else (0.0, 90.0)))
    by = {(r[0], r[1], r[2]): r for r in rows}
    bl = f"Beltrami β = {BETA_255:g} (0–255)"
    first = {label: times[0] for label, _, times in flows}
    edge_t = [f"{r[0]}, {r[1]}, {r[2]}" for r in rows if r[2] != "–" and r[3] == first[r[1]]]
    wins = [c for c, _ in cases if by[(c, bl, "chromaticity")][5] < by[(c, bl, "coupled")][5]]
    verdict = ("holds" if len(wins) == len(cases) else "partly holds" if wins else "does not hold")
    why = (f"Rule: the brightness + chromaticity model must give a smaller chroma angle error than coupled "
           f"Beltrami on each image. It does on: {', '.join(wins) or 'neither'}. "
           + "; ".join(f"{c}: chroma {by[(c, bl, 'chromaticity')][5]:.2f}° vs {by[(c, bl, 'coupled')][5]:.2f}° "
                       f"(coupled), PSNR {by[(c, bl, 'chromaticity')][4]:.2f} vs {by[(c, bl, 'coupled')][4]:.2f} dB"
                       for c, _ in cases) + "."
           + (f" Best times at the first time tried (smaller ones might do better): {', '.join(edge_t)}."
              if edge_t else ""))
    return result(
        NAME, title="Colour images on level sets: coupled channels or brightness + chromaticity",
        thesis="§6.2, figs. 6.4–6.6 (lines 2250–2278)",
        setup=("Six colour slabs on an icosphere and `astronaut` on a paraboloid (meshes scaled to mean edge 1), "
               "converted to level sets (voxel 1, band ±5); noise σ = 40/255 per channel, clipped to [0, 1]; "
               "each flow at its best-PSNR time among a few; results read back at the vertices."),
        conventions=f"Colours are in [0, 1]: the thesis's β = {BETA_255:g} on 0–255 is our β = {beta:g}.",
        claim="Smoothing brightness and chromaticity (on the unit sphere) keeps the colours better than "
              "treating the three channels as one coupled vector image (§6.2.2, figs. 6.4–6.6).",
        columns=["image", "flow", "colour model", "best t", "PSNR (dB)", "chroma angle (°)", "brightness RMSE"],
        rows=rows, verdict=verdict, why=why, pictures=pics)
