"""The implicit representation: a signed distance on a voxel grid, data in a narrow band.

A LevelSet holds ψ densely (exact in the band, clamped to ±(W+1)h outside),
the voxel-to-world affine, and per-band-voxel data: the fields, and for
each band voxel the closest triangle and barycentric coordinates of its
closest point on the source mesh (so fields can be re-extended later
without the mesh). Band data are stored sparsely (#B values, channels last),
so memory grows with the band, not the box; `dense_field` expands one field
with NaN outside the band, as the files store it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import DataError


@dataclass
class LevelSet:
    """Signed distance ψ and band data.

    Attributes
    ----------
    psi : (nx, ny, nz) float64
        Signed distance in world units, negative inside.
    affine : (4, 4) float64
        Voxel index (i, j, k, 1) → world (x, y, z, 1).
    band : float
        Half-width W of the band, in voxels (of the largest spacing h).
    band_index : (#B,) int64
        Sorted flat (C-order) indices of the band voxels.
    fields : dict name -> (#B,) or (#B, C) float64
    kinds : dict name -> "scalar" | "vector" | "rgb"
    closest_face : (#B,) int64 or None
    closest_bary : (#B, 3) float64 or None
    provenance : dict (source file, its hash, options, version)
    """

    psi: np.ndarray
    affine: np.ndarray
    band: float
    band_index: np.ndarray
    fields: dict = field(default_factory=dict)
    kinds: dict = field(default_factory=dict)
    closest_face: np.ndarray | None = None
    closest_bary: np.ndarray | None = None
    provenance: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.psi = np.asarray(self.psi, dtype=np.float64)
        self.affine = np.asarray(self.affine, dtype=np.float64)
        self.band_index = np.asarray(self.band_index, dtype=np.int64)
        if self.psi.ndim != 3:
            raise DataError(f"ψ must be a 3-D volume, got shape {self.psi.shape}")
        if self.affine.shape != (4, 4):
            raise DataError(f"the affine must be 4×4, got {self.affine.shape}")
        for name, v in self.fields.items():
            if v.shape[0] != self.band_index.shape[0]:
                raise DataError(f"field '{name}' has {v.shape[0]} band values "
                                f"for {self.band_index.shape[0]} band voxels")

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.psi.shape)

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
        out = np.full((int(np.prod(self.shape)),) + C, fill, dtype=np.float64)
        out[self.band_index] = v
        return out.reshape(self.shape + C)
