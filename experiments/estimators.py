"""Laplace–Beltrami estimators (thesis §3.1) against the sphere's exact Laplacian, on irregular meshes.

f = z + (x² − y²) + 3xyz on the unit sphere (spherical harmonics of degree 1, 2 and 3) has
Δ_S f = −2z − 6(x² − y²) − 36xyz. The meshes: icospheres of increasing refinement whose vertices are
moved tangentially by a random displacement, uniform in a disc of radius 0.3 × the mesh's mean edge
(seeded), and put back on the sphere: irregular at every level in the same proportion, as scanned
meshes are, where the icosphere's own subdivision is regular. Estimators, at every vertex:

* cotangent, mixed Voronoi mass: −(M⁻¹ L f)_i, L the cotangent stiffness (meshlevel.explicit.cotmatrix);
* cotangent, barycentric mass (area/3 per triangle);
* the intrinsic Delaunay Laplacian (meshlevel.explicit.intrinsic_delaunay) with its lumped mass;
* the parametric quadratic fit (meshlevel.explicit.parametric).

Error: the relative RMS over the vertices, ‖Δ̂f − Δf‖ / ‖Δf‖, and the relative L² error weighted by the
vertex areas; order: log₂ of the ratio of successive errors (each subdivision halves the edge). Two
numbers of the old version of this experiment are identities, not measurements, and are stated, not
measured: the thesis's area average (its eqs. 3.3–3.4, the cotangent sum over the whole one-ring area)
is exactly 2/3 of the cotangent operator with barycentric mass at every vertex, so its error tends to
1/3 wherever that one converges.

Rule (order), stated before the run: holds if, on the irregular sequence, the cotangent estimator (Voronoi
mass) converges — its order at the finest pair of levels is above 0.5 with its interval (mean ± std over
the jitter seeds) — and it is the most accurate of the four at the finest level by the interval rule;
partly holds if one of the two; does not hold if neither.
"""

from __future__ import annotations

import os

import numpy as np
from common import claim, compare, picture, pm, result, stat

from meshlevel.explicit.cotmatrix import cotmatrix
from meshlevel.explicit.intrinsic_delaunay import intrinsic_delaunay_laplacian
from meshlevel.explicit.massmatrix import massmatrix
from meshlevel.explicit.parametric import parametric_laplacian
from meshlevel.geometry.shapes import icosphere
from meshlevel.render import Panel

NAME = "estimators"
SEEDED = True  # the jitter
COST = 1.0
JITTER = 0.3
RULES = {"order": (
    "holds if, on the irregular sequence, the cotangent estimator (Voronoi mass) converges — its order at the "
    "finest pair of levels is above 0.5 with its interval (mean ± std over the jitter seeds) — and it is the most "
    "accurate of the four at the finest level by the interval rule; partly holds if one of the two; does not hold "
    "if neither.")}
ESTIMATORS = ("cotan (Voronoi)", "cotan (barycentric)", "intrinsic Delaunay", "parametric fit")


def levels(quick: bool) -> tuple[int, ...]:
    return (1, 2, 3, 4) if quick else (2, 3, 4, 5, 6)


def field(V: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, y, z = V.T
    return z + (x * x - y * y) + 3 * x * y * z, -2 * z - 6 * (x * x - y * y) - 36 * x * y * z


def jittered_icosphere(k: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """icosphere(k) with each vertex moved tangentially, uniformly in a disc of radius JITTER × mean edge."""
    V, F = icosphere(k)
    e = V[F[:, [1, 2, 0]]] - V[F]
    h = float(np.linalg.norm(e, axis=2).mean())
    rng = np.random.default_rng(seed)
    a = np.cross(V, rng.normal(size=V.shape))  # a random tangent direction
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    r = JITTER * h * np.sqrt(rng.random(len(V)))
    W = V + r[:, None] * a
    return W / np.linalg.norm(W, axis=1, keepdims=True), F


def estimates(V: np.ndarray, F: np.ndarray, f: np.ndarray) -> tuple[dict, np.ndarray]:
    L = cotmatrix(V, F)
    Lf = -(L @ f)  # cotmatrix is the stiffness (positive semidefinite): Δ ≈ −M⁻¹ L
    Li, mi = intrinsic_delaunay_laplacian(V, F)
    m_vor = massmatrix(V, F, "voronoi")
    return {"cotan (Voronoi)": Lf / m_vor, "cotan (barycentric)": Lf / massmatrix(V, F, "barycentric"),
            "intrinsic Delaunay": -(Li @ f) / mi, "parametric fit": parametric_laplacian(V, F) @ f}, m_vor


def trial(quick: bool, seed: int | None) -> dict:
    out: dict = {"levels": [], "errors": {n: [] for n in ESTIMATORS}, "l2": {n: [] for n in ESTIMATORS},
                 "n_vertices": [], "obtuse_share": []}
    for k in levels(quick):
        V, F = jittered_icosphere(k, 1000 * k + seed)
        f, lap = field(V)
        est, m = estimates(V, F, f)
        out["levels"].append(k)
        out["n_vertices"].append(len(V))
        e = V[F[:, [1, 2, 0]]] - V[F]
        cosines = -np.einsum("fij,fij->fi", e, np.roll(e, 1, axis=1))
        out["obtuse_share"].append(float(np.mean((cosines < 0).any(axis=1))))
        for n, v in est.items():
            out["errors"][n].append(float(np.linalg.norm(v - lap) / np.linalg.norm(lap)))
            out["l2"][n].append(float(np.sqrt(np.sum(m * (v - lap) ** 2) / np.sum(m * lap**2))))
        if k == levels(quick)[-1] and seed == 0:
            out["_fields"] = (V, F, lap, est)
    return out


def summarize(quick: bool, trials: list[dict], outdir: str) -> dict:
    lv = trials[0]["levels"]
    rows = []
    err = {n: [stat([t["errors"][n][i] for t in trials]) for i in range(len(lv))] for n in ESTIMATORS}
    l2 = {n: [stat([t["l2"][n][i] for t in trials]) for i in range(len(lv))] for n in ESTIMATORS}
    order = {n: [None] + [stat([np.log2(t["errors"][n][i - 1] / t["errors"][n][i]) for t in trials])
                          for i in range(1, len(lv))] for n in ESTIMATORS}
    for i, k in enumerate(lv):
        row = [k, trials[0]["n_vertices"][i], stat([t["obtuse_share"][i] for t in trials])]
        for n in ESTIMATORS:
            row += [err[n][i], order[n][i] if i else float("nan")]
        rows.append(row)
    cols = ["subdivisions", "#V", "obtuse triangles"]
    for n in ESTIMATORS:
        cols += [f"{n} error", "order"]
    l2_table = {"title": "relative L² error (vertex areas as weights) at each level",
                "columns": ["subdivisions"] + list(ESTIMATORS),
                "rows": [[k] + [l2[n][i] for n in ESTIMATORS] for i, k in enumerate(lv)]}
    V, F, lap, est = trials[0]["_fields"]
    pics = [picture(os.path.join(outdir, "estimators.png"),
                    [Panel(V, F, lap, title="exact Δf")] + [Panel(V, F, est[n], title=n) for n in ESTIMATORS],
                    size=(1250, 300), vrange=(float(lap.min()), float(lap.max())),
                    label=f"Δ_S f on a jittered icosphere({lv[-1]}), seed 0")]
    cot = "cotan (Voronoi)"
    o_last = order[cot][-1]
    conv = o_last["mean"] - o_last["std"] > 0.5
    fin = {n: err[n][-1] for n in ESTIMATORS}
    beaten = [n for n in ESTIMATORS if n != cot and compare(fin[cot], fin[n], higher_is_better=False) != "better"]
    best = not beaten
    verdict = "holds" if conv and best else ("does not hold" if not (conv or best) else "partly holds")
    most = min(ESTIMATORS, key=lambda n: fin[n]["mean"])
    why = (f"Cotangent (Voronoi) at the finest level ({lv[-1]} subdivisions, {trials[0]['n_vertices'][-1]:,} "
           f"vertices): relative error {pm(fin[cot])}, order {pm(o_last)} at the finest pair "
           f"({'converges' if conv else 'does not converge: its error stalls at the jitter'}); "
           + ("; ".join(f"{n}: error {pm(fin[n])}, order {pm(order[n][-1])}" for n in ESTIMATORS if n != cot))
           + f". Most accurate at the finest level: {most}"
           + ("" if best else f"; the cotangent formula is not better than {', '.join(beaten)} by the interval "
              "rule") + ". On the unjittered icospheres (regular subdivision) the cotangent error converges at "
           "first order; the jitter, in proportion to the edge at every level, is what stops it. The thesis's "
           "area average is 2/3 of the barycentric cotangent operator by its formula (an identity), so its "
           "error tends to 1/3, and it is left out of the table.")
    headline = (f"The cotangent estimator {'converges' if conv else 'does not converge'} on irregular meshes "
                f"(order {pm(o_last)}) and {'is' if best else 'is not'} the most accurate of four.")
    c = claim("order", quote="The cotangent formula is the best known discretization of Δ_S (line 244, citing "
                             "Xu); the thesis uses it with the whole one-ring area as the normalization (eq. 3.3).",
              rule=RULES["order"], verdict=verdict, why=why, headline=headline)
    return result(
        NAME, title="Laplace–Beltrami estimators on irregular spheres",
        thesis="§3.1, eqs. 2.7 (line 497) and 3.3–3.4 (lines 769–782)",
        setup=(f"Unit icospheres with {', '.join(map(str, lv))} subdivisions, each vertex moved tangentially by up "
               f"to {JITTER:g} × the mean edge (uniform in a disc, seeded) and put back on the sphere; f = z + "
               "(x² − y²) + 3xyz, exact Δf = −2z − 6(x² − y²) − 36xyz; relative RMS error over the vertices; "
               "order = log₂ of successive errors."),
        conventions="The thesis's eq. 3.3 has its sign reversed (I(p) − I(p_i)); re-derived as I(p_i) − I(p).",
        claims=[c], columns=cols, rows=rows, tables=[l2_table], pictures=pics,
        numbers={"final_errors": {n: fin[n]["mean"] for n in ESTIMATORS},
                 "final_orders": {n: order[n][-1]["mean"] for n in ESTIMATORS}})
