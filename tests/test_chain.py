"""The implicit backend from the user's side: chained from meshes, level-set files, volumes along a surface."""

import json

import numpy as np
import pytest
from click.testing import CliRunner
from helpers import sphere_exact, sphere_field

from meshlevel.chain import smooth_surface_implicit
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_surface
from meshlevel.options import GridSpec, TimeSpec
from meshlevel.smooth import smooth_surface
from meshlevel_cli.main import main

T = 0.05


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def ico5():
    V, F = icosphere(5)
    return Surface(V, F, {"u": sphere_field(V)})


def test_chained_heat_on_the_sphere_converges(ico5):
    V = ico5.vertices
    ref = sphere_exact(V, T)
    rows = []
    for res in (20, 32, 40, None):  # None: the default grid (79³ here)
        out, rep = smooth_surface_implicit(ico5, ["u"], Flow("heat"), TimeSpec(time=T), GridSpec(resolution=res))
        err = np.linalg.norm(out.fields["u"] - ref) / np.linalg.norm(ref)
        rows.append((rep["conversion"]["grid"]["shape"][0], rep["conversion"]["band"]["voxels"], err,
                     rep["transfer"]["data"]["u"]["relative_rms"]))
    print("\ngrid  band voxels  rel. L2 at vertices  round-trip floor")
    for r in rows:
        print(f"{r[0]:4d}  {r[1]:11d}  {100 * r[2]:18.4f}%  {100 * r[3]:.4f}%")
    assert rows[-1][2] <= 0.005  # 0.5 % at the finest grid
    # measured 1.5 %, 0.047 %, 0.031 %: falls until it meets the floor of the mesh's own linear
    # interpolation (≈ 0.04–0.06 % from 48³ on, where the round-trip column sits too)
    assert rows[0][2] > rows[1][2] > rows[2][2]


@pytest.mark.parametrize("flow", [Flow("beltrami", beta=0.1), Flow("tv", epsilon=0.1)], ids=["beltrami", "tv"])
def test_implicit_agrees_with_explicit(ico5, flow):
    imp, rep = smooth_surface_implicit(ico5, ["u"], flow, TimeSpec(time=T), GridSpec())
    exp, _ = smooth_surface(ico5, ["u"], flow, TimeSpec(time=T))
    a, b = exp.fields["u"], imp.fields["u"]
    diff = np.linalg.norm(a - b) / np.linalg.norm(a)
    floor = rep["transfer"]["data"]["u"]["relative_rms"]
    print(f"\n{flow.name}: implicit vs explicit {100 * diff:.3f}%, round-trip floor {100 * floor:.3f}%")
    assert diff <= floor + 0.01  # measured 0.07 % against a 0.06 % floor


def test_levelset_file_smoothing_and_errors(tmp_path, ico5):
    V, F = icosphere(3)
    s = Surface(V, F, {"u": sphere_field(V)})
    mesh = tmp_path / "s.ply"
    write_surface(s, str(mesh))
    ls = tmp_path / "s.npz"
    assert run("convert", mesh, ls, "--resolution", "40", "-q").exit_code == 0
    out = tmp_path / "o.npz"
    r = run("smooth", ls, out, "--flow", "beltrami", "--beta", "0.1", "--time", "0.02", "--report", tmp_path / "r.json")
    assert r.exit_code == 0, r.output
    rep = json.load(open(tmp_path / "r.json"))
    assert rep["scheme"] == "closest-point" and rep["band_voxels"] > 1000
    # a level set without fields
    assert run("convert", mesh, tmp_path / "bare.npz", "--resolution", "40", "--field", "u", "-q").exit_code == 0
    z = dict(np.load(tmp_path / "bare.npz"))
    z.pop("field:u")
    np.savez(tmp_path / "nofield.npz", **z)
    r = run("smooth", tmp_path / "nofield.npz", tmp_path / "x.npz", "--time", "0.01")
    assert r.exit_code == 2 and "no field" in r.stderr
    # a field missing on part of the band
    z = dict(np.load(tmp_path / "bare.npz"))
    z["field:u"][:10] = np.nan
    np.savez(tmp_path / "hole.npz", **z)
    r = run("smooth", tmp_path / "hole.npz", tmp_path / "x.npz", "--time", "0.01")
    assert r.exit_code == 1 and "band voxels" in r.stderr
    # ψ that is not a distance: refused
    z = dict(np.load(tmp_path / "bare.npz"))
    z["psi_band"] = z["psi_band"] * 5
    np.savez(tmp_path / "scaled.npz", **z)
    r = run("smooth", tmp_path / "scaled.npz", tmp_path / "x.npz", "--time", "0.01")
    assert r.exit_code == 1 and "not a signed distance" in r.stderr
    assert not (tmp_path / "x.npz").exists()


def _slabs(gap):
    """Two slabs facing each other across a thin gap: the banks of a sulcus."""
    import trimesh

    A = trimesh.creation.box(extents=(6, 6, 2))
    A.apply_translation((0, 0, -1 - gap / 2))
    B = trimesh.creation.box(extents=(6, 6, 2))
    B.apply_translation((0, 0, 1 + gap / 2))
    return Surface(np.vstack([A.vertices, B.vertices]), np.vstack([A.faces, B.faces + len(A.vertices)]))


def _oblique_two_banks(h, n):
    """An oblique n³ grid of spacing h centred on the slabs, and data 1 below z = 0, 0 above:
    (affine (4, 4), voxel centres (n³, 3), data (n, n, n))."""
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))  # an oblique acquisition
    A = np.eye(4)
    A[:3, :3] = Q * h
    A[:3, 3] = -A[:3, :3] @ np.full(3, (n - 1) / 2)
    ijk = np.stack(np.meshgrid(*[np.arange(n)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    X = ijk @ A[:3, :3].T + A[:3, 3]
    return A, X, np.where(X[:, 2] < 0, 1.0, 0.0).reshape(n, n, n)


def _contrasts(smoothed, data, X, gap, h, t):
    """The contrast between the two banks next to the gap: of ``smoothed``, and of a 3-D Gaussian of
    the same σ = √(2t) applied to ``data``."""
    from scipy import ndimage

    inner = (np.abs(X[:, 0]) < 2) & (np.abs(X[:, 1]) < 2)
    lo = inner & (X[:, 2] < -gap / 2) & (X[:, 2] > -gap / 2 - 0.3)
    hi = inner & (X[:, 2] > gap / 2) & (X[:, 2] < gap / 2 + 0.3)
    g3 = ndimage.gaussian_filter(data, np.sqrt(2 * t) / h).reshape(-1)
    along = smoothed.reshape(-1)
    return along[lo].mean() - along[hi].mean(), g3[lo].mean() - g3[hi].mean()


def test_volume_along_surface_keeps_the_banks_apart(tmp_path):
    nib = pytest.importorskip("nibabel")

    gap, h, n, t = 0.6, 0.15, 56, 0.2
    surf = _slabs(gap)
    A, X, data = _oblique_two_banks(h, n)
    series = np.stack([data, 2 * data], axis=3)  # 4-D: smoothed volume by volume
    bold = tmp_path / "bold.nii.gz"
    nib.save(nib.Nifti1Image(series.astype(np.float32), A), str(bold))
    mesh = tmp_path / "slabs.ply"
    write_surface(surf, str(mesh))
    out = tmp_path / "bold_s.nii.gz"
    r = run("smooth", bold, out, "--surface", mesh, "--time", t, "--band", "3", "--report", tmp_path / "r.json")
    assert r.exit_code == 0, r.output
    res = np.asarray(nib.load(str(out)).dataobj)
    assert res.shape == series.shape
    c_along, c_3d = _contrasts(res[..., 0], data, X, gap, h, t)
    print(f"\ncontrast across the gap: along the surface {c_along:.4f}, 3-D Gaussian {c_3d:.4f}")
    assert c_along > 0.95 and c_3d < 0.7
    assert np.allclose(res[..., 1], 2 * res[..., 0], atol=1e-5)
    rep = json.load(open(tmp_path / "r.json"))
    assert rep["volumes"] == 2 and rep["folds"]["fold_voxels"] > 0  # the banks' bands touch: reported
    far = np.abs(X[:, 2]) > 3.5  # outside the band: untouched
    assert np.array_equal(res[..., 0].reshape(-1)[far], data.reshape(-1)[far].astype(np.float32))


def test_volume_along_surface_library_calls(tmp_path):
    """smooth_volume_along_surface / smooth_nifti_along_surface called directly: the banks stay apart,
    volume by volume, the file version writes the array version's numbers (float32), and a grid
    other than the data's is refused naming the parameter."""
    nib = pytest.importorskip("nibabel")

    from meshlevel.errors import ParameterError
    from meshlevel.volume_smooth import smooth_nifti_along_surface, smooth_volume_along_surface

    gap, h, n, t = 0.6, 0.15, 56, 0.2
    surf = _slabs(gap)
    A, X, data = _oblique_two_banks(h, n)
    series = np.stack([data, 2 * data], axis=3)
    res, rep = smooth_volume_along_surface(series, A, surf, Flow("heat"), TimeSpec(time=t), GridSpec(band=3))
    assert res.shape == series.shape and rep["volumes"] == 2 and rep["folds"]["fold_voxels"] > 0
    assert rep["conversion"]["band"]["half_width_voxels"] == 3.0
    c_along, c_3d = _contrasts(res[..., 0], data, X, gap, h, t)
    print(f"\nmust-show library volume smoothing: contrast across the gap {c_along:.4f} (3-D Gaussian {c_3d:.4f})")
    assert c_along > 0.95 and c_3d < 0.7
    assert np.allclose(res[..., 1], 2 * res[..., 0], atol=1e-12)
    far = np.abs(X[:, 2]) > 3.5  # outside the band: untouched
    assert np.array_equal(res[..., 0].reshape(-1)[far], data.reshape(-1)[far])
    # the default band is 3 voxels: the same run
    res3, _ = smooth_volume_along_surface(series, A, surf, Flow("heat"), TimeSpec(time=t), GridSpec())
    assert np.array_equal(res3, res)
    bold, out = tmp_path / "bold.nii.gz", tmp_path / "bold_s.nii.gz"
    nib.save(nib.Nifti1Image(series, A), str(bold))
    frep = smooth_nifti_along_surface(str(bold), str(out), surf, Flow("heat"), TimeSpec(time=t), GridSpec(band=3))
    assert frep["volumes"] == 2
    # the file stores the affine in float32: the array version on the stored affine is the reference
    ref, _ = smooth_volume_along_surface(series, nib.load(str(bold)).affine, surf, Flow("heat"), TimeSpec(time=t),
                                         GridSpec(band=3))
    assert np.array_equal(np.asarray(nib.load(str(out)).dataobj), ref.astype(np.float32))
    for bad in (GridSpec(voxel_size=0.1), GridSpec(resolution=32)):
        with pytest.raises(ParameterError) as err:
            smooth_volume_along_surface(data, A, surf, Flow("heat"), TimeSpec(time=t), bad)
        assert err.value.parameter in ("voxel_size", "resolution")
    with pytest.raises(ParameterError, match="outside"):
        smooth_volume_along_surface(data, A, surf, Flow("heat"), TimeSpec(time=t), GridSpec(), outside="drop")
    zeroed, _ = smooth_volume_along_surface(data, A, surf, Flow("heat"), TimeSpec(time=t), GridSpec(), outside="zero")
    assert np.array_equal(zeroed.reshape(-1)[far], np.zeros(int(far.sum())))


def test_volume_surface_not_overlapping(tmp_path):
    nib = pytest.importorskip("nibabel")
    V, F = icosphere(2)
    mesh = tmp_path / "far.ply"
    write_surface(Surface(V + 100.0, F), str(mesh))
    vol = tmp_path / "v.nii.gz"
    nib.save(nib.Nifti1Image(np.zeros((10, 10, 10), np.float32), np.eye(4)), str(vol))
    r = run("smooth", vol, tmp_path / "o.nii.gz", "--surface", mesh, "--time", "1")
    assert r.exit_code == 1 and "does not overlap" in r.stderr
    assert not (tmp_path / "o.nii.gz").exists()


def test_info_on_a_level_set(tmp_path):
    V, F = icosphere(3)
    mesh = tmp_path / "s.ply"
    write_surface(Surface(V, F, {"u": sphere_field(V)}), str(mesh))
    assert run("convert", mesh, tmp_path / "s.npz", "--resolution", "40", "-q").exit_code == 0
    r = run("info", tmp_path / "s.npz")
    assert r.exit_code == 0 and "band ±5" in r.output and "u: scalar" in r.output
    d = json.loads(run("info", tmp_path / "s.npz", "--json").output)
    assert abs(d["distance_check"]["grad_norm_median"] - 1) < 0.05


def test_vertices_on_no_triangle_keep_their_values_on_the_level_set():
    # a sphere whose cap was cut away with its vertices left in the file: they are off the surface (and off
    # the band), so they keep their values, as the mesh operators keep them, and the rest is smoothed
    V, F = icosphere(3)
    F = F[V[F].mean(axis=1)[:, 2] <= 0.93]
    u = V[:, 0] + 0.5 * V[:, 2]
    used = np.zeros(len(V), bool)
    used[F.ravel()] = True
    out, rep = smooth_surface_implicit(Surface(V, F, {"u": u}), ["u"], Flow("heat"), TimeSpec(time=0.005),
                                       GridSpec(resolution=48))
    s = out.fields["u"]
    assert (~used).sum() == 13
    assert np.array_equal(s[~used], u[~used])
    assert np.all(np.isfinite(s)) and u.min() <= s.min() and s.max() <= u.max()
    assert np.abs(s[used] - u[used]).max() > 1e-4  # smoothed where there is surface
    assert any("13 vertices on no triangle keep their values" in w for w in rep["warnings"])
    assert rep["transfer"]["geometry"]["input_to_levelset"]["max_voxels"] < 1.0
