"""Marching cubes: the triangle mesh of {volume = level} in index coordinates.

marching_cubes(volume, level=0.0) -> (verts, faces)
    volume : (nx, ny, nz) float array, at least 2 voxels along each axis
marching_cubes_slabs(shape, planes, level=0.0, slab_bytes=None) -> (verts, faces)
    The same mesh, number for number and in the same order, from a volume
    never held whole: ``planes(i0, i1)`` returns the (i1 - i0, ny, nz)
    float64 planes i0 .. i1 - 1 (consecutive slabs share one plane; a slab
    holds about ``slab_bytes``, default SLAB_BYTES).
    verts : #V by 3 float64 vertex positions in index coordinates (voxel
        (i, j, k) at (i, j, k)), one per grid edge the level crosses, at the
        linear zero along that edge
    faces : #F by 3 int64, oriented so that normals point towards increasing
        values (outward for a signed distance negative inside); no triangle of
        zero area, no unreferenced vertex

The compiled kernel (_marching.c) walks the volume one slab of cells at a
time; its case table is built at import from the rule in its header (face
crossings joined into oriented loops, four-crossing faces resolved by the
bilinear saddle), so neighbouring cells always agree and the surface is
closed wherever the level set is. A grid point where the volume equals the
level (or a vertex within 1e-6 of an edge's length from it) is shared by the
edges around it: their vertices are welded there, and the triangles that
collapse are dropped, as are triangles of exactly zero area.

Without the compiled kernel, scikit-image's Lewiner marching cubes gives the
same kind of mesh (its float32 arithmetic, its own ambiguity rules).

See also: extract.extract_surface (world coordinates, fields), skimage.measure.marching_cubes.

Known bugs: no cell-interior ambiguity test (a tunnel through one cell whose
six faces do not show it is not generated), as in the original algorithm.
scikit-image's fallback has one, so the two agree on components, Euler
characteristic and closedness wherever the volume is smooth at the voxel
scale (every level set of the tests), and differ on volumes rough at that
scale: there the fallback has more tunnels (Gaussian-filtered noise,
σ = 1 voxel: χ −938 against −890; tests/test_marching_cubes.py).

References
----------
.. [1] W. E. Lorensen and H. E. Cline, "Marching cubes: a high resolution 3D
   surface construction algorithm", SIGGRAPH Comput. Graph. 21(4), 163-169, 1987.
.. [2] G. M. Nielson and B. Hamann, "The asymptotic decider: resolving the
   ambiguity in marching cubes", Proc. IEEE Visualization 1991, 83-91.
.. [3] T. Lewiner, H. Lopes, A. W. Vieira and G. Tavares, "Efficient
   implementation of marching cubes' cases with topological guarantees",
   J. Graphics Tools 8(2), 1-15, 2003 (scikit-image's algorithm).
"""

from __future__ import annotations

import numpy as np

from .._kernels import load

_marching = load("meshlevel.convert._marching")  # None: scikit-image's marching cubes


def marching_cubes(volume: np.ndarray, level: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (#V, 3) in index coordinates and outward-oriented faces (#F, 3) of {volume = level}.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.linspace(-1, 1, 21)
    >>> psi = np.sqrt(x[:, None, None]**2 + x[None, :, None]**2 + x[None, None, :]**2) - 0.5
    >>> verts, faces = marching_cubes(psi)
    >>> bool(abs(np.linalg.norm((verts - 10) / 10, axis=1) - 0.5).max() < 0.01)
    True
    """
    vol = np.ascontiguousarray(volume, dtype=np.float64)
    if vol.ndim != 3 or min(vol.shape) < 2:
        raise ValueError(f"marching cubes needs a 3-D volume of at least 2 voxels per axis, got {vol.shape}")
    if _marching is None:
        from skimage.measure import marching_cubes as skimage_mc

        if not vol.min() < level < vol.max():  # scikit-image raises here; no crossing is an empty mesh
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)

        verts, faces, _, _ = skimage_mc(vol, level=level, gradient_direction="descent", allow_degenerate=False)
        verts, faces = verts.astype(np.float64), faces.astype(np.int64)
        e1, e2 = verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]]
        faces = faces[np.einsum("ij,ij->i", *(np.cross(e1, e2),) * 2) > 0.0]
        return _compact(verts, faces, np.full(len(verts), -1), np.zeros(0, dtype=np.int64))
    bv, bf, bc, dropped = _marching.marching_cubes(vol, *vol.shape, float(level))
    verts = np.frombuffer(bv, dtype=np.float64).reshape(-1, 3)
    faces = np.frombuffer(bf, dtype=np.int64).reshape(-1, 3)
    corner = np.frombuffer(bc, dtype=np.int64)
    on_point = np.flatnonzero(corner >= 0)
    if on_point.size or dropped:
        return _compact(verts, faces, corner, on_point)
    return verts, faces


#: Bytes of one slab of marching_cubes_slabs. Small on purpose: slabs of equal size reuse the memory the
#: previous one freed, where each slab of a large size would be fresh memory paying its first-touch page
#: faults (benchmarks/README.md, marching cubes back).
SLAB_BYTES = 1 << 22


def marching_cubes_slabs(shape, planes, level: float = 0.0,
                         slab_bytes: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """:func:`marching_cubes` of a volume given slab by slab (module header): verts (#V, 3), faces (#F, 3).

    Each slab is run by the compiled kernel with its plane offset, so vertex
    coordinates and grid-point indices are those of the whole volume; a slab
    repeats the last plane of the one before, whose vertices (the same, in
    the same order) it maps to the earlier ones instead of adding. The raw
    arrays so joined are the single pass's, and the welding after it is
    the same. Needs the compiled kernel (``KERNELS``).
    """
    if _marching is None:
        raise RuntimeError("marching_cubes_slabs needs the compiled kernel")
    nx, ny, nz = (int(s) for s in shape)
    if min(nx, ny, nz) < 2:
        raise ValueError(f"marching cubes needs a 3-D volume of at least 2 voxels per axis, got {tuple(shape)}")
    slab_bytes = SLAB_BYTES if slab_bytes is None else int(slab_bytes)
    step = max(1, slab_bytes // (8 * ny * nz))  # cells (planes - 1) per slab
    verts, faces, corners = [], [], []
    dropped = 0
    count = 0          # vertices kept so far
    shared = None      # global number of the first vertex of the previous slab's last plane
    n_shared = 0
    for i0 in range(0, nx - 1, step):
        i1 = min(nx, i0 + step + 1)
        vol = np.ascontiguousarray(planes(i0, i1), dtype=np.float64)
        if vol.shape != (i1 - i0, ny, nz):
            raise ValueError(f"planes({i0}, {i1}) returned shape {vol.shape}, not {(i1 - i0, ny, nz)}")
        bv, bf, bc, nd, first_end, last_start, last_end = _marching.marching_cubes(vol, *vol.shape, float(level), i0)
        del vol
        v = np.frombuffer(bv, dtype=np.float64).reshape(-1, 3)
        f = np.frombuffer(bf, dtype=np.int64).reshape(-1, 3)
        c = np.frombuffer(bc, dtype=np.int64)
        skip = 0 if shared is None else first_end
        if shared is not None and first_end != n_shared:
            raise RuntimeError("marching_cubes_slabs: a shared plane's vertices differ between slabs")
        remap = np.empty(len(v), dtype=np.int64)
        remap[:skip] = np.arange(skip) + (shared if shared is not None else 0)
        remap[skip:] = count + np.arange(len(v) - skip)
        verts.append(v[skip:])
        corners.append(c[skip:])
        faces.append(remap[f].astype(np.int32))  # < 2³¹ vertices (the kernel's limit): half the memory
        dropped += nd
        shared, n_shared = count + last_start - skip, last_end - last_start
        count += len(v) - skip
    verts_all = np.concatenate(verts) if verts else np.zeros((0, 3))
    faces_all = np.concatenate(faces, dtype=np.int64) if faces else np.zeros((0, 3), dtype=np.int64)
    corner = np.concatenate(corners) if corners else np.zeros(0, dtype=np.int64)
    on_point = np.flatnonzero(corner >= 0)
    if on_point.size or dropped:
        return _compact(verts_all, faces_all, corner, on_point)
    return verts_all, faces_all


#: Whether the compiled kernel is loaded (marching_cubes_slabs needs it).
KERNELS = _marching is not None


def _compact(verts: np.ndarray, faces: np.ndarray, corner: np.ndarray, on_point: np.ndarray):
    """Weld the vertices on grid points, drop collapsed triangles and unreferenced vertices."""
    if on_point.size:
        # vertices exactly on a grid point: one vertex per point, collapsed triangles out
        _, first, inv = np.unique(corner[on_point], return_index=True, return_inverse=True)
        remap = np.arange(verts.shape[0])
        remap[on_point] = on_point[first][inv]
        faces = remap[faces]
        keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])
        faces = faces[keep]
    used = np.flatnonzero(np.bincount(faces.ravel(), minlength=verts.shape[0]))
    remap = np.full(verts.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return verts[used], remap[faces]
