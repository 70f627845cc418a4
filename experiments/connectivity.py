"""Mesh connectivity (thesis §5.2.3, figs. 5.3–5.4): the same flat points meshed two ways, heat on each.

The thesis meshes a flat grid of pixels twice — each square cut along the same diagonal ("biased") or
alternately ("symmetric") — and shows that the (parametric) diffusion depends on the meshing; it
concludes that for complicated PDEs "it may be better to go straight to the level-set representation".

Two sets of points, each meshed both ways: the regular grid (the thesis's) and the same grid with every
vertex moved uniformly within ±0.25 of its place (seeded; the same points for both meshings). A Gaussian
spot of std 3 (peak 255) sampled at the vertices diffuses for a time t; on the plane the exact result is
the Gaussian of variance 3² + 2t. The plane is tilted (10° and 7° about two axes) so that the level set's
voxels, aligned with the mesh's bounding box, lie neither on the vertices nor on the sheet (the regular
grid's level set is also run untilted, for its error). Routes: heat with the cotangent, parametric and
intrinsic Delaunay operators, TV and Beltrami with the cotangent operator, and heat on the level set of each mesh (voxel
0.7, so that no voxel sits on a vertex; the spot carried into the band from the mesh's vertices by
closest-point interpolation, as a user's data would be; read back at the vertices). Measures, relative to
the exact peak at t: D = max |u_biased − u_symmetric| (what the meshing changes) and, for heat, E = max
|u − exact| on each meshing (the route's own error).

Identities, not measurements: on the regular grid the two meshings give the same cotangent operator
(the cotangent weight of the diagonal of a right isosceles triangle pair is 0), so cotangent heat's D is
0 there; on a flat surface the intrinsic Delaunay triangulation of a point set is its Delaunay
triangulation, one for both meshings, so that operator's D is 0 up to ties.

Rule (meshing), stated before the run: on the jittered points, by the interval rule over the seeds, the
level set's D must be (a) below cotangent heat's D and (b) below parametric heat's D; holds if both are
met, ties if both tie, does not hold if neither is met, partly holds otherwise.
"""

from __future__ import annotations

import os

import numpy as np
from common import BandRun, claim, criteria_verdict, outcome_text, picture, pm, result, smooth_mesh, stat

from meshlevel.flows import Flow
from meshlevel.geometry.shapes import grid
from meshlevel.options import GridSpec
from meshlevel.render import Panel

NAME = "connectivity"
SEEDED = True  # the jitter
COST = 2.0
S0, JITTER, VOXEL = 3.0, 0.25, 0.7
TILT = (10.0, 7.0)  # degrees
RULES = {"meshing": (
    "on the jittered points, by the interval rule over the seeds, the level set's D must be (a) below cotangent "
    "heat's D and (b) below parametric heat's D; holds if both are met, ties if both tie, does not hold if neither "
    "is met, partly holds otherwise.")}
ROUTES = (("heat, cotan", Flow("heat"), "cotan"), ("heat, parametric", Flow("heat"), "parametric"),
          ("heat, intrinsic Delaunay", Flow("heat"), "intrinsic-delaunay"),
          ("Beltrami β = 0.01, cotan", Flow("beltrami", beta=0.01), "cotan"),
          ("TV ε = 1, cotan", Flow("tv", epsilon=1.0), "cotan"), ("heat, level set", Flow("heat"), "level set"))
LS, COT, PAR = "heat, level set", "heat, cotan", "heat, parametric"


def sizes(quick: bool) -> tuple[int, float]:
    return (31, 5.0) if quick else (61, 20.0)


def spread(V: np.ndarray, u: np.ndarray) -> float:
    """λ_max / λ_min − 1 of the u-weighted covariance of the positions (0 for isotropic spread)."""
    w = np.clip(u, 0, None)
    X = V[:, :2]
    m = (w[:, None] * X).sum(0) / w.sum()
    D = X - m
    C = (w[:, None, None] * D[:, :, None] * D[:, None, :]).sum(0) / w.sum()
    lam = np.linalg.eigvalsh(C)
    return float(lam[1] / lam[0] - 1.0)


def tilted(V: np.ndarray) -> np.ndarray:
    """The plane z = 0 turned by TILT about the x axis and then about the y axis: no voxel layer of the level
    set's grid (aligned with the mesh's bounding box) then lies on the sheet, as none does for a scanned one."""
    a, b = np.radians(TILT)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    return V @ (ry @ rx).T


def points(n: int, seed: int | None) -> tuple[np.ndarray, dict]:
    """The n×n grid's vertices in its plane (jittered when seed is not None) and its two meshings' faces."""
    V, F_b = grid(n, n, 1.0, "biased")
    V2, F_s = grid(n, n, 1.0, "symmetric")
    assert np.array_equal(V, V2)
    if seed is not None:  # boundary vertices move along the boundary only: the square stays a square
        V = V.copy()
        d = np.random.default_rng(seed).uniform(-JITTER, JITTER, (len(V), 2))
        lo, hi = V[:, :2].min(axis=0), V[:, :2].max(axis=0)
        d[(V[:, :2] == lo) | (V[:, :2] == hi)] = 0.0
        V[:, :2] += d
    return V, {"biased": F_b, "symmetric": F_s}


def run_case(V: np.ndarray, faces: dict, t: float) -> tuple[dict, dict]:
    c = V[:, :2].mean(axis=0)
    r2 = ((V[:, :2] - c) ** 2).sum(axis=1)
    spot = 255.0 * np.exp(-r2 / (2 * S0**2))
    var = S0**2 + 2 * t
    exact = 255.0 * S0**2 / var * np.exp(-r2 / (2 * var))
    peak = float(exact.max())
    u = {}
    W = tilted(V)
    for label, flow, op in ROUTES:
        for tri, F in faces.items():
            if op == "level set":
                band = BandRun(W, F, spot, GridSpec(voxel_size=VOXEL))
                u[(label, tri)] = band.at_vertices(band.step(band.B0, flow, t))
            else:
                u[(label, tri)] = smooth_mesh(W, F, spot, flow, t, operator=op)
    out = {}
    for label, flow, _ in ROUTES:
        ub, us = u[(label, "biased")], u[(label, "symmetric")]
        row = {"D": float(np.abs(ub - us).max() / peak), "aniso_biased": spread(V, ub),
               "aniso_symmetric": spread(V, us)}
        if flow.linear:
            row["E_biased"] = float(np.abs(ub - exact).max() / peak)
            row["E_symmetric"] = float(np.abs(us - exact).max() / peak)
        out[label] = row
    return out, u


def trial(quick: bool, seed: int | None) -> dict:
    n, t = sizes(quick)
    out: dict = {}
    if seed == 0:  # the regular grid has no noise: once
        V, faces = points(n, None)
        out["regular"], u = run_case(V, faces, t)
        out["_fields"] = {"regular": (V, faces, u)}
        c = V[:, :2].mean(axis=0)
        r2 = ((V[:, :2] - c) ** 2).sum(axis=1)
        var = S0**2 + 2 * t
        exact = 255.0 * S0**2 / var * np.exp(-r2 / (2 * var))
        band = BandRun(V, faces["symmetric"], 255.0 * np.exp(-r2 / (2 * S0**2)), GridSpec(voxel_size=VOXEL))
        u0 = band.at_vertices(band.step(band.B0, Flow("heat"), t))
        out["untilted_level_set"] = {"E": float(np.abs(u0 - exact).max() / exact.max()), "aniso": spread(V, u0)}
    V, faces = points(n, seed)
    out["jittered"], u = run_case(V, faces, t)
    if seed == 0:
        out["_fields"]["jittered"] = (V, faces, u)
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    n, t = sizes(quick)
    nan = float("nan")
    rows = []
    for case in ("regular", "jittered"):
        src = [tr[case] for tr in trials if case in tr]
        for label, _, _ in ROUTES:
            cells = []
            for key in ("D", "E_biased", "E_symmetric", "aniso_biased", "aniso_symmetric"):
                vals = [x[label].get(key, nan) for x in src]
                cells.append(stat(vals) if len(vals) > 1 else vals[0])
            rows.append([case, label] + cells)
    by = {(r[0], r[1]): r for r in rows}
    d = {lab: by[("jittered", lab)][2] for lab, _, _ in ROUTES}
    oa, ta = outcome_text("(a) level set vs cotangent heat", d[LS], d[COT], higher_is_better=False)
    ob, tb = outcome_text("(b) level set vs parametric heat", d[LS], d[PAR], higher_is_better=False)
    verdict = criteria_verdict([oa, ob])
    reg = {lab: by[("regular", lab)][2] for lab, _, _ in ROUTES}
    why = (f"D (max |u_biased − u_symmetric| / peak) on the jittered points: {ta}; {tb}. Intrinsic Delaunay heat: "
           f"{pm(d['heat, intrinsic Delaunay'])}; TV: {pm(d['TV ε = 1, cotan'])}. The routes' own errors (E, "
           f"biased / symmetric): level set {pm(by[('jittered', LS)][3])} / {pm(by[('jittered', LS)][4])}, "
           f"cotangent {pm(by[('jittered', COT)][3])} / {pm(by[('jittered', COT)][4])}, parametric "
           f"{pm(by[('jittered', PAR)][3])} / {pm(by[('jittered', PAR)][4])}. On the regular grid (the thesis's): "
           f"parametric D {pm(reg[PAR])}, TV {pm(reg['TV ε = 1, cotan'])}, level set {pm(reg[LS])}, cotangent "
           f"{pm(reg[COT])} (an identity: the same operator on both meshings). The level set is blind to the "
           f"meshing but not exact: on the tilted plane its error is {pm(by[('jittered', LS)][3])} and its spread "
           f"anisotropic ({pm(by[('jittered', LS)][5])}), where untilted (voxel layers parallel to the grid) it is "
           f"{trials[0]['untilted_level_set']['E']:.2g} ({trials[0]['untilted_level_set']['aniso']:.2g}).")
    words = {"met": "below", "not met": "not below", "tie": "level with"}
    parts = sorted([(oa, f"the level set's D ({pm(d[LS])} of the peak) is {words[oa]} cotangent heat's "
                         f"({pm(d[COT])})"),
                    (ob, f"{words[ob]} parametric heat's ({pm(d[PAR])})")], key=lambda p: p[0] != "not met")
    headline = (f"Meshing the same jittered flat points two ways, {parts[0][1]} and {parts[1][1]}; the intrinsic "
                f"Delaunay mesh operator's is {pm(d['heat, intrinsic Delaunay'])}.")
    c = claim("meshing", quote="Different meshes of the same surface give different diffusion results on the mesh "
                               "(fig. 5.4); for complicated PDE models it may be better to go straight to the "
                               "level-set representation (§5.2.3).",
              rule=RULES["meshing"], verdict=verdict, why=why, headline=headline)
    V, faces, u = trials[0]["_fields"]["jittered"]
    panels = [Panel(V, faces[tri], u[(lab, tri)], title=f"{tri}: {lab}") for lab in (PAR, LS)
              for tri in ("biased", "symmetric")]
    Vr, fr, ur = trials[0]["_fields"]["regular"]
    diff = [Panel(Vr, fr["biased"], ur[(PAR, "biased")] - ur[(PAR, "symmetric")], title="regular: parametric, "
                  "biased − symmetric")]
    pics = [picture(os.path.join(outdir, "connectivity.png"), panels, view=(0.0, 90.0), shading=False,
                    size=(1200, 340), columns=4, cmap="magma", label=f"u after heat to t = {t:g} (jittered, seed 0)"),
            picture(os.path.join(outdir, "connectivity_difference.png"), diff, view=(0.0, 90.0), shading=False,
                    size=(400, 360), cmap="RdBu_r", label="difference between the meshings")]
    return result(
        NAME, title="Flat points meshed two ways: does the diffusion see the diagonals?",
        thesis="§5.2.3, figs. 5.3–5.4 (lines 1983–2003)",
        setup=(f"{n}×{n} unit grid, regular and jittered (±{JITTER:g}, uniform, per seed), each square split along one "
               f"diagonal (biased) or alternately (symmetric, 4-8 mesh), tilted by {TILT[0]:g}° and {TILT[1]:g}°; "
               f"a Gaussian "
               f"spot of std {S0:g} at the centre; "
               f"each flow to t = {t:g}; level sets at voxel {VOXEL:g}, band ±5; exact heat: the Gaussian of "
               f"variance {S0:g}² + 2t. Regular grid: one run; jittered: one per seed."),
        claims=[c], columns=["points", "flow, operator", "D: |biased − symmetric| / peak", "E biased",
                             "E symmetric", "anisotropy − 1 (biased)", "anisotropy − 1 (symmetric)"],
        rows=rows, pictures=pics)
