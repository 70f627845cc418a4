"""Level-set files and marching-cubes extraction with field sampling, on an analytic sphere."""

import numpy as np
import pytest

from meshlevel.convert.extract import extract_surface
from meshlevel.geometry.levelset import LevelSet
from meshlevel.io.levelset import read_levelset, write_levelset


def sphere_levelset(n=40, affine=None, band=3.0):
    h = 2.6 / n
    if affine is None:
        affine = np.eye(4)
        affine[:3, :3] *= h
        affine[:3, 3] = -1.3
    ijk = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), axis=-1).reshape(-1, 3).astype(float)
    X = ijk @ affine[:3, :3].T + affine[:3, 3]
    psi = (np.linalg.norm(X, axis=1) - 1).reshape(n, n, n)
    hh = np.linalg.norm(affine[:3, :3], axis=0).max()
    bi = np.flatnonzero(np.abs(psi).ravel() <= band * hh)
    P = X[bi] / np.linalg.norm(X[bi], axis=1)[:, None]
    u = P[:, 2] + P[:, 0] ** 2 - P[:, 1] ** 2 + 3 * P[:, 0] * P[:, 1] * P[:, 2]
    return LevelSet(np.clip(psi, -(band + 1) * hh, (band + 1) * hh), affine, band, bi, {"u": u, "v": P.copy()},
                    {"v": "vector"})


def exact(V):
    Q = V / np.linalg.norm(V, axis=1)[:, None]
    return Q[:, 2] + Q[:, 0] ** 2 - Q[:, 1] ** 2 + 3 * Q[:, 0] * Q[:, 1] * Q[:, 2]


@pytest.mark.parametrize("interp,tol", [("linear", 3e-3), ("cubic", 1e-4)])
def test_extraction_geometry_orientation_and_fields(interp, tol):
    ls = sphere_levelset()
    s = extract_surface(ls, interp=interp)
    V, F = s.vertices, s.faces
    r = np.linalg.norm(V, axis=1)
    assert np.abs(r - 1).max() < 0.02 * ls.h  # marching cubes on an exact distance
    vol = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6
    assert vol == pytest.approx(4 * np.pi / 3, rel=5e-3)  # positive: outward normals
    assert np.abs(s.fields["u"] - exact(V)).max() < tol  # measured 1.9e-3 linear, 3.9e-5 cubic
    assert s.fields["v"].shape == (len(V), 3)


def test_oblique_mirrored_affine_keeps_outward_orientation():
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    if np.linalg.det(Q) > 0:
        Q[:, 0] *= -1  # a mirroring (radiological) orientation
    h = 2.6 / 40
    A = np.eye(4)
    A[:3, :3] = Q * h
    A[:3, 3] = -A[:3, :3] @ np.full(3, 19.5)
    s = extract_surface(sphere_levelset(affine=A))
    V, F = s.vertices, s.faces
    vol = np.einsum("ij,ij->i", V[F[:, 0]], np.cross(V[F[:, 1]], V[F[:, 2]])).sum() / 6
    assert vol == pytest.approx(4 * np.pi / 3, rel=5e-3)


@pytest.mark.parametrize("ext", [".npz", ".nii.gz"])
def test_levelset_files_round_trip(tmp_path, ext):
    ls = sphere_levelset(24, band=4.0)
    ls.closest_face = np.arange(ls.n_band)
    ls.closest_bary = np.full((ls.n_band, 3), 1 / 3)
    p = str(tmp_path / ("ls" + ext))
    write_levelset(ls, p)
    back = read_levelset(p)
    assert back.shape == ls.shape and np.allclose(back.affine, ls.affine, rtol=1e-6, atol=1e-7)  # NIfTI: float32 srows
    assert np.array_equal(back.band_index, ls.band_index)
    assert back.band == ls.band
    tol = 0 if ext == ".npz" else 1e-6
    assert np.abs(back.psi.reshape(-1)[ls.band_index] - ls.psi.reshape(-1)[ls.band_index]).max() <= tol
    for name in ("u", "v"):
        assert np.abs(back.fields[name] - ls.fields[name]).max() <= tol
    if ext == ".npz":
        assert np.array_equal(back.closest_face, ls.closest_face)
        assert back.kinds == {"v": "vector"}
    else:
        assert (tmp_path / "ls.u.nii.gz").exists() and (tmp_path / "ls.v.nii.gz").exists()
        assert back.closest_face is None


def test_no_zero_crossing_is_refused():
    from meshlevel.errors import DataError

    ls = sphere_levelset(16)
    ls.psi[:] = 1.0
    with pytest.raises(DataError):
        extract_surface(ls)
