"""Input files written to do harm: whatever their bytes say, a command prints one line, exits 1 (2 for
a format not supported yet), writes nothing, and opens no file outside the input's own folder.

GIfTI external data files and glTF buffers must be named relative to the file and resolve inside its
folder; the files they name are inputs (meshlevel.io.referenced_files) that no output may replace.
NIfTI volumes need a finite, invertible affine and a finite ψ; CIFTI is refused as not supported;
``.npz`` level sets are checked member by member before anything is allocated for them; headers that
announce more than their file holds are refused before the announced memory is taken.
"""

from __future__ import annotations

import builtins
import json
import os
import struct
import zipfile

import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel.errors import DataError
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_field, read_surface, write_field, write_surface
from meshlevel_cli.main import main

# a 4 x 3 grid of points, 12 triangles
_GX, _GY = np.meshgrid(np.arange(4.0), np.arange(3.0), indexing="ij")
VERTICES = np.stack([_GX.ravel(), _GY.ravel(), 0.1 * _GX.ravel() * _GY.ravel()], 1)
_ID = np.arange(12).reshape(4, 3)
_A, _B, _C, _D = _ID[:-1, :-1].ravel(), _ID[1:, :-1].ravel(), _ID[1:, 1:].ravel(), _ID[:-1, 1:].ravel()
FACES = np.concatenate([np.stack([_A, _B, _C], 1), np.stack([_A, _C, _D], 1)])
NV = len(VERTICES)
VALUES = np.linspace(1.0, 2.0, NV).astype(np.float32)


def referenced_files(path: str, **kw) -> list[str]:
    from meshlevel.io import referenced_files as listed

    return listed(path, **kw)


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def refused(r, code: int = 1) -> str:
    """The command failed with ``code`` and exactly one line on stderr: no traceback, no warning."""
    err = r.stderr.strip()
    assert r.exit_code == code, (r.exit_code, r.output)
    assert len(err.splitlines()) == 1 and err.startswith("meshlevel: error: "), err
    assert "Traceback" not in r.output and "Warning" not in r.output, r.output
    return err


def leftovers(folder) -> list[str]:
    return sorted(p for p in os.listdir(folder) if p.startswith(".meshlevel-tmp-") or p.startswith("out"))


@pytest.fixture
def mesh(tmp_path):
    path = tmp_path / "s.ply"
    write_surface(Surface(VERTICES, FACES), str(path))
    return path


def gifti_with_external(path, name: str, n: int = NV) -> None:
    """A GIfTI data file with one float32 ExternalFileBinary array of ``n`` values in the file ``name``,
    written by hand (nibabel writes no external arrays)."""
    xml = ('<?xml version="1.0" encoding="UTF-8"?>\n<GIFTI Version="1.0" NumberOfDataArrays="1">\n'
           '<MetaData/>\n<LabelTable/>\n'
           '<DataArray Intent="NIFTI_INTENT_NONE" DataType="NIFTI_TYPE_FLOAT32" ArrayIndexingOrder="RowMajorOrder" '
           f'Dimensionality="1" Dim0="{n}" Encoding="ExternalFileBinary" Endian="LittleEndian" '
           f'ExternalFileName="{name}" ExternalFileOffset="0">\n<MetaData/>\n<Data></Data>\n</DataArray>\n</GIFTI>\n')
    with open(path, "w") as f:
        f.write(xml)


class Opened:
    """Records every path opened through open(), np.fromfile and np.memmap while installed."""

    def __init__(self, monkeypatch) -> None:
        self.paths: list[str] = []
        real_open, real_fromfile, real_memmap = builtins.open, np.fromfile, np.memmap

        def record(p):
            if isinstance(p, (str, bytes, os.PathLike)):
                self.paths.append(os.path.realpath(os.fsdecode(p)))

        def opener(file, *a, **k):
            record(file)
            return real_open(file, *a, **k)

        def fromfile(file, *a, **k):
            record(file)
            return real_fromfile(file, *a, **k)

        class Memmap(real_memmap):
            def __new__(cls, filename, *a, **k):
                record(filename)
                return real_memmap.__new__(real_memmap, filename, *a, **k)

        monkeypatch.setattr(builtins, "open", opener)
        monkeypatch.setattr(np, "fromfile", fromfile)
        monkeypatch.setattr(np, "memmap", Memmap)


# ---------------------------------------------------------------------------
# GIfTI external data files
# ---------------------------------------------------------------------------


def outside_name(tmp_path, how: str) -> str:
    """An ExternalFileName for data/ext.func.gii naming a file outside data/ that holds NV float32 values."""
    secret = tmp_path / "secret" / "values.bin"
    secret.parent.mkdir()
    secret.write_bytes(VALUES.tobytes())
    if how == "absolute":
        return str(secret)
    if how == "/etc/passwd":
        return "/etc/passwd"
    if how == "dotdot":
        return "../secret/values.bin"
    link = tmp_path / "data" / "link.bin"  # a name inside the folder that leads out of it
    link.symlink_to(secret)
    return "link.bin"


@pytest.mark.parametrize("how", ["absolute", "/etc/passwd", "dotdot", "symlink"])
def test_gifti_external_data_outside_its_folder_is_refused_and_never_opened(tmp_path, mesh, monkeypatch, how):
    data = tmp_path / "data"
    data.mkdir()
    name = outside_name(tmp_path, how)
    gifti_with_external(data / "ext.func.gii", name)
    opened = Opened(monkeypatch)
    out = data / "pw.npy"
    r = run("noise", mesh, out, "--field-file", f"pw={data / 'ext.func.gii'}", "--field", "pw", "--sigma", "0")
    monkeypatch.undo()
    err = refused(r, 1)
    assert "ext.func.gii" in err and repr(name) in err and ("outside" in err or "absolute" in err), err
    assert not out.exists() and not [p for p in os.listdir(data) if p.startswith(".meshlevel-tmp-")]
    forbidden = {os.path.realpath(tmp_path / "secret" / "values.bin"), "/etc/passwd"}
    assert not forbidden & set(opened.paths), opened.paths
    assert referenced_files(str(data / "ext.func.gii")) == []  # a name the reader refuses is no input of it


def test_gifti_external_data_in_its_folder_or_below_is_read_and_declared(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "v.bin").write_bytes(VALUES.tobytes())
    gii = tmp_path / "ext.func.gii"
    gifti_with_external(gii, "sub/v.bin")
    np.testing.assert_array_equal(read_field(str(gii), NV), VALUES.astype(np.float64))
    assert referenced_files(str(gii)) == [os.path.join(str(tmp_path), "sub/v.bin")]
    # shorter than the array it should hold: refused before nibabel reads it
    (tmp_path / "sub" / "v.bin").write_bytes(VALUES[:-1].tobytes())
    with pytest.raises(DataError, match=r"has 44 bytes, the array needs 48"):
        read_field(str(gii))
    # a gzipped GIfTI has no folder to find the file in
    import gzip

    zipped = tmp_path / "ext.func.gii.gz"
    zipped.write_bytes(gzip.compress(gii.read_bytes()))
    with pytest.raises(DataError, match="gzipped GIfTI cannot use an external data file"):
        read_field(str(zipped))
    assert referenced_files(str(zipped)) == []


def test_output_onto_a_gifti_external_data_file_is_a_collision(tmp_path, mesh):
    """The external data file is an input: an OUTPUT that would replace it is refused (exit 2, both named)."""
    ext = tmp_path / "vals.npy"  # raw float32 values, whatever the name says
    ext.write_bytes(VALUES.tobytes())
    gifti_with_external(tmp_path / "ext.func.gii", "vals.npy")
    before = ext.read_bytes()
    for out in (ext, tmp_path / "." / "vals.npy"):
        r = run("noise", mesh, out, "--field-file", f"pw={tmp_path / 'ext.func.gii'}", "--field", "pw",
                "--sigma", "0")
        err = refused(r, 2)
        assert "OUTPUT" in err and "--field-file's referenced file" in err and "vals.npy" in err, err
        assert ext.read_bytes() == before
    # the same GIfTI as a mesh's data array given as INPUT: the collision check sees it too
    r = run("noise", tmp_path / "ext.func.gii", ext, "--field", "pw", "--sigma", "0")
    assert r.exit_code in (1, 2) and ext.read_bytes() == before


@pytest.mark.parametrize("dims", ['Dimensionality="7000000" Dim0="12"', 'Dimensionality="1" Dim0="-12"',
                                  'Dimensionality="1" Dim0="4000000000000"'])
def test_gifti_headers_that_announce_the_impossible_are_refused_before_reading(tmp_path, dims):
    """A dimension count nibabel would loop over, a negative or a terabyte-sized dimension."""
    import base64

    xml = ('<?xml version="1.0" encoding="UTF-8"?>\n<GIFTI Version="1.0" NumberOfDataArrays="1">\n'
           '<DataArray Intent="NIFTI_INTENT_NONE" DataType="NIFTI_TYPE_FLOAT32" ArrayIndexingOrder="RowMajorOrder" '
           f'{dims} Encoding="Base64Binary" Endian="LittleEndian">\n'
           f'<Data>{base64.b64encode(VALUES.tobytes()).decode()}</Data>\n</DataArray>\n</GIFTI>\n')
    p = tmp_path / "d.func.gii"
    p.write_text(xml)
    with pytest.raises(DataError, match=r"Dimensionality|negative dimensions|announces 4,000,000,000,000 values"):
        read_field(str(p))


def test_gifti_miscounted_arrays_read_without_a_warning(tmp_path, recwarn):
    """NumberOfDataArrays is not used: a wrong count is no reason for a warning line beside the output."""
    import nibabel as nib

    da = nib.gifti.GiftiDataArray(VALUES, intent="NIFTI_INTENT_NONE", datatype="NIFTI_TYPE_FLOAT32")
    raw = nib.gifti.GiftiImage(darrays=[da]).to_bytes().replace(b'NumberOfDataArrays="1"', b'NumberOfDataArrays="3"')
    (tmp_path / "d.func.gii").write_bytes(raw)
    np.testing.assert_array_equal(read_field(str(tmp_path / "d.func.gii")), VALUES.astype(np.float64))
    assert not [w for w in recwarn if "data arrays" in str(w.message)]


# ---------------------------------------------------------------------------
# glTF buffers and images
# ---------------------------------------------------------------------------


def gltf_files(folder, uri: str | None = None, images=()) -> str:
    """scan.gltf with its buffers beside it; the first buffer renamed to ``uri`` when given."""
    import trimesh

    m = trimesh.Trimesh(VERTICES, FACES, process=False)
    files = m.export(file_type="gltf")
    tree = json.loads(files.pop("model.gltf"))
    for name, blob in files.items():
        (folder / name).write_bytes(blob)
    if uri is not None:
        tree["buffers"][0]["uri"] = uri
    if images:
        tree["images"] = [{"uri": u} for u in images]
    path = folder / "scan.gltf"
    path.write_text(json.dumps(tree))
    return str(path)


def test_gltf_names_outside_its_folder_are_refused(tmp_path):
    inner = tmp_path / "in"
    inner.mkdir()
    path = gltf_files(inner)
    assert read_surface(path).n_vertices == NV
    buffers = [os.path.join(str(inner), n) for n in sorted(os.listdir(inner)) if n.endswith(".bin")]
    assert referenced_files(path) == buffers
    first = os.path.basename(buffers[0])
    (tmp_path / first).write_bytes((inner / first).read_bytes())
    # an absolute name whose last component is also in the folder: trimesh's own resolver would read
    # the folder's file instead; a name up and out; an image elsewhere
    for uri, images in ((str(tmp_path / first), ()), (f"../{first}", ()), (None, ("/etc/passwd",))):
        path = gltf_files(inner, uri, images)
        with pytest.raises(DataError, match=r"(outside the file's folder|absolute path): refused"):
            read_surface(path)


@pytest.mark.parametrize("name", ["../tex.png", "/etc/passwd"])
def test_collada_texture_outside_its_folder_is_refused(tmp_path, name):
    """A COLLADA image is read through the same resolver as glTF buffers: the same rule."""
    pytest.importorskip("collada")
    import trimesh

    dae = trimesh.Trimesh(VERTICES, FACES, process=False).export(file_type="dae")
    dae = dae.decode() if isinstance(dae, bytes) else dae
    image = '<library_images><image id="tex"><init_from>{}</init_from></image></library_images><asset>'
    path = tmp_path / "m.dae"
    path.write_text(dae.replace("<asset>", image.format(name), 1))
    with pytest.raises(DataError, match=r"(outside the file's folder|absolute path): refused"):
        read_surface(str(path))
    assert referenced_files(str(path)) == []
    path.write_text(dae.replace("<asset>", image.format("tex.png"), 1))
    assert read_surface(str(path)).n_vertices == NV
    assert referenced_files(str(path)) == [os.path.join(str(tmp_path), "tex.png")]


def test_output_onto_a_gltf_buffer_is_a_collision(tmp_path):
    """A glTF buffer is an input whatever its name: an OUTPUT that would replace it is refused."""
    path = gltf_files(tmp_path)
    first = sorted(n for n in os.listdir(tmp_path) if n.endswith(".bin"))[0]
    os.rename(tmp_path / first, tmp_path / "buf.ply")
    path = gltf_files(tmp_path, "buf.ply")
    write_field(np.arange(NV, dtype=float), str(tmp_path / "u.npy"))
    before = (tmp_path / "buf.ply").read_bytes()
    r = run("smooth", path, tmp_path / "buf.ply", "--field-file", f"u={tmp_path / 'u.npy'}", "--fwhm", "1")
    err = refused(r, 2)
    assert "INPUT's referenced file" in err and "buf.ply" in err, err
    assert (tmp_path / "buf.ply").read_bytes() == before


# ---------------------------------------------------------------------------
# NIfTI and CIFTI
# ---------------------------------------------------------------------------


def sphere_distance(n: int = 12) -> np.ndarray:
    ijk = np.indices((n, n, n)).astype(np.float64)
    return np.sqrt(((ijk - (n - 1) / 2) ** 2).sum(0)) - n / 4


def nifti(path, data: np.ndarray, srows=None) -> None:
    """An uncompressed NIfTI-1 of ``data``; with ``srows`` (3 × 4), that sform (qform off), written into
    the header's bytes (nibabel refuses to make such an image)."""
    import nibabel as nib

    nib.save(nib.Nifti1Image(np.asarray(data, np.float32), np.eye(4)), str(path))
    if srows is not None:
        raw = bytearray(open(path, "rb").read())
        raw[252:256] = struct.pack("<hh", 0, 1)  # qform_code 0, sform_code 1
        raw[280:328] = np.asarray(srows, dtype="<f4").tobytes()
        with open(path, "wb") as f:
            f.write(bytes(raw))


def nan_affine():
    a = np.eye(4)[:3].copy()
    a[0, 0] = np.nan
    return a


NIFTI_CASES = {
    "NaN affine": (sphere_distance(), nan_affine(), "affine holds NaN"),
    "singular affine": (sphere_distance(), np.zeros((3, 4)), "affine is singular"),
    "parallel axes": (sphere_distance(), np.array([[1.0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 1, 0]]), "singular"),
    "all-NaN ψ": (np.full((12, 12, 12), np.nan), None, "NaN or infinite at 1728 of 1728 voxels"),
    "no voxel near ψ = 0": (np.full((12, 12, 12), 50.0), None, "no voxel lies within the band"),
}


@pytest.mark.parametrize("case", list(NIFTI_CASES))
def test_nifti_with_a_bad_affine_or_no_finite_value_is_refused(tmp_path, mesh, case):
    data, srows, message = NIFTI_CASES[case]
    path = tmp_path / "ls.nii"
    nifti(path, data, srows)
    for args in (["info", path], ["convert", path, tmp_path / "out.ply"],
                 ["render", path, tmp_path / "out.png"],
                 ["smooth", path, tmp_path / "out.nii", "--fwhm", "1"]):
        err = refused(run(*args), 1)
        assert message in err and "ls.nii" in err, (args, err)
    if srows is not None:  # volume data along a surface: the same affine check
        err = refused(run("smooth", path, tmp_path / "out.nii", "--surface", mesh, "--fwhm", "1"), 1)
        assert message in err, err
    assert leftovers(tmp_path) == []


def test_nifti_level_set_field_volumes_are_declared_inputs(tmp_path):
    """A NIfTI level set reads STEM.NAME.nii.gz beside it as fields: they are inputs no output replaces."""
    import nibabel as nib

    affine = np.diag([0.5, 0.5, 0.5, 1.0])
    psi = sphere_distance() * 0.5
    nib.save(nib.Nifti1Image(psi.astype(np.float32), affine), str(tmp_path / "ls.nii.gz"))
    nib.save(nib.Nifti1Image(np.ones((12, 12, 12), np.float32), affine), str(tmp_path / "ls.u.nii.gz"))
    assert referenced_files(str(tmp_path / "ls.nii.gz")) == [os.path.join(str(tmp_path), "ls.u.nii.gz")]
    assert referenced_files(str(tmp_path / "ls.nii.gz"), volume_data=True) == []
    before = (tmp_path / "ls.u.nii.gz").read_bytes()
    err = refused(run("smooth", tmp_path / "ls.nii.gz", tmp_path / "ls.u.nii.gz", "--fwhm", "1"), 2)
    assert "INPUT's referenced file" in err, err
    assert (tmp_path / "ls.u.nii.gz").read_bytes() == before


def cifti(path) -> None:
    import nibabel as nib
    from nibabel import cifti2

    axis = cifti2.BrainModelAxis.from_mask(np.ones(NV, bool), name="CortexLeft")
    img = cifti2.Cifti2Image(VALUES[None, :], header=(cifti2.ScalarAxis(["v"]), axis))
    nib.save(img, str(path))


@pytest.mark.parametrize("name", ["x.dscalar.nii", "x.dtseries.nii", "plain.nii"])
def test_cifti_where_a_mesh_data_or_volume_goes_is_refused(tmp_path, mesh, name):
    """CIFTI as volume data (--surface), as a level set (info, convert) and as --field-file: one line,
    exit 2. A CIFTI name is smoothed as CIFTI (tests/test_cifti.py), so --surface is refused as a flag
    it does not read; a CIFTI file named plain .nii is refused as what it is."""
    path = tmp_path / name
    cifti(path)
    cases = [["convert", path, tmp_path / ("out.ply" if name == "plain.nii" else "out.npz")]]
    if name == "plain.nii":  # a plain .nii is no per-vertex data name: 'unknown data file type'
        cases += [["smooth", path, tmp_path / "out.nii", "--surface", mesh, "--fwhm", "1"], ["info", path]]
    else:
        cases.append(["smooth", mesh, tmp_path / "out.npy", "--field-file", f"v={path}", "--fwhm", "1"])
        err = refused(run("smooth", path, tmp_path / "out.nii", "--surface", mesh, "--fwhm", "1"), 2)
        assert "--surface does not apply to a CIFTI INPUT" in err, err
    for args in cases:
        err = refused(run(*args), 2)
        assert "is a CIFTI file" in err and name in err, (args, err)
    assert leftovers(tmp_path) == []


# ---------------------------------------------------------------------------
# .npz level sets
# ---------------------------------------------------------------------------


def good_npz(path) -> dict:
    from meshlevel.geometry.levelset import LevelSet
    from meshlevel.io.levelset import write_levelset

    psi = sphere_distance()
    band = np.flatnonzero(np.abs(psi.ravel()) <= 2.0)
    ls = LevelSet(psi, np.eye(4), 2.0, band, fields={"u": np.linspace(0.0, 1.0, band.size)})
    write_levelset(ls, str(path))
    with np.load(str(path)) as z:
        return {k: z[k] for k in z.files}


def npz_variant(members: dict, change: str) -> dict:
    m = dict(members)
    b = m["band_index"]
    if change == "negative shape":
        m["shape"] = np.array([-12, 12, 12])
    elif change == "10^15 voxels":
        m["shape"] = np.array([10**5, 10**5, 10**5])
        del m["outside_bits"]
    elif change == "float shape":
        m["shape"] = np.array([12.0, 12.0, 12.0])
    elif change == "index out of range":
        m["band_index"] = b + 12**3 - b.max()
    elif change == "negative index":
        m["band_index"] = b - b.min() - 1
    elif change == "float index":
        m["band_index"] = b.astype(np.float64)
    elif change == "unsorted index":
        m["band_index"] = b[::-1].copy()
    elif change == "repeated index":
        m["band_index"] = np.sort(np.r_[b[:-1], b[0]])
    elif change == "short psi_band":
        m["psi_band"] = m["psi_band"][:-1]
    elif change == "NaN psi_band":
        m["psi_band"] = np.where(np.arange(b.size) == 3, np.nan, m["psi_band"])
    elif change == "NaN affine":
        m["affine"] = np.full((4, 4), np.nan)
    elif change == "singular affine":
        m["affine"] = np.diag([1.0, 0.0, 1.0, 1.0])
    elif change == "zero band":
        m["band"] = np.float64(0.0)
    elif change == "band of three numbers":
        m["band"] = np.ones(3)
    elif change == "short field":
        m["field:u"] = m["field:u"][:-2]
    elif change == "short outside bits":
        m["outside_bits"] = m["outside_bits"][:-1]
    elif change == "meta a list":
        m["meta"] = np.array(json.dumps([1, 2]))
    elif change == "unknown kind":
        m["meta"] = np.array(json.dumps({"kinds": {"u": "tensor"}}))
    elif change == "empty band":
        keep = np.zeros(b.size, bool)
        m.update(band_index=b[keep], psi_band=m["psi_band"][keep], **{"field:u": m["field:u"][keep]})
    elif change == "deep meta":
        m["meta"] = np.array("[" * 100000 + "]" * 100000)
    return m


NPZ_CASES = ["negative shape", "10^15 voxels", "float shape", "index out of range", "negative index", "float index",
             "unsorted index", "repeated index", "short psi_band", "NaN psi_band", "NaN affine", "singular affine",
             "zero band", "band of three numbers", "short field", "short outside bits", "meta a list",
             "unknown kind", "deep meta", "empty band"]


@pytest.mark.parametrize("change", NPZ_CASES)
def test_damaged_npz_level_set_is_refused_before_work(tmp_path, change):
    members = good_npz(tmp_path / "good.npz")
    path = tmp_path / "ls.npz"
    np.savez(str(path), **npz_variant(members, change))
    for args in (["info", path], ["convert", path, tmp_path / "out.ply"], ["render", path, tmp_path / "out.png"]):
        err = refused(run(*args), 1)
        assert "ls.npz" in err, (args, err)
    assert leftovers(tmp_path) == []


def npy_claiming(blob: bytes, shape: tuple) -> bytes:
    """The .npy bytes ``blob`` with its header's shape replaced by ``shape`` (the data bytes kept)."""
    import io

    f = io.BytesIO(blob)
    np.lib.format.read_magic(f)
    _, fortran, dtype = np.lib.format.read_array_header_1_0(f)
    data = f.read()
    out = io.BytesIO()
    np.lib.format.write_array_header_1_0(out, {"descr": np.lib.format.dtype_to_descr(dtype),
                                              "fortran_order": fortran, "shape": shape})
    return out.getvalue() + data


def test_npz_member_announcing_more_than_it_holds_is_refused_before_allocating(tmp_path):
    """A .npy header inside the zip claiming 10^12 values: refused from the header and the member's size."""
    from meshlevel.io.levelset import read_levelset

    good_npz(tmp_path / "ls.npz")
    with zipfile.ZipFile(str(tmp_path / "ls.npz")) as zf:
        blobs = {n: zf.read(n) for n in zf.namelist()}
    blobs["psi_band.npy"] = npy_claiming(blobs["psi_band.npy"], (10**12,))
    with zipfile.ZipFile(str(tmp_path / "ls.npz"), "w") as zf:
        for n, blob in blobs.items():
            zf.writestr(n, blob)
    with pytest.raises(DataError, match=r"member psi_band announces shape \(1000000000000,\)"):
        read_levelset(str(tmp_path / "ls.npz"))


# ---------------------------------------------------------------------------
# headers of per-vertex data that announce more than their file holds
# ---------------------------------------------------------------------------


def test_npy_header_announcing_a_terabyte_is_refused_from_the_header(tmp_path):
    path = tmp_path / "d.npy"
    np.save(str(path), VALUES.astype(np.float64))
    path.write_bytes(npy_claiming(path.read_bytes(), (10**12,)))
    with pytest.raises(DataError, match=r"truncated: its header announces shape \(1000000000000,\)"):
        read_field(str(path))


def test_annot_announcing_more_vertices_than_the_file_holds_is_refused(tmp_path):
    import nibabel.freesurfer as fs

    ctab = np.array([[10, 20, 30, 0, 0], [40, 50, 60, 0, 0]], np.int32)
    path = tmp_path / "lh.aparc.annot"
    fs.write_annot(str(path), (np.arange(NV) % 2).astype(np.int32), ctab, [b"a", b"b"], fill_ctab=True)
    raw = bytearray(path.read_bytes())
    raw[0:4] = struct.pack(">i", 2**28)  # 2 GiB of vertex/label pairs announced
    path.write_bytes(bytes(raw))
    with pytest.raises(DataError, match=r"announces 268435456 vertices"):
        read_field(str(path))


def test_ply_numbered_property_with_a_huge_number_is_a_plain_scalar(tmp_path):
    """``vec_0`` beside ``vec_2000000``: not a 2,000,001-channel vector to look for (the search was
    as long as the number), two scalar fields, in a few kilobytes of memory."""
    import tracemalloc

    path = tmp_path / "m.ply"
    head = ("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
            "property float vec_0\nproperty float vec_2000000\nelement face 1\n"
            "property list uchar int vertex_indices\nend_header\n")
    path.write_text(head + "0 0 0 1 2\n1 0 0 3 4\n0 1 0 5 6\n3 0 1 2\n")
    tracemalloc.start()
    s = read_surface(str(path))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert sorted(s.fields) == ["vec_0", "vec_2000000"]
    np.testing.assert_array_equal(s.fields["vec_2000000"], [2.0, 4.0, 6.0])
    assert peak < 20 * 2**20, peak  # the names of 2 million candidate channels would take over 100 MiB


#: A signalling NaN (float32 0x7f800001): numpy's float arithmetic and casts report it as an invalid value.
LOUD_NAN = b"\x01\x00\x80\x7f"


@pytest.mark.parametrize("what", ["glb", "stl"])
def test_damaged_values_are_refused_without_a_runtime_warning(tmp_path, recwarn, what):
    """A coordinate's bytes replaced by a NaN: refused by the geometry check, and numpy's RuntimeWarning
    about the NaN (trimesh's casts, the STL corner merge) is not a second line on stderr."""
    import trimesh

    m = trimesh.Trimesh(VERTICES, FACES, process=False)
    raw = bytearray(m.export(file_type=what))
    if what == "glb":
        at = bytes(raw).find(VERTICES.astype(np.float32)[5].tobytes())
        assert at > 0
    else:
        at = 84 + 50 * 3 + 12  # the fourth triangle's first corner, x (80 + 4 header bytes, 50 per record)
    raw[at:at + 4] = LOUD_NAN
    path = tmp_path / f"m.{what}"
    path.write_bytes(bytes(raw))
    with pytest.raises(DataError, match="NaN or infinite coordinates"):
        read_surface(str(path))
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]
