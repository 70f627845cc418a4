"""Lumped (diagonal) mass of a triangle mesh.

massmatrix(V, F, kind) -> M
    M : (#V,) the area each vertex stands for; Σ M = total area.

kind="barycentric": A_f / 3 to each corner.
kind="voronoi": the mixed Voronoi area of Meyer et al. 2003 — the Voronoi
    region inside non-obtuse faces, (A/2 at the obtuse corner, A/4 at the
    others) for obtuse faces, so that it never goes negative.

See also: grad, cotmatrix.

References
----------
M. Meyer, M. Desbrun, P. Schröder and A. H. Barr, "Discrete
differential-geometry operators for triangulated 2-manifolds",
Visualization and Mathematics III, Springer, 2003.
"""

from __future__ import annotations

import numpy as np

from ..geometry.corners import corner_geometry


def massmatrix(vertices: np.ndarray, faces: np.ndarray, kind: str = "voronoi") -> np.ndarray:
    """Lumped mass per vertex, see the module header.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    kind : {"voronoi", "barycentric"}

    Returns
    -------
    M : (#V,) float64

    Examples
    --------
    >>> V = np.array([[0., 0, 0], [1, 0, 0], [0, 1, 0]]); F = np.array([[0, 1, 2]])
    >>> massmatrix(V, F, "barycentric").round(6).tolist()
    [0.166667, 0.166667, 0.166667]
    """
    n = vertices.shape[0]
    area, cot, l2, dots = corner_geometry(vertices, faces)
    return mass_from_geometry(faces, n, area, cot, l2, dots, kind)


def mass_from_geometry(faces, n, area, cot, l2, dots, kind: str = "voronoi") -> np.ndarray:
    """Lumped mass from corner_geometry's output (see massmatrix)."""
    if kind == "barycentric":
        per = np.repeat(area[:, None] / 3.0, 3, axis=1)
    elif kind == "voronoi":
        # Voronoi share of corner i: (|e_{i+1}|² cot_{i+1} + |e_{i+2}|² cot_{i+2}) / 8
        per = np.stack(
            [(l2[:, (i + 1) % 3] * cot[:, (i + 1) % 3] + l2[:, (i + 2) % 3] * cot[:, (i + 2) % 3]) / 8.0
             for i in range(3)],
            axis=1,
        )
        obtuse = dots < 0
        any_obt = obtuse.any(axis=1)
        per[any_obt] = np.where(obtuse[any_obt], area[any_obt, None] / 2.0, area[any_obt, None] / 4.0)
    else:
        raise ValueError(f"unknown mass kind {kind!r} (voronoi, barycentric)")
    return np.bincount(faces.ravel(), weights=per.ravel(), minlength=n)
