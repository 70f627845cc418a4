"""Mesh connectivity (thesis figs. 5.3–5.4): the same flat grid cut by one diagonal or symmetrically.

A spot (a narrow Gaussian, peak 255, at the grid's centre) diffuses for a time t; the result's spread
is its covariance matrix C = Σ u_i (x_i − x̄)(x_i − x̄)ᵀ / Σ u_i over the vertices (unit spacing: every
vertex the same area). Anisotropy = λ_max(C) / λ_min(C): 1 for isotropic diffusion. Its principal
axis tells a spread along the biased mesh's diagonal.
"""

from __future__ import annotations

import os

import numpy as np
from common import BandRun, picture, result, smooth_mesh

from meshlevel.flows import Flow
from meshlevel.options import GridSpec
from meshlevel.render import Panel
from meshlevel.shapes import grid

NAME = "connectivity"


def spread(V: np.ndarray, u: np.ndarray) -> tuple[float, float]:
    """(λ_max / λ_min of the weighted covariance of the positions, angle of the major axis in degrees)."""
    w = np.clip(u, 0, None)
    X = V[:, :2]
    m = (w[:, None] * X).sum(0) / w.sum()
    D = X - m
    C = (w[:, None, None] * D[:, :, None] * D[:, None, :]).sum(0) / w.sum()
    lam, vec = np.linalg.eigh(C)
    ang = float(np.degrees(np.arctan2(vec[1, 1], vec[0, 1])) % 180.0)
    return float(lam[1] / lam[0]), ang


def run(quick: bool, outdir: str) -> dict:
    n = 41 if quick else 81
    t = 8.0 if quick else 20.0
    cases = [("heat, cotan", Flow("heat"), "cotan"), ("heat, parametric", Flow("heat"), "parametric"),
             ("Beltrami β = 0.01, cotan", Flow("beltrami", beta=0.01), "cotan"),
             ("TV ε = 1, cotan", Flow("tv", epsilon=1.0), "cotan"),
             ("heat, level set", Flow("heat"), "level set")]
    rows, fields = [], {}
    c = (n - 1) / 2
    for tri in ("biased", "symmetric"):
        V, F = grid(n, n, 1.0, tri)
        r2 = (V[:, 0] - c) ** 2 + (V[:, 1] - c) ** 2
        spot = 255.0 * np.exp(-r2 / 2.0)
        for label, flow, op in cases:
            if op == "level set":  # the implicit route: the grid's level set at voxel 1, read back
                band = BandRun(V, F, spot, GridSpec(voxel_size=1.0))
                u = band.at_vertices(band.step(band.B0, flow, t))
            else:
                u = smooth_mesh(V, F, spot, flow, t, operator=op)
            ratio, ang = spread(V, u)
            rows.append([tri, label, ratio - 1.0, ang])
            fields[(tri, label)] = (V, F, u)
    by = {(r[0], r[1]): 1.0 + r[2] for r in rows}
    panels = [Panel(*fields[(tri, lab)], title=f"{tri}: {lab}") for lab in ("heat, parametric", "heat, level set")
              for tri in ("biased", "symmetric")]
    pics = [picture(os.path.join(outdir, "connectivity.png"), panels, view=(0.0, 90.0), shading=False,
                    size=(1200, 340), columns=4, cmap="magma", label="u after heat")]
    labels = [x[0] for x in cases]
    diffs = {lab: abs(by[("biased", lab)] - by[("symmetric", lab)]) for lab in labels}
    gap = {lab: float(np.abs(fields[("biased", lab)][2] - fields[("symmetric", lab)][2]).max()
                      / fields[("symmetric", lab)][2].max()) for lab in labels}
    sensitive = [lab for lab in labels if diffs[lab] > 0.01 or gap[lab] > 0.01]
    blind = [lab for lab in labels if lab not in sensitive]
    explicit = [lab for lab in sensitive if lab != "heat, level set"]
    implicit_blind = "heat, level set" in blind
    verdict = "holds" if explicit and implicit_blind else ("partly holds" if explicit or implicit_blind
                                                           else "does not hold")
    why = (f"Rule: a scheme 'sees the mesh' when its anisotropy (λ ratio) differs by more than 0.01 between the "
           f"two meshings, or its results differ by more than 1 % of the peak anywhere. The claim holds if "
           f"some explicit operator sees the mesh and the level set (built from either meshing) does not; partly "
           f"if one of the two. Sensitive: {', '.join(sensitive) or 'none'}; "
           f"blind: {', '.join(blind) or 'none'}. "
           + "; ".join(f"{lab}: largest difference {gap[lab]:.2%} of the peak" for lab in labels)
           + ". For heat with the cotangent operator the two meshings give the same 5-point operator (the "
           "hypotenuse of a right isosceles triangle has cotangent weight 0).")
    return result(
        NAME, title="A flat grid meshed two ways: does the diffusion see the diagonal?",
        thesis="§5.2.3, figs. 5.3–5.4 (lines 2000–2003)",
        setup=(f"{n}×{n} unit grid, each square split along one diagonal (biased) or alternately (symmetric, "
               f"4-8 mesh); a Gaussian spot of std 1 at the centre; each flow to t = {t:g}."),
        claim="Different meshes of the same surface give different diffusion results on the mesh (fig. 5.4); "
              "the level set does not depend on the meshing (§5.3: the implicit route is more robust).",
        columns=["mesh", "flow, operator", "anisotropy λmax/λmin − 1", "major axis (deg)"], rows=rows,
        verdict=verdict, why=why, pictures=pics, numbers={"anisotropy_difference": diffs, "largest_difference": gap},
        tables=[{"title": "largest |u_biased − u_symmetric| / peak", "columns": ["flow, operator", "difference"],
                 "rows": [[lab, gap[lab]] for lab in labels]}])
