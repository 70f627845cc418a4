"""The level set keeps the band only: file layout and size, old files, round trips,
band-only maps and extraction, and the memory of a convert against the box it would have filled."""

from __future__ import annotations

import json
import os
import tracemalloc
import zipfile

import numpy as np
import pytest

from meshlevel.convert.pipeline import mesh_to_levelset
from meshlevel.geometry.levelset import LevelSet
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io.levelset import read_levelset, write_levelset
from meshlevel.options import GridSpec


@pytest.fixture(scope="module")
def sphere_ls():
    V, F = icosphere(4)
    s = Surface(V, F, {"z": V[:, 2].copy(), "xy": V[:, :2].copy()})
    ls, _ = mesh_to_levelset(s, ["z", "xy"], GridSpec(resolution=56, band=3))
    return s, ls


def _members(path: str) -> dict:
    with zipfile.ZipFile(path) as zf:
        return {i.filename[:-4]: (i.file_size, i.compress_type) for i in zf.infolist()}


def test_npz_bytes_per_band_voxel(tmp_path, sphere_ls):
    s, ls = sphere_ls
    geo = ls.with_fields({}, {})
    p = str(tmp_path / "geo.npz")
    write_levelset(geo, p)
    size = os.path.getsize(p)
    B, N = ls.n_band, ls.n_voxels
    print(f"\nband-only .npz: {size} bytes, {ls.n_band} band voxels of {N}: {size / B:.2f} B per band voxel; "
          f"beyond 32 B per band voxel: {8 * (size - 32 * B) / N:.4f} bits per box voxel")
    assert size <= 32 * B + N / 8  # 32 B a band voxel plus a bit a box voxel
    assert size / B <= 32.5  # 32 B of arrays per band voxel, a fixed header besides
    m = _members(p)
    assert "psi" not in m and "outside_bits" not in m  # nothing of the box: signs come from the band
    assert all(c == zipfile.ZIP_STORED for _, c in m.values())  # read as a straight copy
    # each field channel adds its float64 values
    p2 = str(tmp_path / "fields.npz")
    write_levelset(ls, p2)
    assert os.path.getsize(p2) - size == pytest.approx(8 * 3 * B, abs=2048)


def test_round_trip_is_bit_for_bit(tmp_path, sphere_ls):
    _, ls = sphere_ls
    p = str(tmp_path / "ls.npz")
    write_levelset(ls, p)
    back = read_levelset(p)
    assert not back.has_dense  # reading expands nothing
    assert back.shape == ls.shape and back.band == ls.band and np.array_equal(back.affine, ls.affine)
    for name in ("band_index", "psi_band", "closest_face", "closest_vw", "closest_bary"):
        a, b = getattr(ls, name), getattr(back, name)
        assert a.dtype == b.dtype and np.array_equal(a, b), name
    assert np.array_equal(np.signbit(back.psi_band), np.signbit(ls.psi_band))  # −0.0 kept
    for k, v in ls.fields.items():
        assert back.fields[k].dtype == v.dtype and np.array_equal(back.fields[k], v)
    assert back.kinds == ls.kinds and back.provenance == ls.provenance
    assert np.array_equal(back.psi, ls.psi)  # and the dense ψ both expand to
    # written again: the same bytes
    p2 = str(tmp_path / "again.npz")
    write_levelset(back, p2)
    with zipfile.ZipFile(p) as a, zipfile.ZipFile(p2) as b:
        assert sorted((i.filename, i.CRC) for i in a.infolist()) == sorted((i.filename, i.CRC) for i in b.infolist())


def test_dense_psi_keeps_its_outside_signs(tmp_path):
    """A level set given a dense ψ (NIfTI, tests) keeps the signs of its outside as packed bits."""
    n = 20
    x = np.arange(n) - 9.5
    r = np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + x[None, None, :] ** 2)
    psi = np.where(np.abs(r - 6) <= 2, r - 6, np.sign(r - 6) * 3.0)
    psi[0, 0, 0] = -3.0  # a corner whose sign the band's regions would not give
    ls = LevelSet(psi, np.eye(4), 2.0, np.flatnonzero(np.abs(psi.ravel() - 0) <= 2))
    p = str(tmp_path / "d.npz")
    write_levelset(ls, p)
    assert _members(p)["outside_bits"][0] == 128 + -(-n**3 // 8)  # the .npy header + one bit per voxel
    back = read_levelset(p)
    assert np.array_equal(back.psi, psi)  # ±3 = (W+1)h outside: exact


def _write_version1(ls: LevelSet, path: str) -> None:
    """The layout format version 1 wrote (np.savez of these members)."""
    meta = {"format": "meshlevel-levelset", "version": 1, "kinds": ls.kinds, "provenance": ls.provenance}
    arrays = {"psi": ls.psi.astype(np.float32), "psi_band": ls.psi_band, "band_index": ls.band_index,
              "affine": ls.affine, "band": np.float64(ls.band),
              "closest_face": ls.closest_face.astype(np.int64), "closest_bary": ls.closest_bary,
              "meta": np.array(json.dumps(meta))}
    arrays.update({f"field:{k}": v for k, v in ls.fields.items()})
    np.savez(path, **arrays)


def test_old_files_still_read(tmp_path, sphere_ls):
    _, ls = sphere_ls
    old = str(tmp_path / "v1.npz")
    _write_version1(ls, old)
    assert os.path.getsize(old) > 4 * ls.n_voxels  # the dense float32 ψ
    got = read_levelset(old)
    assert got.shape == ls.shape and np.array_equal(got.band_index, ls.band_index)
    assert np.array_equal(got.psi_band, ls.psi_band)
    assert np.array_equal(got.closest_face, ls.closest_face) and np.array_equal(got.closest_bary, ls.closest_bary)
    for k, v in ls.fields.items():
        assert np.array_equal(got.fields[k], v)
    # the dense member was not read: outside the band ψ is ±(W+1)h with the signs it had (as float32)
    z = np.load(old)
    assert np.array_equal(np.sign(got.psi), np.sign(z["psi"]))
    assert np.abs(got.psi - z["psi"]).max() <= 1e-6 * (ls.band + 1) * ls.h
    # a file with no psi_band member (the oldest) takes the band values from the dense one
    bare = str(tmp_path / "v0.npz")
    np.savez(bare, **{k: z[k] for k in z.files if k != "psi_band"})
    assert np.array_equal(read_levelset(bare).psi_band, z["psi"].reshape(-1)[ls.band_index].astype(np.float64))


def test_block_table_equals_the_dense_map(sphere_ls, monkeypatch):
    from meshlevel.geometry import band_index as BI

    _, ls = sphere_ls
    rng = np.random.default_rng(0)
    ijk = np.concatenate([ls.band_ijk()[rng.integers(0, ls.n_band, 3000)] + rng.integers(-2, 3, (3000, 3)),
                          rng.integers(-3, max(ls.shape) + 3, (3000, 3))])
    dense = BI.lookup(ls, ijk)
    nb = {(a, s): BI.shifted(ls, a, s) for a in range(3) for s in (-2, -1, 1, 2)}
    fresh = ls.with_fields({}, {})  # no cached maps
    monkeypatch.setattr(BI, "DENSE_MAP_MAX_BYTES", 0)
    assert BI.position_map(fresh) is None
    assert np.array_equal(BI.lookup(fresh, ijk), dense)
    assert (dense >= 0).sum() > 2000 and (dense < 0).sum() > 1000
    for (a, s), v in nb.items():
        assert np.array_equal(BI.shifted(fresh, a, s), v), (a, s)


def test_band_only_normals_and_extraction_equal_the_dense_ones(sphere_ls):
    from meshlevel.convert.extract import extract_surface
    from meshlevel.convert.transfer import transfer_error
    from meshlevel.implicit.band import band_normals

    s, ls = sphere_ls
    band_only = ls.with_fields(dict(ls.fields), dict(ls.kinds))
    band_only.release_dense()
    dense = LevelSet(ls.psi, ls.affine, ls.band, ls.band_index, dict(ls.fields), dict(ls.kinds),
                     ls.closest_face, ls.closest_bary)
    assert np.array_equal(band_normals(band_only), band_normals(dense))
    a, b = extract_surface(band_only, fields=[]), extract_surface(dense, fields=[])
    assert not band_only.has_dense
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    ta, tb = transfer_error(s, band_only, a, ["z"]), transfer_error(s, dense, b, ["z"])
    assert ta["geometry"] == tb["geometry"] and ta["data"] == tb["data"]


def test_convert_memory_follows_the_band(monkeypatch):
    """A small sphere in a large box (dense ψ: 8 B × 22.0 M voxels = 176 MB): the convert, the file and its
    reading, and the transfer error's marching cubes trace far less than the box."""
    from meshlevel.convert import marching_cubes as MC
    from meshlevel.convert.transfer import transfer_error

    monkeypatch.setattr(MC, "SLAB_BYTES", 1 << 20)  # marching cubes in slabs of 1 MB
    V, F = icosphere(4)
    s = Surface(V, F)
    spec = GridSpec(voxel_size=0.04, margin=115, band=3)
    mesh_to_levelset(s, [], GridSpec(voxel_size=0.2, band=3))  # imports and kernels loaded before tracing
    tracemalloc.start()
    try:
        ls, rep = mesh_to_levelset(s, [], spec)
        _, peak_convert = tracemalloc.get_traced_memory()
        tracemalloc.reset_peak()
        tr = transfer_error(s, ls, None, [], extract=True)
        _, peak_transfer = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    N, B = ls.n_voxels, ls.n_band
    print(f"\nbox {ls.shape} = {N} voxels, band {B} voxels; traced peak: convert {peak_convert / 1e6:.1f} MB "
          f"({peak_convert / B:.0f} B per band voxel), transfer error {peak_transfer / 1e6:.1f} MB; "
          f"a dense ψ alone: {8 * N / 1e6:.0f} MB")
    assert N > 2e7 and B < 1e5
    assert not ls.has_dense
    assert peak_convert <= 400 * B + 4 * N / 512 + 2e6  # the band's arrays (and a block table), not the box
    assert peak_transfer <= 400 * B + (1 << 20) * 4 + 2e6
    assert tr["topology"]["before"] == tr["topology"]["after"]


@pytest.mark.needs_kernels
def test_marching_cubes_by_slabs_is_the_single_pass():
    """Slabs of 1, 3 and all cells: the same vertices and faces, in the same order, as one pass over the
    volume, on a rough volume with a grid point exactly on the level (welded vertices)."""
    from meshlevel.convert.marching_cubes import marching_cubes, marching_cubes_slabs

    rng = np.random.default_rng(0)
    x = np.linspace(-1, 1, 37)
    psi = (np.sqrt(x[:, None, None] ** 2 + x[None, :, None] ** 2 + (1.3 * x[None, None, :]) ** 2) - 0.6
           + 0.05 * rng.standard_normal((37, 37, 37)))
    psi[5, 5, 5] = 0.0
    v, f = marching_cubes(psi)
    assert len(f) > 5000
    for planes in (1, 3, 100):
        v2, f2 = marching_cubes_slabs(psi.shape, lambda a, b: psi[a:b], 0.0, 8 * 37 * 37 * planes)
        assert np.array_equal(v, v2) and np.array_equal(f, f2) and f2.dtype == np.int64


def test_fold_count_alone_or_beside_the_extraction(sphere_ls, monkeypatch):
    from meshlevel.convert import transfer as T

    s, ls = sphere_ls
    beside = T.transfer_error(s, ls, None, ["z"], extract=True)
    monkeypatch.setattr(T, "CONCURRENT_FOLDS_MAX_BAND", 0)
    alone = T.transfer_error(s, ls, None, ["z"], extract=True)
    assert alone == beside and "folds" in alone
