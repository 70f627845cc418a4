"""CIFTI-2 file names: the endings Connectome Workbench gives its CIFTI types (NIfTI-2 files that are no
volume). The registry's CIFTI format (io.formats) lists these; the NIfTI reader refuses them by name."""

import os

#: Connectome Workbench's CIFTI-2 types (dense ones smoothed, dlabel read as labels only), lower-case.
CIFTI_SUFFIXES = (".dtseries.nii", ".dscalar.nii", ".dlabel.nii", ".dconn.nii", ".dpconn.nii", ".pconnseries.nii",
                  ".pconnscalar.nii", ".ptseries.nii", ".pscalar.nii", ".plabel.nii", ".pdconn.nii", ".pconn.nii",
                  ".dfan.nii", ".fibertemp.nii")


def is_cifti_name(path: str) -> bool:
    """Whether a file name ends like a CIFTI-2 file (``x.dscalar.nii``, ``x.dtseries.nii``, ``.gz`` too)."""
    low = os.path.basename(os.fspath(path)).lower()
    if low.endswith(".gz"):
        low = low[:-3]
    return low.endswith(CIFTI_SUFFIXES)
