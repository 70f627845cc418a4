"""The knot (thesis figs. 1.1–1.2): 3-D Gaussian smoothing against surface heat on a trefoil tube.

A narrow bump (std 0.1) sits on strand A of a trefoil tube (radius 0.35) right at a crossing, where
strand B passes 0.514 away through space but ≈ 11 away along the surface. Heat for time T (σ = √(2T))
by three routes: the mesh (explicit cotangent, exact in time), the level set (closest-point scheme on
the band, read back at the vertices), and the 3-D Gaussian of std σ applied to the band's volume
(zero outside the band; the thesis's "Euclidean Laplacian"). Measure: the largest value on strand B
(vertices within 0.6 rad of the crossing's parameter on B) over the peak.

The implicit row uses the backend as it is; rerunning after a change to the band (two sheets closer
than the band is wide) updates the numbers and the verdict. No noise: one run.

Rule (strands), stated before the run: on the finest grid, holds if the mesh and the level set carry less
than 1e-06 of the peak to strand B and the 3-D Gaussian more than 0.001; partly holds if one of the two;
does not hold if neither.
"""

from __future__ import annotations

import math
import os

import numpy as np
from common import claim, picture, result, smooth_mesh
from scipy import ndimage

from meshlevel.convert.folds import count_folds
from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.flows import Flow
from meshlevel.geometry.grid import grid_for_mesh
from meshlevel.geometry.shapes import trefoil_tube
from meshlevel.geometry.surface import Surface
from meshlevel.implicit.closest_point import interpolation_matrix
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.render import Panel
from meshlevel.smooth_levelset import smooth_levelset

NAME = "knot"
RADIUS, BAND = 0.35, 5
T_A, T_B = 0.1665, 4.0228  # curve parameters of one crossing: strand A (the source) and strand B
LEAK_SURFACE, LEAK_EUCLID = 1e-6, 1e-3
SEEDED = False
COST = 3.0
RULES = {"strands": ("on the finest grid, holds if the mesh and the level set carry less than 1e-06 of the peak "
                     "to strand B and the 3-D Gaussian more than 0.001; partly holds if one of the two; does not "
                     "hold if neither.")}


def param_dist(a, b):
    d = np.abs(np.asarray(a) - np.asarray(b)) % (2 * np.pi)
    return np.minimum(d, 2 * np.pi - d)


def trial(quick: bool, seed: int | None) -> dict:
    n_around, n_tube = (200, 16) if quick else (300, 24)
    grids = (0.06,) if quick else (0.045, 0.06)
    times = (0.02,) if quick else (0.02, 0.05)
    V, F = trefoil_tube(n_around, n_tube, RADIUS)
    tv = np.repeat(2 * np.pi * np.arange(n_around) / n_around, n_tube)
    A, B = param_dist(tv, T_A) < 0.6, param_dist(tv, T_B) < 0.6
    dB = np.min(np.linalg.norm(V[A][:, None] - V[B][None], axis=2), axis=1)
    src = np.flatnonzero(A)[np.argmin(dB)]
    d = np.linalg.norm(V - V[src], axis=1)
    u0 = np.where(d < 0.3, np.exp(-d**2 / (2 * 0.1**2)), 0.0)
    rows, shown = [], {}
    for T in times:
        u = smooth_mesh(V, F, u0, Flow("heat"), T)
        rows.append([f"{T:g}", "mesh (cotangent)", "–", "–", float(u[B].max() / u.max())])
        shown.setdefault(T, {})["mesh"] = u
    for h in grids:
        g = grid_for_mesh(V, F, voxel_size=h, band=BAND)
        ls, _ = mesh_to_levelset(Surface(V, F, {"u": u0}), ["u"], GridSpec(like=g, band=BAND))
        folds = count_folds(ls, V, F)["fold_voxels"]
        E = interpolation_matrix(ls, V, order=3)
        for T in times:
            out, _ = smooth_levelset(ls, ["u"], Flow("heat"), TimeSpec(time=T), vertices=V, faces=F)
            u = E @ out.fields["u"]
            rows.append([f"{T:g}", "level set (closest point)", f"{h:g}", folds, float(np.abs(u[B]).max() / u.max())])
            gauss = ndimage.gaussian_filter(ls.dense_field("u", fill=0.0), math.sqrt(2 * T) / ls.h)
            ug = E @ gauss.reshape(-1)[ls.band_index]
            rows.append([f"{T:g}", "3-D Gaussian of the band", f"{h:g}", folds, float(ug[B].max() / ug.max())])
            if h == grids[0]:
                shown[T]["level set"], shown[T]["3-D Gaussian"] = u, ug
    return {"rows": rows, "grids": list(grids), "times": list(times), "n": [n_around, n_tube],
            "_fields": (V, F, u0, shown)}


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    t = trials[0]
    rows, grids, times = t["rows"], t["grids"], t["times"]
    n_around, n_tube = t["n"]
    V, F, u0, shown = t["_fields"]
    T0 = times[-1]
    panels = [Panel(V, F, u0, title="bump on strand A")] + [
        Panel(V, F, np.log10(np.maximum(np.abs(shown[T0][k]) / np.abs(shown[T0][k]).max(), 1e-12)),
              title=f"{k}, t = {T0:g}") for k in ("mesh", "level set", "3-D Gaussian")]
    panels[0].values = np.log10(np.maximum(u0, 1e-12))
    pics = [picture(os.path.join(outdir, "knot.png"), panels, view=(20.0, 60.0), size=(1200, 340),
                    vrange=(-12.0, 0.0), label="log10(u / peak)")]
    fine = [r for r in rows if r[2] in ("–", f"{grids[0]:g}")]
    surf_ok = all(r[4] < LEAK_SURFACE for r in fine if r[1] != "3-D Gaussian of the band")
    eucl_ok = all(r[4] > LEAK_EUCLID for r in fine if r[1] == "3-D Gaussian of the band")
    verdict = "holds" if surf_ok and eucl_ok else ("partly holds" if eucl_ok or surf_ok else "does not hold")
    coarse = [r for r in rows if r[2] == "0.06" and r[1].startswith("level")]
    gauss = [r[4] for r in fine if r[1] == "3-D Gaussian of the band"]
    why = (f"On the {'finest' if len(grids) > 1 else 'only'} grid, h = {grids[0]:g}: surface routes below "
           f"{LEAK_SURFACE:g}: {'yes' if surf_ok else 'no'} (largest "
           f"{max(r[4] for r in fine if r[1] != '3-D Gaussian of the band'):.1e}); Gaussian above {LEAK_EUCLID:g}: "
           f"{'yes' if eucl_ok else 'no'}. "
           + ("On the coarse grid h = 0.06 (the two strands' bands overlap: "
              f"{coarse[0][3]} fold voxels) the level set carries "
              + ", ".join(f"{r[4]:.1e} (t = {r[0]})" for r in coarse)
              + (" across: there the band, not the method, leaks." if max(r[4] for r in coarse) > LEAK_SURFACE
                 else f" across: below {LEAK_SURFACE:g} even there.")
              if coarse else ""))
    leak = max(r[4] for r in fine if r[1] != "3-D Gaussian of the band")
    headline = (f"On a trefoil knot, heat on the mesh and on the level set carries at most {leak:.0e} of a bump's "
                f"peak to the strand passing 0.51 away in space, 3-D smoothing {min(gauss):.0%}–{max(gauss):.0%}.")
    c = claim("strands", quote="A 3-D (Euclidean) smoothing mixes data of surface parts close in space but far along "
                               "the surface; an intrinsic operator does not (figs. 1.1–1.2).",
              rule=RULES["strands"], verdict=verdict, why=why, headline=headline)
    return result(
        NAME, title="The knot: surface heat stays on its strand, 3-D smoothing does not",
        thesis="figs. 1.1–1.2 (lines 60–71, 110–115)",
        setup=(f"Trefoil tube, radius {RADIUS}, {n_around}×{n_tube} mesh; strands 0.514 apart in space at the "
               f"crossings; bump of std 0.1 on strand A; heat to t = {', '.join(map(str, times))}; level sets at "
               f"h = {', '.join(map(str, grids))}, band ±{BAND} voxels. The level-set rows use the implicit "
               "backend as it is: rerun `python experiments/run.py --only knot` after a change to the band "
               "(sheets closer than its width) to update them and the verdict."),
        claims=[c], columns=["t", "route", "voxel h", "fold voxels", "strand B / peak"], rows=rows, pictures=pics,
        seeded=False)
