"""The projected-gradient scheme on a narrow band (Bertalmío et al.; thesis eqs. 4.8, 10.1–10.4).

projection_discretization(ls, normals=None) -> Discretization
    Nodes and quadrature points are the band voxels (``ls.band_index``
    order). At voxel q the surface gradient is P_q D₊u: D₊ forward
    differences along the three voxel axes, taken to world coordinates by
    ∇_world = A^{-T} ∇_index (A = affine[:3, :3], any oblique or anisotropic
    grid), and P_q = I − N Nᵀ/|N|² with N = ∇ψ by central differences.
    weights = mass = |N_q| × voxel volume, avg = None.

With Φ the flow's conductance the shared form M u_t = −ψ ⊙ Dᵀ W D u then
reads, since D₋ = −D₊ᵀ (on an axis-aligned grid),

    u_t = ψ · (1/|N|) D₋·( |N| Φ P D₊u ),

the thesis's scheme in the common time normalization.

Boundary treatment: where the forward neighbour along an axis is not a
band voxel, that difference is zero (its stencil column points back at the
voxel with weight 0). Nothing flows out of the band: the scheme is a
Neumann problem on the band, constants stay in the kernel and the
|N|-weighted mean of heat is conserved.

Measured on the unit sphere (ψ = |x| − 1, band 5, heat to t = 0.05, relative
L2 error at the surface; tests/test_implicit.py): 0.28 %, 0.40 %, 0.74 %,
1.29 % on grids of h = 2.6/n, n = 32, 48, 64, 96 — it does not converge, it
gets worse. At the voxels nearest the surface it is 0.9–1.3 %. A wider band
helps (64³: 0.74 % at 5 voxels, 0.15 % at 8, 0.12 % at 12), which points at
the no-flux staircase edge of the band leaking inwards (the band, W·h,
thins as h falls while T stays), on top of the shells' drift (every level
set |x| = r evolves with its own Laplacian, 1/r² times the surface one).
Re-extending after every step (``project=E @ U`` with
closest_point.extension_matrix) removes both and makes the scheme second
order: 0.135 %, 0.060 %, 0.034 %, 0.015 % (every 5 steps: 0.053 % at 64³,
every 20: 0.31 %). The Closest Point Method (closest_point.cpm_problem) is
4 times more accurate again at the same cost: prefer it.

See also: band.forward_discretization (the construction),
closest_point.flat_discretization, closest_point.cpm_problem,
meshlevel.integrate.integrate.

Known bugs: without re-extension the error does not fall with h (above);
on a kink of ψ inside the band (|N| < band.MIN_NORM) P is the identity and
|N| is floored. The integrator factors linear semi-implicit systems with
SuperLU up to 40 000 nodes, which fills in badly on band matrices (3-D
stencils), where CG converges in a dozen iterations.

References
----------
.. [1] M. López-Pérez, *Regularisation of images defined on non-flat
   surfaces*, PhD thesis, 2006.
.. [2] M. Bertalmío, L.-T. Cheng, S. Osher and G. Sapiro, "Variational
   problems and partial differential equations on implicit surfaces",
   J. Comput. Phys. 174(2), 759-780, 2001.
"""

from __future__ import annotations

import numpy as np

from ..discretization import Discretization
from ..errors import DataError
from ..geometry.levelset import LevelSet
from .band import forward_discretization


def projection_discretization(ls: LevelSet, normals: np.ndarray | None = None) -> Discretization:
    """The thesis's projected forward-difference scheme on the band voxels.

    Parameters
    ----------
    ls : LevelSet
        ψ a signed distance (or any level-set function: |N| weights the
        quadrature); ``ls.band_index`` gives the nodes.
    normals : (#B, 3) float or None
        N = ∇ψ in world coordinates at the band voxels; None computes it by
        central differences of ψ (one-sided at the band's edge, where the
        stored ψ is clamped).

    Returns
    -------
    Discretization
        cols (#B, 4) int64, grad (#B, 3, 4), weights = mass = |N| × voxel
        volume (#B,), avg None, neighbors the closed 6-neighbourhood in the
        band (for the integrator's clamp).

    Raises
    ------
    DataError
        An empty band, or normals of the wrong shape.

    Examples
    --------
    >>> from meshlevel.implicit.projection import projection_discretization
    >>> from meshlevel.integrate import Problem, integrate
    >>> from meshlevel.flows import Flow
    >>> d = projection_discretization(ls)                      # doctest: +SKIP
    >>> u, info = integrate(Problem(d, Flow("heat")), u0, time=0.05)  # doctest: +SKIP
    """
    if ls.n_band == 0:
        raise DataError("the level set has no band voxels")
    if normals is not None and np.shape(normals) != (ls.n_band, 3):
        raise DataError(f"normals must be (#B, 3) = ({ls.n_band}, 3), got {np.shape(normals)}")
    return forward_discretization(ls, normals=normals, project=True)
