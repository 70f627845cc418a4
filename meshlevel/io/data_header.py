"""What a per-vertex data file says beside its values, kept so that a result is written back in kind.

A BOLD run on the surface is read by the next tool of a pipeline through its header: a GIfTI's
intent (``NIFTI_INTENT_TIME_SERIES``), its file metadata (``TimeStep``, ``AnatomicalStructurePrimary``,
…) and each DataArray's name and metadata; an MGH's repetition time, flip angle, echo and inversion
times and its geometry. :class:`DataHeader` holds them as read (gifti.read_gifti_data_header,
freesurfer.read_mgh_header); the writers of the same format take one and copy it onto the values they
write, so a smoothed run keeps what the input said.

See also: meshlevel.io.read_field_and_header, meshlevel.io.write_field (``header=``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: NIfTI's intent code of label keys (a ``.label.gii``'s arrays).
NIFTI_INTENT_LABEL = 1002


@dataclass(frozen=True)
class GiftiArrayHeader:
    """One GIfTI DataArray's header: its NIfTI intent code, its metadata (name → value pairs, ``Name``
    among them) and how many columns of the field it holds (1 for a 1-D array, K for #V by K)."""

    intent: int
    meta: tuple[tuple[str, str], ...]
    columns: int


@dataclass(frozen=True)
class DataHeader:
    """The header of a per-vertex data file, as read.

    Attributes
    ----------
    format : "gifti" or "mgh" (meshlevel.io's data format names)
    columns : the field's columns (frames) in the file
    gifti_meta : the GIfTI file's metadata, name → value pairs (empty for MGH)
    gifti_arrays : one GiftiArrayHeader a data array, in file order (empty for MGH)
    mgh : nibabel's MGHHeader of the file (a copy), None for GIfTI
    """

    format: str
    columns: int
    gifti_meta: tuple[tuple[str, str], ...] = ()
    gifti_arrays: tuple[GiftiArrayHeader, ...] = ()
    mgh: Any = None

    @property
    def labels(self) -> bool:
        """Whether the file holds labels (a GIfTI data array of intent NIFTI_INTENT_LABEL)."""
        return any(a.intent == NIFTI_INTENT_LABEL for a in self.gifti_arrays)

    def fits(self, fmt: str, columns: int) -> bool:
        """Whether this header may be written with ``columns`` columns in format ``fmt``: the same
        format and as many columns (frames) as the file it came from."""
        return self.format == fmt and self.columns == columns

    def describe(self) -> dict:
        """For reports: the format, the columns, the GIfTI intents and file metadata, the MGH TR (ms)."""
        out: dict = {"format": self.format, "columns": self.columns}
        if self.format == "gifti":
            out["intents"] = sorted({a.intent for a in self.gifti_arrays})
            out["meta"] = dict(self.gifti_meta)
        if self.mgh is not None:
            out["tr"] = float(self.mgh["tr"])
        return out
