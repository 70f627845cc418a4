"""Level-set files: ``.npz`` (everything) and NIfTI (ψ plus one volume per field).

read_levelset(path) -> LevelSet, write_levelset(ls, path)

.npz keys
    ``psi`` (nx, ny, nz) float32, ψ everywhere (clamped outside the band);
    ``psi_band`` (#B,) float64, the exact band values; ``band_index`` (#B,)
    int64 flat C-order indices of the band voxels; ``affine`` (4, 4);
    ``band`` (); ``closest_face`` (#B,) int64 and ``closest_bary`` (#B, 3)
    (if known); ``field:NAME`` (#B,) or (#B, C): each field on the band
    only, aligned with ``band_index`` (``LevelSet.dense_field`` expands it
    with NaN elsewhere, channels last); ``meta``: JSON with kinds,
    provenance and the format version. Not compressed: a 256³ volume writes
    in a fraction of a second.
NIfTI
    ψ (float32) in the named file with the affine in its header (sform and
    qform) and ``meshlevel band=W`` in ``descrip``; each field beside it as
    ``<stem>.<field>.nii.gz``, dense with NaN outside the band (4-D for
    several channels). Reading a NIfTI level set finds those siblings.

Known bugs: NIfTI cannot carry the closest-triangle table, so a level set
read from NIfTI has none (fields can still be smoothed; re-extension from
the mesh needs the .npz); ψ in NIfTI is float32 (≈ 1e-7 relative).
"""

from __future__ import annotations

import glob
import json
import os
import zipfile

import numpy as np

from ..errors import DataError, UsageError
from ..levelset import LevelSet
from ._common import check_input_file
from .atomic import atomic_output

FORMAT_VERSION = 1


def _stem(path: str) -> str:
    base = os.path.basename(path)
    for suf in (".nii.gz", ".nii", ".npz"):
        if base.lower().endswith(suf):
            return base[: -len(suf)]
    return base


def levelset_files(path: str, field_names) -> list[str]:
    """Every file :func:`write_levelset` writes for ``path``: the file itself and, for NIfTI, one
    ``STEM.NAME.nii.gz`` beside it per field (a NIfTI holds one volume)."""
    low = path.lower()
    if not low.endswith((".nii", ".nii.gz")):
        return [path]
    folder = os.path.dirname(os.path.abspath(path))
    return [path] + [os.path.join(folder, f"{_stem(path)}.{name}.nii.gz") for name in field_names]


def write_levelset(ls: LevelSet, path: str) -> None:
    """Write a level set to ``.npz`` or NIfTI (see module header), atomically."""
    low = path.lower()
    if low.endswith(".npz"):
        arrays = {
            "psi": ls.psi,                      # stored as float32, converted chunk by chunk
            "psi_band": ls.psi.reshape(-1)[ls.band_index],
            "band_index": ls.band_index,
            "affine": ls.affine,
            "band": np.float64(ls.band),
        }
        if ls.closest_face is not None:
            arrays["closest_face"] = ls.closest_face
            arrays["closest_bary"] = ls.closest_bary
        for name, v in ls.fields.items():
            arrays[f"field:{name}"] = v
        meta = {"format": "meshlevel-levelset", "version": FORMAT_VERSION, "kinds": ls.kinds, "provenance": ls.provenance}
        arrays["meta"] = np.array(json.dumps(meta, default=str))
        with atomic_output(path) as tmp:
            with open(tmp, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
                for name, a in arrays.items():
                    _write_member(zf, name, a, np.float32 if name == "psi" else None)
    elif low.endswith((".nii", ".nii.gz")):
        import nibabel as nib

        def image(data: np.ndarray):
            img = nib.Nifti1Image(data.astype(np.float32), ls.affine)
            img.header.set_sform(ls.affine, code=2)
            img.header.set_qform(ls.affine, code=2)
            img.header["descrip"] = f"meshlevel band={ls.band:g}".encode()
            img.header.set_xyzt_units("mm")
            return img

        files = levelset_files(path, list(ls.fields))
        outputs = [(path, ls.psi)] + [(f, ls.dense_field(name)) for f, name in zip(files[1:], ls.fields)]
        # write every file to its temporary name first, so that a failure leaves none behind
        from contextlib import ExitStack

        with ExitStack() as stack:
            for target, data in outputs:
                tmp = stack.enter_context(atomic_output(target))
                nib.save(image(data), tmp)
    else:
        raise UsageError(f"unknown level-set format for {path} (use .npz, .nii or .nii.gz)")


#: Bytes per write of an .npz member.
_CHUNK = 1 << 22


def _write_member(zf: zipfile.ZipFile, name: str, array, dtype=None) -> None:
    """``name``.npy in an uncompressed zip, as np.savez writes it, from the array's own memory.

    np.savez copies each array into fresh 16 MB buffers (tobytes), and ψ would need a float32 copy of
    the whole box first; fresh pages are what a write costs on a VM (64 MB of ψ: 0.14 s to convert,
    against 0.03 s to write). Here the data goes out in 4 MB slices of the array, and a conversion to
    ``dtype`` goes through one 4 MB buffer.
    """
    a = np.asarray(array)
    out = a.dtype if dtype is None else np.dtype(dtype)
    header = {"descr": np.lib.format.dtype_to_descr(out), "fortran_order": False, "shape": a.shape}
    with zf.open(name + ".npy", "w", force_zip64=True) as fid:
        try:
            np.lib.format.write_array_header_1_0(fid, header)
        except ValueError:  # a header too long for format 1.0
            np.lib.format.write_array_header_2_0(fid, header)
        if a.dtype.kind not in "biuf" or not a.dtype.isnative or a.size * a.itemsize <= _CHUNK:
            fid.write(np.ascontiguousarray(a, dtype=out).tobytes())
            return
        flat = np.ascontiguousarray(a).reshape(-1)
        if out == a.dtype:
            data = memoryview(flat).cast("B")
            for i in range(0, len(data), _CHUNK):
                fid.write(data[i:i + _CHUNK])
            return
        step = max(1, _CHUNK // out.itemsize)
        buf = np.empty(min(step, flat.size), dtype=out)
        for i in range(0, flat.size, step):
            part = flat[i:i + step]
            chunk = buf[: len(part)]
            np.copyto(chunk, part, casting="same_kind")
            fid.write(memoryview(chunk).cast("B"))


class _NpzMembers:
    """The arrays of an .npz, those stored uncompressed mapped from the file (copy-on-write) rather
    than read: the closest-triangle table (a third of the file) costs nothing unless used, and ψ is
    converted straight from the page cache. Compressed members are read by np.load."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._npz = np.load(path, allow_pickle=False)
        self.files = self._npz.files
        self._where = {}
        with zipfile.ZipFile(path) as zf, open(path, "rb") as f:
            for info in zf.infolist():
                if info.compress_type != zipfile.ZIP_STORED or not info.filename.endswith(".npy"):
                    continue
                f.seek(info.header_offset)
                local = f.read(30)
                if local[:4] != b"PK\x03\x04":
                    continue
                start = info.header_offset + 30 + int.from_bytes(local[26:28], "little") + int.from_bytes(local[28:30], "little")
                f.seek(start)
                version = np.lib.format.read_magic(f)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(f)
                elif version == (2, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(f)
                else:
                    continue
                if dtype.hasobject:
                    continue
                self._where[info.filename[:-4]] = (f.tell(), shape, fortran, dtype)

    def __contains__(self, key: str) -> bool:
        return key in self.files

    def __getitem__(self, key: str) -> np.ndarray:
        where = self._where.get(key)
        if where is None or int(np.prod(where[1])) == 0:
            return self._npz[key]
        offset, shape, fortran, dtype = where
        try:
            return np.asarray(np.memmap(self.path, dtype=dtype, mode="c", offset=offset, shape=shape,
                                        order="F" if fortran else "C"))
        except (OSError, ValueError):  # a file system without mmap, a short file: read it the plain way
            return self._npz[key]


def read_levelset(path: str) -> LevelSet:
    """Read a level set written by :func:`write_levelset` (or any NIfTI distance volume)."""
    check_input_file(path)
    low = path.lower()
    if low.endswith(".npz"):
        try:
            z = _NpzMembers(path)
            meta = json.loads(str(z["meta"])) if "meta" in z else {}
            psi = z["psi"].astype(np.float64)
            band_index = z["band_index"].astype(np.int64, copy=False)  # no copies of what is already right
            if "psi_band" in z:
                psi.reshape(-1)[band_index] = z["psi_band"]
            fields = {k[6:]: z[k].astype(np.float64, copy=False) for k in z.files if k.startswith("field:")}
            ls = LevelSet(
                psi=psi, affine=z["affine"], band=float(z["band"]), band_index=band_index, fields=fields,
                kinds=meta.get("kinds", {}),
                closest_face=z["closest_face"].astype(np.int64, copy=False) if "closest_face" in z else None,
                closest_bary=z["closest_bary"].astype(np.float64, copy=False) if "closest_bary" in z else None,
                provenance=meta.get("provenance", {}),
            )
        except (KeyError, ValueError, OSError, EOFError, zipfile.BadZipFile) as err:
            raise DataError(f"{path} is not a meshlevel level set ({type(err).__name__}: {err})") from None
        return ls
    if low.endswith((".nii", ".nii.gz")):
        import nibabel as nib

        try:
            img = nib.load(path)
            psi = np.asarray(img.dataobj, dtype=np.float64)
        except Exception as err:  # nibabel raises many kinds for a bad file
            raise DataError(f"cannot read {path} as NIfTI: {err}") from None
        if psi.ndim == 4 and psi.shape[3] == 1:
            psi = psi[..., 0]
        if psi.ndim != 3:
            raise DataError(f"{path}: a level set is a 3-D volume, got shape {psi.shape}")
        affine = img.affine
        descrip = img.header["descrip"].item().rstrip(b"\x00").decode(errors="ignore")
        band = 3.0
        if "band=" in descrip:
            try:
                band = float(descrip.split("band=")[1].split()[0])
            except ValueError:
                pass
        h = float(np.linalg.norm(affine[:3, :3], axis=0).max())
        band_index = np.flatnonzero(np.abs(psi).reshape(-1) <= band * h)
        folder = os.path.dirname(os.path.abspath(path))
        stem = _stem(path)
        fields = {}
        for f in sorted(glob.glob(os.path.join(glob.escape(folder), glob.escape(stem) + ".*.nii.gz"))):
            name = os.path.basename(f)[len(stem) + 1 : -len(".nii.gz")]
            data = np.asarray(nib.load(f).dataobj, dtype=np.float64)
            if data.shape[:3] != psi.shape:
                raise DataError(f"field volume {f} has shape {data.shape[:3]}, ψ has {psi.shape}")
            flat = data.reshape(int(np.prod(psi.shape)), -1)[band_index]
            fields[name] = flat[:, 0] if flat.shape[1] == 1 else flat
        return LevelSet(psi=psi, affine=affine, band=band, band_index=band_index, fields=fields,
                        provenance={"source": os.path.abspath(path)})
    raise UsageError(f"unknown level-set format for {path} (use .npz, .nii or .nii.gz)")
