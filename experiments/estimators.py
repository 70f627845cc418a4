"""Laplace–Beltrami estimators (thesis §3.1) against the sphere's exact Laplacian: error and order.

f = z + (x² − y²) + 3xyz on the unit sphere (spherical harmonics of degree 1, 2, 3) has
Δ_S f = −2z − 6(x² − y²) − 36xyz. Estimators, at every vertex of icospheres of increasing refinement:

* cotangent, Voronoi mass: −(M⁻¹ L f)_i, L the cotangent stiffness (meshlevel.explicit.cotmatrix);
* cotangent, barycentric mass (area/3 per triangle);
* the thesis's area average (its eq. 3.3–3.4): (1/A_i) Σ_j (cot θ_ij + cot β_ij)(f_j − f_i), A_i the
  whole one-ring area, i.e. −2 (L f)_i / A_i;
* the parametric quadratic fit (meshlevel.explicit.parametric).

Error: the relative RMS over the vertices, ‖Δ̂f − Δf‖ / ‖Δf‖; order: log₂ of the ratio of successive
errors (each subdivision halves the edge).
"""

from __future__ import annotations

import os

import numpy as np
from common import picture, result

from meshlevel.explicit.cotmatrix import cotmatrix
from meshlevel.explicit.massmatrix import massmatrix
from meshlevel.explicit.parametric import parametric_laplacian
from meshlevel.render import Panel
from meshlevel.shapes import icosphere

NAME = "estimators"


def field(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, y, z = V.T
    return z + (x * x - y * y) + 3 * x * y * z, -2 * z - 6 * (x * x - y * y) - 36 * x * y * z


def estimates(V: np.ndarray, F: np.ndarray, f: np.ndarray) -> dict:
    L = cotmatrix(V, F)
    Lf = -(L @ f)  # cotmatrix is the stiffness (positive semidefinite): Δ ≈ −M⁻¹ L
    m_bary = massmatrix(V, F, "barycentric")
    return {"cotan (Voronoi)": Lf / massmatrix(V, F, "voronoi"),
            "cotan (barycentric)": Lf / m_bary,
            "thesis area average": 2.0 * Lf / (3.0 * m_bary),
            "parametric fit": parametric_laplacian(V, F) @ f}


def run(quick: bool, outdir: str) -> dict:
    levels = (1, 2, 3) if quick else (2, 3, 4, 5, 6)
    errs, rows, last = {}, [], None
    for k in levels:
        V, F = icosphere(k)
        f, lap = field(V)
        est = estimates(V, F, f)
        row = [k, len(V)]
        for name, e in est.items():
            err = float(np.linalg.norm(e - lap) / np.linalg.norm(lap))
            prev = errs.get(name)
            errs[name] = err
            row += [err, float(np.log2(prev / err)) if prev else float("nan")]
        ratio = float(np.median(est["thesis area average"] / est["cotan (barycentric)"]))
        row.append(ratio)
        rows.append(row)
        last = (V, F, lap, est)
    names = list(last[3])
    cols = ["subdivisions", "#V"]
    for n in names:
        cols += [f"{n} error", "order"]
    cols.append("thesis / cotan")
    V, F, lap, est = last
    pics = [picture(os.path.join(outdir, "estimators.png"),
                    [Panel(V, F, lap, title="exact Δf")] + [Panel(V, F, est[n], title=n) for n in names],
                    size=(1200, 300), label="Δ_S f")]
    final = rows[-1]
    e = {n: final[2 + 2 * i] for i, n in enumerate(names)}
    o = {n: final[3 + 2 * i] for i, n in enumerate(names)}
    cot_conv = o["cotan (Voronoi)"] > 0.8
    cot_best = e["cotan (Voronoi)"] <= min(e.values())
    verdict = "holds" if cot_conv and cot_best else ("partly holds" if cot_conv else "does not hold")
    why = (f"Rule: holds if the cotangent estimator converges (order > 0.8 at the finest pair) and is the "
           f"most accurate of the four at the finest mesh; partly if it only converges. Cotangent (Voronoi): "
           f"error {e['cotan (Voronoi)']:.2e}, order {o['cotan (Voronoi)']:.2f} (first order on icospheres, "
           f"whose subdivision is not regular enough for the second); parametric fit: error "
           f"{e['parametric fit']:.2e}, order {o['parametric fit']:.2f} — "
           f"{'more' if e['parametric fit'] < e['cotan (Voronoi)'] else 'less'} accurate. The thesis's formula read "
           f"literally has error {e['thesis area average']:.4f} → 1/3: it is 2/3 of the cotangent operator "
           f"(ratio {final[-1]:.4f} at every level), a constant rescaling of time, not a different estimator.")
    return result(
        NAME, title="Laplace–Beltrami estimators on icospheres",
        thesis="§3.1, eqs. 2.7 (line 497) and 3.3–3.4 (lines 769–782)",
        setup=(f"Unit icospheres with {', '.join(str(k) for k in levels)} subdivisions; f = z + (x² − y²) + "
               "3xyz, exact Δf = −2z − 6(x² − y²) − 36xyz; relative RMS error over the vertices."),
        conventions="The thesis's eq. 3.3 has its sign reversed (I(p) − I(p_i)); re-derived as I(p_i) − I(p).",
        claim="The cotangent formula is the best known discretization of Δ_S (line 244, citing Xu); the "
              "thesis uses it with the whole one-ring area as the normalization (eq. 3.3).",
        columns=cols, rows=rows, verdict=verdict, why=why, pictures=pics,
        numbers={"final_errors": e, "final_orders": o})
