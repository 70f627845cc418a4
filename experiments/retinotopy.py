"""Retinotopy (thesis figs. 7.6, 7.7, 7.10, 7.11 and 5.5) on the synthetic maps of meshlevel.retinotopy.

Known polar-angle and eccentricity maps of three adjacent visual areas (alternating visual field
sign) are laid on fsaverage5's left white surface through its sphere, with wrapped Gaussian phase
noise (0.7 rad), eccentricity noise (1) and 10 % dropout (uniform phases: the "holes"). Each method
smooths, then the visual field sign (VFS) is computed; the measure is the share of vertices, away
from the area borders, whose VFS sign is right (meshlevel.retinotopy.synthetic_vfs_comparison).
Fig. 5.5 (level set against mesh on the same data): the noisy eccentricity smoothed by heat
(σ = 3 mm) on the mesh and on its level set, each against the clean map.
"""

from __future__ import annotations

import os

import nibabel as nib
import nilearn
import numpy as np
from common import Clock, picture, result, smooth_implicit, smooth_mesh

from meshlevel import retinotopy as rt
from meshlevel.flows import Flow
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.render import Panel

NAME = "retinotopy"
FSAVERAGE5 = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
SIGMA_MM = 3.0


def gifti(name: str) -> list[np.ndarray]:
    return [a.data for a in nib.load(os.path.join(FSAVERAGE5, name)).darrays]


def methods(quick: bool) -> list:
    t = TimeSpec(time=SIGMA_MM**2 / 2)
    m = [("raw", None, None, "phases"), (f"heat σ = {SIGMA_MM:g} mm", Flow("heat"), t, "phases")]
    betas = (0.3, 3.0) if quick else (0.1, 0.3, 0.5, 1.0, 3.0)
    m += [(f"Beltrami β = {b:g}", Flow("beltrami", beta=b), t, "phases") for b in betas]
    m += [("TV ε = 0.05", Flow("tv", epsilon=0.05), t, "phases"),
          ("gradients, heat dt = 0.1, n = 10", Flow("heat"), TimeSpec(dt=0.1, steps=10), "gradients")]
    return m


def run(quick: bool, outdir: str) -> dict:
    W, F = gifti("white_left.gii.gz")
    S, _ = gifti("sphere_left.gii.gz")
    W, F, S = np.asarray(W, np.float64), np.asarray(F, np.int64), np.asarray(S, np.float64)
    res = rt.synthetic_vfs_comparison(W, F, S, methods(quick))
    rows = [[r["method"], r["right_sign"]] for r in res["rows"]]
    by = dict((r[0], r[1]) for r in rows)
    infl, _ = gifti("infl_left.gii.gz")
    show = ["noise-free maps", "raw", f"heat σ = {SIGMA_MM:g} mm",
            "Beltrami β = 0.3", "TV ε = 0.05", "gradients, heat dt = 0.1, n = 10"]
    panels = [Panel(infl, F, np.where(res["truth"] != 0, res["maps"][k], 0.0), title=k) for k in show]
    pics = [picture(os.path.join(outdir, "vfs.png"), panels, view="posterior", columns=3, size=(900, 560),
                    vrange=(-1.0, 1.0), cmap="RdBu_r", label="visual field sign (inflated surface)")]
    # fig. 5.5: the same data on the mesh and on its level set
    syn = rt.synthetic_retinotopy(S)
    inside = syn["area"] >= 0
    ecc = syn["eccentricity"] + np.random.default_rng(5).normal(0.0, 1.0, len(W))
    t = SIGMA_MM**2 / 2
    clock = Clock()
    on_mesh = smooth_mesh(W, F, ecc, Flow("heat"), t)
    s_mesh = clock()
    clock = Clock()
    h = 2.0 if quick else 1.0
    on_ls = smooth_implicit(W, F, ecc, Flow("heat"), t, GridSpec(voxel_size=h))
    s_ls = clock()

    def rmse(u):
        return float(np.sqrt(np.mean((u - syn["eccentricity"])[inside] ** 2)))
    t55 = {"title": f"fig. 5.5: noisy eccentricity (noise std 1) smoothed by heat σ = {SIGMA_MM:g} mm, RMSE "
                    "against the clean map inside the three areas",
           "columns": ["route", "RMSE", "seconds"],
           "rows": [["noisy", rmse(ecc), 0.0], ["mesh (cotangent)", rmse(on_mesh), s_mesh],
                    [f"level set (voxel {h:g} mm, closest point)", rmse(on_ls), s_ls],
                    ["mesh vs level set (RMS difference)",
                     float(np.sqrt(np.mean((on_mesh - on_ls)[inside] ** 2))), float("nan")]]}
    pics.append(picture(os.path.join(outdir, "mesh_vs_levelset.png"),
                        [Panel(infl, F, ecc, title="noisy eccentricity"), Panel(infl, F, on_mesh, title="mesh"),
                         Panel(infl, F, on_ls, title="level set")], view="posterior", size=(900, 330),
                        vrange=(0.0, 10.0), label="eccentricity (deg)"))
    belt = {k: v for k, v in by.items() if k.startswith("Beltrami") and float(k.split("= ")[1]) <= 0.5}
    b_best = max(belt, key=belt.get)
    heat, tv = by[f"heat σ = {SIGMA_MM:g} mm"], by["TV ε = 0.05"]
    ok_heat, ok_tv = belt[b_best] >= heat, belt[b_best] >= tv
    verdict = "holds" if ok_heat and ok_tv else ("partly holds" if ok_heat or ok_tv else "does not hold")
    why = (f"Rule: holds if the best Beltrami β in 0.1–0.5 gets at least as many signs right as heat and as TV. "
           f"{b_best}: {belt[b_best]:.1%}; heat: {heat:.1%}; TV: {tv:.1%}; raw: {by['raw']:.1%}; the thesis's "
           f"gradient smoothing: {by['gradients, heat dt = 0.1, n = 10']:.1%}; Beltrami β = 3 (outside the thesis's "
           f"range, for scale): {by['Beltrami β = 3']:.1%}. Fig. 5.5: the mesh and level-set "
           f"results differ by {t55['rows'][3][1]:.3f} RMS (noise 1); their errors are {t55['rows'][1][1]:.3f} and "
           f"{t55['rows'][2][1]:.3f}. The thesis's cortex slice (97×222×143) and its fMRI data are not available: "
           "the synthetic maps stand in for them.")
    return result(
        NAME, title="Retinotopic maps on a cortical surface",
        thesis="figs. 7.6, 7.7, 7.10, 7.11 (lines 2341–2413) and 5.5 (line 2019)",
        setup=(f"fsaverage5 left white surface ({len(W):,} vertices); synthetic three-area maps; every smoothing "
               f"to the heat time of σ = {SIGMA_MM:g} mm (t = σ²/2) except the thesis's gradient smoothing "
               "(10 steps of dt = 0.1); angles smoothed as unit vectors (cos θ, sin θ); "
               f"{int(res['scored'].sum())} vertices scored."),
        conventions="β acts on the unit vectors (cos θ, sin θ) in mm: |∇| ≈ 1/mm where the phase turns by a "
                    "radian per mm, so β = 0.1–0.5 is mildly anisotropic there.",
        claim="Beltrami with β between 0.1 and 0.5 fills the holes while keeping the borders, better than "
              "isotropic and L1 (TV) smoothing (line 2357); smoothing the gradients gives better maps than the "
              "phases (figs. 7.10–7.11).",
        columns=["method", "right VFS sign"], rows=rows, tables=[t55], verdict=verdict, why=why, pictures=pics)
