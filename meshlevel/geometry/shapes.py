"""Deterministic test and benchmark surfaces.

Every function returns a pair ``(vertices, faces)``: ``vertices`` is a #V by 3
float64 array, ``faces`` a #F by 3 int64 array of counter-clockwise triangles
(outward normals for closed surfaces, +z normals for the flat grid), the same
convention as :class:`meshlevel.geometry.surface.Surface`.  Wrap them with
``Surface(*icosphere(4))``.

Only numpy is used: these shapes are built in tests and benchmarks many times,
and going through trimesh would add its import to every one of them.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ..errors import UsageError

__all__ = ["icosphere", "torus", "grid", "trefoil_tube"]


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """The regular icosahedron inscribed in the unit sphere, outward faces."""
    t = (1.0 + np.sqrt(5.0)) / 2.0
    v = np.array(
        [
            [-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0],
            [0, -1, t], [0, 1, t], [0, -1, -t], [0, 1, -t],
            [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1],
        ],
        dtype=np.float64,
    )
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    f = np.array(
        [
            [0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
            [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
            [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
            [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1],
        ],
        dtype=np.int64,
    )
    return v, f


def icosphere(subdivisions: int, radius: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A geodesic sphere: the icosahedron refined ``subdivisions`` times.

    Each refinement splits every triangle into four through its edge
    midpoints (shared between the two faces of an edge) and pushes the new
    vertices onto the sphere, so the triangles stay nearly equilateral.

    Parameters
    ----------
    subdivisions : int
        Number of 1-to-4 refinements, >= 0.  The mesh has
        ``10 * 4**subdivisions + 2`` vertices and ``20 * 4**subdivisions``
        faces (5 -> 10242 vertices, 7 -> 163842).
    radius : float
        Sphere radius; every vertex lies on it to rounding.

    Returns
    -------
    vertices : (#V, 3) float64
    faces : (#F, 3) int64
        Counter-clockwise seen from outside.  The first 12 vertices are the
        icosahedron's; each level appends its midpoints after the previous
        vertices, so coarser levels are prefixes of finer ones.
    """
    subdivisions = int(subdivisions)
    if subdivisions < 0:
        raise UsageError(f"icosphere subdivisions must be >= 0, got {subdivisions}")
    if not radius > 0:
        raise UsageError(f"icosphere radius must be > 0, got {radius}")
    v, f = _icosahedron()
    for _ in range(subdivisions):
        # One midpoint per undirected edge: sorting each pair makes the two
        # half-edges of an edge identical, so np.unique shares the midpoint.
        # (one int64 key per edge: np.unique on rows would sort structured records)
        half = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        keys, inverse = np.unique(half[:, 0] * len(v) + half[:, 1], return_inverse=True)
        inverse = inverse.reshape(-1)
        mid = v[keys // len(v)] + v[keys % len(v)]
        mid /= np.linalg.norm(mid, axis=1, keepdims=True)
        m = len(f)
        ab, bc, ca = (inverse[k * m:(k + 1) * m] + len(v) for k in range(3))
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        # The three corner triangles and the centre one keep the parent's
        # orientation because each lists its vertices in the parent's cyclic order.
        f = np.concatenate(
            [
                np.stack([a, ab, ca], axis=1),
                np.stack([b, bc, ab], axis=1),
                np.stack([c, ca, bc], axis=1),
                np.stack([ab, bc, ca], axis=1),
            ]
        )
        v = np.concatenate([v, mid])
    return np.ascontiguousarray(v * float(radius)), np.ascontiguousarray(f, dtype=np.int64)


def torus(R: float, r: float, n_major: int, n_minor: int) -> tuple[np.ndarray, np.ndarray]:
    """A closed ring torus around the z axis, on a regular angular grid.

    The point of angles (u, v) is ``((R + r cos v) cos u, (R + r cos v) sin u,
    r sin v)``, with u = 2 pi i / n_major and v = 2 pi j / n_minor.

    Parameters
    ----------
    R : float
        Distance from the axis to the centre of the tube.
    r : float
        Tube radius, 0 < r < R (a horn or spindle torus would self-touch).
    n_major : int
        Samples around the axis (angle u), >= 3.
    n_minor : int
        Samples around the tube (angle v), >= 3.

    Returns
    -------
    vertices : (n_major * n_minor, 3) float64
        Vertex ``i * n_minor + j`` sits at angles (u_i, v_j).
    faces : (2 * n_major * n_minor, 3) int64
        Counter-clockwise seen from outside; every angular quad is split along
        the same diagonal.  Euler characteristic 0, genus 1.
    """
    n_major, n_minor = int(n_major), int(n_minor)
    if n_major < 3 or n_minor < 3:
        raise UsageError(f"torus needs n_major, n_minor >= 3, got {n_major}, {n_minor}")
    if not 0 < r < R:
        raise UsageError(f"torus needs 0 < r < R, got R={R}, r={r}")
    u = 2.0 * np.pi * np.arange(n_major) / n_major
    v = 2.0 * np.pi * np.arange(n_minor) / n_minor
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = R + r * np.cos(vv)
    verts = np.stack([ring * np.cos(uu), ring * np.sin(uu), r * np.sin(vv)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_major), np.arange(n_minor), indexing="ij")
    i, j = i.ravel(), j.ravel()
    i1, j1 = (i + 1) % n_major, (j + 1) % n_minor
    a, b, c, d = i * n_minor + j, i1 * n_minor + j, i1 * n_minor + j1, i * n_minor + j1
    # d/du x d/dv points away from the tube's core, so (u, v)-increasing order
    # a -> b -> c is counter-clockwise seen from outside.
    faces = np.concatenate([np.stack([a, b, c], axis=1), np.stack([a, c, d], axis=1)])
    return np.ascontiguousarray(verts), faces.astype(np.int64)


def grid(
    nx: int,
    ny: int,
    spacing: float = 1.0,
    triangulation: Literal["biased", "symmetric"] = "biased",
) -> tuple[np.ndarray, np.ndarray]:
    """A flat rectangular grid of vertices in the z = 0 plane, triangulated.

    These are the two meshings of the plane compared in the thesis (§5.2.3,
    figs. 5.3-5.4): one vertex per pixel centre, pixels joined into squares,
    and each square cut by a diagonal.  The thesis only says the second
    meshing connects the same vertices "in a more symmetrical manner"; with
    no extra vertices the symmetric choice is to alternate the diagonals in a
    checkerboard (the "union jack" / 4-8 mesh, vertex valences 4 and 8), which
    is what "symmetric" builds.  It is invariant under the grid's reflections
    and quarter turns about a vertex (about the centre when nx = ny is odd),
    whereas "biased" singles out one diagonal direction.  The cotangent
    Laplacian cannot tell them apart (hypotenuses of right isosceles
    triangles get weight 0); per-face gradients, barycentric lumped masses and
    one-ring (parametric) estimates can.

    Parameters
    ----------
    nx, ny : int
        Number of vertices along x and y, each >= 2.
    spacing : float
        Distance between neighbouring vertices; the grid spans
        [0, (nx - 1) * spacing] x [0, (ny - 1) * spacing].
    triangulation : {"biased", "symmetric"}
        "biased": every quad split along its (i, j)-(i+1, j+1) diagonal.
        "symmetric": quad (i, j) split along that diagonal when i + j is even
        and along the other one when it is odd.

    Returns
    -------
    vertices : (nx * ny, 3) float64
        Vertex ``j * nx + i`` is at ``(i * spacing, j * spacing, 0)``, i.e.
        x varies fastest, like the rows of an image read from the bottom.
    faces : (2 * (nx - 1) * (ny - 1), 3) int64
        Counter-clockwise seen from +z; the two triangles of quad (i, j) are
        faces ``2 * (j * (nx - 1) + i)`` and the one after it.
    """
    nx, ny = int(nx), int(ny)
    if nx < 2 or ny < 2:
        raise UsageError(f"grid needs nx, ny >= 2, got {nx}, {ny}")
    if not spacing > 0:
        raise UsageError(f"grid spacing must be > 0, got {spacing}")
    if triangulation not in ("biased", "symmetric"):
        raise UsageError(f"grid triangulation must be 'biased' or 'symmetric', got {triangulation!r}")
    x = np.arange(nx) * float(spacing)
    y = np.arange(ny) * float(spacing)
    xx, yy = np.meshgrid(x, y, indexing="xy")
    verts = np.stack([xx.ravel(), yy.ravel(), np.zeros(nx * ny)], axis=1)
    jj, ii = np.meshgrid(np.arange(ny - 1), np.arange(nx - 1), indexing="ij")
    i, j = ii.ravel(), jj.ravel()
    a = j * nx + i          # (i, j)
    b = a + 1               # (i+1, j)
    c = a + nx + 1          # (i+1, j+1)
    d = a + nx              # (i, j+1)
    # Diagonal a-c: triangles (a, b, c), (a, c, d); diagonal b-d: (a, b, d),
    # (b, c, d).  All four are counter-clockwise in the xy plane.
    t1 = np.stack([a, b, c], axis=1)
    t2 = np.stack([a, c, d], axis=1)
    if triangulation == "symmetric":
        flip = ((i + j) % 2 == 1)[:, None]
        t1 = np.where(flip, np.stack([a, b, d], axis=1), t1)
        t2 = np.where(flip, np.stack([b, c, d], axis=1), t2)
    faces = np.stack([t1, t2], axis=1).reshape(-1, 3)
    return verts, faces.astype(np.int64)


def trefoil_tube(
    n_around: int, n_tube: int, tube_radius: float, scale: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """A closed tube around the trefoil knot: a knotted torus whose strands pass close.

    The core curve is the standard trefoil, scaled:
    ``c(t) = scale * (sin t + 2 sin 2t, cos t - 2 cos 2t, -sin 3t)``,
    t in [0, 2 pi).  Its length is 28.826 * scale and its smallest radius of
    curvature 1.2873 * scale.  Points of the curve far apart in parameter
    come closest at the three crossings of the knot diagram, all alike by the
    curve's threefold symmetry: ``1.21431 * scale`` apart, at parameters
    separated by 2.427 rad, e.g. t = 0.1665 and t = 4.0228, and t + 2 pi/3,
    t + 4 pi/3 (measured on 4000 samples; along the curve the two points are
    ≈ 11.1 * scale apart).  So the gap between the tube surfaces of two
    strands is

        gap = 1.21431 * scale - 2 * tube_radius

    for the smooth tube (the polygonal one is inscribed in it, so its gap is
    larger by at most 2 r (1 - cos(pi / n_tube))), and the tube is free of
    self-intersection for tube_radius < 0.607 * scale (the crossings bind
    before the curvature does).  E.g. tube_radius = 0.35: gap = 0.514,
    0.73 tube radii.

    The circle around the core at sample i lies in the normal plane,
    ``c_i + r (cos v_j N_i + sin v_j B_i)``, with (N, B) a rotation-minimizing
    frame (the double-reflection method of Wang, Jüttler, Zheng & Liu 2008,
    a parallel transport that never looks at the curvature, so it is
    defined where the Frenet frame is not and does not spin with the
    torsion).  Transported once around, the frame comes back turned by the
    curve's total torsion mod 2 pi (127.5 degrees for the trefoil); that
    angle is spread evenly over the samples so the tube closes without a
    seam and twists at a constant rate, the least possible (0.425 degrees
    per sample at n_around = 300, constant to 0.2 %).

    Parameters
    ----------
    n_around : int
        Samples along the curve, t_i = 2 pi i / n_around, >= 8.
    n_tube : int
        Samples around the tube, v_j = 2 pi j / n_tube, >= 3.
    tube_radius : float
        0 < tube_radius < 0.607 * scale (see above).
    scale : float
        Multiplies the curve (and not the radius), > 0.

    Returns
    -------
    vertices : (n_around * n_tube, 3) float64
        Vertex ``i * n_tube + j`` sits on the circle of curve parameter
        t_i = 2 pi i / n_around, at angle v_j.
    faces : (2 * n_around * n_tube, 3) int64
        Counter-clockwise seen from outside (outward normals); Euler
        characteristic 0, one component, genus 1.
    """
    n_around, n_tube = int(n_around), int(n_tube)
    if n_around < 8 or n_tube < 3:
        raise UsageError(f"trefoil_tube needs n_around >= 8 and n_tube >= 3, got {n_around}, {n_tube}")
    if not scale > 0:
        raise UsageError(f"trefoil_tube scale must be > 0, got {scale}")
    r, s = float(tube_radius), float(scale)
    limit = 0.5 * 1.21431 * s
    if not 0 < r < limit:
        raise UsageError(f"trefoil_tube needs 0 < tube_radius < {limit:.4g} (half the closest approach of "
                         f"its strands at scale {s:g}), got {tube_radius}")
    t = 2.0 * np.pi * np.arange(n_around) / n_around
    c = s * np.stack([np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)], axis=1)
    d = s * np.stack([np.cos(t) + 4 * np.cos(2 * t), -np.sin(t) + 4 * np.sin(2 * t), -3 * np.cos(3 * t)], axis=1)
    T = d / np.linalg.norm(d, axis=1, keepdims=True)
    # Double reflection: reflect (N, T) through the bisector plane of c_i, c_{i+1}, then through
    # the plane that brings the reflected tangent onto T_{i+1}.  Sequential by nature, on 3-vectors.
    N = np.empty_like(T)
    a = np.array([0.0, 0.0, 1.0]) if abs(T[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    N[0] = a - (a @ T[0]) * T[0]
    N[0] /= np.linalg.norm(N[0])
    chord = np.roll(c, -1, axis=0) - c
    c1 = np.einsum("ij,ij->i", chord, chord)
    n_prev = N[0]
    end = None
    for i in range(n_around):
        j = (i + 1) % n_around
        v1 = chord[i]
        nL = n_prev - (2.0 / c1[i]) * (v1 @ n_prev) * v1
        tL = T[i] - (2.0 / c1[i]) * (v1 @ T[i]) * v1
        v2 = T[j] - tL
        c2 = v2 @ v2
        n_next = nL - (2.0 / c2) * (v2 @ nL) * v2 if c2 > 0 else nL
        n_next -= (n_next @ T[j]) * T[j]
        n_next /= np.linalg.norm(n_next)
        if j == 0:
            end = n_next
        else:
            N[j] = n_next
            n_prev = n_next
    # holonomy: the angle from N_0 to the transported-around frame, about T_0; spread it out
    B0 = np.cross(T[0], N[0])
    phi = np.arctan2(end @ B0, end @ N[0])
    B = np.cross(T, N)
    turn = -phi * np.arange(n_around) / n_around
    N, B = (np.cos(turn)[:, None] * N + np.sin(turn)[:, None] * B,
            -np.sin(turn)[:, None] * N + np.cos(turn)[:, None] * B)
    v = 2.0 * np.pi * np.arange(n_tube) / n_tube
    verts = (c[:, None, :] + r * (np.cos(v)[None, :, None] * N[:, None, :]
                                  + np.sin(v)[None, :, None] * B[:, None, :])).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(n_around), np.arange(n_tube), indexing="ij")
    i, j = i.ravel(), j.ravel()
    i1, j1 = (i + 1) % n_around, (j + 1) % n_tube
    a, b, cc, dd = i * n_tube + j, i1 * n_tube + j, i1 * n_tube + j1, i * n_tube + j1
    # (T, N, B) is right-handed, so d/dt x d/dv = T x (-sin v N + cos v B) points to the core:
    # (t, v)-increasing order is clockwise from outside, and the faces list it reversed.
    faces = np.concatenate([np.stack([a, cc, b], axis=1), np.stack([a, dd, cc], axis=1)])
    return np.ascontiguousarray(verts), faces.astype(np.int64)
