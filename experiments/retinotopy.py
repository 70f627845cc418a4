"""Retinotopy (thesis figs. 7.6, 7.7, 7.10, 7.11, §7.3 and 5.5) on the synthetic maps of meshlevel.retinotopy.

Known polar-angle and eccentricity maps of three adjacent visual areas (alternating visual field sign)
are laid on fsaverage5's left white surface through its sphere. As in the thesis's data (phase maps of
wedge and ring stimuli), both maps are phases: the eccentricity is a ring stimulus's phase, one turn over
its range, wrapping inside the map (meshlevel.retinotopy.eccentricity_as_phase). Noise: wrapped Gaussian
phase noise (0.7 rad on the polar angle; on the eccentricity, the phase of noise of std 1 in 0–10) and
10 % dropouts (both maps uniform phases: the "holes"). Each method smooths, then the visual field sign
(VFS) is computed; the measure is the share of vertices, away from the area borders, whose VFS sign is
right (meshlevel.retinotopy.synthetic_vfs_comparison), over seeds. Every smoothing runs to the heat time
of σ = 3 mm (t = σ²/2, FWHM 7.1 mm) except the thesis's gradient smoothing (10 steps of dt = 0.1). The
3-D (volume) smoothing: the two maps' unit vectors splatted into a 1 mm grid round the white surface
(trilinear weights), blurred by the 3-D Gaussian of the same σ (normalized by the blurred weights), read
back at the vertices. One row reads the eccentricity as a number, as `vfs` did before
`--eccentricity-units`. Fig. 5.5 (level set against mesh on the same data): a noisy eccentricity (a
number) smoothed by heat σ = 3 mm on the mesh and on its level set, each against the clean map.

Rule (surface), stated before the run: holds if heat along the surface (σ = 3 mm) gets more signs right
than the raw maps by the interval rule over the seeds, ties if they tie, does not hold otherwise.

Rule (volume), stated before the run: holds if heat along the surface gets more signs right than the 3-D
Gaussian of the same σ by the interval rule over the seeds, ties if they tie, does not hold otherwise.

Rule (beta), stated before the run: the Beltrami β in 0.1–0.5 with the most signs right (by the mean over
the seeds) must get (a) more signs right than heat and (b) more than TV, by the interval rule; holds if
both are met, ties if both tie, does not hold if neither is met, partly holds otherwise.

Rule (gradients), stated before the run: holds if smoothing the gradients by heat at the phases' time
(σ = 3 mm) gets more signs right than smoothing the phases by heat at that time, by the interval rule over
the seeds, ties if they tie, does not hold otherwise.
"""

from __future__ import annotations

import os

import nibabel as nib
import nilearn
import numpy as np
from common import (
    claim,
    criteria_verdict,
    outcome_text,
    picture,
    pm,
    result,
    smooth_implicit,
    smooth_mesh,
    stat,
)
from scipy import ndimage

from meshlevel import retinotopy as rt
from meshlevel.angles import from_unit_vectors, to_unit_vectors
from meshlevel.flows import Flow
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.render import Panel

NAME = "retinotopy"
SEEDED = True
COST = 6.0
FSAVERAGE5 = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
SIGMA_MM = 3.0
BETAS = (0.1, 0.3, 0.5)
RULES = {
    "surface": ("holds if heat along the surface (σ = 3 mm) gets more signs right than the raw maps by the interval "
                "rule over the seeds, ties if they tie, does not hold otherwise."),
    "volume": ("holds if heat along the surface gets more signs right than the 3-D Gaussian of the same σ by the "
               "interval rule over the seeds, ties if they tie, does not hold otherwise."),
    "beta": ("the Beltrami β in 0.1–0.5 with the most signs right (by the mean over the seeds) must get (a) more "
             "signs right than heat and (b) more than TV, by the interval rule; holds if both are met, ties if both "
             "tie, does not hold if neither is met, partly holds otherwise."),
    "gradients": ("holds if smoothing the gradients by heat at the phases' time (σ = 3 mm) gets more signs right "
                  "than smoothing the phases by heat at that time, by the interval rule over the seeds, ties if they "
                  "tie, does not hold otherwise.")}
HEAT = f"heat σ = {SIGMA_MM:g} mm"
NUMBER = f"heat σ = {SIGMA_MM:g} mm, eccentricity read as a number"
TV = "TV ε = 0.05"
GRAD_THESIS = "gradients, heat dt = 0.1, n = 10 (the thesis's)"
GRAD = f"gradients, heat σ = {SIGMA_MM:g} mm"
VOLUME = f"3-D Gaussian σ = {SIGMA_MM:g} mm (volume)"


def gifti(name: str) -> list[np.ndarray]:
    return [a.data for a in nib.load(os.path.join(FSAVERAGE5, name)).darrays]


def methods(quick: bool) -> list:
    t = TimeSpec(time=SIGMA_MM**2 / 2)
    m = [("raw", None, None, "phases"), (HEAT, Flow("heat"), t, "phases"),
         (NUMBER, Flow("heat"), t, "phases", "degrees")]
    betas = (0.3,) if quick else BETAS + (1.0, 3.0)
    m += [(f"Beltrami β = {b:g}", Flow("beltrami", beta=b), t, "phases") for b in betas]
    m += [(TV, Flow("tv", epsilon=0.05), t, "phases"),
          (GRAD_THESIS, Flow("heat"), TimeSpec(dt=0.1, steps=10), "gradients"),
          (GRAD, Flow("heat"), t, "gradients")]
    return m


def volume_smooth(V: np.ndarray, X: np.ndarray, sigma: float, h: float = 1.0) -> np.ndarray:
    """Per-vertex data X (#V, C) smoothed in 3-D: splatted into an h-grid round V (trilinear weights), blurred by the
    Gaussian of std ``sigma`` (world units), divided by the blurred weights, read back trilinearly at V."""
    lo = V.min(axis=0) - 4 * sigma
    shape = tuple(int(s) for s in np.ceil((V.max(axis=0) + 4 * sigma - lo) / h) + 2)
    g = (V - lo) / h
    i0 = np.floor(g).astype(np.int64)
    f = g - i0
    acc = np.zeros((X.shape[1] + 1,) + shape)
    vals = np.concatenate([X, np.ones((len(X), 1))], axis=1)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                w = (np.where(dx, f[:, 0], 1 - f[:, 0]) * np.where(dy, f[:, 1], 1 - f[:, 1])
                     * np.where(dz, f[:, 2], 1 - f[:, 2]))
                idx = (i0[:, 0] + dx, i0[:, 1] + dy, i0[:, 2] + dz)
                for c in range(vals.shape[1]):
                    np.add.at(acc[c], idx, w * vals[:, c])
    blurred = np.stack([ndimage.gaussian_filter(a, sigma / h, mode="constant") for a in acc])
    at = np.stack([ndimage.map_coordinates(b, g.T, order=1) for b in blurred], axis=1)
    return at[:, :-1] / np.maximum(at[:, -1:], 1e-300)


def volume_vfs(W: np.ndarray, F: np.ndarray, theta: np.ndarray, phi: np.ndarray, sigma: float) -> np.ndarray:
    """The VFS after both phase maps are smoothed as unit vectors by the 3-D Gaussian."""
    X = volume_smooth(W, np.concatenate([to_unit_vectors(theta), to_unit_vectors(phi)], axis=1), sigma)
    th, ph = from_unit_vectors(X[:, :2]), from_unit_vectors(X[:, 2:])
    g_rho, g_theta = (rt.vertex_gradient(W, F, x, angle=True) for x in (ph, th))
    return rt.visual_field_sign(W, F, g_rho, g_theta)


def surfaces() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    W, F = gifti("white_left.gii.gz")
    S, _ = gifti("sphere_left.gii.gz")
    infl, _ = gifti("infl_left.gii.gz")
    return np.asarray(W, np.float64), np.asarray(F, np.int64), np.asarray(S, np.float64), np.asarray(infl, np.float64)


def trial(quick: bool, seed: int | None) -> dict:
    W, F, S, infl = surfaces()
    res = rt.synthetic_vfs_comparison(W, F, S, methods(quick), eccentricity_cycles=1.0, seed=seed)
    right = {r["method"]: r["right_sign"] for r in res["rows"]}
    scored, truth = res["scored"], res["truth"]
    vol = volume_vfs(W, F, res["polar_angle"], res["eccentricity"], SIGMA_MM)
    right[VOLUME] = float(np.mean(np.sign(vol[scored]) == truth[scored]))
    out = {"right_sign": right, "scored": int(scored.sum())}
    # fig. 5.5: the same noisy eccentricity (a number) on the mesh and on its level set
    syn = rt.synthetic_retinotopy(S)
    inside = syn["area"] >= 0
    ecc = syn["eccentricity"] + np.random.default_rng(1000 + seed).normal(0.0, 1.0, len(W))
    t = SIGMA_MM**2 / 2
    on_mesh = smooth_mesh(W, F, ecc, Flow("heat"), t)
    on_ls = smooth_implicit(W, F, ecc, Flow("heat"), t, GridSpec(voxel_size=2.0 if quick else 1.0))

    def rmse(u):
        return float(np.sqrt(np.mean((u - syn["eccentricity"])[inside] ** 2)))
    out["fig55"] = {"noisy": rmse(ecc), "mesh": rmse(on_mesh), "level set": rmse(on_ls),
                    "difference": float(np.sqrt(np.mean((on_mesh - on_ls)[inside] ** 2)))}
    if seed == 0:
        maps = dict(res["maps"])
        maps[VOLUME] = vol
        out["_fields"] = {"maps": maps, "truth": truth, "F": F, "infl": infl, "ecc": ecc, "on_mesh": on_mesh,
                          "on_ls": on_ls}
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    labels = list(trials[0]["right_sign"])
    r = {lab: stat([t["right_sign"][lab] for t in trials]) for lab in labels}
    pct = {lab: {**x, "mean": 100 * x["mean"], "std": 100 * x["std"], "values": [100 * v for v in x["values"]]}
           for lab, x in r.items()}
    rows = [[lab, pct[lab]] for lab in labels]
    h = 2.0 if quick else 1.0
    f55 = {k: stat([t["fig55"][k] for t in trials]) for k in ("noisy", "mesh", "level set", "difference")}
    t55 = {"title": f"fig. 5.5: noisy eccentricity (a number, noise std 1) smoothed by heat σ = {SIGMA_MM:g} mm, RMSE "
                    "against the clean map inside the three areas",
           "columns": ["route", "RMSE"],
           "rows": [["noisy", f55["noisy"]], ["mesh (cotangent)", f55["mesh"]],
                    [f"level set (voxel {h:g} mm, closest point)", f55["level set"]],
                    ["mesh vs level set (RMS difference)", f55["difference"]]]}
    fl = trials[0]["_fields"]
    show = ["noise-free maps", "raw", HEAT, NUMBER, "Beltrami β = 0.3", TV, GRAD, VOLUME]
    panels = [Panel(fl["infl"], fl["F"], np.where(fl["truth"] != 0, fl["maps"][k], 0.0), title=k.split(",")[0]
                    + (", ecc. as a number" if k == NUMBER else "")) for k in show]
    pics = [picture(os.path.join(outdir, "vfs.png"), panels, view="posterior", columns=4, size=(1200, 600),
                    vrange=(-1.0, 1.0), cmap="RdBu_r", label="visual field sign (inflated surface, seed 0)"),
            picture(os.path.join(outdir, "mesh_vs_levelset.png"),
                    [Panel(fl["infl"], fl["F"], fl["ecc"], title="noisy eccentricity"),
                     Panel(fl["infl"], fl["F"], fl["on_mesh"], title="mesh"),
                     Panel(fl["infl"], fl["F"], fl["on_ls"], title="level set")], view="posterior", size=(900, 330),
                    vrange=(0.0, 10.0), label="eccentricity (deg)")]
    P = {k: pct[k] for k in labels}
    claims = []
    o, txt = outcome_text("heat σ = 3 mm vs raw", P[HEAT], P["raw"], unit=" %")
    v = {"met": "holds", "tie": "ties", "not met": "does not hold"}
    claims.append(claim(
        "surface", quote="Surface-based smoothing improves the retinotopic maps (§7.3); against it, fig. 7.6: 'The "
                         "smoothing does not globally improve the global result' (isotropic smoothing, σ = 3 mm).",
        rule=RULES["surface"], verdict=v[o],
        why=f"{txt}. The thesis's fig. 7.6 observation does {'not ' if o == 'met' else ''}hold on the synthetic case.",
        headline=(f"On synthetic phase-encoded maps of three visual areas, heat along the cortex raises the right "
                  f"visual-field sign from {pm(P['raw'], ' %')} (raw) to {pm(P[HEAT], ' %')}"
                  + ("" if o == "met" else " (not by more than the spread)") + ".")))
    o, txt = outcome_text("surface heat vs 3-D Gaussian", P[HEAT], P[VOLUME], unit=" %")
    claims.append(claim(
        "volume", quote="A surface-based regularization rather than a volume regularization leads to better results "
                        "(§7.3, fig. 1.1).", rule=RULES["volume"], verdict=v[o], why=txt + ".",
        headline=(f"Smoothing the same data in 3-D at the same σ gives {pm(P[VOLUME], ' %')} "
                  f"({'below' if o == 'met' else 'not below' if o == 'not met' else 'level with'} the surface's).")))
    betas = [f"Beltrami β = {b:g}" for b in BETAS if f"Beltrami β = {b:g}" in P]
    best = max(betas, key=lambda k: P[k]["mean"])
    oa, ta = outcome_text(f"(a) {best} vs heat", P[best], P[HEAT], unit=" %")
    ob, tb = outcome_text(f"(b) {best} vs TV", P[best], P[TV], unit=" %")
    vb = criteria_verdict([oa, ob])
    words = {"met": "above", "not met": "below", "tie": "level with"}
    parts = sorted([(oa, f"{words[oa]} heat's ({pm(P[HEAT], ' %')})"), (ob, f"{words[ob]} TV's ({pm(P[TV], ' %')})")],
                   key=lambda p: {"not met": 0, "tie": 1, "met": 2}[p[0]])
    claims.append(claim(
        "beta", quote="Choosing β in a range from 0.1 to 0.5 produces better results: the holes are filled in and the "
                      "borders kept, where isotropic smoothing loses borders and L1 (TV) leaves holes (line 2357).",
        rule=RULES["beta"], verdict=vb, why=f"{ta}; {tb}. " + ", ".join(f"{k}: {pm(P[k], ' %')}" for k in betas)
        + ".", headline=(f"The thesis's β = 0.1–0.5 (best: {best.split('= ')[1]}, {pm(P[best], ' %')}) is "
                         + " and ".join(p[1] for p in parts) + ".")))
    o, txt = outcome_text("gradients vs phases, heat σ = 3 mm", P[GRAD], P[HEAT], unit=" %")
    claims.append(claim(
        "gradients", quote="VFS maps from the smoothed gradient fields are better than those from the smoothed phase "
                           "maps (§7.2.3, figs. 7.10–7.11).", rule=RULES["gradients"], verdict=v[o],
        why=f"{txt}; the thesis's own gradient smoothing (t = 1): {pm(P[GRAD_THESIS], ' %')}.",
        headline=(f"Smoothing the gradients instead of the phases at the same time gives {pm(P[GRAD], ' %')} "
                  f"({'above' if o == 'met' else 'below' if o == 'not met' else 'level with'} the phases').")))
    claims[0]["why"] += (f" Reading the eccentricity phase as a number (as `vfs` did before `--eccentricity-units`): "
                         f"{pm(P[NUMBER], ' %')} with heat. Fig. 5.5: the mesh and level-set results differ by "
                         f"{pm(f55['difference'])} RMS (noise 1); their errors are {pm(f55['mesh'])} and "
                         f"{pm(f55['level set'])}. The thesis's cortex slice (97×222×143) and its fMRI data are not "
                         "available: the synthetic maps stand in for them.")
    return result(
        NAME, title="Retinotopic maps on a cortical surface",
        thesis="figs. 7.6, 7.7, 7.10, 7.11 (lines 2326–2413), §7.3 and fig. 5.5 (line 2019)",
        setup=(f"fsaverage5 left white surface (10,242 vertices); synthetic three-area maps, both phases (the "
               f"eccentricity one ring-stimulus turn over 0–10, wrapping inside the map); every smoothing to the heat "
               f"time of σ = {SIGMA_MM:g} mm (t = {SIGMA_MM**2 / 2:g} mm²) except the thesis's gradient smoothing "
               f"(10 steps of dt = 0.1); phases smoothed as unit vectors; {trials[0]['scored']} vertices scored."),
        conventions="β acts on the unit vectors (cos θ, sin θ) in mm: |∇| ≈ 1/mm where the phase turns by a "
                    "radian per mm, so β = 0.1–0.5 is mildly anisotropic there.",
        claims=claims, columns=["method", "right VFS sign (%)"], rows=rows, tables=[t55], pictures=pics)
