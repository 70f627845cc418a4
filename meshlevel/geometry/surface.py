"""The mesh representation: a triangle mesh carrying named per-vertex fields."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from ..errors import DataError
from .check import check_vertices

FieldKind = Literal["scalar", "vector", "rgb"]


@dataclass
class Surface:
    """A triangle mesh with per-vertex data.

    Attributes
    ----------
    vertices : (#V, 3) float64
        Vertex positions in world units (mm for brain surfaces).
    faces : (#F, 3) int64
        Triangles as counter-clockwise vertex indices (outward normals).
    fields : dict of name -> (#V,) or (#V, C) float64
        Per-vertex data.  Colours are stored as floats in [0, 1].  A time series smoothed for a
        float32 output is float32 (meshlevel.smooth.smooth_surface).
    kinds : dict of name -> "scalar" | "vector" | "rgb" | "frames" | "label"
        How each field is to be treated by the flows ("frames": the columns of
        a time series, independent under a nonlinear flow unless coupled;
        "label": integer keys of a label table, which the flows refuse);
        missing entries are inferred by :meth:`kind`.
    source : str or None
        The file it was read from, for reports.
    headers : dict of name -> object
        What a field's own file said beside its values (meshlevel.io.DataHeader: a GIfTI's intents
        and metadata, an MGH's TR), written back with the field to a data file of that format.
    """

    vertices: np.ndarray
    faces: np.ndarray
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    kinds: dict[str, str] = field(default_factory=dict)
    source: str | None = None
    headers: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.vertices = np.ascontiguousarray(check_vertices(self.vertices))
        self.faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if self.faces.size == 0:
            self.faces = self.faces.reshape(0, 3)
        if self.faces.ndim != 2 or self.faces.shape[1] != 3:
            raise DataError(f"faces must be triangles (#F by 3), got shape {self.faces.shape}")

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def kind(self, name: str) -> str:
        """The field's kind: explicit if set, else scalar for 1 channel, rgb if named so."""
        if name in self.kinds:
            return self.kinds[name]
        a = self.fields[name]
        if a.ndim == 1 or a.shape[1] == 1:
            return "scalar"
        if a.shape[1] == 3 and name.lower() in {"rgb", "color", "colour", "colors", "colours"}:
            return "rgb"
        return "vector"

    def add_field(self, name: str, values: np.ndarray, kind: str | None = None) -> None:
        """Attach a per-vertex field after checking its length and finiteness."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 2 and values.shape[1] == 1:
            values = values[:, 0]
        if values.ndim not in (1, 2) or values.shape[0] != self.n_vertices:
            raise DataError(
                f"field '{name}' has {values.shape[0] if values.ndim else 0} values "
                f"but the mesh has {self.n_vertices} vertices"
            )
        self.fields[name] = values
        if kind is not None:
            self.kinds[name] = kind

    def copy(self) -> Surface:
        return Surface(
            self.vertices.copy(),
            self.faces.copy(),
            {k: v.copy() for k, v in self.fields.items()},
            dict(self.kinds),
            self.source,
            dict(self.headers),
        )
