"""Level-set files: ``.npz`` (everything, on the band) and NIfTI (ψ plus one volume per field).

read_levelset(path) -> LevelSet, write_levelset(ls, path)

.npz keys (format version 2: the band only)
    ``psi_band`` (#B,) float64, ψ at the band voxels; ``band_index`` (#B,)
    their sorted flat C-order indices, int32 (int64 for boxes of 2³¹ voxels
    or more); ``shape`` (3,) int64 the box; ``affine`` (4, 4); ``band`` ();
    ``closest_face`` (#B,) int32 (int64 beyond 2³¹ faces) and
    ``closest_vw`` (#B, 2) float64, the barycentric weights of the closest
    triangle's second and third corners (the first is max(1 − v − w, 0):
    LevelSet); ``outside_bits`` (⌈nx ny nz / 8⌉,) uint8, np.packbits of
    ψ > 0 over the box, only for level sets given a dense ψ (those built
    from a mesh recompute the outside signs from the band's:
    convert.outside); ``field:NAME`` (#B,) or (#B, C): each field on the
    band, aligned with ``band_index``; ``meta``: JSON with kinds,
    provenance and the format version.  That is 32 bytes per band voxel
    (8 + 4 + 4 + 16) plus 8 per field channel, plus at most one bit per box
    voxel; outside the band ψ reads back as ±(W+1)h.  Members are stored,
    not compressed, so reading is a straight copy (checked by its CRC).
Version 1 (still read)
    ``psi`` (nx, ny, nz) float32 dense, ``psi_band`` float64, ``band_index``
    int64, ``closest_face`` int64, ``closest_bary`` (#B, 3) float64. The
    dense member is not read: its band values are ``psi_band`` and its
    outside signs those recomputed from the band's (how version 1 files
    were written).
NIfTI
    ψ (float32) in the named file with the affine in its header (sform and
    qform) and ``meshlevel band=W`` in ``descrip``; each field beside it as
    ``<stem>.<field>.nii.gz``, dense with NaN outside the band (4-D for
    several channels). Reading a NIfTI level set finds those siblings.

Why no other chunked format: HDF5 (h5py) or Zarr would add a dependency
for what the band layout already gives: files that grow with the band and
read at copy speed; their chunking and compression pay off for dense
volumes, and the dense volume is what this layout no longer stores. zlib
compression of the members (np.savez_compressed, still readable) saves
little on ψ and the weights (doubles of full precision) and costs a
decompression pass on every read.

Known bugs: NIfTI cannot carry the closest-triangle table, so a level set
read from NIfTI has none (fields can still be smoothed; re-extension from
the mesh needs the .npz); ψ in NIfTI is float32 (≈ 1e-7 relative). A dense
ψ given to a LevelSet keeps only its signs outside the band in the .npz.
"""

from __future__ import annotations

import glob
import json
import os
import zipfile

import numpy as np

from ..errors import DataError, UsageError
from ..levelset import BandPsi, LevelSet
from ._common import check_input_file
from .atomic import atomic_output

FORMAT_VERSION = 2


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
        small = ls.n_voxels < 2**31
        arrays = {
            "psi_band": ls.psi_band,
            "band_index": ls.band_index.astype(np.int32) if small else ls.band_index,
            "shape": np.asarray(ls.shape, dtype=np.int64),
            "affine": ls.affine,
            "band": np.float64(ls.band),
        }
        if ls.closest_face is not None and ls.closest_vw is not None:
            arrays["closest_face"] = ls.closest_face
            arrays["closest_vw"] = ls.closest_vw
        if ls.outside_bits is not None:
            arrays["outside_bits"] = ls.outside_bits
        for name, v in ls.fields.items():
            arrays[f"field:{name}"] = v
        meta = {"format": "meshlevel-levelset", "version": FORMAT_VERSION, "kinds": ls.kinds,
                "provenance": ls.provenance}
        arrays["meta"] = np.array(json.dumps(meta, default=str))
        with atomic_output(path) as tmp, open(tmp, "wb") as f, \
                zipfile.ZipFile(f, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
            for name, a in arrays.items():
                _write_member(zf, name, a)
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
    the whole box first; touching fresh pages costs more than the write itself. Here the data goes out
    in 4 MB slices of the array, and a conversion to ``dtype`` goes through one 4 MB buffer.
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


def _npz_members(zf: zipfile.ZipFile) -> set[str]:
    """Names of the arrays of an open .npz (members ``NAME.npy``)."""
    return {n[:-4] for n in zf.namelist() if n.endswith(".npy")}


def _read_member(zf: zipfile.ZipFile, name: str, dtype=None) -> np.ndarray:
    """Array ``name`` of an open .npz, read with np.lib.format from ``ZipFile.open``.

    Stored or deflated members alike; zipfile checks each member's CRC as its
    last byte is read.  With ``dtype`` (ψ: float32 on disk, float64 in
    memory) the values are converted through one ``_CHUNK``-byte buffer
    straight into the result, instead of reading the whole stored array and
    then converting a copy of it; without (or with the stored type) the bytes
    go straight into the result.  numpy offers no memory map of a zip member
    (and zipfile no documented data offset), so members are read, not mapped.
    """
    with zf.open(name + ".npy") as fp:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, fortran, stored = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, fortran, stored = np.lib.format.read_array_header_2_0(fp)
        else:
            raise ValueError(f"member {name}: .npy format version {version} is not one we write")
        if stored.kind == "U" and dtype is None:  # the JSON meta
            count = int(np.prod(shape))
            return np.frombuffer(fp.read(count * stored.itemsize), dtype=stored).reshape(shape).copy()
        if stored.hasobject or stored.kind not in "biuf":
            raise ValueError(f"member {name} holds {stored}, not numbers")
        if dtype is None or np.dtype(dtype) == stored:  # straight into the result, 4 MB at a time
            out = np.empty(shape, dtype=stored, order="F" if fortran else "C")
            raw = memoryview(out.reshape(-1, order="A")).cast("B")
            got = 0
            while got < len(raw):
                n = fp.readinto(raw[got:got + _CHUNK])
                if not n:
                    raise EOFError(f"member {name} ends after {got} bytes of data")
                got += n
            return out
        out = np.empty(shape, dtype=dtype, order="F" if fortran else "C")
        flat = out.reshape(-1, order="F" if fortran else "C")  # a view: out is contiguous in that order
        step = max(1, _CHUNK // stored.itemsize)
        buf = np.empty(min(step, flat.size), dtype=stored)
        raw = memoryview(buf).cast("B")
        for i in range(0, flat.size, step):
            k = min(step, flat.size - i)
            want = k * stored.itemsize
            got = 0
            while got < want:
                n = fp.readinto(raw[got:want])
                if not n:
                    raise EOFError(f"member {name} ends after {i * stored.itemsize + got} bytes of data")
                got += n
            flat[i : i + k] = buf[:k]
        return out


def _member_shape(zf: zipfile.ZipFile, name: str) -> tuple[int, ...]:
    """The shape in the .npy header of member ``name``, without reading its data."""
    with zf.open(name + ".npy") as fp:
        version = np.lib.format.read_magic(fp)
        if version == (1, 0):
            shape, _, _ = np.lib.format.read_array_header_1_0(fp)
        elif version == (2, 0):
            shape, _, _ = np.lib.format.read_array_header_2_0(fp)
        else:
            raise ValueError(f"member {name}: .npy format version {version} is not one we write")
    return tuple(int(x) for x in shape)


def read_levelset(path: str) -> LevelSet:
    """Read a level set written by :func:`write_levelset` (or any NIfTI distance volume)."""
    check_input_file(path)
    low = path.lower()
    if low.endswith(".npz"):
        try:
            with zipfile.ZipFile(path) as zf:
                names = _npz_members(zf)

                def member(key: str, dtype=None) -> np.ndarray:
                    return _read_member(zf, key, dtype)

                meta = json.loads(str(member("meta"))) if "meta" in names else {}
                band_index = member("band_index").astype(np.int64)  # int32 on disk
                if "shape" in names:  # version 2: the band only
                    shape = tuple(int(x) for x in member("shape"))
                    psi_band = member("psi_band")
                else:  # version 1: the dense member's shape from its header, its values not read
                    shape = _member_shape(zf, "psi")
                    psi_band = (member("psi_band") if "psi_band" in names
                                else member("psi", np.float64).reshape(-1)[band_index])
                if "closest_vw" in names:
                    bary = member("closest_vw")
                elif "closest_bary" in names:
                    bary = member("closest_bary")
                else:
                    bary = None
                fields = {k[6:]: member(k).astype(np.float64, copy=False)
                          for k in sorted(names) if k.startswith("field:")}
                outside = member("outside_bits") if "outside_bits" in names else None
                ls = LevelSet(
                    BandPsi(psi_band, shape, outside), member("affine"), float(member("band")), band_index,
                    fields=fields, kinds=meta.get("kinds", {}),
                    closest_face=member("closest_face") if "closest_face" in names and bary is not None else None,
                    closest_bary=bary, provenance=meta.get("provenance", {}),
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
            raise DataError(f"cannot read {path} as NIfTI: {err}") from err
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
