"""The implicit representation: a signed distance on a voxel grid, data in a narrow band.

A LevelSet keeps the band only: ψ at the band voxels (exact), their sorted
flat indices, the voxel-to-world affine and the box shape, and per band
voxel the fields and the closest triangle and barycentric coordinates of the
closest point on the source mesh (so fields can be re-extended later with
the mesh). Memory grows with the band, not the box.

Outside the band ψ is ±(W+1)h by contract, its sign recomputed from the
band's signs (geometry.outside.fill_signs: each region of non-band voxels
takes the sign of the band voxels around it) or, for a level set built from
a dense ψ or read from a file that stores them, from packed sign bits (one
bit per box voxel). ``ls.psi`` expands the dense (nx, ny, nz) volume on
first use and keeps it (``release_dense`` drops it); dense consumers (the
NIfTI writer, ``dense_field``, marching cubes of a level set given densely)
use it, the band code uses ``psi_band``.

Storage types (the narrowest that keep every result): ψ float64 (the
closest points x − ψ∇ψ need it), band_index int64 in memory (int32 on disk
when the box allows), closest_face int32 (int64 beyond 2³¹ faces), the
barycentric coordinates as the two float64 weights (v, w) of the triangle's
second and third corners, the first recomputed as max(1 − v − w, 0): the
closest-point routines compute it exactly so, except on the edge opposite
the first corner, where they return 0 and the formula returns 0 or one
rounding error (≤ 1.2e-16) instead.

See also: meshlevel.io.levelset (files), meshlevel.geometry.band_index
(box → band positions), meshlevel.convert.pipeline (builds one from a mesh).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DataError
from .grid import refuse_if_needed
from .outside import band_signs, fill_signs

__all__ = ["LevelSet", "BandPsi", "check_affine"]

#: An affine whose columns span less than this fraction of the volume of their lengths is singular
#: (axes parallel to within about 1e-9 radians): no grid, and no inverse to map world points into it.
_SINGULAR = 1e-9


def check_affine(affine, what: str | None = None) -> np.ndarray:
    """The (4, 4) float64 voxel-to-world affine, or DataError (its message begins with ``what``: a file).

    Refused: another shape, NaN or infinite entries, and a singular map: a zero column, or
    columns so close to parallel that ``|det A| <= 1e-9 |a0| |a1| |a2|`` (A the upper-left
    3 × 3, a_i its columns: voxel steps of no volume).
    """
    head = f"{what}: " if what else ""
    a = np.asarray(affine, dtype=np.float64)
    if a.shape != (4, 4):
        raise DataError(f"{head}the affine must be 4×4, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise DataError(f"{head}the voxel-to-world affine holds NaN or infinite values")
    lin = a[:3, :3]
    lengths = np.linalg.norm(lin, axis=0)
    if not (lengths > 0).all() or abs(np.linalg.det(lin)) <= _SINGULAR * float(np.prod(lengths)):
        raise DataError(f"{head}the voxel-to-world affine is singular (voxel steps of length "
                        f"{', '.join(f'{x:.4g}' for x in lengths)} spanning no volume)")
    return a


@dataclass(frozen=True)
class BandPsi:
    """ψ given on the band only, for :class:`LevelSet`.

    Attributes
    ----------
    values : (#B,) float
        ψ at the band voxels, in the order of the level set's band_index.
    shape : 3 ints
        The box.
    outside_bits : (ceil(nx ny nz / 8),) uint8 or None
        ``np.packbits`` of ψ > 0 over the box (flat C order); None: the
        outside signs are recomputed from the band's.
    """

    values: np.ndarray
    shape: tuple
    outside_bits: np.ndarray | None = None


class LevelSet:
    """Signed distance ψ and band data, stored on the band.

    Parameters
    ----------
    psi : (nx, ny, nz) float, or BandPsi
        A dense ψ (negative inside): kept as ``ls.psi`` as given, its band
        values become ``psi_band`` and the signs of the rest packed sign
        bits. Or ψ on the band only (:class:`BandPsi`).
    affine : (4, 4) float
        Voxel index (i, j, k, 1) → world (x, y, z, 1).
    band : float
        Half-width W of the band, in voxels (of the largest spacing h).
    band_index : (#B,) int
        Sorted flat (C-order) indices of the band voxels.
    fields : dict name -> (#B,) or (#B, C) float64
    kinds : dict name -> "scalar" | "vector" | "rgb"
    closest_face : (#B,) int or None
    closest_bary : (#B, 3) float or None
        Stored as its last two columns (module header).
    provenance : dict (source file, its hash, options, version)

    Examples
    --------
    >>> import numpy as np
    >>> ls = LevelSet(BandPsi([-0.5], (3, 3, 3)), np.eye(4), 1.0, [13])
    >>> ls.psi[1, 1, 1], ls.psi[0, 0, 0]
    (-0.5, -2.0)
    """

    def __init__(self, psi, affine, band: float, band_index, fields: dict | None = None,
                 kinds: dict | None = None, closest_face=None, closest_bary=None,
                 provenance: dict | None = None) -> None:
        self.affine = check_affine(affine)
        self.band = float(band)
        if not (np.isfinite(self.band) and self.band > 0):
            raise DataError(f"the band half-width must be a positive number of voxels, got {band}")
        index = np.asarray(band_index)
        if index.size and index.dtype.kind not in "iu":
            raise DataError(f"band voxel indices must be integers, got {index.dtype}")
        if index.ndim != 1:
            raise DataError(f"band voxel indices must be (#B,), got shape {index.shape}")
        self.band_index = index.astype(np.int64, copy=False)
        self.fields = {} if fields is None else fields
        self.kinds = {} if kinds is None else kinds
        self.provenance = {} if provenance is None else provenance
        self._dense = None
        self._outside = None
        if isinstance(psi, BandPsi):
            self._shape = tuple(int(s) for s in psi.shape)
            if len(self._shape) != 3 or min(self._shape) < 1:
                raise DataError(f"ψ must be a 3-D volume of at least one voxel per axis, got shape {self._shape}")
            self.psi_band = np.asarray(psi.values, dtype=np.float64)
            if psi.outside_bits is not None:
                self._outside = np.asarray(psi.outside_bits, dtype=np.uint8)
                want = (self.n_voxels + 7) // 8
                if self._outside.shape != (want,):
                    raise DataError(f"the packed outside signs hold {self._outside.size} bytes, "
                                    f"the box {'×'.join(map(str, self._shape))} needs {want}")
        else:
            self.psi = psi
        if self.psi_band.shape != self.band_index.shape:
            raise DataError(f"{self.psi_band.shape[0]} band values of ψ for {self.band_index.shape[0]} band voxels")
        self.closest_face = closest_face
        self.closest_bary = closest_bary
        for name, v in self.fields.items():
            if v.shape[0] != self.band_index.shape[0]:
                raise DataError(f"field '{name}' has {v.shape[0]} band values "
                                f"for {self.band_index.shape[0]} band voxels")

    def validate(self) -> LevelSet:
        """Check what the constructor does not (it runs on every derived level set): a band of at least
        one voxel, its indices strictly increasing inside the box, ψ finite on the band, the closest-triangle table
        (non-negative triangles, finite weights) and the fields (numbers). Linear in the band;
        readers call it on what a file gives. Returns self; raises DataError."""
        b = self.band_index
        if not b.size:
            raise DataError(f"no voxel lies within the band (±{self.band:g} voxels of ψ = 0): the level set holds "
                            "no surface")
        if b.size:
            if b[0] < 0 or b[-1] >= self.n_voxels:
                raise DataError(f"band voxel indices range over [{int(b.min())}, {int(b.max())}], "
                                f"outside the box {'×'.join(map(str, self.shape))} (0 .. {self.n_voxels - 1})")
            if b.size > 1 and not bool((b[1:] > b[:-1]).all()):
                raise DataError("band voxel indices are not strictly increasing (sorted, each voxel once)")
        if not bool(np.isfinite(self.psi_band).all()):
            raise DataError(f"ψ is NaN or infinite at {int(np.count_nonzero(~np.isfinite(self.psi_band)))} of the "
                            f"{self.n_band} band voxels: not a signed distance")
        if self._face is not None and self._face.size and int(self._face.min()) < 0:
            raise DataError("the closest-triangle table holds negative triangle numbers")
        if self._bary_vw is not None and not bool(np.isfinite(self._bary_vw).all()):
            raise DataError("the closest-triangle table holds NaN or infinite barycentric weights")
        for name, v in self.fields.items():
            if np.asarray(v).dtype.kind not in "biuf":
                raise DataError(f"field '{name}' holds {np.asarray(v).dtype}, not numbers")
        return self

    # -- ψ ------------------------------------------------------------------
    @property
    def psi(self) -> np.ndarray:
        """(nx, ny, nz) float64 dense ψ: as given, or expanded from the band on first use (and kept)."""
        if self._dense is None:
            self._dense = self._expand()
        return self._dense

    @psi.setter
    def psi(self, value) -> None:
        dense = np.asarray(value, dtype=np.float64)
        if dense.ndim != 3:
            raise DataError(f"ψ must be a 3-D volume, got shape {dense.shape}")
        self._shape = tuple(int(s) for s in dense.shape)
        self._dense = dense
        self.psi_band = dense.reshape(-1)[self.band_index]
        self._outside = np.packbits(dense.reshape(-1) > 0)  # what the files keep of the rest

    @property
    def has_dense(self) -> bool:
        """Whether the dense ψ is in memory (given, or expanded by an earlier ``psi``)."""
        return self._dense is not None

    @property
    def outside_bits(self) -> np.ndarray | None:
        """Packed signs (ψ > 0) of the box, flat C order, or None when they follow from the band's."""
        return self._outside

    def release_dense(self) -> None:
        """Drop an expanded dense ψ (band values and sign bits keep everything the files keep)."""
        self._dense = None

    def _expand(self) -> np.ndarray:

        n = self.n_voxels
        value = (self.band + 1.0) * self.h
        dims = "×".join(map(str, self.shape))
        if self._outside is not None:
            refuse_if_needed(9 * n, None, f"the dense ψ of the grid {dims}", "write .npz rather than NIfTI")
            out = np.empty(n)
            step = 1 << 23  # a multiple of 8: whole bytes of the packed signs per slice
            for i in range(0, n, step):
                k = min(step, n - i)
                bits = np.unpackbits(self._outside[i // 8: (i + k + 7) // 8], count=k)
                np.multiply(bits, 2.0 * value, out=out[i:i + k])
                out[i:i + k] -= value
        else:
            refuse_if_needed(10 * n, None, f"the dense ψ of the grid {dims}", "write .npz rather than NIfTI")
            out = fill_signs(self.shape, self.band_index, band_signs(self.psi_band), value=value).reshape(-1)
        out[self.band_index] = self.psi_band
        return out.reshape(self.shape)

    # -- closest triangles ----------------------------------------------------
    @property
    def closest_bary(self) -> np.ndarray | None:
        """(#B, 3) float64 barycentric coordinates (u, v, w), u recomputed from the stored (v, w)."""
        vw = self._bary_vw
        if vw is None:
            return None
        out = np.empty((vw.shape[0], 3))
        out[:, 1:] = vw
        np.subtract(1.0, vw[:, 0], out=out[:, 0])
        out[:, 0] -= vw[:, 1]
        np.maximum(out[:, 0], 0.0, out=out[:, 0])
        return out

    @closest_bary.setter
    def closest_bary(self, value) -> None:
        if value is None:
            self._bary_vw = None
            return
        b = np.asarray(value, dtype=np.float64)
        if b.ndim != 2 or b.shape[1] not in (2, 3) or b.shape[0] != self.n_band:
            raise DataError(f"closest_bary must be ({self.n_band}, 3), got {b.shape}")
        self._bary_vw = np.ascontiguousarray(b[:, -2:])

    @property
    def closest_vw(self) -> np.ndarray | None:
        """(#B, 2) float64 the stored weights (v, w) of the closest triangle's second and third corners."""
        return self._bary_vw

    @property
    def closest_face(self) -> np.ndarray | None:
        """(#B,) closest triangle of each band voxel (int32, or int64 for meshes of 2³¹ faces or more)."""
        return self._face

    @closest_face.setter
    def closest_face(self, value) -> None:
        if value is None:
            self._face = None
            return
        f = np.asarray(value)
        if f.shape != (self.n_band,):
            raise DataError(f"closest_face must be ({self.n_band},), got {f.shape}")
        if f.size and f.dtype.kind not in "iu":
            raise DataError(f"closest_face must hold triangle numbers (integers), got {f.dtype}")
        small = f.size == 0 or (f.min() >= -(2**31) and f.max() < 2**31)
        self._face = f.astype(np.int32 if small else np.int64, copy=False)

    def with_fields(self, fields: dict, kinds: dict | None = None) -> LevelSet:
        """A level set sharing this one's ψ, band and closest triangles (no copies), with other fields."""
        out = LevelSet(BandPsi(self.psi_band, self.shape, self._outside), self.affine, self.band, self.band_index,
                       fields, dict(self.kinds) if kinds is None else kinds, None, None, dict(self.provenance))
        out._dense, out._face, out._bary_vw = self._dense, self._face, self._bary_vw
        return out

    # -- geometry -------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int, int]:
        return self._shape

    @property
    def n_voxels(self) -> int:
        return int(self._shape[0]) * int(self._shape[1]) * int(self._shape[2])

    @property
    def spacing(self) -> np.ndarray:
        """(3,) world length of one voxel step along each index axis."""
        return np.linalg.norm(self.affine[:3, :3], axis=0)

    @property
    def h(self) -> float:
        return float(self.spacing.max())

    @property
    def n_band(self) -> int:
        return int(self.band_index.shape[0])

    def band_ijk(self) -> np.ndarray:
        """(#B, 3) voxel indices of the band voxels (int64, read-only, cached while band_index is the same array)."""
        hit = self.__dict__.get("_band_ijk")
        if hit is not None and hit[0] is self.band_index:
            return hit[1]
        ijk = np.stack(np.unravel_index(self.band_index, self.shape), axis=1)
        ijk.setflags(write=False)
        self.__dict__["_band_ijk"] = (self.band_index, ijk)
        return ijk

    def index_to_world(self, ijk: np.ndarray) -> np.ndarray:
        return ijk @ self.affine[:3, :3].T + self.affine[:3, 3]

    def world_to_index(self, xyz: np.ndarray) -> np.ndarray:
        inv = np.linalg.inv(self.affine)
        return xyz @ inv[:3, :3].T + inv[:3, 3]

    def remember_band_points(self, points: np.ndarray) -> None:
        """Keep already computed (#B, 3) band-voxel world positions (convert has them) for band_points."""
        X = np.asarray(points, dtype=np.float64)
        if X.shape != (self.n_band, 3):
            raise ValueError(f"band points must be ({self.n_band}, 3), got {X.shape}")
        X.setflags(write=False)
        self.__dict__["_band_points"] = (self.band_index, self.affine, X)

    def band_points(self) -> np.ndarray:
        """(#B, 3) world coordinates of the band voxels (read-only, cached like band_ijk)."""
        hit = self.__dict__.get("_band_points")
        if hit is not None and hit[0] is self.band_index and hit[1] is self.affine:
            return hit[2]
        X = self.index_to_world(self.band_ijk().astype(np.float64))
        X.setflags(write=False)
        self.__dict__["_band_points"] = (self.band_index, self.affine, X)
        return X

    def kind(self, name: str) -> str:
        if name in self.kinds:
            return self.kinds[name]
        v = self.fields[name]
        return "scalar" if v.ndim == 1 else "vector"

    def dense_field(self, name: str, fill: float = np.nan) -> np.ndarray:
        """(nx, ny, nz) or (nx, ny, nz, C) volume of a field, ``fill`` outside the band."""
        v = self.fields[name]
        C = () if v.ndim == 1 else (v.shape[1],)
        out = np.full((self.n_voxels,) + C, fill, dtype=np.float64)
        out[self.band_index] = v
        return out.reshape(self.shape + C)
