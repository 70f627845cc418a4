"""The thesis's timings beside ours on this machine, on the thesis-sized cases where they are feasible.

Each row runs here (wall clock, library calls, two shared cores): the level-set cases are the mesh's
conversion (distances, signs, band) and 20 explicit Beltrami steps on the band (the thesis's "20
iterations"); the mesh case builds the operator and runs Beltrami to t = 10; the retinotopy row is the
whole synthetic visual-field-sign comparison (nine smoothings). The thesis ran on 2006 hardware
(its Ella on "a 386 sun, 260 MB"), so the ratio says little about the method; the sizes differ where
said. It runs alone, after the other experiments (their trials share the cores), once: wall times are
not noise-dependent numbers, but they do depend on the machine's load, which results.json records.

Rule (seconds), stated before the run: holds if every case runs here within the thesis's time (the upper
end of its range); partly holds if some do; does not hold if none does.
"""

from __future__ import annotations

import numpy as np
from common import BandRun, Clock, add_noise, claim, result

from meshlevel.flows import Flow
from meshlevel.options import GridSpec, TimeSpec

NAME = "timings"
SEEDED = False
ALONE = True
RULES = {"seconds": ("holds if every case runs here within the thesis's time (the upper end of its range); partly "
                     "holds if some do; does not hold if none does.")}


def band_case(V, F, clean) -> tuple[int, float, float]:
    b = BandRun(V, F, add_noise(clean), GridSpec(voxel_size=1.0))
    clock = Clock()
    b.step(b.B0, Flow("beltrami", beta=0.1), 0.0, TimeSpec(steps=20, dt=0.1, integrator="explicit"))
    return b.n_band, b.convert_seconds, clock()


def trial(quick: bool, seed: int | None) -> dict:
    import ella
    import retinotopy
    import text_mesh
    import torus
    from common import smooth_mesh

    from meshlevel import retinotopy as rt

    rows = []
    V, F, clean, _ = torus.torus_image(*((100, 32) if quick else (200, 64)))
    nb, conv, s20 = band_case(V, F, clean)
    rows.append(["torus, fig. 4.4 (line 1538)", "12,500 pixels, 20 iterations", "< 2",
                 f"{len(V):,} vertices → {nb:,} band voxels", conv, s20, conv + s20])
    m = 48 if quick else 140
    V, F, clean = ella.paraboloid_image(m)
    nb, conv, s20 = band_case(V, F, clean)
    rows.append(["Ella, fig. 4.5 (line 1540)", "140³ = 2.744 M voxels, 20 iterations", "≈ 210",
                 f"{m}×{m} pixels → {nb:,} band voxels", conv, s20, conv + s20])
    V, F, clean, (nx, ny) = text_mesh.text_surface(0.25 if quick else 1.0)
    clock = Clock()
    smooth_mesh(V, F, add_noise(clean), Flow("beltrami", beta=0.1), 10.0)
    s = clock()
    rows.append(["text mesh, fig. 3.3 (line 1268)", "set-up ≈ 120, iterations 60–300 (size not given)", "180–420",
                 f"{len(V):,} vertices, Beltrami to t = 10", float("nan"), s, s])
    W, Fw = retinotopy.gifti("white_left.gii.gz")
    S, _ = retinotopy.gifti("sphere_left.gii.gz")
    clock = Clock()
    rt.synthetic_vfs_comparison(np.asarray(W, float), np.asarray(Fw, np.int64), np.asarray(S, float))
    s = clock()
    rows.append(["retinotopy, fig. 7.7 (line 2357)", "cortex slice 97×222×143, several β", "< 600",
                 f"fsaverage5 white, {len(W):,} vertices, 9 methods", float("nan"), s, s])
    return {"rows": rows}


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    rows = trials[0]["rows"]
    thesis_hi = [2.0, 210.0, 420.0, 600.0]
    faster = [r[6] < t for r, t in zip(rows, thesis_hi)]
    verdict = "holds" if all(faster) else ("partly holds" if any(faster) else "does not hold")
    why = (f"{sum(faster)} of {len(rows)} cases run within the thesis's time ("
           + ", ".join(f"{r[0].split(',')[0]}: {r[6]:.1f} s" for r in rows) + "). The thesis's level sets were dense "
           "volumes; ours store the band, so its Ella's 2.744 M voxels are set against our band of the same "
           "surface, and its cortex slice against fsaverage5.")
    c = claim("seconds", quote="The examples run in seconds (torus) to minutes (Ella, the text mesh, the cortex).",
              rule=RULES["seconds"], verdict=verdict, why=why,
              headline=f"{sum(faster)} of {len(rows)} of the thesis's timed cases run here within its time.")
    return result(
        NAME, title="Timings: the thesis's beside ours",
        thesis="lines 1268, 1538, 1540, 2357",
        setup=("Thesis-sized cases where the data allow: the torus at ≈ 12,800 vertices, Ella's paraboloid at "
               "140×140, the full 448×172 text picture as a mesh, fsaverage5 for the cortex."
               + (" (Quick run: smaller sizes.)" if quick else "")),
        claims=[c], columns=["case", "thesis size", "thesis (s)", "ours", "convert (s)", "smooth (s)", "total (s)"],
        rows=rows, seeded=False)
