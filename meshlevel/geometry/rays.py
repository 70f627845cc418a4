"""Ray casting against a triangle mesh through Embree (embreex), in float32.

RayScene(V, F)
    V : #V by 3, F : #F by 3.  An Embree scene of the mesh, translated to its
    bounding-box centre so that float32 keeps ~7 digits of the mesh's size.
RayScene.first_hit(origins, directions, start=0) -> (t, face)
    origins, directions : n by 3; t : (n,) distance to the first hit along
    each ray, face : (n,) int64 the face hit, -1 for none.
RayScene.crossings(origins, direction) -> (n,) int64
    Faces crossed by each ray from ``origins`` along one direction (a face
    hit again right after stepping past it counts once).

Used by the ``rays`` sign (sign.ray_votes: parity of the crossings) and the
thin-feature rule of the default voxel size (grid.sheet_separation).

See also: sign.ray_votes, grid.sheet_separation.

Known bugs: float32 arithmetic: points within ~1e-6 of the mesh's size from
the surface may be counted on either side; rays grazing an edge or a vertex
may count it twice or not at all (the ``rays`` sign votes over 7 directions
for that reason).
"""

from __future__ import annotations

import numpy as np

__all__ = ["RayScene"]


class RayScene:
    """An Embree scene of the mesh, float32 around the bounding-box centre.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int

    Examples
    --------
    >>> import numpy as np
    >>> from meshlevel.geometry.shapes import icosphere
    >>> t, face = RayScene(*icosphere(2)).first_hit(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))
    >>> bool(0.95 < t[0] <= 1.0 and face[0] >= 0)
    True
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        from embreex import mesh_construction, rtcore_scene

        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64)
        used = np.flatnonzero(np.bincount(np.asarray(f).ravel()))  # sorted used vertices; np.unique hashes slowly
        lo, hi = v[used].min(axis=0), v[used].max(axis=0)
        self.centre = 0.5 * (lo + hi)
        self.scale = float(max(np.max(hi - lo), 1e-300))
        #: Step past a hit before casting again: ~16 float32 ulps of the scene size.
        self.eps = 2e-6 * self.scale
        self.scene = rtcore_scene.EmbreeScene()
        mesh_construction.TriangleMesh(
            scene=self.scene,
            vertices=np.ascontiguousarray(v - self.centre, dtype=np.float32),
            indices=np.ascontiguousarray(f, dtype=np.int32),
        )

    def first_hit(
        self, origins: np.ndarray, directions: np.ndarray, start: float = 0.0
    ) -> tuple[np.ndarray, np.ndarray]:
        """Distance along each ray (from ``origins + start * dir``) to the first hit, and the face (-1: none)."""
        o = np.asarray(origins, dtype=np.float64) - self.centre + start * np.asarray(directions)
        r = self.scene.run(o.astype(np.float32), np.asarray(directions, dtype=np.float32), output=1)
        return r["tfar"].astype(np.float64) + start, np.asarray(r["primID"], dtype=np.int64)

    def crossings(self, origins: np.ndarray, direction: np.ndarray, max_hits: int = 10_000) -> np.ndarray:
        """Number of faces each ray from ``origins`` along one ``direction`` crosses."""
        o = np.asarray(origins, dtype=np.float64) - self.centre
        n = len(o)
        d = np.broadcast_to(np.asarray(direction, dtype=np.float64), (n, 3))
        count = np.zeros(n, dtype=np.int64)
        t = np.zeros(n)
        last = np.full(n, -1, dtype=np.int64)
        live = np.arange(n)
        d32 = np.ascontiguousarray(d, dtype=np.float32)
        for _ in range(max_hits):
            if len(live) == 0:
                break
            org = (o[live] + t[live, None] * d[live]).astype(np.float32)
            r = self.scene.run(org, d32[live], output=1)
            prim = np.asarray(r["primID"], dtype=np.int64)
            hit = prim >= 0
            live, prim, tf = live[hit], prim[hit], r["tfar"][hit].astype(np.float64)
            # The same face again right away is the hit we stepped past, seen
            # again through float32 rounding: move on without counting it.
            fresh = prim != last[live]
            count[live[fresh]] += 1
            last[live] = prim
            t[live] += tf + self.eps
        return count
