"""Which surface operator is accurate on which mesh: the table behind ``--backend auto``.

    .venv/bin/python benchmarks/bench_operators.py            # prints the table (markdown)
    .venv/bin/python benchmarks/run_all.py --only bench_operators

Every mesh is a unit sphere meshed badly in one of the ways real meshes are
bad, built here in code. The field f = z + (x² − y²) + 3xyz (spherical
harmonics of degree 1, 2, 3) under heat to t = 0.05 has the exact solution
e^{−2t} z + e^{−6t} (x² − y²) + 3 e^{−12t} xyz; the error is the plain
relative L2 norm over the vertices, ‖u − u*‖ / ‖u*‖ (every vertex counts
once, not area-weighted).

Routes: explicit cotan (Chebyshev, exact in time), explicit intrinsic
Delaunay (robust-laplacian; the project's integrator, semi-implicit BDF2
with 64 steps), implicit (mesh → level set → closest-point heat →
vertices, the defaults of ``meshlevel smooth --backend implicit``), and
auto (the route backend_choice.choose_route picks, with its error). A row
passes when auto is within 1.25× of the best route.

See also: meshlevel.backend_choice, meshlevel.geometry.quality.operator_diagnostics.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from meshlevel.options import GridSpec, TimeSpec

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

T = 0.05
TARGET = 1.25
ROUTES = ("cotan", "intrinsic-delaunay", "implicit")


# -- the exact solution ---------------------------------------------------------------------------------------

def sphere_field(V: np.ndarray) -> np.ndarray:
    """f = z + (x² − y²) + 3xyz at the (#V, 3) points V: degrees 1, 2 and 3."""
    x, y, z = V.T
    return z + (x * x - y * y) + 3 * x * y * z


def sphere_exact(V: np.ndarray, t: float) -> np.ndarray:
    """Heat of sphere_field at time t on the unit sphere (eigenvalues −ℓ(ℓ + 1))."""
    x, y, z = V.T
    return np.exp(-2 * t) * z + np.exp(-6 * t) * (x * x - y * y) + 3 * np.exp(-12 * t) * x * y * z


def relative_error(u: np.ndarray, V: np.ndarray, t: float = T) -> float:
    """Plain relative L2 error over the vertices against sphere_exact."""
    ex = sphere_exact(V, t)
    return float(np.linalg.norm(u - ex) / np.linalg.norm(ex))


# -- the meshes -----------------------------------------------------------------------------------------------

def on_sphere(X: np.ndarray) -> np.ndarray:
    """The (#P, 3) points X pushed radially onto the unit sphere."""
    return X / np.linalg.norm(X, axis=1, keepdims=True)


def latlong(n_lat: int = 40, n_lon: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Latitude–longitude sphere: n_lat bands of n_lon quads, each split along one diagonal; fans at the poles.

    Needles everywhere (aspect ratio up to 50 near the poles) but every quad is an
    isosceles trapezoid, so no edge is non-Delaunay.
    """
    th = np.pi * np.arange(1, n_lat) / n_lat
    ph = 2 * np.pi * np.arange(n_lon) / n_lon
    Th, Ph = np.meshgrid(th, ph, indexing="ij")
    V = np.c_[(np.sin(Th) * np.cos(Ph)).ravel(), (np.sin(Th) * np.sin(Ph)).ravel(), np.cos(Th).ravel()]
    V = np.vstack([V, [[0.0, 0.0, 1.0]], [[0.0, 0.0, -1.0]]])
    north, south = len(V) - 2, len(V) - 1
    i, j = np.meshgrid(np.arange(n_lat - 2), np.arange(n_lon), indexing="ij")
    a = (i * n_lon + j).ravel()
    b = (i * n_lon + (j + 1) % n_lon).ravel()
    c, d = a + n_lon, b + n_lon
    jj = np.arange(n_lon)
    last = (n_lat - 2) * n_lon
    F = np.vstack([np.c_[np.full(n_lon, north), jj, (jj + 1) % n_lon], np.c_[a, c, b], np.c_[b, c, d],
                   np.c_[np.full(n_lon, south), last + (jj + 1) % n_lon, last + jj]])
    return V, F.astype(np.int64)


def split_near_edge(k: int = 4, eta: float = 0.04, hanging: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """icosphere(k) with half its faces split at a point near an edge.

    In every parent triangle of the last refinement, the corner child (a, ab, ca)
    and the centre child (ab, bc, ca) share the edge (ab, ca): half the faces, in
    disjoint pairs. ``hanging=False``: each face of a pair is split 1 → 3 at a
    point a fraction ``eta`` of the way from the shared edge's midpoint to its
    opposite corner (on the sphere): caps of up to 173° on both sides of the
    edge, conforming. ``hanging=True``: only the corner child is split, 1 → 2,
    at the edge's midpoint (on the sphere), and the centre child is left whole:
    a T-junction with a hanging vertex on every shared edge, a crack.
    """
    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(k)
    m = len(F) // 4
    corner, centre, rest = F[:m], F[3 * m:], F[m:3 * m]
    A, P, Q = corner[:, 0], corner[:, 1], corner[:, 2]
    C = centre[:, 1]
    mid = 0.5 * (V[P] + V[Q])
    n = len(V)
    ip = n + np.arange(m)
    if hanging:
        new = np.vstack([np.c_[A, P, ip], np.c_[Q, A, ip], centre])
        V2 = np.vstack([V, on_sphere(mid)])
    else:
        iq = n + m + np.arange(m)
        new = np.vstack([np.c_[A, P, ip], np.c_[P, Q, ip], np.c_[Q, A, ip],
                         np.c_[P, C, iq], np.c_[C, Q, iq], np.c_[Q, P, iq]])
        V2 = np.vstack([V, on_sphere((1 - eta) * mid + eta * V[A]), on_sphere((1 - eta) * mid + eta * V[C])])
    return V2, np.vstack([rest, new]).astype(np.int64)


def pulled(k: int = 5, frac: float = 0.03, lo: float = 0.6, hi: float = 1.15, seed: int = 0):
    """icosphere(k) with a fraction ``frac`` of its vertices (no two adjacent) pulled toward a random
    neighbour by a factor in [lo, hi] of the edge, then put back on the sphere: slivers, and
    folded-over (inverted) faces where the factor passes 1."""
    from meshlevel.geometry.edges import edges_unique
    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(k)
    rng = np.random.default_rng(seed)
    E, _ = edges_unique(F)
    n = len(V)
    cand = rng.permutation(n)[: int(frac * n)]
    chosen = np.zeros(n, dtype=bool)
    chosen[cand] = True
    rank = np.full(n, n)
    rank[cand] = np.arange(len(cand))
    both = chosen[E[:, 0]] & chosen[E[:, 1]]
    chosen[np.where(rank[E[both, 0]] > rank[E[both, 1]], E[both, 0], E[both, 1])] = False
    half = np.r_[E, E[:, ::-1]]
    half = half[chosen[half[:, 0]]]
    half = half[rng.permutation(len(half))]
    _, first = np.unique(half[:, 0], return_index=True)
    v, w = half[first, 0], half[first, 1]
    W = V.copy()
    W[v] = V[v] + rng.uniform(lo, hi, len(v))[:, None] * (V[w] - V[v])
    return on_sphere(W), F


def noisy(k: int = 5, sigma: float = 0.3, seed: int = 1):
    """icosphere(k) with every vertex moved tangentially by Gaussian noise of ``sigma`` mean edge lengths
    (a noisy scan with its vertices still on the surface): obtuse and non-Delaunay edges all over."""
    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(k)
    rng = np.random.default_rng(seed)
    h = float(np.linalg.norm(V[F[:, 0]] - V[F[:, 1]], axis=1).mean())
    D = rng.normal(scale=sigma * h, size=V.shape)
    D -= np.einsum("ij,ij->i", D, V)[:, None] * V
    return on_sphere(V + D), F


def marching_cubes(h: float = 0.04):
    """The unit sphere's distance sampled on a grid of spacing h, its zero level by marching cubes,
    vertices put back on the sphere: the slivers and caps of a converted volume."""
    from skimage.measure import marching_cubes as mc

    x = np.arange(-1.2, 1.2 + h / 2, h)
    X, Y, Z = np.meshgrid(x, x, x, indexing="ij")
    V, F, _, _ = mc(np.sqrt(X**2 + Y**2 + Z**2) - 1.0, 0.0, spacing=(h, h, h))
    V = V + x[0]
    return on_sphere(V), F.astype(np.int64)


def decimated(k: int = 6, faces: int = 20000):
    """icosphere(k) decimated by libigl's edge collapse to ``faces`` faces, vertices put back on the sphere."""
    import igl

    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(k)
    U, G, _, _ = igl.decimate(V, F, faces)
    return on_sphere(np.asarray(U, dtype=np.float64)), np.asarray(G, dtype=np.int64)


def meshes() -> dict:
    """name -> (description, builder) of the table's rows."""
    from meshlevel.geometry.shapes import icosphere

    return {
        "icosphere(5)": ("healthy", lambda: icosphere(5)),
        "lat-long 40x400": ("needles, no non-Delaunay edge", latlong),
        "icosphere(4) caps": ("half the faces split near an edge, conforming", split_near_edge),
        "icosphere(4) T-junctions": ("the same split with hanging vertices", lambda: split_near_edge(hanging=True)),
        "icosphere(5) pulled 3%": ("slivers and folded-over faces", pulled),
        "icosphere(5) pulled 10%": ("more slivers and folded-over faces", lambda: pulled(frac=0.1)),
        "icosphere(5) noisy 0.2": ("tangential noise 0.2 edge", lambda: noisy(sigma=0.2)),
        "icosphere(5) noisy 0.3": ("tangential noise 0.3 edge", noisy),
        "marching cubes h=0.04": ("converted volume", marching_cubes),
        "decimated icosphere(6)": ("libigl edge collapse to 20k faces", decimated),
    }


# -- the routes -----------------------------------------------------------------------------------------------

def run_route(route: str, V: np.ndarray, F: np.ndarray) -> float:
    """Relative L2 error of heat to T by one route (raises what the route raises)."""
    from meshlevel.flows import Flow
    from meshlevel.geometry.surface import Surface
    from meshlevel.smooth import smooth_surface

    s = Surface(V, F, {"f": sphere_field(V)})
    if route == "implicit":
        out = smooth_implicit(s)
    elif route == "intrinsic-delaunay":
        out, _ = smooth_surface(s, ["f"], Flow("heat"), TimeSpec(time=T, integrator="semi-implicit"), operator=route)
    else:
        out, _ = smooth_surface(s, ["f"], Flow("heat"), TimeSpec(time=T), operator=route, allow_nonmanifold=True)
    return relative_error(out.fields["f"], V)


def smooth_implicit(surface):
    """The implicit route with the CLI's defaults: the one call to change when its signature does."""
    from meshlevel.chain import smooth_surface_implicit
    from meshlevel.flows import Flow

    out, _ = smooth_surface_implicit(surface, ["f"], Flow("heat"), TimeSpec(time=T), GridSpec())
    return out


def table() -> list[dict]:
    """One record per mesh: diagnostics, each route's error (None when it failed), auto's choice."""
    from meshlevel.backend_choice import choose_route, mesh_quality
    from meshlevel.errors import MeshlevelError

    rows = []
    for name, (what, build) in meshes().items():
        V, F = build()
        q = mesh_quality(V, F)
        backend, operator, why = choose_route(q)
        auto = "implicit" if backend == "implicit" else operator
        errors, failures, seconds = {}, {}, {}
        for route in ROUTES:
            t0 = time.perf_counter()
            try:
                errors[route] = run_route(route, V, F)
            except MeshlevelError as e:  # a route that refuses the mesh is a table entry, not the end of it
                errors[route], failures[route] = None, f"{type(e).__name__}: {e}"
            seconds[route] = time.perf_counter() - t0
        ok = [e for e in errors.values() if e is not None]
        best = min(ok) if ok else None
        ea = errors.get(auto)
        rows.append({"mesh": name, "what": what, "n_vertices": len(V), "n_faces": len(F),
                     "diagnostics": {k: q[k] for k in ("needle_faces", "max_angle_deg", "nondelaunay_fraction",
                                                       "inverted_faces", "t_junctions", "crack_edges")},
                     "errors": errors, "failures": failures, "seconds": seconds, "auto": auto, "auto_reason": why,
                     "auto_error": ea, "best": best,
                     "pass": None if best is None else (ea is not None and ea <= TARGET * best)})
    return rows


def format_table(rows: list[dict]) -> str:
    def pct(e):
        return "fails" if e is None else f"{100 * e:.3f} %"

    head = ("| mesh | non-Delaunay | inverted | T-junctions | cotan | intrinsic Delaunay | implicit | auto picks "
            "| auto / best |\n|---|---|---|---|---|---|---|---|---|")
    body = []
    for r in rows:
        d = r["diagnostics"]
        ratio = "—" if r["auto_error"] is None or not r["best"] else f"{r['auto_error'] / r['best']:.2f}"
        body.append(f"| {r['mesh']} | {100 * d['nondelaunay_fraction']:.1f} % | {d['inverted_faces']} | "
                    f"{d['t_junctions']} | {pct(r['errors']['cotan'])} | {pct(r['errors']['intrinsic-delaunay'])} | "
                    f"{pct(r['errors']['implicit'])} | {r['auto']} | {ratio} |")
    notes = [f"- {r['mesh']}: {route} failed: {msg}" for r in rows for route, msg in r["failures"].items()]
    return "\n".join([head, *body, *notes])


def run(repeats: int = 1) -> list[dict]:
    """run_all's entry: one record per mesh (accuracy, not timing: ``repeats`` is not used)."""
    import _common as C

    out = []
    for r in table():
        out.append(C.result(f"operators {r['mesh']}",
                            what=f"heat t={T} on a unit sphere, {r['what']}; auto -> {r['auto']}",
                            ours=None, target=f"auto error <= {TARGET}x best route", passed=r["pass"],
                            notes=", ".join(f"{k} {'fails' if v is None else f'{100 * v:.3f}%'}"
                                            for k, v in r["errors"].items()),
                            operators=r))
    return out


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    print(format_table(table()))
