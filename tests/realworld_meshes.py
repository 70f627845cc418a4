"""Meshes as scanners and CAD exports deliver them, built in memory for the tests.

Every builder returns ``(V, F)``: V (#V by 3) float64, F (#F by 3) int64, counter-clockwise seen from
outside where the mesh has an outside. They are small (a few hundred to a few thousand vertices) so
that a test can convert, smooth and render each of them in seconds.

CORPUS : dict name -> (builder, what it is)
    The meshes of the real-world corpus, in a fixed order.
field(V) -> (#V,)
    A smooth field with a little seeded noise, the same rule for every mesh.

The defects, one or more per mesh: closed parts pushed into each other (a union whose inside the sign
must get right), open shells with a non-manifold edge, duplicated pole and seam vertices, needle
faces, interior faces, a thin plate, a single part passing through itself, several components with
debris, a crack, obtuse (non-Delaunay) triangles.
"""

from __future__ import annotations

import numpy as np
import trimesh

from meshlevel.geometry.shapes import icosphere


def concat(*parts: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The parts in one vertex and face list, nothing merged (as a scanner's export concatenates them)."""
    Vs, Fs, n = [], [], 0
    for V, F in parts:
        Vs.append(np.asarray(V, float))
        Fs.append(np.asarray(F, np.int64) + n)
        n += len(V)
    return np.vstack(Vs), np.vstack(Fs)


def moved(V: np.ndarray, F: np.ndarray, shift=(0.0, 0.0, 0.0), scale=1.0) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(V, float) * scale + np.asarray(shift, float), np.asarray(F, np.int64)


def tm(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64)


def two_spheres() -> tuple[np.ndarray, np.ndarray]:
    """Two unit spheres whose centres are 1 apart, concatenated: closed, manifold, oriented, overlapping."""
    V, F = icosphere(3)
    return concat(moved(V, F, (-0.5, 0, 0)), moved(V, F, (0.5, 0, 0)))


def scanned_parts() -> tuple[np.ndarray, np.ndarray]:
    """Fifteen closed parts pushed into each other: a body, a head, limbs, buttons (a scanned figure)."""
    parts = [tm(trimesh.creation.capsule(height=2.0, radius=0.6, count=[8, 8]))]
    Vs, Fs = icosphere(1)
    parts.append(moved(Vs, Fs, (0, 0, 1.9), 0.55))                       # head into the body
    for k, a in enumerate(np.linspace(0, 2 * np.pi, 6, endpoint=False)):  # six limbs into the body
        limb = trimesh.creation.cylinder(radius=0.15, height=1.6, sections=8)
        direction = np.array([np.cos(a), np.sin(a), 0.3 * (-1) ** k])
        limb.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], direction))
        limb.apply_translation(0.9 * direction / np.linalg.norm(direction))
        parts.append(tm(limb))
    for k in range(7):                                                   # buttons half inside
        z = -0.9 + 0.3 * k
        parts.append(moved(Vs, Fs, (0.0, 0.6, z), 0.12))
    return concat(*parts)


def nonmanifold_shell() -> tuple[np.ndarray, np.ndarray]:
    """An open fuselage (a tube without caps) with a one-sided fin whose root edge is a fuselage edge:
    that edge is shared by three triangles."""
    n, m = 24, 12
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    x = np.linspace(-3, 3, m)
    A, X = np.meshgrid(a, x)
    V = np.c_[X.ravel(), np.cos(A).ravel(), np.sin(A).ravel()]
    i, j = np.meshgrid(np.arange(m - 1), np.arange(n), indexing="ij")
    v0 = i * n + j
    v1 = i * n + (j + 1) % n
    v2 = (i + 1) * n + j
    v3 = (i + 1) * n + (j + 1) % n
    F = np.r_[np.c_[v0.ravel(), v2.ravel(), v1.ravel()], np.c_[v1.ravel(), v2.ravel(), v3.ravel()]]
    # the fin stands on the top line (angle π/2, index n/4) between two rings
    top = n // 4
    r0, r1 = 5, 6
    root = [r0 * n + top, r1 * n + top]
    p0, p1 = V[root[0]], V[root[1]]
    tip = len(V)
    V = np.vstack([V, p0 + [0.3, 0, 1.5], p1 + [0.6, 0, 1.5]])
    F = np.vstack([F, [root[0], root[1], tip], [root[1], tip + 1, tip]])
    return V, F


def globe_duplicate_poles(n_lat: int = 18, n_lon: int = 36) -> tuple[np.ndarray, np.ndarray]:
    """A latitude–longitude sphere as map projections export it: each pole is n_lon coincident
    vertices and the 0°/360° seam is a column of duplicates (closed once they are merged)."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)
    lon = np.linspace(0, 2 * np.pi, n_lon + 1)
    LA, LO = np.meshgrid(lat, lon, indexing="ij")
    V = np.c_[(np.cos(LA) * np.cos(LO)).ravel(), (np.cos(LA) * np.sin(LO)).ravel(), np.sin(LA).ravel()]
    w = n_lon + 1
    i, j = np.meshgrid(np.arange(n_lat), np.arange(n_lon), indexing="ij")
    v0, v1, v2, v3 = i * w + j, i * w + j + 1, (i + 1) * w + j, (i + 1) * w + j + 1
    F = np.r_[np.c_[v0.ravel(), v1.ravel(), v3.ravel()], np.c_[v0.ravel(), v3.ravel(), v2.ravel()]]
    # the triangles of the pole rows with two coincident corners are degenerate; exports keep them
    return V, F


def needles() -> tuple[np.ndarray, np.ndarray]:
    """A long cylinder of few rings: every side triangle is a needle (aspect ratio about 100), the caps fans."""
    return tm(trimesh.creation.cylinder(radius=0.5, height=10.0, sections=96))


def welded(V: np.ndarray, F: np.ndarray, decimals: int = 9) -> tuple[np.ndarray, np.ndarray]:
    """Vertices at the same coordinates (to ``decimals``) made one, faces renumbered."""
    _, first, inverse = np.unique(np.round(V, decimals), axis=0, return_index=True, return_inverse=True)
    return V[first], inverse.reshape(-1)[F]


def interior_faces() -> tuple[np.ndarray, np.ndarray]:
    """A closed 2 by 1 by 1 box with an internal wall x = 0 dividing it in two, welded to the box:
    the edges along the wall's border are shared by three triangles, its inner edges by two."""
    V, F = tm(trimesh.creation.box(extents=[2, 1, 1]).subdivide().subdivide())
    s = np.linspace(-0.5, 0.5, 5)
    Y, Z = np.meshgrid(s, s, indexing="ij")
    W = np.c_[np.zeros(Y.size), Y.ravel(), Z.ravel()]
    g = np.arange(25).reshape(5, 5)
    a, b, c, d = g[:-1, :-1].ravel(), g[1:, :-1].ravel(), g[:-1, 1:].ravel(), g[1:, 1:].ravel()
    wall = np.r_[np.c_[a, b, d], np.c_[a, d, c]]
    return welded(*concat((V, F), (W, wall)))


def thin_plate() -> tuple[np.ndarray, np.ndarray]:
    """A 10 by 10 by 0.3 plate: thinner than a voxel of the default grid."""
    plate = trimesh.creation.box(extents=[10, 10, 0.3]).subdivide().subdivide().subdivide()
    return tm(plate)


def self_intersecting() -> tuple[np.ndarray, np.ndarray]:
    """A spindle torus (tube radius larger than the centre circle's): one closed, manifold, oriented
    part whose tube passes through itself around the axis."""
    n_major, n_minor, R, r = 32, 16, 0.6, 1.0
    u = np.linspace(0, 2 * np.pi, n_major, endpoint=False)
    v = np.linspace(0, 2 * np.pi, n_minor, endpoint=False)
    U, W = np.meshgrid(u, v, indexing="ij")
    V = np.c_[((R + r * np.cos(W)) * np.cos(U)).ravel(), ((R + r * np.cos(W)) * np.sin(U)).ravel(),
              (r * np.sin(W)).ravel()]
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    v0 = i * n_minor + j
    v1 = ((i + 1) % n_major) * n_minor + j
    v2 = i * n_minor + (j + 1) % n_minor
    v3 = ((i + 1) % n_major) * n_minor + (j + 1) % n_minor
    F = np.r_[np.c_[v0.ravel(), v1.ravel(), v3.ravel()], np.c_[v0.ravel(), v3.ravel(), v2.ravel()]]
    return V, F


def multi_component() -> tuple[np.ndarray, np.ndarray]:
    """A scan of three separate objects and a floating open fragment (debris)."""
    V, F = icosphere(2)
    frag_V = np.array([[3.0, 3.0, 0.0], [3.2, 3.0, 0.05], [3.0, 3.2, 0.02], [3.2, 3.2, 0.1]])
    frag_F = np.array([[0, 1, 3], [0, 3, 2]])
    return concat(moved(V, F, (0, 0, 0)), moved(V, F, (2.5, 0, 0), 0.7),
                  tm(trimesh.creation.box(extents=[0.8, 0.8, 0.8]).subdivide().subdivide()
                     .apply_translation([0, 2.5, 0])),
                  (frag_V, frag_F))


def cracked_sphere() -> tuple[np.ndarray, np.ndarray]:
    """A sphere cut along a meridian whose two sides do not share vertices (a crack), plus a hole."""
    V, F = icosphere(3)
    centroid = V[F].mean(axis=1)
    hole = (centroid[:, 2] > 0.93)
    F = F[~hole]
    # split the vertices on the meridian y = 0, x > 0: faces on the y < 0 side use copies
    on = np.flatnonzero((np.abs(V[:, 1]) < 1e-9) & (V[:, 0] > 0))
    copy = np.arange(len(V))
    copy[on] = len(V) + np.arange(len(on))
    side = V[F].mean(axis=1)[:, 1] < 0
    F2 = F.copy()
    F2[side] = copy[F[side]]
    return np.vstack([V, V[on]]), F2


def non_delaunay(seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """A sphere squashed 4:1 and jittered: many obtuse triangles (negative cotangent weights)."""
    rng = np.random.default_rng(seed)
    V, F = icosphere(3)
    V = V * [2.0, 1.0, 0.5]
    V = V + rng.normal(0, 0.02, V.shape)
    return V, F


CORPUS = {
    "two-spheres": (two_spheres, "two closed spheres overlapping"),
    "scanned-parts": (scanned_parts, "15 interpenetrating closed parts"),
    "nonmanifold-shell": (nonmanifold_shell, "open shell with a non-manifold edge"),
    "globe-poles": (globe_duplicate_poles, "duplicated pole and seam vertices"),
    "needles": (needles, "needle faces"),
    "interior-faces": (interior_faces, "closed box with an interior wall"),
    "thin-plate": (thin_plate, "10 x 10 x 0.3 plate"),
    "self-intersecting": (self_intersecting, "one part passing through itself"),
    "multi-component": (multi_component, "three objects and debris"),
    "cracked-sphere": (cracked_sphere, "a crack and a hole"),
    "non-delaunay": (non_delaunay, "obtuse triangles"),
}


def field(V: np.ndarray, seed: int = 0) -> np.ndarray:
    """A smooth field over the mesh's box plus 5 % seeded noise: (#V,) float64."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    P = (V - lo) / np.where(hi > lo, hi - lo, 1.0)
    rng = np.random.default_rng(seed)
    return np.sin(3 * P[:, 0]) + P[:, 1] * P[:, 2] + 0.05 * rng.standard_normal(len(V))
