"""“Ella” (thesis fig. 4.5): a photograph on a quadratic surface, β ∈ {0, 0.01, 0.1, 1} and TV.

The thesis's photograph is not available; scikit-image's ``camera`` stands in. It is painted on the
paraboloid z = a(x² + y²), one vertex per pixel (the picture downsampled), noise σ = 40, and the
flows run on the mesh (explicit backend: a sweep of times per flow on the level set would take far
longer here). β = 0 is heat. The thesis's timing (20 iterations on 140³ = 2.744 M voxels, "almost 3.5
minutes") is set beside 20 Beltrami steps on the level set of the same paraboloid at 140 × 140 pixels
(our band only: the voxels within 5 of the surface).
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
    image_masks,
    middle_beta_verdict,
    picture,
    result,
    smooth_mesh,
    standard_flows,
)
from skimage import data, transform

from meshlevel.flows import Flow
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.render import Panel
from meshlevel.shapes import grid

NAME = "ella"
THESIS_SECONDS = 210.0  # line 1540: "almost 3.5 minutes" for 20 iterations, 140³ voxels
A_CURV = 0.004


def paraboloid_image(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    img = transform.resize(data.camera().astype(np.float64), (n, n), anti_aliasing=True, preserve_range=True)
    V, F = grid(n, n, 1.0, "symmetric")
    x, y = V[:, 0] - (n - 1) / 2, V[:, 1] - (n - 1) / 2
    V[:, 2] = A_CURV * 140.0 / n * (x * x + y * y)
    return V, F, img[::-1].reshape(-1)


def run(quick: bool, outdir: str) -> dict:
    n = 64 if quick else 128
    V, F, clean = paraboloid_image(n)
    masks = image_masks(F, clean)
    noisy = add_noise(clean)
    flows = standard_flows(4.0, (0.01, 0.1, 1.0), cap=15.0, t_tv=60.0)
    flows[0] = ("β = 0 (heat)", flows[0][1], flows[0][2])
    clock = Clock()
    rows, fields = denoise_rows(lambda U, fl, dt: smooth_mesh(V, F, U, fl, dt), lambda U: U, noisy, clean, F,
                                flows, masks, target=10.0, n_times=3 if quick else 6)
    sweep_seconds = clock()
    show = ["noisy", "β = 0 (heat)", "Beltrami β = 0.01", "Beltrami β = 0.1", "Beltrami β = 1", "TV ε = 1"]
    panels = [Panel(V, F, clean, title="clean")] + [
        Panel(V, F, np.clip(fields[k][1] if fields[k][1] is not None else fields[k][0], 0, 255), title=k)
        for k in show[:-1]] + [Panel(V, F, np.clip(fields["TV ε = 1"][0], 0, 255), title="TV ε = 1 (best t)")]
    pics = [picture(os.path.join(outdir, "ella.png"), panels, view=(0.0, 90.0), columns=4, size=(1000, 560),
                    cmap="gray", vrange=(0, 255), label="0–255, at equal noise (TV: best time)")]
    # timing beside the thesis's: 20 Beltrami steps on the level set of the paraboloid at 140×140 pixels
    m = 48 if quick else 140
    Vt, Ft, ct = paraboloid_image(m)
    band = BandRun(Vt, Ft, add_noise(ct), GridSpec(voxel_size=1.0))
    clock = Clock()
    band.step(band.B0, Flow("beltrami", beta=0.1), 0.0, TimeSpec(steps=20, dt=0.1, integrator="explicit"))
    s20 = clock()
    t_table = {"title": "20 Beltrami iterations on the level set (explicit steps, dt = 0.1)",
               "columns": ["grid", "band voxels", "convert (s)", "20 iterations (s)", "thesis (s)"],
               "rows": [[f"{m}×{m} pixels, voxel 1, {band.ls.shape}", band.n_band, band.convert_seconds, s20,
                         THESIS_SECONDS]]}
    verdict, why = middle_beta_verdict(rows, "Beltrami β = 0.1", "β = 0 (heat)", "TV ε = 1",
                                       "std of u − clean ≤ 10 away from edges")
    why += (f" Time: 20 iterations on {band.n_band:,} band voxels took {s20:.1f} s "
           f"(thesis: {THESIS_SECONDS:g} s on 2.744 M voxels, a dense 140³ volume, on a 2006 Sun).")
    return result(
        NAME, title="A photograph on a paraboloid: which β?",
        thesis="fig. 4.5, lines 1540–1560 (“β = 0.1 gives a better result”)",
        setup=(f"`camera` at {n}×{n} on z = a(x² + y²) (a = {A_CURV * 140 / n:.4f} per pixel, the same shape as "
               f"a 140-pixel one with a = {A_CURV}), {len(V):,} vertices; noise σ = 40; explicit backend; each "
               f"flow measured at {3 if quick else 6} geometric times (heat to 4, Beltrami to 4·min(1 + (40β)², 15), "
               "TV to 60)."),
        conventions="The thesis's Ella is implicit: its β is ours (metric I + β²∇U∇Uᵀ).",
        claim="On a strongly noised photograph the intermediate β = 0.1 gives a better result than TV-like "
              "anisotropic regularization, which keeps some noise as edges (line 1542).",
        columns=DENOISE_COLUMNS, rows=rows, tables=[t_table], verdict=verdict, why=why, pictures=pics,
        numbers={"sweep_seconds": sweep_seconds, "seconds_20_iterations": s20, "n_band": band.n_band,
                 "thesis_seconds_20_iterations": THESIS_SECONDS})
