"""The part of a surface a flow runs on: a region of interest (a cortex mask) less the vertices without data.

A cortical surface's medial wall carries no signal (zeros or NaN in fMRIPrep's and FreeSurfer's
outputs); smoothing across it mixes the wall into the cortex. As Workbench's ``-metric-smoothing
-roi``, FreeSurfer's ``mri_surf2surf --cortex`` and AFNI's ``SurfSmooth -c_mask`` do, the flow runs on
the sub-mesh of the domain's vertices: the triangles whose three corners are in the domain, with the
natural (no-flux) boundary at its border, so nothing flows across it. Vertices outside the domain
keep their input values, or become zero or NaN (``outside``); vertices of the domain on none of its
triangles (islands of one vertex) keep theirs.

restrict(surface, inside) -> (Surface, Domain)
    The sub-surface on the domain's triangles, its vertices renumbered, and how to go back.
Domain.extend(result, original, names, outside) -> Surface
    The original surface with the sub-surface's results at the domain's vertices.
missing_vertices(surface, names, missing) -> (#V,) bool
    Vertices whose data are declared missing: NaN in any column, or exactly zero in every column.

See also: meshlevel_cli (``--roi``, ``--missing``, ``--outside``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .errors import DataError, ParameterError
from .geometry.surface import Surface

#: What vertices outside the domain become.
OUTSIDE_CHOICES = ("keep", "zero", "nan")
#: Which values mean "no data" (``--missing``).
MISSING_CHOICES = ("nan", "zero")


@dataclass(frozen=True)
class Domain:
    """Where the flow ran: (#V,) bool masks of the original surface and the sub-surface's vertex map.

    Attributes
    ----------
    inside : (#V,) bool, the domain's vertices (region of interest less missing data)
    kept : (#D,) int64, the original index of each sub-surface vertex (domain vertices on a domain triangle)
    """

    inside: np.ndarray
    kept: np.ndarray

    @property
    def isolated(self) -> int:
        """Domain vertices on none of the domain's triangles: they keep their values."""
        return int(np.count_nonzero(self.inside)) - int(self.kept.size)

    def extend(self, result: Surface, original: Surface, names: Sequence[str], outside: str = "keep", *,
               reuse_original: bool = False) -> Surface:
        """``original`` (a copy) with ``result``'s fields ``names`` at the domain's vertices; outside the
        domain the input values (``keep``), zeros or NaN; the domain's isolated vertices keep theirs.

        ``reuse_original``: the fields ``names`` are written into ``original``'s own arrays where those are
        writable float64 (a caller that has no further use for them saves a copy of each); every other array
        is copied."""
        if outside not in OUTSIDE_CHOICES:
            raise ParameterError("outside", f"must be one of {', '.join(OUTSIDE_CHOICES)}, got {outside!r}")
        out = Surface(original.vertices.copy(), original.faces.copy(),
                      {k: (v if reuse_original and k in names and v.dtype == np.float64 and v.flags.writeable
                           else v.copy()) for k, v in original.fields.items()},
                      dict(original.kinds), original.source, dict(original.headers))
        for name in names:
            values = out.fields[name]
            if outside != "keep":
                values[~self.inside] = 0.0 if outside == "zero" else np.nan
            values[self.kept] = result.fields[name]
        return out

    def describe(self) -> dict:
        """For reports: the domain's vertices, those outside, the isolated ones, the sub-mesh's size."""
        return {"vertices": int(np.count_nonzero(self.inside)), "outside": int(np.count_nonzero(~self.inside)),
                "isolated": self.isolated, "smoothed_vertices": int(self.kept.size)}


def restrict(surface: Surface, inside: np.ndarray) -> tuple[Surface, Domain]:
    """The sub-surface of ``surface`` on the triangles whose three corners are ``inside``.

    Parameters
    ----------
    surface : Surface with #V vertices
    inside : (#V,) bool

    Returns
    -------
    sub : Surface, its vertices the domain's vertices on a domain triangle (in their original order), its
        fields and kinds those of ``surface`` there
    domain : Domain

    Raises
    ------
    DataError
        A mask of the wrong length, no vertex inside, or no triangle with its three corners inside.
    """
    inside = np.asarray(inside)
    if inside.shape != (surface.n_vertices,):
        raise DataError(f"the domain mask has {inside.size} values but the mesh has {surface.n_vertices} vertices")
    inside = inside.astype(bool)
    if not inside.any():
        raise DataError("the domain is empty: no vertex is inside")
    faces = surface.faces[np.all(inside[surface.faces], axis=1)]
    if faces.size == 0:
        raise DataError(f"the domain's {int(inside.sum())} vertices hold no triangle (all three corners inside): "
                        "nothing to smooth on")
    used = np.zeros(surface.n_vertices, dtype=bool)
    used[faces.ravel()] = True
    kept = np.flatnonzero(used)
    renumber = np.full(surface.n_vertices, -1, dtype=np.int64)
    renumber[kept] = np.arange(kept.size)
    sub = Surface(surface.vertices[kept], renumber[faces], {k: v[kept] for k, v in surface.fields.items()},
                  dict(surface.kinds), surface.source, dict(surface.headers))
    return sub, Domain(inside, kept)


@dataclass(frozen=True)
class DomainSpec:
    """Where a flow runs, as asked: a region of interest, missing data, what becomes of the rest.

    Attributes
    ----------
    roi : (#V,) bool or None, the region of interest (None: every vertex)
    missing : one of MISSING_CHOICES or None, values that mean no data (missing_vertices)
    outside : one of OUTSIDE_CHOICES, what vertices outside the domain become

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> u = np.where(V[:, 2] > -0.5, 1.0, np.nan)          # no data on a polar cap
    >>> s = Surface(V, F, {"u": u})
    >>> int(DomainSpec(missing="nan").inside(s, ["u"]).sum()) == int((V[:, 2] > -0.5).sum())
    True

    meshlevel.smooth_data(..., domain=DomainSpec(...)) smooths on it.
    """

    roi: np.ndarray | None = None
    missing: str | None = None
    outside: str = "keep"

    def __post_init__(self) -> None:
        if self.missing is not None and self.missing not in MISSING_CHOICES:
            raise ParameterError("missing", f"must be one of {', '.join(MISSING_CHOICES)}, got {self.missing!r}")
        if self.outside not in OUTSIDE_CHOICES:
            raise ParameterError("outside", f"must be one of {', '.join(OUTSIDE_CHOICES)}, got {self.outside!r}")

    def inside(self, surface: Surface, names: Sequence[str]) -> np.ndarray:
        """(#V,) bool: the region of interest less the vertices without data in the fields ``names``."""
        if self.roi is None:
            inside = np.ones(surface.n_vertices, dtype=bool)
        else:
            inside = np.asarray(self.roi)
            if inside.shape != (surface.n_vertices,):
                raise DataError(f"the region of interest has {inside.size} values but the mesh has "
                                f"{surface.n_vertices} vertices")
            inside = inside.astype(bool)
        if self.missing is not None:
            inside = inside & ~missing_vertices(surface, names, self.missing)
        return inside


def missing_vertices(surface: Surface, names: Sequence[str], missing: str) -> np.ndarray:
    """(#V,) bool: vertices without data in the fields ``names``: ``missing="nan"``, a NaN in any column of
    any of them; ``"zero"``, every column of every one of them exactly zero (Workbench's -fix-zeros)."""
    if missing not in MISSING_CHOICES:
        raise ParameterError("missing", f"must be one of {', '.join(MISSING_CHOICES)}, got {missing!r}")
    out = np.zeros(surface.n_vertices, dtype=bool) if missing == "nan" else np.ones(surface.n_vertices, dtype=bool)
    for name in names:
        v = surface.fields[name].reshape(surface.n_vertices, -1)
        if missing == "nan":
            out |= np.isnan(v).any(axis=1)
        else:
            out &= (v == 0).all(axis=1)
    return out
