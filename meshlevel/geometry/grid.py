"""The voxel grid of a level set, how to choose it for a mesh, and its memory check.

Grid(shape, affine)
    shape : (nx, ny, nz) voxels; affine : 4 by 4, voxel index (i, j, k) ->
    world (x, y, z), the NIfTI convention (voxel centres at integer indices).
    Flat voxel indices are C-order: ``(i * ny + j) * nz + k``.
grid_for_mesh(V, F, voxel_size=None, resolution=None, margin_voxels=None, band=3.0) -> Grid
    V : #V by 3, F : #F by 3; axis-aligned, isotropic grid around the mesh.
grid_like(affine, shape) -> Grid
    The exact grid of a reference volume (``--like``), oblique or anisotropic.
check_memory(grid, bytes_per_voxel, max_memory_bytes=None) -> int
    Refuses (DataError) a dense allocation above the limit, before it is made.

The default voxel size (:func:`default_voxel_size`) is the smallest of

* the median edge length -- finer than the mesh's own sampling the level set
  gains nothing, coarser it loses triangles;
* ``t5 / (2 band)``, with ``t5`` the 5th percentile over faces of the local
  *sheet separation*: the distance from a face centroid along its normal, both
  ways, to the next sheet of the mesh (a sulcal gap outside, a plate's
  thickness inside), found by ray casting.  Two sheets closer than
  ``2 band h`` have touching bands, and the 3-D stencil of the implicit
  backend leaks data across them (DESIGN, "folded surfaces"); this keeps 95 %
  of the surface free of it.  (fsaverage5 pial: median edge 3.0 mm,
  t5 = 2.4 mm, so 0.39 mm at band 3.)
* ``L / 64`` (L the longest side of the bounding box), so that a coarse mesh
  of a simple shape still gets a usable level set;

and then at least ``L / 512`` (the default never exceeds 512 voxels along the
longest side; ``--voxel-size`` / ``--resolution`` override it).  The rule and
the numbers behind it are kept in ``Grid.description`` for the report.

``voxel_size="auto-thin"`` (:func:`thin_voxel_size`) asks instead for
THIN_VOXELS voxels across the thinnest *part*: the thickness of each
connected component measured inward from its faces (:func:`part_thickness`,
the THIN_PERCENTILE-th area-weighted percentile of each part), the smallest
over the parts.  The default's percentile is over all faces, so a part with
few faces (a tail fin on a fuselage, an insect's legs) does not move it, and
the default grid can lose such a part; auto-thin keeps it, at the cost of a
finer grid (no 512 cap: the memory check refuses what does not fit).

Known limitations: the thin-feature estimate looks along face normals only
(a narrow gap seen at a grazing angle is missed) and needs embreex.  A thin
region of a part (a fin that is not a component of its own) counts only
where it covers THIN_PERCENTILE % of its part's area.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import DataError, UsageError
from .check import check_mesh
from .rays import RayScene
from .topology import connected_components

__all__ = [
    "Grid",
    "grid_for_mesh",
    "grid_like",
    "check_memory",
    "default_max_memory",
    "parse_memory_size",
    "default_voxel_size",
    "sheet_separation",
    "PartThickness",
    "part_thickness",
    "thin_voxel_size",
    "AUTO_THIN",
    "format_bytes",
    "refuse_if_needed",
]

#: Fraction of physical memory a single dense allocation may use by default.
DEFAULT_MEMORY_FRACTION = 0.5
#: Default grids have at least this many voxels along the longest side ...
MIN_DEFAULT_RESOLUTION = 64
#: ... and at most this many (before the margin).
MAX_DEFAULT_RESOLUTION = 512
#: Percentile of the sheet separation used by the thin-feature rule.
THIN_PERCENTILE = 5.0
#: The ``voxel_size`` that asks for a voxel from the thinnest part (:func:`thin_voxel_size`).
AUTO_THIN = "auto-thin"
#: Voxels across the thinnest part that :func:`thin_voxel_size` asks for.  Two keep a flat plate
#: one closed part wherever the grid falls; the third covers a part thinner than its percentile.
THIN_VOXELS = 3.0
#: Faces whose inward thickness part_thickness measures (a sample above it).
THICKNESS_MAX_FACES = 1_000_000


@dataclass(eq=False)
class Grid:
    """A regular voxel grid: a shape and the affine from voxel indices to world.

    Attributes
    ----------
    shape : tuple of 3 ints
        Number of voxels along i, j, k.
    affine : (4, 4) float64
        ``world = affine @ [i, j, k, 1]``; voxel centres sit at integer
        indices.  Any invertible linear part (oblique, anisotropic) is allowed.
    description : str
        How the grid was chosen (for reports); free text.
    """

    shape: tuple[int, int, int]
    affine: np.ndarray
    description: str = field(default="")

    def __post_init__(self) -> None:
        shape = tuple(int(s) for s in np.asarray(self.shape).ravel())
        if len(shape) != 3 or min(shape) < 1:
            raise UsageError(f"a grid needs three positive dimensions, got {self.shape}")
        self.shape = shape  # type: ignore[assignment]
        a = np.array(self.affine, dtype=np.float64)
        if a.shape != (4, 4):
            raise UsageError(f"a grid affine must be 4 by 4, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise DataError("the grid affine contains NaN or infinity")
        if not np.allclose(a[3], [0.0, 0.0, 0.0, 1.0]):
            raise DataError(f"the grid affine's last row must be [0, 0, 0, 1], got {a[3].tolist()}")
        a[3] = [0.0, 0.0, 0.0, 1.0]
        lin = a[:3, :3]
        sv = np.linalg.svd(lin, compute_uv=False)
        if not sv[-1] > 1e-12 * sv[0]:
            raise DataError("the grid affine is singular (a voxel axis has zero length or two are parallel)")
        a.setflags(write=False)
        self.affine = a
        inv = np.linalg.inv(a)
        inv.setflags(write=False)
        self._inverse = inv

    # -- geometry -------------------------------------------------------
    @property
    def linear(self) -> np.ndarray:
        """(3, 3) linear part; column ``a`` is the world step of one voxel along axis ``a``."""
        return self.affine[:3, :3]

    @property
    def origin(self) -> np.ndarray:
        """(3,) world position of voxel (0, 0, 0)."""
        return self.affine[:3, 3]

    @property
    def inverse(self) -> np.ndarray:
        """(4, 4) world -> voxel index affine."""
        return self._inverse

    @property
    def spacing(self) -> np.ndarray:
        """(3,) voxel size along each index axis (norms of the affine's columns)."""
        return np.sqrt(np.sum(self.linear**2, axis=0))

    @property
    def h(self) -> float:
        """The largest spacing: the length unit of band widths."""
        return float(self.spacing.max())

    @property
    def n_voxels(self) -> int:
        return int(self.shape[0]) * int(self.shape[1]) * int(self.shape[2])

    @property
    def axis_aligned(self) -> bool:
        """Whether the linear part is diagonal (voxel axes along world axes)."""
        lin = self.linear
        return bool(np.all(lin[~np.eye(3, dtype=bool)] == 0.0))

    def world_to_index(self, xyz: np.ndarray) -> np.ndarray:
        """Continuous voxel coordinates of world points.

        Parameters
        ----------
        xyz : (n, 3) or (3,) float

        Returns
        -------
        (n, 3) or (3,) float64
            Round to the nearest integers for the containing voxel centre.
        """
        x = np.asarray(xyz, dtype=np.float64)
        inv = self._inverse
        return x @ inv[:3, :3].T + inv[:3, 3]

    def index_to_world(self, ijk: np.ndarray) -> np.ndarray:
        """World positions of (possibly fractional) voxel indices.

        Parameters
        ----------
        ijk : (n, 3) or (3,) int or float

        Returns
        -------
        (n, 3) or (3,) float64
            Computed as ``origin + i a0 + j a1 + k a2`` (the same arithmetic as
            the distance engines, so voxel centres agree bit for bit).
        """
        q = np.asarray(ijk, dtype=np.float64)
        lin, org = self.linear, self.origin
        return org + q[..., 0:1] * lin[:, 0] + q[..., 1:2] * lin[:, 1] + q[..., 2:3] * lin[:, 2]

    def flat_to_ijk(self, index: np.ndarray) -> np.ndarray:
        """(n,) flat C-order indices -> (n, 3) int64 voxel indices."""
        idx = np.asarray(index, dtype=np.int64)
        return np.stack(np.unravel_index(idx, self.shape), axis=-1).astype(np.int64, copy=False)

    def ijk_to_flat(self, ijk: np.ndarray) -> np.ndarray:
        """(n, 3) int voxel indices -> (n,) flat C-order int64 indices (no bounds check)."""
        q = np.asarray(ijk, dtype=np.int64)
        ny, nz = self.shape[1], self.shape[2]
        return (q[..., 0] * ny + q[..., 1]) * nz + q[..., 2]

    def points(self, index: np.ndarray) -> np.ndarray:
        """World positions (n, 3) of the voxels with flat indices ``index``.

        Bit-identical to ``index_to_world(flat_to_ijk(index))`` (same sums in
        the same order), one column at a time: no (n, 3) temporaries, whose
        fresh pages dominate on bands of millions of voxels.
        """
        idx = np.asarray(index, dtype=np.int64)
        ny, nz = self.shape[1], self.shape[2]
        i, rem = np.divmod(idx, ny * nz)
        j, k = np.divmod(rem, nz)
        q = [i.astype(np.float64), j.astype(np.float64), k.astype(np.float64)]
        lin, org = self.linear, self.origin
        out = np.empty((idx.shape[0], 3))
        for d in range(3):
            col = out[:, d]
            np.multiply(q[0], lin[d, 0], out=col)
            col += org[d]  # org + q0 a0 first, as index_to_world adds them
            col += q[1] * lin[d, 1]
            col += q[2] * lin[d, 2]
        return out

    def __repr__(self) -> str:
        sp = ", ".join(f"{s:.4g}" for s in self.spacing)
        return f"Grid(shape={self.shape}, spacing=({sp}), origin={np.round(self.origin, 6).tolist()})"


# ---------------------------------------------------------------- memory
def format_bytes(n: float) -> str:
    """Bytes as GiB (or MiB below 1 GiB) with one decimal: '64.0 GiB'."""
    if n >= 2**30:
        return f"{n / 2**30:.1f} GiB"
    return f"{n / 2**20:.1f} MiB"


def default_max_memory() -> int:
    """Default memory limit: half the physical memory (8 GiB if unknown)."""
    try:
        total = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (ValueError, OSError, AttributeError):
        total = 16 * 2**30
    return int(DEFAULT_MEMORY_FRACTION * total)


_UNITS = {"": 1, "b": 1, "k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}


def parse_memory_size(text: str | int | float) -> int:
    """Parse a memory size: a number of bytes or '500M', '8G', '8GiB', '1.5 GB' (binary units).

    Raises
    ------
    UsageError
        For anything else, or a size <= 0.
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        value = float(text)
    else:
        m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*", str(text))
        if not m:
            raise UsageError(f"cannot read the memory size {text!r} (use e.g. 500M, 8G, 16GiB)")
        value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not value > 0:
        raise UsageError(f"the memory limit must be positive, got {text!r}")
    return int(value)


def refuse_if_needed(need: int, limit: int | None, what: str, advice: str) -> int:
    """Raise DataError when ``need`` bytes exceed ``limit`` (default :func:`default_max_memory`); else return need.

    ``what`` names the allocation and ``advice`` the first remedy in the
    one-line message ("{what} would need 3.1 GiB (limit 2.0 GiB): {advice} or
    raise --max-memory").
    """
    limit = default_max_memory() if limit is None else int(limit)
    if need > limit:
        raise DataError(
            f"{what} would need {format_bytes(need)} (limit {format_bytes(limit)}): {advice} or raise --max-memory"
        )
    return need


def check_memory(grid: Grid, bytes_per_voxel: float, max_memory_bytes: int | None = None) -> int:
    """Refuse a dense per-voxel allocation that would exceed the memory limit.

    Call it *before* allocating ``grid.n_voxels * bytes_per_voxel`` bytes.

    Parameters
    ----------
    grid : Grid
    bytes_per_voxel : float
        Total bytes per voxel of the dense arrays about to be allocated
        (e.g. 8 for one float64 volume, 4 + 4 for a float32 and an int32).
    max_memory_bytes : int, optional
        The limit; default :func:`default_max_memory` (half the physical memory).

    Returns
    -------
    int
        The bytes needed.

    Raises
    ------
    DataError
        "the grid 2048×2048×2048 would need 64.0 GiB (limit 8.0 GiB): use a
        larger --voxel-size or raise --max-memory".
    """
    need = int(math.ceil(grid.n_voxels * float(bytes_per_voxel)))
    dims = "×".join(str(s) for s in grid.shape)
    return refuse_if_needed(need, max_memory_bytes, f"the grid {dims}", "use a larger --voxel-size")


# ---------------------------------------------------------------- construction
def sheet_separation(
    vertices: np.ndarray, faces: np.ndarray, max_faces: int = 50_000, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Distance from face centroids along +normal and -normal to the next sheet of the mesh.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    max_faces : int
        At most this many faces are sampled (uniformly, reproducibly).
    seed : int
        Seed of the sample.

    Returns
    -------
    outward : (k,) float64
        Gap on the side the normal points to, for the rays that hit something.
    inward : (k',) float64
        Same on the other side (a plate's thickness for a closed mesh).
    """
    v, f = check_mesh(vertices, faces)
    if len(f) > max_faces:
        f = f[np.sort(np.random.default_rng(seed).choice(len(f), max_faces, replace=False))]
    x = v[f]
    c = x.mean(axis=1)
    n = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    ln = np.sqrt(np.einsum("ij,ij->i", n, n))
    ok = ln > 0
    c, n = c[ok], n[ok] / ln[ok, None]
    scene = RayScene(v, np.asarray(faces, dtype=np.int64))
    out = []
    for sgn in (1.0, -1.0):
        t, prim = scene.first_hit(c, sgn * n, start=scene.eps)
        out.append(t[prim >= 0])
    return out[0], out[1]


@dataclass(frozen=True)
class PartThickness:
    """Thickness of each part (connected component) of a mesh: :func:`part_thickness`.

    Attributes
    ----------
    thickness : (#parts,) float64
        The ``percentile``-th area-weighted percentile of the inward thickness of
        each part's faces; NaN for a part with nothing measured (an open sheet
        whose rays escape).
    measured : (#parts,) int64
        Faces whose inward ray met the part again.
    percentile : float
    """

    thickness: np.ndarray
    measured: np.ndarray
    percentile: float

    def thinnest(self) -> tuple[int, float] | None:
        """(part, thickness) of the thinnest measured part, or None when none was measured."""
        ok = np.isfinite(self.thickness)
        if not ok.any():
            return None
        k = int(np.flatnonzero(ok)[np.argmin(self.thickness[ok])])
        return k, float(self.thickness[k])


def part_thickness(vertices: np.ndarray, faces: np.ndarray, percentile: float = THIN_PERCENTILE,
                   max_faces: int = THICKNESS_MAX_FACES, seed: int = 0) -> PartThickness:
    """How thick each part of a mesh is, measured inward from its faces.

    From each face's centroid a ray is cast into the part (against the
    normal; along it for a part whose signed volume is negative, i.e. that is
    oriented inside out) to the next face *of the same part*: other parts'
    faces on the way (parts pushed into each other) are stepped through.
    The distance is the local thickness; per part, the ``percentile``-th
    percentile of it weighted by face area (a low percentile: the thin region
    of a part, without the near-zero distances next to its sharp edges).

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    percentile : float in [0, 100]
    max_faces : int
        At most this many faces cast rays (a uniform, reproducible sample).
    seed : int

    Returns
    -------
    PartThickness
        Parts numbered as :func:`meshlevel.geometry.topology.connected_components` numbers them.
    """
    v, f = check_mesh(vertices, faces)
    if not 0.0 <= percentile <= 100.0:
        raise UsageError(f"the thickness percentile must be in [0, 100], got {percentile}")
    n_parts, labels = connected_components(f, len(v))
    part = labels[f[:, 0]]
    x = v[f]
    n = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    # signed volume per part: sum of x0 · (x1 × x2) / 6 over its faces
    vol = np.bincount(part, weights=np.einsum("ij,ij->i", x[:, 0], np.cross(x[:, 1], x[:, 2])), minlength=n_parts)
    ln = np.sqrt(np.einsum("ij,ij->i", n, n))
    rows = np.flatnonzero(ln > 0)
    if len(rows) > max_faces:
        rows = np.sort(np.random.default_rng(seed).choice(rows, max_faces, replace=False))
    inward = -np.where(vol[part[rows]] < 0, -1.0, 1.0)[:, None] * n[rows] / ln[rows, None]
    origin = x[rows].mean(axis=1)
    scene = RayScene(v, f)
    t = np.full(len(rows), np.nan)
    travelled = np.zeros(len(rows))
    live = np.arange(len(rows))
    for _ in range(16):          # rays through other parts: step past each hit, at most 16 of them
        if len(live) == 0:
            break
        d, hit = scene.first_hit(origin[live] + travelled[live, None] * inward[live], inward[live], start=scene.eps)
        met = hit >= 0
        own = met & (part[np.maximum(hit, 0)] == part[rows[live]])
        t[live[own]] = travelled[live[own]] + d[own]
        go = met & ~own
        travelled[live[go]] += d[go]
        live = live[go]
    ok = np.isfinite(t) & (t > 0)
    area = 0.5 * ln[rows]
    p, tk, a = part[rows][ok], t[ok], area[ok]
    measured = np.bincount(p, minlength=n_parts)
    thick = np.full(n_parts, np.nan)
    if len(p):
        order = np.lexsort((tk, p))             # by part, then thickness
        p, tk, a = p[order], tk[order], a[order]
        cum = np.cumsum(a)
        start = np.searchsorted(p, np.arange(n_parts), side="left")
        stop = np.searchsorted(p, np.arange(n_parts), side="right")
        has = stop > start
        before = np.where(start > 0, cum[np.maximum(start - 1, 0)], 0.0)
        total = np.where(has, cum[np.maximum(stop - 1, 0)] - before, 0.0)
        goal = before + percentile / 100.0 * total
        # the first face of each part at which the part's cumulative area reaches the goal
        k = np.minimum(np.searchsorted(cum, goal[has] * (1.0 - 1e-12), side="left"), stop[has] - 1)
        thick[has] = tk[np.maximum(k, start[has])]
    return PartThickness(thick, measured.astype(np.int64), float(percentile))


def thin_voxel_size(vertices: np.ndarray, faces: np.ndarray, voxels: float = THIN_VOXELS,
                    thickness: PartThickness | None = None) -> tuple[float, str]:
    """``voxels`` voxels across the thinnest part (:func:`part_thickness`): the voxel size and the reason.

    Raises DataError when no part has an inside to measure (every part an open sheet).
    """
    v, f = check_mesh(vertices, faces)
    th = part_thickness(v, f) if thickness is None else thickness
    thin = th.thinnest()
    if thin is None:
        raise DataError("--voxel-size auto-thin: no part of the mesh has an inside to measure (an open sheet has "
                        "no thickness); give a --voxel-size")
    k, t = thin
    n_parts = len(th.thickness)
    which = "the mesh" if n_parts == 1 else f"part {k + 1} of {n_parts}"
    h = t / float(voxels)
    return h, (f"voxel size {h:.4g} from auto-thin: {voxels:g} voxels across the thinnest part ({which}, "
               f"{th.percentile:g}th percentile thickness {t:.4g})")


STENCIL_BAND = 3.0


def default_voxel_size(vertices: np.ndarray, faces: np.ndarray, band: float = 3.0,
                       sheet_faces: np.ndarray | None = None) -> tuple[float, str]:
    """The default voxel size of :func:`grid_for_mesh` and the reason (module header).

    ``sheet_faces`` (#S by 3, default ``faces``) are the faces whose sheets the thin-feature rule
    measures: where parts pass through each other, the faces on the boundary of their union
    (sign.union_boundary_faces). Crossing sheets come arbitrarily close near their crossing, and a
    face buried inside another part is not on ψ = 0; neither is a thin feature.

    Returns
    -------
    h : float
    reason : str
        The candidates and which one won, for reports.
    """
    v, f = check_mesh(vertices, faces)
    used = np.flatnonzero(np.bincount(np.asarray(f).ravel()))  # sorted used vertices; np.unique hashes slowly
    ext = np.ptp(v[used], axis=0)
    L = float(ext.max())
    e = np.concatenate([v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 1]], v[f[:, 0]] - v[f[:, 2]]])
    el = np.sqrt(np.einsum("ij,ij->i", e, e))
    el = el[el > 0]
    if L <= 0 or el.size == 0:
        raise DataError("the mesh has zero extent: all its vertices coincide")
    h_edge = float(np.median(el))
    cands = {"median edge length": h_edge,
             f"1/{MIN_DEFAULT_RESOLUTION} of the longest side": L / MIN_DEFAULT_RESOLUTION}
    try:
        out, inn = sheet_separation(v, f if sheet_faces is None else sheet_faces)
        sep = np.concatenate([out, inn])
        sep = sep[sep > 0]
    except ImportError:  # pragma: no cover - embreex is a dependency
        sep = np.zeros(0)
    if sep.size:
        t5 = float(np.percentile(sep, THIN_PERCENTILE))
        cands[f"thin features: {THIN_PERCENTILE:g}th percentile sheet separation {t5:.4g} / (2 x band {band:g})"] = (
            t5 / (2.0 * band)
        )
    name = min(cands, key=cands.get)
    h = cands[name]
    reason = f"voxel size {h:.4g} from the {name}"
    floor = L / MAX_DEFAULT_RESOLUTION
    if h < floor:
        h = floor
        reason += f", raised to {floor:.4g} (at most {MAX_DEFAULT_RESOLUTION} voxels along the longest side)"
    reason += f" (median edge {h_edge:.4g})"
    return float(h), reason


def grid_for_mesh(
    vertices: np.ndarray,
    faces: np.ndarray,
    voxel_size: float | None = None,
    resolution: int | None = None,
    margin_voxels: int | None = None,
    band: float = 3.0,
    sheet_faces: np.ndarray | None = None,
) -> Grid:
    """An axis-aligned isotropic grid around a mesh: bounding box plus margin.

    Parameters
    ----------
    vertices : (#V, 3) float
    faces : (#F, 3) int
    voxel_size : float or "auto-thin", optional
        Voxel edge in world units (``--voxel-size``), or AUTO_THIN: THIN_VOXELS
        voxels across the thinnest part (:func:`thin_voxel_size`).
    resolution : int, optional
        Voxels along the longest side of the *whole grid*, margins included
        (``--resolution``; "256³" means 256 here).  Exclusive with voxel_size.
    margin_voxels : int, optional
        Voxels added on each side of the bounding box; at least ``band + 2``
        (the default, rounded up) so that the band fits and the outside stays
        connected around the surface.
    band : float
        Half-width of the narrow band in voxels (only used for the margin and
        the default voxel size).
    sheet_faces : (#S, 3) int, optional
        The faces the default voxel size's thin-feature rule measures (:func:`default_voxel_size`).

    Returns
    -------
    Grid
        Voxel centres on a lattice of step h; the mesh's bounding box is
        centred in the grid.  ``description`` says how h was chosen.

    Raises
    ------
    UsageError
        Both voxel_size and resolution, non-positive values, a margin below
        band + 2, a resolution too small for the margins.
    DataError
        Empty mesh, NaN coordinates.
    """
    v, f = check_mesh(vertices, faces)
    if not band > 0 or not math.isfinite(band):
        raise UsageError(f"the band half-width must be a positive number of voxels, got {band}")
    need_margin = int(math.ceil(band)) + 2
    if margin_voxels is None:
        margin = need_margin
    else:
        margin = int(margin_voxels)
        if margin < band + 2:
            raise UsageError(f"the grid margin must be at least band + 2 = {band + 2:g} voxels, got {margin_voxels}")
    used = np.flatnonzero(np.bincount(np.asarray(f).ravel()))  # sorted used vertices; np.unique hashes slowly
    lo, hi = v[used].min(axis=0), v[used].max(axis=0)
    ext = hi - lo
    L = float(ext.max())
    if voxel_size is not None and resolution is not None:
        raise UsageError("give either --voxel-size or --resolution, not both")
    if isinstance(voxel_size, str):
        if voxel_size != AUTO_THIN:
            raise UsageError(f"--voxel-size must be a number or {AUTO_THIN}, got {voxel_size!r}")
        h, why = thin_voxel_size(v, f)
    elif voxel_size is not None:
        h = float(voxel_size)
        if not (h > 0 and math.isfinite(h)):
            raise UsageError(f"--voxel-size must be positive, got {voxel_size}")
        why = f"voxel size {h:.4g} given"
    elif resolution is not None:
        res = int(resolution)
        inner = res - 1 - 2 * margin
        if inner < 1:
            raise UsageError(
                f"--resolution must be at least {2 * margin + 2} with a margin of {margin} voxels, got {resolution}"
            )
        if L <= 0:
            raise DataError("the mesh has zero extent: all its vertices coincide")
        h = L / inner
        why = f"voxel size {h:.4g} = longest side {L:.4g} / {inner} ({res} voxels with the margins)"
    else:
        # sheets are kept apart for the 3-voxel reach of the 3-D stencils, whatever the band: a wider
        # band only carries interpolation stencils (closest-point method), and halving h for it would
        # cost 8× the voxels
        h, why = default_voxel_size(v, f, band=min(band, STENCIL_BAND), sheet_faces=sheet_faces)
    # Number of steps to cover each extent (a hair of tolerance so that an
    # exact multiple does not gain a voxel from rounding).
    steps = np.ceil(ext / h * (1.0 - 1e-12) - 1e-9).astype(np.int64)
    steps = np.maximum(steps, 0)
    shape = steps + 1 + 2 * margin
    centre = 0.5 * (lo + hi)
    origin = centre - 0.5 * h * (shape - 1)
    affine = np.eye(4)
    affine[:3, :3] *= h
    affine[:3, 3] = origin
    dims = "×".join(str(int(s)) for s in shape)
    return Grid(tuple(int(s) for s in shape), affine, description=f"{dims} grid, {why}, margin {margin} voxels")


def grid_like(affine: np.ndarray, shape: tuple[int, int, int] | np.ndarray) -> Grid:
    """The exact grid of a reference volume (``--like``).

    Parameters
    ----------
    affine : (4, 4) float
        Voxel index -> world, as stored in the NIfTI header (may be oblique,
        anisotropic, or flip axes).
    shape : 3 ints
        The volume's spatial dimensions (extra dimensions are dropped).

    Returns
    -------
    Grid

    Raises
    ------
    DataError
        Non-finite or singular affine, or a last row other than [0, 0, 0, 1].
    """
    shape = tuple(int(s) for s in np.asarray(shape).ravel()[:3])
    if len(shape) != 3:
        raise UsageError(f"the reference volume needs three spatial dimensions, got {shape}")
    return Grid(shape, np.asarray(affine, dtype=np.float64), description="grid of the reference volume")
