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
    geometry.outside); ``field:NAME`` (#B,) or (#B, C): each field on the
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

from ..errors import DataError, MeshlevelError, UsageError
from ..geometry.grid import format_bytes
from ..geometry.levelset import BandPsi, LevelSet
from ._common import check_declared_size, check_input_file, memory_limit, one_line
from .atomic import atomic_output
from .nifti import load_nifti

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


def _read_member(zf: zipfile.ZipFile, name: str, dtype=None, path: str = "the .npz") -> np.ndarray:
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
        count = int(np.prod(shape, dtype=object))
        have = zf.getinfo(name + ".npy").file_size - fp.tell()
        if count * stored.itemsize > have:
            raise DataError(f"{path}: member {name} announces shape {shape} ({count * stored.itemsize} bytes) "
                            f"but holds {have} bytes")
        check_declared_size(path, count, max(stored.itemsize, np.dtype(dtype or stored).itemsize), f"member {name}")
        if stored.kind == "U" and dtype is None:  # the JSON meta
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


def field_volume_files(path: str) -> list[str]:
    """The field volumes :func:`read_levelset` reads with the NIfTI level set ``path``: the files
    ``STEM.NAME.nii.gz`` in its folder (sorted), as ``os.path.join(os.path.dirname(path), name)``."""
    folder = os.path.dirname(path)
    stem = _stem(path)
    found = glob.glob(os.path.join(glob.escape(folder or "."), glob.escape(stem) + ".*.nii.gz"))
    return sorted(os.path.join(folder, os.path.basename(f)) for f in found)


#: The kinds a level set's fields may have (the .npz meta's "kinds").
_KINDS = ("scalar", "vector", "rgb")


def _check_box(path: str, shape) -> tuple[int, int, int]:
    """The box (nx, ny, nz) of a level-set file: three positive integers whose voxels, at one bit
    each (the packed outside signs, the least any whole-box step holds), fit the memory limit."""
    a = np.asarray(shape)
    if a.shape != (3,) or a.dtype.kind not in "iu":
        raise DataError(f"{path}: the box shape must be three integers, got {a.tolist()!r} ({a.dtype})")
    box = tuple(int(x) for x in a)
    if min(box) < 1:
        raise DataError(f"{path}: the box shape {'×'.join(map(str, box))} has an empty or negative axis")
    n = box[0] * box[1] * box[2]
    limit = memory_limit()
    if (n + 7) // 8 > limit:
        raise DataError(f"{path}: the box {'×'.join(map(str, box))} has {n:.3g} voxels: even one bit per voxel "
                        f"({format_bytes(n / 8)}) exceeds the memory limit ({format_bytes(limit)})")
    return box


def _check_meta(meta) -> dict:
    """The .npz meta (a JSON object): kinds a mapping of field names to scalar/vector/rgb, provenance a mapping."""
    if not isinstance(meta, dict):
        raise ValueError(f"member meta is not a JSON object ({type(meta).__name__})")
    kinds, provenance = meta.get("kinds", {}), meta.get("provenance", {})
    if not isinstance(kinds, dict) or not all(isinstance(k, str) and v in _KINDS for k, v in kinds.items()):
        raise ValueError(f"member meta: kinds must map field names to one of {', '.join(_KINDS)}")
    if not isinstance(provenance, dict):
        raise ValueError("member meta: provenance is not a JSON object")
    return meta


def _read_npz(path: str) -> LevelSet:
    """The level set of an .npz (format versions 1 and 2), every member checked (read_levelset)."""
    with zipfile.ZipFile(path) as zf:
        names = _npz_members(zf)

        def member(key: str, dtype=None) -> np.ndarray:
            return _read_member(zf, key, dtype, path)

        meta = _check_meta(json.loads(str(member("meta")))) if "meta" in names else {}
        if "shape" in names:  # version 2: the band only
            shape = _check_box(path, member("shape"))
        else:  # version 1: the dense member's shape from its header, its values not read
            dense = _member_shape(zf, "psi")
            if len(dense) != 3:
                raise DataError(f"{path}: member psi has shape {dense}, not a 3-D volume")
            shape = _check_box(path, np.asarray(dense, dtype=np.int64))
        band_index = member("band_index")
        if band_index.dtype.kind not in "iu" or band_index.ndim != 1:
            raise DataError(f"{path}: band_index must be (#B,) integers, got {band_index.shape} {band_index.dtype}")
        band_index = band_index.astype(np.int64)  # int32 on disk
        if "psi_band" in names:
            psi_band = member("psi_band")
        else:  # version 1 without band values: the dense member (its box checked above)
            psi_band = member("psi", np.float64).reshape(-1)
            if band_index.size and (band_index.min() < 0 or band_index.max() >= psi_band.size):
                raise DataError(f"{path}: band_index points outside the {'×'.join(map(str, shape))} box")
            psi_band = psi_band[band_index]
        if psi_band.dtype.kind != "f" or psi_band.ndim != 1:
            raise DataError(f"{path}: psi_band must be (#B,) floats, got {psi_band.shape} {psi_band.dtype}")
        if "closest_vw" in names:
            bary = member("closest_vw")
        elif "closest_bary" in names:
            bary = member("closest_bary")
        else:
            bary = None
        fields = {}
        for k in sorted(names):
            if k.startswith("field:"):
                v = member(k)
                if v.dtype.kind not in "biuf" or v.ndim not in (1, 2):
                    raise DataError(f"{path}: member {k} must be (#B,) or (#B, C) numbers, got {v.shape} {v.dtype}")
                fields[k[6:]] = v.astype(np.float64, copy=False)
        outside = member("outside_bits") if "outside_bits" in names else None
        if outside is not None and outside.dtype != np.uint8:
            raise DataError(f"{path}: outside_bits must be packed bytes (uint8), got {outside.dtype}")
        band = member("band")
        if band.shape != () or band.dtype.kind not in "iuf":
            raise DataError(f"{path}: band must be one number, got {band.shape} {band.dtype}")
        return LevelSet(
            BandPsi(psi_band, shape, outside), member("affine"), float(band), band_index,
            fields=fields, kinds=meta.get("kinds", {}),
            closest_face=member("closest_face") if "closest_face" in names and bary is not None else None,
            closest_bary=bary, provenance=meta.get("provenance", {}),
        ).validate()


def _read_nifti(path: str) -> LevelSet:
    """The level set of a NIfTI distance volume and its field volumes (read_levelset)."""
    img = load_nifti(path)
    try:
        with np.errstate(all="ignore"):  # damaged values are counted below, not warned about
            psi = np.asarray(img.dataobj, dtype=np.float64)
    except Exception as err:  # nibabel raises many kinds for a bad file
        raise DataError(f"cannot read {path} as NIfTI: {one_line(err)}") from None
    if psi.ndim == 4 and psi.shape[3] == 1:
        psi = psi[..., 0]
    if psi.ndim != 3:
        raise DataError(f"{path}: a level set is a 3-D volume, got shape {psi.shape}")
    bad = psi.size - int(np.count_nonzero(np.isfinite(psi)))
    if bad:
        raise DataError(f"{path}: ψ is NaN or infinite at {bad} of {psi.size} voxels"
                        f"{' (all of them)' if bad == psi.size else ''}: not a signed distance")
    affine = img.affine
    descrip = img.header["descrip"].item().rstrip(b"\x00").decode(errors="ignore")
    band = 3.0
    if "band=" in descrip:
        try:
            band = float(descrip.split("band=")[1].split()[0])
        except ValueError:
            pass
        if not (np.isfinite(band) and band > 0):
            raise DataError(f"{path}: its header gives the band half-width {band:g}, not a positive number")
    h = float(np.linalg.norm(affine[:3, :3], axis=0).max())
    band_index = np.flatnonzero(np.abs(psi).reshape(-1) <= band * h)
    stem = _stem(path)
    fields = {}
    for f in field_volume_files(path):
        name = os.path.basename(f)[len(stem) + 1 : -len(".nii.gz")]
        vol = load_nifti(f)
        try:
            with np.errstate(all="ignore"):
                data = np.asarray(vol.dataobj, dtype=np.float64)
        except Exception as err:  # nibabel raises many kinds for a bad file
            raise DataError(f"cannot read {f} as NIfTI: {one_line(err)}") from None
        if data.shape[:3] != psi.shape:
            raise DataError(f"field volume {f} has shape {data.shape[:3]}, ψ has {psi.shape}")
        if not np.allclose(vol.affine, affine, rtol=0, atol=1e-6 * max(h, 1e-12)):
            raise DataError(f"field volume {f} lies on another grid than ψ (its affine differs)")
        flat = data.reshape(int(np.prod(psi.shape)), -1)[band_index]
        fields[name] = flat[:, 0] if flat.shape[1] == 1 else flat
    try:
        return LevelSet(psi=psi, affine=affine, band=band, band_index=band_index, fields=fields,
                        provenance={"source": os.path.abspath(path)}).validate()
    except DataError as err:
        raise DataError(f"{path}: {err}") from None


def read_levelset(path: str) -> LevelSet:
    """Read a level set written by :func:`write_levelset` (or any NIfTI distance volume).

    Everything a file gives is checked before work on it (DataError, one line naming the file):
    the box (three positive integers; a box whose voxels at one bit each exceed the memory limit
    is refused before anything is allocated), every member's declared size against its bytes,
    the affine (finite, invertible), the band half-width (positive), the band voxel indices
    (integers, strictly increasing, inside the box), ψ (finite: on the band for .npz, everywhere
    for NIfTI), array lengths that agree, the closest-triangle table and the meta's field kinds.
    A CIFTI file is refused (UsageError): not supported yet.
    """
    check_input_file(path)
    low = path.lower()
    if low.endswith(".npz"):
        try:
            return _read_npz(path)
        except DataError as err:
            if str(err).startswith(path):
                raise
            raise DataError(f"{path}: {err}") from None
        except (MeshlevelError, MemoryError):
            raise
        except Exception as err:  # any failure on a bad file (zip, .npy header, JSON) is the file's fault
            raise DataError(f"{path} is not a meshlevel level set ({one_line(err)})") from None
    if low.endswith((".nii", ".nii.gz")):
        return _read_nifti(path)
    raise UsageError(f"unknown level-set format for {path} (use .npz, .nii or .nii.gz)")
