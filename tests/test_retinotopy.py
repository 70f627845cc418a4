"""Angles smoothed as angles, intrinsic gradients, the visual field sign and the synthetic retinotopy case."""

import math
import os

import nibabel as nib
import nilearn
import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel import retinotopy as rt
from meshlevel.angles import from_unit_vectors, smooth_angles, to_unit_vectors, wrap
from meshlevel.flows import Flow
from meshlevel.geometry.normals import vertex_normals
from meshlevel.geometry.shapes import grid, icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_field, write_surface
from meshlevel.options import TimeSpec
from meshlevel.smooth import smooth_surface
from meshlevel_cli.main import main

FSAVERAGE5 = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def gifti(name):
    return [a.data for a in nib.load(os.path.join(FSAVERAGE5, name)).darrays]


def test_unit_vectors_round_trip_and_wrap():
    theta = np.array([-179.0, -90.0, 0.0, 45.0, 180.0])
    xy = to_unit_vectors(theta, "degrees")
    assert np.allclose(np.hypot(xy[:, 0], xy[:, 1]), 1.0)
    back = from_unit_vectors(xy, "degrees")
    assert np.allclose(wrap(back - theta, "degrees"), 0.0, atol=1e-12)
    assert np.allclose(from_unit_vectors(xy, "degrees", positive=True), [181, 270, 0, 45, 180])
    # the mean of 359° and 1° is 0°, not 180°
    mean = from_unit_vectors(to_unit_vectors(np.array([359.0, 1.0]), "degrees").mean(axis=0)[None], "degrees")
    assert abs(mean[0]) < 1e-9


def test_angles_near_pi_stay_near_pi():
    """must-show 3: angles near ±π smoothed as angles stay near ±π; smoothed as numbers they go to 0."""
    V, F = icosphere(4)
    rng = np.random.default_rng(0)
    theta = wrap(math.pi + rng.normal(0, 0.3, len(V)))  # both sides of the cut: near +π and near −π
    assert (theta > 0).mean() > 0.3 and (theta < 0).mean() > 0.3
    s = Surface(V, F, {"phase": theta})
    for flow in (Flow("heat"), Flow("beltrami", beta=1.0)):
        out, rep = smooth_angles(s, ["phase"], flow, TimeSpec(time=0.02))
        as_angle = out.fields["phase"]
        as_number, _ = smooth_surface(s, ["phase"], flow, TimeSpec(time=0.02))
        dist_angle = np.abs(wrap(as_angle - math.pi))  # distance to ±π round the circle
        dist_number = np.abs(wrap(as_number.fields["phase"] - math.pi))
        print(f"\nmust-show 3: {flow.name}: |θ − π| mean {dist_angle.mean():.3f}, max {dist_angle.max():.3f} "
              f"as angles; as numbers {dist_number.mean():.3f} "
              f"(|θ| mean {np.abs(as_number.fields['phase']).mean():.3f}); "
              f"raw {np.abs(wrap(theta - math.pi)).mean():.3f}; resultant length mean "
              f"{rep['angles']['phase']['resultant_mean']:.3f}")
        raw = np.abs(wrap(theta - math.pi)).mean()
        if flow.name == "heat":
            assert dist_angle.max() < 0.15 and dist_angle.mean() < 0.05  # near ±π, far less noisy than raw
            assert dist_number.mean() > 2.5  # as numbers: collapsed towards 0
            assert rep["angles"]["phase"]["resultant_mean"] > 0.9
        else:  # Beltrami keeps large jumps: as numbers it keeps the ±π cut as an edge and smooths little
            assert dist_angle.mean() < 0.8 * raw
            assert dist_number.mean() > 0.95 * raw


def test_gradient_of_z_on_the_sphere():
    V, F = icosphere(5)
    g = rt.vertex_gradient(V, F, V[:, 2])
    exact = np.array([0.0, 0.0, 1.0]) - V * V[:, 2:3]  # the tangent part of e_z
    err = np.linalg.norm(g - exact, axis=1).max()
    print(f"\ngradient of z on icosphere(5): max error {err:.2e}")
    assert err < 5e-3
    assert np.abs(np.einsum("ij,ij->i", g, vertex_normals(V, F))).max() < 1e-12  # tangent


def test_angle_gradient_has_no_jump_at_the_wrap():
    V, F = grid(21, 21, spacing=0.05)
    V = V + np.array([0.5, -0.5, 0.0])  # x in [0.5, 1.5], y in [-0.5, 0.5]
    x, y = V[:, 0], V[:, 1]
    theta = wrap(np.arctan2(y, x) + math.pi)  # crosses the cut ±π along y = 0
    exact = np.stack([-y, x, 0 * x], axis=1) / (x * x + y * y)[:, None]
    g = rt.vertex_gradient(V, F, theta, angle=True)
    g_num = rt.vertex_gradient(V, F, theta)
    e, e_num = (np.linalg.norm(a - exact, axis=1) for a in (g, g_num))
    inner = (np.abs(x - 1.0) < 0.49) & (np.abs(y) < 0.49)
    print(f"\nangle gradient across the cut: max error {e[inner].max():.3g} inside, {e.max():.3g} with the "
          f"(one-sided) boundary, as an angle; {e_num.max():.3g} as a number")
    assert e[inner].max() < 0.02 and e.max() < 0.15  # O(h²) inside, O(h) on the boundary (h = 0.05)
    assert e_num.max() > 10
    gd = rt.vertex_gradient(V, F, np.degrees(theta), angle=True, units="degrees")
    assert np.allclose(gd, np.degrees(g))


def test_visual_field_sign_on_a_plane():
    V, F = grid(6, 6, spacing=0.2)
    x, y = V[:, 0], V[:, 1]
    gr = rt.vertex_gradient(V, F, x)
    assert np.allclose(rt.visual_field_sign(V, F, gr, rt.vertex_gradient(V, F, y)), 1.0)
    assert np.allclose(rt.visual_field_sign(V, F, gr, rt.vertex_gradient(V, F, -y)), -1.0)
    # 45° from ∇ρ to ∇θ: sin = 1/√2
    assert np.allclose(rt.visual_field_sign(V, F, gr, rt.vertex_gradient(V, F, x + y)), math.sqrt(0.5))
    assert np.allclose(rt.visual_field_sign(V, F, gr, rt.vertex_gradient(V, F, 0 * x)), 0.0)


def test_synthetic_vfs_table_on_fsaverage5():
    """must-show 2: fraction of vertices with the right sign away from borders, per method."""
    W, F = gifti("white_left.gii.gz")
    S, F2 = gifti("sphere_left.gii.gz")
    assert np.array_equal(F, F2)
    res = rt.synthetic_vfs_comparison(W, F, S)
    rows = {r["method"]: r["right_sign"] for r in res["rows"]}
    print(f"\nmust-show 2: synthetic VFS on fsaverage5 white, {int(res['scored'].sum())} scored vertices")
    print("| method | right sign % |\n|---|---|")
    for r in res["rows"]:
        print(f"| {r['method']} | {100 * r['right_sign']:.1f} |")
    best = max((r for r in res["rows"][2:]), key=lambda r: r["right_sign"])
    print(f"best: {best['method']} ({100 * best['right_sign']:.1f} %)")
    assert rows["noise-free maps"] == 1.0  # the mesh resolves the known map everywhere scored
    assert 0.45 < rows["raw"] < 0.65  # the noise makes the raw sign little better than a coin
    assert rows["heat σ = 3 mm"] > rows["raw"] + 0.2
    assert best["right_sign"] > 0.9
    assert all(r["right_sign"] >= rows["raw"] - 0.02 for r in res["rows"][2:])
    assert res["scored"].sum() > 500


def test_synthetic_maps_alternate_across_known_borders():
    S, _ = gifti("sphere_left.gii.gz")
    syn = rt.synthetic_retinotopy(S)
    inside = syn["area"] >= 0
    assert set(np.unique(syn["area"][inside])) == {0, 1, 2}
    assert np.array_equal(np.unique(syn["parity"][inside]), [-1, 1])
    assert np.all(syn["parity"][syn["area"] == 1] == -1) and np.all(syn["parity"][syn["area"] == 0] == 1)
    assert syn["polar_angle"][inside].min() >= -math.pi / 2 and syn["polar_angle"][inside].max() <= math.pi / 2


def test_vfs_phases_and_gradients_smoothing_run():
    V, F = grid(15, 15, spacing=1 / 14)
    x, y = V[:, 0], V[:, 1]
    s = Surface(V, F, {"pa": wrap(3 * y + 2.5), "ecc": 10 * x})
    for smoothing in ("phases", "gradients"):
        v, rep = rt.visual_field_sign_maps(s, "pa", "ecc", flow=Flow("heat"), timing=TimeSpec(time=1e-3),
                                           smoothing=smoothing)
        assert rep["smoothing"] == smoothing
        assert np.allclose(v, 1.0, atol=1e-6)  # linear maps stay linear (away from nothing: the sign is +1)


def test_cli_gradient_and_vfs(tmp_path):
    V, F = grid(11, 11, spacing=0.1)
    x, y = V[:, 0], V[:, 1]
    p = tmp_path / "plane.ply"
    write_surface(Surface(V, F, {"pa": wrap(2 * y + 3.0), "ecc": 5 * x}), str(p))
    r = run("gradient", p, tmp_path / "g.npy", "--field", "pa", "--angle")
    assert r.exit_code == 0, r.output
    assert np.allclose(read_field(str(tmp_path / "g.npy")), [0, 2, 0])
    r = run("vfs", p, tmp_path / "v.npy", "--polar-angle", "pa", "--eccentricity", "ecc")
    assert r.exit_code == 0, r.output
    assert np.allclose(read_field(str(tmp_path / "v.npy")), 1.0)
    r = run("vfs", p, tmp_path / "v2.ply", "--polar-angle", "pa", "--eccentricity", "ecc", "--fwhm", "0.1",
            "--beta", "1", "--smooth", "phases")
    assert r.exit_code == 0, r.output
    r = run("vfs", p, tmp_path / "v3.npy", "--polar-angle", "nope", "--eccentricity", "ecc")
    assert r.exit_code == 2 and "nope" in r.output
    r = run("vfs", p, tmp_path / "v3.npy", "--polar-angle", "pa", "--eccentricity", "ecc", "--beta", "2")
    assert r.exit_code == 2 and "--time" in r.output
    r = run("vfs", p, tmp_path / "v3.npy", "--polar-angle", "pa", "--eccentricity", "ecc", "--time", "-1")
    assert r.exit_code == 2 and r.output.startswith("meshlevel: error: --time must be")
    assert not os.path.exists(tmp_path / "v3.npy")


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_gradient_refuses_non_finite(bad):
    from meshlevel.errors import DataError

    V, F = icosphere(1)
    u = V[:, 0].copy()
    u[3] = bad
    with pytest.raises(DataError, match="NaN or inf"):
        rt.vertex_gradient(V, F, u)


def plane_with_wrapped_eccentricity(n=21):
    """A unit square: polar angle rising along y, eccentricity a phase turning 1.5 times along x (wrapping twice)."""
    V, F = grid(n, n, spacing=1 / (n - 1))
    x, y = V[:, 0], V[:, 1]
    return V, F, {"pa": wrap(2 * y - 1.0), "ecc": wrap(3 * math.pi * x + 2.0)}


def test_eccentricity_phase_differentiated_from_wrapped_differences():
    V, F, maps = plane_with_wrapped_eccentricity()
    s = Surface(V, F, maps)
    as_phase, rep = rt.visual_field_sign_maps(s, "pa", "ecc", eccentricity_units="phase")
    as_number, rep_n = rt.visual_field_sign_maps(s, "pa", "ecc")
    print(f"\nraw maps, eccentricity wrapping twice: right sign {np.mean(as_phase > 0):.3f} read as a phase, "
          f"{np.mean(as_number > 0):.3f} read as a number")
    assert rep["eccentricity"] == "phase" and rep_n["eccentricity"] == "number"
    assert np.allclose(as_phase, 1.0, atol=1e-9)  # ∇ρ ⟂ ∇θ everywhere: the sine is 1
    assert np.mean(as_number < 0) > 0.05  # the two wrap lines: wrong signs
    # smoothed as phases, the linear phases stay linear: still +1 everywhere
    sm, rep = rt.visual_field_sign_maps(s, "pa", "ecc", flow=Flow("heat"), timing=TimeSpec(time=1e-3),
                                        eccentricity_units="phase")
    assert np.all(sm > 0.99) and set(rep["smooth"]["angles"]) == {"pa", "ecc"}
    sm_n, _ = rt.visual_field_sign_maps(s, "pa", "ecc", flow=Flow("heat"), timing=TimeSpec(time=1e-3))
    assert np.mean(sm_n < 0) > 0.05
    # the same maps in degrees, each declared so
    deg = Surface(V, F, {"pa": np.degrees(maps["pa"]), "ecc": np.degrees(maps["ecc"])})
    d, _ = rt.visual_field_sign_maps(deg, "pa", "ecc", flow=Flow("heat"), timing=TimeSpec(time=1e-3),
                                     units="degrees", eccentricity_units="phase-degrees")
    assert np.allclose(d, sm, atol=1e-9)
    mixed = Surface(V, F, {"pa": maps["pa"], "ecc": np.degrees(maps["ecc"])})
    m, _ = rt.visual_field_sign_maps(mixed, "pa", "ecc", eccentricity_units="phase-degrees")
    assert np.allclose(m, 1.0, atol=1e-9)
    from meshlevel.errors import ParameterError

    with pytest.raises(ParameterError, match="eccentricity_units"):
        rt.visual_field_sign_maps(s, "pa", "ecc", eccentricity_units="turns")


def test_phase_encoded_eccentricity_on_fsaverage5():
    """The synthetic three areas with the eccentricity a ring stimulus's phase (wrapping inside the map, its
    noise wrapped, 10 % dropouts uniform phases), heat at FWHM 12 mm: both maps smoothed as phases against
    the eccentricity smoothed and differentiated as a number."""
    W, F = gifti("white_left.gii.gz")
    S, _ = gifti("sphere_left.gii.gz")
    t, t3 = TimeSpec(fwhm=12.0), TimeSpec(time=4.5)
    methods = [("raw", None, None, "phases"), ("raw, eccentricity as a number", None, None, "phases", "degrees"),
               ("heat σ = 3 mm, both maps as phases", Flow("heat"), t3, "phases"),
               ("heat σ = 3 mm, eccentricity as a number", Flow("heat"), t3, "phases", "degrees"),
               ("heat, both maps as phases", Flow("heat"), t, "phases"),
               ("heat, eccentricity as a number", Flow("heat"), t, "phases", "degrees")]
    res = rt.synthetic_vfs_comparison(W, F, S, methods, eccentricity_cycles=1.0, dropout=0.1)
    rows = {r["method"]: r["right_sign"] for r in res["rows"]}
    print(f"\nphase-encoded eccentricity, {int(res['scored'].sum())} scored vertices:")
    print("| method | right sign % |\n|---|---|")
    for r in res["rows"]:
        print(f"| {r['method'].replace('heat,', 'heat FWHM 12 mm,')} | {100 * r['right_sign']:.1f} |")
    print(f"heat FWHM 12 mm: right sign {rows['heat, both maps as phases']:.3f} with both maps smoothed as phases, "
          f"{rows['heat, eccentricity as a number']:.3f} with the eccentricity as a number (raw {rows['raw']:.3f})")
    assert rows["heat σ = 3 mm, eccentricity as a number"] < rows["heat σ = 3 mm, both maps as phases"] - 0.2
    assert res["eccentricity_units"] == "phase"
    assert rows["noise-free maps"] == 1.0
    assert rows["heat, both maps as phases"] > 0.95
    assert rows["heat, eccentricity as a number"] < rows["heat, both maps as phases"] - 0.25
    assert np.ptp(res["eccentricity"]) > 6.0  # the phases do wrap (both ends of [−π, π) are used)


def test_cli_vfs_eccentricity_units(tmp_path):
    V, F, maps = plane_with_wrapped_eccentricity(15)
    p = tmp_path / "plane.ply"
    write_surface(Surface(V, F, maps), str(p))
    r = run("vfs", p, tmp_path / "phase.npy", "--polar-angle", "pa", "--eccentricity", "ecc",
            "--eccentricity-units", "phase", "--fwhm", "0.05")
    assert r.exit_code == 0, r.output
    assert "eccentricity as a phase" in r.output
    assert np.all(read_field(str(tmp_path / "phase.npy")) > 0.99)
    r = run("vfs", p, tmp_path / "number.npy", "--polar-angle", "pa", "--eccentricity", "ecc", "--fwhm", "0.05")
    assert r.exit_code == 0 and "eccentricity as a number" in r.output
    assert np.mean(read_field(str(tmp_path / "number.npy")) < 0) > 0.05
    np.save(tmp_path / "pa_deg.npy", np.degrees(maps["pa"]))
    np.save(tmp_path / "ecc_deg.npy", np.degrees(maps["ecc"]))
    r = run("vfs", p, tmp_path / "deg.npy", "--polar-angle", tmp_path / "pa_deg.npy", "--eccentricity",
            tmp_path / "ecc_deg.npy", "--polar-angle-units", "degrees", "--eccentricity-units", "phase-degrees")
    assert r.exit_code == 0, r.output
    assert np.allclose(read_field(str(tmp_path / "deg.npy")), 1.0)
    r = run("vfs", p, tmp_path / "bad.npy", "--polar-angle", "pa", "--eccentricity", "ecc",
            "--eccentricity-units", "turns")
    assert r.exit_code == 2 and not os.path.exists(tmp_path / "bad.npy")
