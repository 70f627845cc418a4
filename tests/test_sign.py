"""Inside/outside signs: exact on closed meshes, robust (winding, rays) on defective ones."""

import numpy as np
import pytest

from meshlevel.convert.distance import band_distances
from meshlevel.convert.sign import (
    choose_sign_method,
    sign_band,
    signs,
    winding_numbers,
)
from meshlevel.errors import DataError, UsageError
from meshlevel.geometry.grid import grid_for_mesh
from meshlevel.geometry.quality import mesh_report
from meshlevel.geometry.shapes import icosphere, torus

pytest.importorskip("igl")
pytest.importorskip("embreex")

METHODS = ["pseudonormal", "winding", "rays", "floodfill"]


def sphere_signed(p):
    return np.linalg.norm(p, axis=1) - 1.0


def torus_signed(p, R=1.0, r=0.35):
    return np.hypot(np.hypot(p[:, 0], p[:, 1]) - R, p[:, 2]) - r


def deviation(v, f, analytic):
    """An upper bound of how far the mesh strays from the analytic surface."""
    x = v[f]
    pts = np.concatenate([x.mean(axis=1), 0.5 * (x[:, 0] + x[:, 1]), 0.5 * (x[:, 1] + x[:, 2]),
                          0.5 * (x[:, 2] + x[:, 0])])
    return float(np.max(np.abs(analytic(pts)))) * 1.01


CASES = {
    "sphere1": (lambda: icosphere(1), sphere_signed, 24),
    "sphere2": (lambda: icosphere(2), sphere_signed, 32),
    "sphere3": (lambda: icosphere(3), sphere_signed, 40),
    "torus12": (lambda: torus(1.0, 0.35, 12, 6), torus_signed, 28),
    "torus24": (lambda: torus(1.0, 0.35, 24, 12), torus_signed, 36),
    "torus48": (lambda: torus(1.0, 0.35, 48, 24), torus_signed, 44),
}


@pytest.fixture(scope="module")
def bands():
    """Each case's band, and the polyhedron's own inside/outside as the truth:
    the analytic sign where the mesh and the surface cannot disagree, the
    exact (direct-sum) winding number of the mesh elsewhere."""
    out = {}
    for name, (make, analytic, res) in CASES.items():
        v, f = make()
        g = grid_for_mesh(v, f, resolution=res)
        bd = band_distances(v, f, g)
        p = bd.points()
        phi = analytic(p)
        clear = np.abs(phi) > deviation(v, f, analytic)
        truth = np.where(phi < 0, -1, 1)
        truth[~clear] = np.where(winding_numbers(v, f, p[~clear], exact=True) > 0.5, -1, 1)
        out[name] = (v, f, bd, truth, clear)
    return out


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("method", METHODS + ["auto"])
def test_every_sign_correct_on_closed_meshes(bands, name, method):
    v, f, bd, truth, clear = bands[name]
    s, info = sign_band(v, f, bd, method)
    assert clear.sum() > 0.8 * bd.n
    assert np.array_equal(s, truth), f"{np.sum(s != truth)} wrong signs"
    print(f"\nmust-show 1: {name}, {method}: {np.sum(s != truth)} wrong signs of {bd.n}")
    assert "warning" not in info
    if method == "auto":
        assert info["method"] == "pseudonormal" and "closed" in info["reason"]


def holed_sphere(k=3, zcut=0.93):
    v, f = icosphere(k)
    c = v[f].mean(axis=1)
    return v, f[c[:, 2] < zcut]


def pinholed_sphere(k=3):
    """The sphere without the faces around its topmost vertex: one small hole."""
    v, f = icosphere(k)
    top = np.argmax(v[:, 2])
    return v, f[~np.any(f == top, axis=1)]


def flipped_sphere(k=3, xcut=0.9):
    v, f = icosphere(k)
    c = v[f].mean(axis=1)
    f = f.copy()
    m = c[:, 0] > xcut
    f[m] = f[m][:, ::-1]
    return v, f


@pytest.fixture(scope="module")
def defective():
    out = {}
    for name, (v, f), centre in [
        ("hole", holed_sphere(), np.array([0.0, 0.0, 1.0])),
        ("flipped", flipped_sphere(), np.array([1.0, 0.0, 0.0])),
    ]:
        g = grid_for_mesh(v, f, resolution=48)
        out[name] = (v, f, band_distances(v, f, g), centre)
    return out


@pytest.mark.parametrize("name", ["hole", "flipped"])
@pytest.mark.parametrize("method", ["winding", "rays", "auto"])
def test_robust_signs_away_from_defects(defective, name, method):
    v, f, bd, centre = defective[name]
    s, info = sign_band(v, f, bd, method)
    p = bd.points()
    away = np.linalg.norm(bd.closest - centre, axis=1) > 0.6       # the defect spans ~0.4
    clear = np.abs(sphere_signed(p)) > deviation(v, f, sphere_signed)
    truth = np.where(sphere_signed(p) < 0, -1, 1)
    sel = away & clear
    assert sel.sum() > 0.5 * bd.n
    print(f"\nmust-show 2: {name}, {method}: {100 * np.mean(s[sel] == truth[sel]):.2f} % right away from the "
          f"defect, {100 * np.mean(s[clear] == truth[clear]):.2f} % overall")
    assert np.mean(s[sel] == truth[sel]) >= 0.99
    # and overall they stay mostly right even next to the defect
    assert np.mean(s[clear] == truth[clear]) >= 0.95
    if method == "auto":
        assert info["method"] == ("winding" if name == "hole" else "rays")


@pytest.mark.parametrize("name", ["hole", "flipped"])
def test_pseudonormal_warns_on_defective_meshes(defective, name):
    v, f, bd, _ = defective[name]
    s, info = sign_band(v, f, bd, "pseudonormal")
    assert "warning" in info and ("boundary" in info["warning"] or "inconsistent" in info["warning"])
    print(f"\nmust-show 2: {name}, pseudonormal warns: {info['warning']}")
    with pytest.raises(DataError, match="pseudonormal"):
        sign_band(v, f, bd, "pseudonormal", strict=True)


def test_pseudonormal_is_wrong_on_flipped_patch_rays_are_not(defective):
    v, f, bd, _ = defective["flipped"]
    p = bd.points()
    truth = np.where(sphere_signed(p) < 0, -1, 1)
    clear = np.abs(sphere_signed(p)) > deviation(v, f, sphere_signed)
    s_pn, _ = sign_band(v, f, bd, "pseudonormal")
    s_ray, _ = sign_band(v, f, bd, "rays")
    print(f"\nmust-show 2: flipped patch, pseudonormal {100 * np.mean(s_pn[clear] != truth[clear]):.2f} % wrong, "
          f"rays {100 * np.mean(s_ray[clear] != truth[clear]):.2f} % wrong")
    assert np.mean(s_pn[clear] != truth[clear]) > 0.01       # the flipped cap is signed inside out
    assert np.array_equal(s_ray[clear], truth[clear])         # parity does not care


def test_floodfill_seals_a_hole_smaller_than_the_band():
    v, f = pinholed_sphere(3)                                 # hole radius ~0.15
    rep = mesh_report(v, f)
    assert rep["boundary_loops"] == 1
    g = grid_for_mesh(v, f, resolution=40)                    # 3 h ~ 0.2 > the hole's radius
    bd = band_distances(v, f, g)
    s, info = sign_band(v, f, bd, "floodfill")
    assert info["inside_regions"] >= 1
    p = bd.points()
    clear = np.abs(sphere_signed(p)) > deviation(v, f, sphere_signed)
    truth = np.where(sphere_signed(p) < 0, -1, 1)
    assert np.mean(s[clear] == truth[clear]) >= 0.99


def test_choose_sign_method_from_reports():
    v, f = icosphere(2)
    assert choose_sign_method(mesh_report(v, f))[0] == "pseudonormal"
    m, why = choose_sign_method(mesh_report(*holed_sphere(2)))
    assert m == "winding" and "boundary" in why
    m, why = choose_sign_method(mesh_report(*flipped_sphere(2)))
    assert m == "rays" and "inconsistent" in why
    m, why = choose_sign_method({**mesh_report(v, f), "self_intersections": 3})
    assert m == "winding" and "self-intersections" in why


def test_exact_is_said_only_of_meshes_checked_free_of_self_intersections():
    from meshlevel.geometry.self_intersection import self_intersections

    v, f = icosphere(2)
    rep = mesh_report(v, f)
    m, why = choose_sign_method(rep)                                # not checked: no claim
    assert m == "pseudonormal" and "exact" not in why and "not checked" in why
    m, why = choose_sign_method({**rep, **self_intersections(v, f)})
    assert m == "pseudonormal" and why.endswith("without self-intersections: pseudonormal signs are exact")
    two_v, two_f = np.vstack([v, v + [1.1, 0.13, 0.07]]), np.vstack([f, f + len(v)])
    rep = mesh_report(two_v, two_f)
    m, why = choose_sign_method({**rep, **self_intersections(two_v, two_f)})
    assert m == "winding" and why.startswith("2 closed parts, 1 intersecting pair (") and "union" in why
    # sign_band's auto runs the check itself when its report lacks it
    g = grid_for_mesh(two_v, two_f, resolution=24)
    _, info = sign_band(two_v, two_f, band_distances(two_v, two_f, g), "auto", report=rep)
    assert info["method"] == "winding" and "the inside is the union" in info["reason"]


def test_winding_sign_is_the_union_of_overlapping_parts():
    """Points inside two overlapping spheres have winding number 2 and are inside, as are points of one only."""
    v, f = icosphere(3)
    two_v, two_f = np.vstack([v, v + [1.0, 0.0, 0.0]]), np.vstack([f, f + len(v)])
    p = np.array([[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0], [1.5, 0.0, 0.0], [0.5, 0.0, 0.95], [3.0, 0.0, 0.0]])
    w = winding_numbers(two_v, two_f, p, exact=True)
    assert np.round(w).tolist() == [2, 1, 1, 0, 0]
    s, _ = signs(two_v, two_f, p, p, np.zeros(len(p), dtype=int), "winding")
    assert s.tolist() == [-1, -1, -1, 1, 1]


def test_fast_winding_matches_direct_sum():
    v, f = torus(1.0, 0.35, 24, 12)
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.5, 1.5, (400, 3))
    w_fast = winding_numbers(v, f, q)
    w_exact = winding_numbers(v, f, q, exact=True)
    assert np.array_equal(w_fast > 0.5, w_exact > 0.5)
    assert np.max(np.abs(w_fast - w_exact)) < 0.05


def test_signs_argument_errors():
    v, f = icosphere(1)
    p = np.zeros((2, 3))
    with pytest.raises(UsageError):
        signs(v, f, p, p, np.zeros(2, int), "parity")
    with pytest.raises(UsageError):
        signs(v, f, p, p[:1], np.zeros(2, int), "rays")
    with pytest.raises(UsageError, match="floodfill"):
        signs(v, f, p, p, np.zeros(2, int), "floodfill")
    with pytest.raises(DataError, match="empty"):
        signs(v, np.zeros((0, 3), int), p, p, np.zeros(2, int), "winding")


def test_fsaverage5_pial_signs_agree(fsaverage5):
    """Folded cortex: pseudonormal, winding, rays and floodfill agree on every band voxel."""
    import os

    nib = pytest.importorskip("nibabel")
    img = nib.load(os.path.join(fsaverage5, "pial_left.gii.gz"))
    v = img.darrays[0].data.astype(np.float64)
    f = img.darrays[1].data.astype(np.int64)
    g = grid_for_mesh(v, f, resolution=96)
    bd = band_distances(v, f, g)
    rep = mesh_report(v, f)
    ref, info = sign_band(v, f, bd, "auto", report=rep)
    assert info["method"] == "pseudonormal"
    for method in ("winding", "rays", "floodfill"):
        s, info = sign_band(v, f, bd, method, report=rep)
        assert np.array_equal(s, ref), f"{method}: {np.sum(s != ref)} disagreements"
    assert info["enclosed_outside_regions"] >= 1     # sulcal pockets sealed by the band
    rng = np.random.default_rng(0)
    rows = rng.choice(bd.n, 300, replace=False)
    exact = np.where(winding_numbers(v, f, bd.points()[rows], exact=True) > 0.5, -1, 1)
    assert np.array_equal(ref[rows], exact)


@pytest.mark.needs_kernels
@pytest.mark.parametrize("name", ["sphere3", "torus12", "torus48"])
def test_compiled_pseudonormal_signs_equal_numpy(bands, name, monkeypatch):
    """The compiled pseudonormal signs (pseudonormals and voxel centres inside the kernel) against the
    numpy path, sign for sign and feature count for feature count, with and without mesh_report's
    edge table."""
    import meshlevel.convert.sign as S

    v, f, bd, truth, _ = bands[name]
    tables = {}
    rep = mesh_report(v, f, quality=False, tables=tables)
    got, info = sign_band(v, f, bd, "pseudonormal", report=rep, tables=tables)
    got2, _ = sign_band(v, f, bd, "pseudonormal")
    with monkeypatch.context() as m:
        m.setattr(S, "_pointtri", None)
        ref, info_ref = sign_band(v, f, bd, "pseudonormal")
    assert np.array_equal(got, ref) and np.array_equal(got2, ref)
    assert np.array_equal(got, truth)
    for k in ("at_faces", "at_edges", "at_vertices"):
        assert info[k] == info_ref[k]
    assert info["at_edges"] > 0 and info["at_vertices"] > 0   # every branch of the kernel ran
