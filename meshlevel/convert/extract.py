"""Level set → triangle mesh: marching cubes at ψ = level, fields sampled at the vertices.

extract_surface(ls, level=0.0, interp="linear", fields=None) -> Surface
    vertices in world coordinates (through the affine), faces oriented with
    outward normals (towards increasing ψ), degenerate triangles removed,
    each requested band field sampled at the new vertices.

See also: marching_cubes (the kernel), sample.sample_band, meshlevel.geometry.levelset.LevelSet.

Known bugs: where the surface passes within 1e-6 voxel of a grid point,
marching cubes welds the vertices there (marching_cubes); small triangles
are kept, so the mesh stays closed.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError
from ..geometry.levelset import LevelSet
from ..geometry.outside import band_planes
from ..geometry.surface import Surface
from .marching_cubes import KERNELS as MC_KERNELS
from .marching_cubes import marching_cubes, marching_cubes_slabs
from .sample import sample_band


def extract_surface(ls: LevelSet, level: float = 0.0, interp: str = "linear", fields=None) -> Surface:
    """Marching-cubes mesh of ψ = level carrying the band fields (see module header)."""
    # normals towards increasing ψ (outward for ψ < 0 inside): checked by the signed volume of the
    # extracted unit sphere in the tests
    if ls.has_dense or not MC_KERNELS or min(ls.shape) < 2:
        psi = ls.psi
        verts, faces = marching_cubes(psi, level)
        lo, hi = (psi.min(), psi.max()) if len(faces) == 0 else (0.0, 0.0)
    else:  # slab by slab from the band: no dense ψ (outside.band_planes; the same mesh, geometry.outside)
        value = (ls.band + 1.0) * ls.h
        verts, faces = marching_cubes_slabs(
            ls.shape, lambda i0, i1: band_planes(ls.shape, ls.band_index, ls.psi_band, value, i0, i1), level)
        lo = min(float(ls.psi_band.min(initial=value)), -value)
        hi = max(float(ls.psi_band.max(initial=-value)), value)
    if len(faces) == 0:  # the range only for the message: two passes over the box otherwise wasted
        raise DataError(f"ψ never crosses {level:g} (range {lo:.4g} .. {hi:.4g}): no surface to extract")
    V = ls.index_to_world(verts)
    if np.linalg.det(ls.affine[:3, :3]) < 0:  # a mirroring affine turns index orientation inside out
        faces = faces[:, ::-1]
    out = Surface(V, faces, source=ls.provenance.get("source"))
    for name in (ls.fields if fields is None else fields):
        if name not in ls.fields:
            raise DataError(f"no field '{name}' in the level set (fields: {', '.join(ls.fields) or 'none'})")
        vals = sample_band(ls, ls.fields[name], V, interp)
        out.add_field(name, vals, ls.kinds.get(name))
    return out
