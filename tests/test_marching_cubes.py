"""The compiled marching cubes (meshlevel/convert/_marching.c): closed, consistently oriented, on the
level set, and the same vertices as scikit-image's where both apply."""

import numpy as np
import pytest

import meshlevel.convert.marching_cubes as MC
from meshlevel.convert.marching_cubes import marching_cubes
from meshlevel.geometry.topology import topology

needs_kernel = pytest.mark.needs_kernels  # the compiled marching cubes itself (_marching.c)


def _grid(n=41):
    x = np.linspace(-1, 1, n)
    return np.meshgrid(x, x, x, indexing="ij"), x[1] - x[0]


def _edge_counts(v, f):
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = len(v)
    _, und = np.unique(np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1]), return_counts=True)
    _, dirc = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    return und, dirc


def _signed_volume(v, f):
    return np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0


@needs_kernel
def test_table_needs_no_face_diagonals_left():
    # loops that no diagonal-free triangulation covers get a centre vertex; the count is a property of
    # the rule, and a change to it means the table changed
    assert MC._marching.centred_configurations == 116


@needs_kernel
@pytest.mark.parametrize("shape", ["sphere", "torus"])
def test_closed_oriented_and_on_the_surface(shape):
    (X, Y, Z), h = _grid()
    if shape == "sphere":
        psi, chi, vol = np.sqrt(X**2 + Y**2 + Z**2) - 0.7, 2, 4 / 3 * np.pi * 0.7**3
    else:
        psi, chi, vol = np.sqrt((np.sqrt(X**2 + Y**2) - 0.6) ** 2 + Z**2) - 0.25, 0, 2 * np.pi**2 * 0.6 * 0.25**2
    v, f = marching_cubes(psi)
    und, dirc = _edge_counts(v, f)
    assert np.all(und == 2) and np.all(dirc == 1)  # closed, each edge used once each way
    t = topology(v, f)
    assert t == {"components": 1, "euler_characteristic": chi}
    w = v * h - 1.0  # world coordinates
    # outward orientation: the signed volume is positive and near the solid's (second-order chords)
    assert _signed_volume(w, f) == pytest.approx(vol, rel=0.01)
    # every vertex lies on a grid edge at the linear zero of psi: within O(h²) of the exact surface
    if shape == "sphere":
        assert np.abs(np.linalg.norm(w, axis=1) - 0.7).max() < 0.5 * h**2 / 0.7


@needs_kernel
def test_noise_volume_is_closed_away_from_the_box_and_matches_skimage():
    from scipy.spatial import cKDTree
    from skimage.measure import marching_cubes as skimage_mc

    psi = np.random.default_rng(0).standard_normal((30, 31, 32))
    v, f = marching_cubes(psi)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = len(v)
    keys = np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1])
    u, cnt = np.unique(keys, return_counts=True)
    assert cnt.max() == 2  # manifold edges, even with every ambiguous face and cell the noise makes
    _, dirc = _edge_counts(v, f)
    assert np.all(dirc == 1)
    open_ = u[cnt == 1]

    def on_box(p):
        return np.any((p == 0) | (p == np.array(psi.shape) - 1), axis=1)

    assert open_.size > 0 and np.all(on_box(v[open_ // n]) & on_box(v[open_ % n]))  # open only at the box
    # the grid-edge vertices are skimage's (it computes them in float32), both ways; the centre
    # vertices each side adds for its ambiguous cells differ
    vs, _, _, _ = skimage_mc(psi, 0.0, gradient_direction="descent", allow_degenerate=False)
    ours = v[np.count_nonzero(np.abs(v - np.round(v)) < 1e-12, axis=1) >= 2]
    theirs = vs[np.count_nonzero(np.abs(vs - np.round(vs)) < 1e-5, axis=1) >= 2]
    assert cKDTree(theirs).query(ours)[0].max() < 1e-4
    assert cKDTree(ours).query(theirs)[0].max() < 1e-4
    assert len(ours) == len(theirs)


@needs_kernel
def test_exact_zeros_on_grid_points_are_welded():
    (X, Y, Z), h = _grid(21)
    psi = X.copy()  # the plane x = 0 passes through grid points exactly
    v, f = marching_cubes(psi)
    used = np.unique(f)
    assert np.allclose(v[used, 0], 10.0)  # on the plane, index 10
    # one vertex per grid point of the plane, no collapsed triangles
    assert len(used) == 21 * 21
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))


def test_fallback_is_skimage(monkeypatch):
    (X, Y, Z), h = _grid(25)
    psi = np.sqrt(X**2 + Y**2 + Z**2) - 0.6
    monkeypatch.setattr(MC, "_marching", None)
    v, f = marching_cubes(psi)
    assert topology(v, f) == {"components": 1, "euler_characteristic": 2}
    assert _signed_volume(v * h, f) > 0


def test_refuses_flat_volume():
    with pytest.raises(ValueError, match="at least 2"):
        marching_cubes(np.zeros((1, 5, 5)))


def _volumes():
    (X, Y, Z), _ = _grid()
    t1 = np.sqrt((np.sqrt((X - 0.4) ** 2 + Y**2) - 0.35) ** 2 + Z**2) - 0.15
    t2 = np.sqrt((np.sqrt((X + 0.4) ** 2 + Y**2) - 0.35) ** 2 + Z**2) - 0.15
    smooth = {
        "sphere": np.sqrt(X**2 + Y**2 + Z**2) - 0.7,
        "torus": np.sqrt((np.sqrt(X**2 + Y**2) - 0.6) ** 2 + Z**2) - 0.25,
        "two spheres": np.minimum(np.sqrt((X - 0.45) ** 2 + Y**2 + Z**2), np.sqrt((X + 0.45) ** 2 + Y**2 + Z**2)) - 0.4,
        "genus 2": np.minimum(t1, t2),
        "plane through grid points": X.copy(),
    }
    import scipy.ndimage as ndi

    rng = np.random.default_rng(0)
    noise = {f"noise, sigma {s}": ndi.gaussian_filter(rng.standard_normal((40, 41, 42)), s) for s in (2.5, 1.5, 1.0)}
    noise["white noise"] = rng.standard_normal((30, 31, 32))
    return smooth, noise


def _mc_topology(v, f, shape):
    """Components, χ, and edges that are open (one face) away from the box or shared by > 2 faces."""
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    n = len(v)
    keys, cnt = np.unique(np.minimum(e[:, 0], e[:, 1]) * n + np.maximum(e[:, 0], e[:, 1]), return_counts=True)
    ends = np.stack([keys[cnt == 1] // n, keys[cnt == 1] % n])
    on_box = np.any((np.abs(v) < 1e-9) | (np.abs(v - (np.array(shape) - 1)) < 1e-9), axis=1)
    t = topology(v, f)
    return {"components": t["components"], "euler_characteristic": t["euler_characteristic"],
            "open_inside": int(np.sum(~(on_box[ends[0]] & on_box[ends[1]]))), "nonmanifold": int(np.sum(cnt > 2))}


@needs_kernel
def test_compiled_and_skimage_fallback_agree_on_topology(monkeypatch):
    """Where the two marching cubes may differ: cells whose faces do not decide the surface. Lewiner's
    fallback resolves them with a cell-interior test, the compiled one does not (its Known bugs), so on
    rough volumes the fallback makes tunnels the compiled one lacks. Measured: identical on the five smooth
    volumes; on noise (Gaussian-filtered at σ voxels) χ −66 vs −68 (σ 2.5), −271 vs −273 (1.5), −890 vs −938
    (1.0) with the same components; white noise 101 vs 94 components, χ −4806 vs −5172. Both are closed and
    manifold inside the box on every volume."""
    smooth, noise = _volumes()
    kernel = MC._marching
    for name, psi in {**smooth, **noise}.items():
        monkeypatch.setattr(MC, "_marching", kernel)
        a = _mc_topology(*marching_cubes(psi), psi.shape)
        monkeypatch.setattr(MC, "_marching", None)
        b = _mc_topology(*marching_cubes(psi), psi.shape)
        print(f"\nmarching cubes topology, {name}: compiled {a}, scikit-image {b}")
        for t in (a, b):
            assert t["open_inside"] == 0 and t["nonmanifold"] == 0, (name, t)
        if name in smooth:
            assert a == b, name
        else:
            # the fallback's extra tunnels lower χ (each by 2); only the ambiguous cells differ
            assert a["euler_characteristic"] >= b["euler_characteristic"], name
            assert (a["euler_characteristic"] - b["euler_characteristic"]) % 2 == 0
            assert abs(a["components"] - b["components"]) <= 0.1 * a["components"], name
