"""Level set → triangle mesh: marching cubes at ψ = level, fields sampled at the vertices.

extract_surface(ls, level=0.0, interp="linear", fields=None) -> Surface
    vertices in world coordinates (through the affine), faces oriented with
    outward normals (towards increasing ψ), degenerate triangles removed,
    each requested band field sampled at the new vertices.

See also: marching_cubes (the kernel), sample.sample_band, meshlevel.levelset.LevelSet.

Known bugs: marching cubes may produce near-zero-area triangles where the
surface passes close to a grid point; those with zero area are dropped, the
vertices they leave unreferenced are removed.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError
from ..levelset import LevelSet
from ..surface import Surface
from .marching_cubes import marching_cubes
from .sample import sample_band


def extract_surface(ls: LevelSet, level: float = 0.0, interp: str = "linear", fields=None) -> Surface:
    """Marching-cubes mesh of ψ = level carrying the band fields (see module header)."""
    psi = ls.psi
    if not (psi.min() < level < psi.max()):
        raise DataError(f"ψ never crosses {level:g} (range {psi.min():.4g} .. {psi.max():.4g}): no surface to extract")
    # normals towards increasing ψ (outward for ψ < 0 inside): checked by the signed volume of the
    # extracted unit sphere in the tests
    verts, faces = marching_cubes(psi, level)
    V = ls.index_to_world(verts)
    if np.linalg.det(ls.affine[:3, :3]) < 0:  # a mirroring affine turns index orientation inside out
        faces = faces[:, ::-1]
    area2 = np.linalg.norm(np.cross(V[faces[:, 1]] - V[faces[:, 0]], V[faces[:, 2]] - V[faces[:, 0]]), axis=1)
    faces = faces[area2 > 1e-14 * ls.h**2]
    used = np.flatnonzero(np.bincount(faces.ravel(), minlength=V.shape[0]))  # sorted, like np.unique, 5x faster
    remap = np.full(V.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    V, faces = V[used], remap[faces]
    out = Surface(V, faces, source=ls.provenance.get("source"))
    for name in (ls.fields if fields is None else fields):
        if name not in ls.fields:
            raise DataError(f"no field '{name}' in the level set (fields: {', '.join(ls.fields) or 'none'})")
        vals = sample_band(ls, ls.fields[name], V, interp)
        out.add_field(name, vals, ls.kinds.get(name))
    return out
