"""NIfTI volumes as meshlevel reads them: nibabel's image, checked before any voxel is read.

load_nifti(path) -> nibabel image; is_cifti_name(path); cifti_error(path)

Checks (each a one-line error naming the file)
    * CIFTI-2 (``.dtseries.nii``, ``.dscalar.nii``, ... or any NIfTI-2 file
      nibabel recognises as CIFTI by its extension): UsageError — CIFTI
      holds data on surface vertices and voxels through a brain-model
      table, not a voxel grid with an affine (meshlevel.io.cifti reads it);
    * the voxel-to-world affine: finite and invertible
      (meshlevel.geometry.levelset.check_affine; DataError);
    * the declared volume: at most 4 dimensions (3-D, or a 4-D series) with
      no zero extent, and one 3-D volume's float64 size within the memory
      limit (DataError).
A NIfTI file is one file (``.nii``/``.nii.gz``): nibabel reads a
``.hdr``/``.img`` pair only when given the ``.hdr`` name, which meshlevel
does not accept, so a NIfTI input reads no other file.
"""

from __future__ import annotations

import numpy as np

from ..errors import DataError, UsageError
from ..geometry.levelset import check_affine
from ._common import check_declared_size, check_input_file, quiet_nibabel
from .cifti_names import is_cifti_name


def cifti_error(path: str) -> UsageError:
    """The one-line refusal of a CIFTI file."""
    return UsageError(f"{path} is a CIFTI file, not a mesh, per-vertex data or a volume: smooth a dense "
                      "CIFTI file (.dtseries.nii, .dscalar.nii) as INPUT with --left-surface/--right-surface")


def load_nifti(path: str):
    """nibabel's image of a NIfTI-1/2 file, checked as the module docstring says, voxels not read.

    Returns
    -------
    nibabel.Nifti1Image or nibabel.Nifti2Image
        ``img.affine`` finite and invertible; ``img.shape`` 3-D or 4-D.

    Raises
    ------
    UsageError
        A missing file, or a CIFTI file.
    DataError
        A file nibabel cannot read, or one the checks refuse.
    """
    import nibabel as nib

    check_input_file(path)
    if is_cifti_name(path):
        raise cifti_error(path)
    try:
        with quiet_nibabel():
            img = nib.load(path)
    except Exception as err:  # nibabel raises many kinds for a bad file
        raise DataError(f"cannot read {path} as NIfTI: {' '.join(str(err).split())[:200]}") from None
    if isinstance(img, nib.cifti2.Cifti2Image):
        raise cifti_error(path)
    if not isinstance(img, (nib.Nifti1Image, nib.Nifti2Image)):
        raise DataError(f"{path} is not a NIfTI image ({type(img).__name__})")
    shape = tuple(int(s) for s in img.shape)
    core = shape[:4] if all(s == 1 for s in shape[4:]) else shape
    if not 3 <= len(core) <= 4:
        raise DataError(f"{path}: a volume is 3-D or a 4-D series, got shape {shape}")
    if any(s <= 0 for s in shape):
        raise DataError(f"{path}: the volume's shape {shape} has an empty dimension")
    # one 3-D volume is read at a time (a 4-D series volume by volume), as float64
    check_declared_size(path, int(np.prod(shape[:3], dtype=object)), 8, "its header")
    check_affine(img.affine, path)
    return img
