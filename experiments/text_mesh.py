"""A mesh with a text image (thesis fig. 3.3): isotropic, TV and Beltrami on the explicit backend.

The thesis paints the Japanese word for peace on a Stanford mesh; here scikit-image's ``text``
(printed text on an uneven background) is painted on a wavy sheet z = A sin(x/λ₁) cos(y/λ₂), one
vertex per pixel (the picture downsampled), with a gentle ramp (0 → 60 across) added so that
staircasing can be seen, and noise σ = 40. The flows run on the mesh (explicit cotangent backend).
"""

from __future__ import annotations

import os

import numpy as np
from common import (
    DENOISE_COLUMNS,
    Clock,
    add_noise,
    denoise_rows,
    image_masks,
    middle_beta_verdict,
    picture,
    result,
    smooth_mesh,
    standard_flows,
)
from skimage import data, transform

from meshlevel.render import Panel
from meshlevel.shapes import grid

NAME = "text-mesh"
THESIS_SECONDS = (120.0, 60.0, 300.0)  # line 1268: set-up "about 2 minutes", iterations 1 to 5 minutes


def text_surface(scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int]]:
    img = transform.rescale(data.text().astype(np.float64), scale, anti_aliasing=True, preserve_range=True)
    ny, nx = img.shape
    V, F = grid(nx, ny, 1.0, "symmetric")
    x, y = V[:, 0], V[:, 1]
    V[:, 2] = 0.08 * nx * np.sin(x / (0.12 * nx)) * np.cos(y / (0.25 * ny))
    # rows of the image run down, the grid's y up
    clean = 0.75 * img[::-1].reshape(-1) + 60.0 * x / x.max()
    return V, F, clean, (nx, ny)


def run(quick: bool, outdir: str) -> dict:
    V, F, clean, (nx, ny) = text_surface(0.2 if quick else 0.35)
    masks = image_masks(F, clean)
    noisy = add_noise(clean)
    flows = standard_flows(6.0, (0.01, 0.1, 1.0), cap=15.0, t_tv=90.0)
    clock = Clock()
    rows, fields = denoise_rows(lambda U, fl, dt: smooth_mesh(V, F, U, fl, dt), lambda U: U, noisy, clean, F,
                                flows, masks, target=10.0, n_times=3 if quick else 6)
    seconds = clock()
    show = ["heat", "Beltrami β = 0.01", "Beltrami β = 0.1", "TV ε = 1"]
    panels = [Panel(V, F, clean, title="clean"), Panel(V, F, np.clip(noisy, 0, 255), title="noisy")] + [
        Panel(V, F, np.clip(fields[k][1] if fields[k][1] is not None else fields[k][0], 0, 255), title=k)
        for k in show]
    pics = [picture(os.path.join(outdir, "text_mesh.png"), panels, view=(0.0, 90.0), columns=2,
                    size=(1000, 720), cmap="gray", vrange=(0, 255), label="0–255, at equal noise")]
    verdict, why = middle_beta_verdict(rows, "Beltrami β = 0.1", "heat", "TV ε = 1",
                                       "std of u − clean ≤ 10 away from the letters' edges")
    why += (" "
           f"The whole sweep ({len(flows)} flows × {3 if quick else 6} times) took {seconds:.0f} s on {len(V):,} "
           f"vertices; the thesis's set-up took about 2 minutes and its iterations 1–5 minutes (its mesh size "
           "is not given).")
    return result(
        NAME, title="Text on a mesh: heat blurs, TV staircases, Beltrami in between",
        thesis="fig. 3.3 (lines 1268–1282)",
        setup=(f"scikit-image `text` at {nx}×{ny} (scaled), ×0.75 plus a ramp 0→60 across, on a wavy sheet mesh "
               f"({len(V):,} vertices, spacing 1); noise σ = 40; explicit cotangent backend; flows measured at "
               f"{3 if quick else 6} geometric times (heat to t = 6, Beltrami to 6·min(1 + (40β)², 15), TV to 90)."),
        conventions="The thesis's mesh Beltrami writes 1/√(1 + β|∇I|²): its β is our β²; our β = 0.1 is its 0.01.",
        claim="Isotropic regularization blurs the text, anisotropic (TV-like) regularization staircases, "
              "Beltrami in between keeps it (fig. 3.3 caption).",
        columns=DENOISE_COLUMNS, rows=rows, verdict=verdict, why=why, pictures=pics,
        numbers={"sweep_seconds": seconds, "n_vertices": len(V), "thesis_seconds": THESIS_SECONDS})
