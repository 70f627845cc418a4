"""Pictures: colours follow the field, a stored reference image, shared ranges, angles, RGB, the CLI."""

import math
import os
import sys

import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel import render as rd
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_field, write_surface
from meshlevel_cli.main import main

DATA = os.path.join(os.path.dirname(__file__), "data")
REFERENCE = os.path.join(DATA, "render_reference.png")


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def lut_index(pixels, cmap="viridis"):
    """Index (0..255) in the colour map of the LUT entry nearest each RGB pixel, and that distance."""
    import matplotlib

    lut = (matplotlib.colormaps[cmap](np.linspace(0, 1, 256))[:, :3] * 255).astype(float)
    d = np.linalg.norm(pixels[:, None, :3].astype(float) - lut[None], axis=2)
    return d.argmin(axis=1), d.min(axis=1)


def painted(img):
    """Mask of pixels that are not the white background."""
    return np.any(img[..., :3] < 250, axis=2)


def reference_scene():
    """The scene of tests/data/render_reference.png (regenerate it with render_png(REFERENCE, ...))."""
    V, F = icosphere(3)
    u = V[:, 2] + 0.5 * np.sin(3 * V[:, 0])
    return [rd.Panel(V, F, u, title="z + sin 3x / 2")], {"view": (30, 20), "size": (240, 180)}


def test_colours_follow_the_field_along_x():
    V, F = icosphere(4)
    for view, sign in (("posterior", 1), ("anterior", -1)):  # screen right is +x from behind, −x from the front
        img, info = rd.render_image([rd.Panel(V, F, V[:, 0])], view=view, size=(200, 200), shading=False,
                                    colorbar=False)
        row = img[100]
        cols = np.flatnonzero(painted(img)[100])
        idx, dist = lut_index(row[cols])
        x_screen = sign * np.linspace(-1, 1, len(cols))
        corr = np.corrcoef(idx, x_screen)[0, 1]
        print(f"\nmust-show 1: {view}: {len(cols)} pixels across, LUT index {idx[0]} -> {idx[-1]}, "
              f"corr with x {corr:.4f}, max distance to the map {dist.max():.1f}/255")
        assert dist.max() < 6  # unshaded pixels are the map's colours (blends of neighbours)
        assert corr * 1 > 0.99
        steps = np.diff(idx) * sign
        assert steps.min() >= -2  # ordered along x (a blend may step back by one LUT entry or two)
        lo, hi = (idx[0], idx[-1]) if sign > 0 else (idx[-1], idx[0])
        assert lo < 20 and hi > 235  # and spanning the range
        assert info["range"] == [-1.0, 1.0]


def test_reference_image_matches_within_tolerance():
    from PIL import Image

    panels, opts = reference_scene()
    img, _ = rd.render_image(panels, **opts)
    ref = np.asarray(Image.open(REFERENCE).convert("RGBA"))
    assert ref.shape == img.shape
    diff = np.abs(img[..., :3].astype(int) - ref[..., :3].astype(int)).max(axis=2)
    off = float(np.mean(diff > 24))
    print(f"\nmust-show 1: reference image {ref.shape[1]}x{ref.shape[0]}: mean |diff| {diff.mean():.3f}/255, "
          f"{100 * off:.3f}% of pixels off by more than 24")
    assert diff.mean() < 2.0 and off < 0.01
    # the tolerance tells pictures apart: the negated field is far outside it
    V, F = panels[0].vertices, panels[0].faces
    other, _ = rd.render_image([rd.Panel(V, F, -panels[0].values, title=panels[0].title)], **opts)
    d2 = np.abs(other[..., :3].astype(int) - ref[..., :3].astype(int)).max(axis=2)
    assert d2.mean() > 10 and np.mean(d2 > 24) > 0.2


def test_grid_panels_share_one_range():
    V, F = icosphere(4)
    panels = [rd.Panel(V, F, V[:, 0]), rd.Panel(V, F, 0.5 * V[:, 0])]  # untitled: only the meshes are painted
    img, info = rd.render_image(panels, view="posterior", size=(400, 200), shading=False, colorbar=False)
    assert info["range"] == [-1.0, 1.0]
    spans = []
    for half in (img[:, :200], img[:, 200:]):
        idx, dist = lut_index(half[painted(half)])
        on_map = dist < 6  # the silhouette's pixels are blended with the background
        assert np.mean(~on_map) < 0.03
        spans.append((int(idx[on_map].min()), int(idx[on_map].max())))
    print(f"\nmust-show 1: --grid LUT spans: x {spans[0]}, x/2 {spans[1]} (shared range [-1, 1])")
    assert spans[0][0] < 10 and spans[0][1] > 245
    # x/2 covers [-0.5, 0.5] of [-1, 1]: LUT entries 64..191, not the whole map
    assert 55 <= spans[1][0] <= 72 and 183 <= spans[1][1] <= 200
    # two rows of two: each quarter of the picture holds one sphere
    img, _ = rd.render_image(panels * 2, columns=2, size=(200, 200), colorbar=False)
    quarters = [painted(img[r:r + 100, c:c + 100]).mean() for r in (0, 100) for c in (0, 100)]
    assert min(quarters) > 0.4
    # a range given by the caller is taken as it is
    _, info = rd.render_image(panels, vrange=(-2, 3), size=(100, 60))
    assert info["range"] == [-2.0, 3.0]


def test_angles_take_a_cyclic_map_and_a_full_turn():
    V, F = icosphere(3)
    theta = np.arctan2(V[:, 1], V[:, 0])
    p = rd.Panel(V, F, theta, kind="angle")
    assert rd.value_range([p]) == pytest.approx((-math.pi, math.pi))
    assert rd.value_range([rd.Panel(V, F, np.mod(theta, 2 * math.pi), kind="angle")]) == pytest.approx((0, 2 * math.pi))
    assert rd.value_range([rd.Panel(V, F, np.degrees(theta), kind="angle", units="degrees")]) == (-180, 180)
    _, info = rd.render_image([p], size=(100, 80))
    assert info["cmap"] == rd.ANGLE_CMAP
    import matplotlib

    cm = matplotlib.colormaps[rd.ANGLE_CMAP]
    near = rd.Panel(V[:2], F[:1] % 2, np.array([math.pi - 1e-3, -math.pi + 1e-3]), kind="angle")
    c = rd.vertex_colors(near, cm, (-math.pi, math.pi))
    assert np.abs(c[0] - c[1]).max() < 0.02  # ±π: one colour
    # the same angle written 2π apart gets the same colour
    same = rd.Panel(V[:2], F[:1] % 2, np.array([0.5, 0.5 + 2 * math.pi]), kind="angle")
    c = rd.vertex_colors(same, cm, (-math.pi, math.pi))
    assert np.abs(c[0] - c[1]).max() < 1e-12


def test_rgb_is_shown_as_it_is():
    V, F = icosphere(3)
    rgb = np.tile([0.2, 0.6, 0.9], (len(V), 1))
    img, info = rd.render_image([rd.Panel(V, F, rgb, kind="rgb")], size=(120, 120), shading=False)
    assert info["range"] is None and info["cmap"] is None
    centre = img[60, 60, :3].astype(int)
    assert np.abs(centre - [51, 153, 230]).max() <= 1


def test_deterministic_on_164k_vertices():
    """Same input, same picture (the ≤ 3 s target is timed by benchmarks/bench_render.py)."""
    V, F = icosphere(7)
    assert len(V) == 163_842
    u = V[:, 0] + np.sin(5 * V[:, 2])
    rd.render_image([rd.Panel(V, F, u)], size=(80, 60))  # warm: the matplotlib import is not the renderer's time
    a, _ = rd.render_image([rd.Panel(V, F, u)])
    b, _ = rd.render_image([rd.Panel(V, F, u)])
    assert np.array_equal(a, b)
    assert len(np.unique(a.reshape(-1, a.shape[2]), axis=0)) > 100  # a picture, not a blank canvas


def test_bad_panels_and_options():
    from meshlevel.errors import DataError, ParameterError, UsageError

    V, F = icosphere(1)
    with pytest.raises(DataError, match="values but the mesh has"):
        rd.Panel(V, F, np.zeros(3))
    with pytest.raises(DataError, match="three channels"):
        rd.Panel(V, F, np.zeros((len(V), 2)), kind="rgb")
    with pytest.raises(ParameterError, match="^size"):
        rd.render_image([rd.Panel(V, F, V[:, 0])], size=(10, 10000))
    with pytest.raises(ParameterError, match="^vrange"):
        rd.render_image([rd.Panel(V, F, V[:, 0])], vrange=(1, 1))
    with pytest.raises(ParameterError, match="^view"):
        rd.render_image([rd.Panel(V, F, V[:, 0])], view="sideways")
    with pytest.raises(UsageError, match="nothing to render"):
        rd.render_image([])


@pytest.fixture
def sphere_file(tmp_path):
    V, F = icosphere(3)
    s = Surface(V, F, {"u": V[:, 2].copy(), "w": V[:, 0].copy()})
    p = tmp_path / "s.ply"
    write_surface(s, str(p))
    write_field(V[:, 1], str(tmp_path / "y.npy"))
    return p


def test_cli_render_png_grid_gif(sphere_file, tmp_path):
    from PIL import Image

    out = tmp_path / "one.png"
    r = run("render", sphere_file, out, "--field", "u", "--view", "30,10", "--size", "300x200", "--cmap", "magma")
    assert r.exit_code == 0, r.output
    assert Image.open(out).size == (300, 200)
    r = run("render", sphere_file, tmp_path / "g.png", "--field", "u", "--field", "w", "--field-file",
            tmp_path / "y.npy", "--grid", "--title", "u", "--title", "w", "--title", "y", "--range", "-1,1")
    assert r.exit_code == 0, r.output
    V, F = icosphere(3)
    write_surface(Surface(V, F, {"u": 0.5 * V[:, 2]}), str(tmp_path / "half.ply"))
    r = run("render", sphere_file, tmp_path / "half.ply", tmp_path / "a.gif", "--field", "u", "--size", "100x80")
    assert r.exit_code == 0, r.output
    gif = Image.open(tmp_path / "a.gif")
    assert gif.n_frames == 2 and gif.size == (100, 80)


def test_cli_render_errors(sphere_file, tmp_path):
    r = run("render", sphere_file, tmp_path / "x.png")
    assert r.exit_code == 2 and "--grid" in r.output  # two fields, one panel asked
    r = run("render", sphere_file, tmp_path / "x.png", "--field", "u", "--size", "9x9")
    assert r.exit_code == 2 and "--size must be" in r.output
    r = run("render", sphere_file, tmp_path / "x.jpg", "--field", "u")
    assert r.exit_code == 2 and ".png or .gif" in r.output
    r = run("render", sphere_file, tmp_path / "x.png", "--field", "u", "--range", "3")
    assert r.exit_code == 2 and "--range" in r.output
    r = run("render", sphere_file, tmp_path / "x.png", "--field", "u", "--angle", "phase")
    assert r.exit_code == 2 and "--angle phase" in r.output
    r = run("render", sphere_file, tmp_path / "nodir" / "x.png", "--field", "u")
    assert r.exit_code == 2 and "does not exist" in r.output
    assert not os.path.exists(tmp_path / "x.png")


def test_cli_render_without_matplotlib_says_what_to_install(sphere_file, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib now raises ImportError
    r = run("render", sphere_file, tmp_path / "x.png", "--field", "u")
    assert r.exit_code == 2
    lines = r.output.strip().splitlines()
    assert lines == ["meshlevel: error: " + rd.INSTALL_HINT]


def test_cli_render_level_set(sphere_file, tmp_path):
    r = run("convert", sphere_file, tmp_path / "s.npz", "--field", "u")
    assert r.exit_code == 0, r.output
    r = run("render", tmp_path / "s.npz", tmp_path / "ls.png", "--field", "u", "--size", "160x120")
    assert r.exit_code == 0, r.output
    assert os.path.getsize(tmp_path / "ls.png") > 1000


def test_snapshots_equal_one_run_and_write_numbered_frames(tmp_path):
    from meshlevel.angles import smooth_angles
    from meshlevel.flows import Flow
    from meshlevel.io import read_surface
    from meshlevel.options import TimeSpec
    from meshlevel.smooth import smooth_surface
    from meshlevel.snapshots import frame_writer, smooth_snapshots

    V, F = icosphere(2)
    s = Surface(V, F, {"u": V[:, 2] + np.sin(4 * V[:, 0]), "phase": np.arctan2(V[:, 1], V[:, 0])})
    timing = TimeSpec(dt=0.002, steps=7, integrator="explicit")
    for flow in (Flow("heat"), Flow("beltrami", beta=2.0)):
        times = []
        out, rep = smooth_snapshots(s, ["u", "phase"], flow, timing, 3,
                                    lambda i, t, f, seen=times: seen.append((i, t)), angles=["phase"])
        assert rep["frames"] == 4 and rep["steps"] == 7
        assert times == [(0, 0.0), (1, pytest.approx(0.006)), (2, pytest.approx(0.012)), (3, pytest.approx(0.014))]
        one_u, _ = smooth_surface(s, ["u"], flow, timing)
        one_a, _ = smooth_angles(s, ["phase"], flow, timing)
        assert np.abs(out.fields["u"] - one_u.fields["u"]).max() < 1e-12
        assert np.abs(out.fields["phase"] - one_a.fields["phase"]).max() < 1e-12
    writer = frame_writer(str(tmp_path), ".ply")
    smooth_snapshots(s, ["u"], Flow("heat"), timing, 2, writer)
    files = sorted(os.listdir(tmp_path))
    assert files == [f"frame_{i:04d}.ply" for i in range(5)]
    assert np.allclose(read_surface(str(tmp_path / "frame_0000.ply")).fields["u"], s.fields["u"], atol=1e-6)
    r = run("render", *(tmp_path / f for f in files), tmp_path / "evolution.gif", "--field", "u", "--size", "120x90")
    assert r.exit_code == 0, r.output
    from PIL import Image

    assert Image.open(tmp_path / "evolution.gif").n_frames == 5


def test_snapshots_need_fixed_steps():
    from meshlevel.errors import ParameterError
    from meshlevel.flows import Flow
    from meshlevel.options import TimeSpec
    from meshlevel.snapshots import smooth_snapshots

    V, F = icosphere(1)
    s = Surface(V, F, {"u": V[:, 0].copy()})
    with pytest.raises(ParameterError, match="^steps"):
        smooth_snapshots(s, ["u"], Flow("heat"), TimeSpec(time=0.1), 2, lambda *a: None)
    with pytest.raises(ParameterError, match="^every"):
        smooth_snapshots(s, ["u"], Flow("heat"), TimeSpec(time=0.1, steps=4), 0, lambda *a: None)


def test_cli_render_bare_geometry(tmp_path):
    """A mesh without fields is drawn grey and shaded, with no colour bar: every pixel grey, the shading
    varying, the mesh taking the height a field's picture gives its colour bar."""
    from PIL import Image

    V, F = icosphere(3)
    bare, with_field = tmp_path / "bare.ply", tmp_path / "field.ply"
    write_surface(Surface(V, F), str(bare))
    write_surface(Surface(V, F, {"u": V[:, 2].copy()}), str(with_field))
    r = run("render", bare, tmp_path / "g.png", "--size", "240x180", "--view", "30,20")
    assert r.exit_code == 0, r.output
    assert "bare geometry" in r.stderr
    g = np.asarray(Image.open(tmp_path / "g.png").convert("RGB")).astype(int)
    r = run("render", with_field, tmp_path / "f.png", "--size", "240x180", "--view", "30,20")
    assert r.exit_code == 0, r.output
    f = np.asarray(Image.open(tmp_path / "f.png").convert("RGB")).astype(int)
    assert g.shape == f.shape == (180, 240, 3)
    mesh = painted(g)
    assert mesh.mean() > 0.3                                               # the sphere is there
    assert np.abs(g[..., 0] - g[..., 1]).max() <= 1 and np.abs(g[..., 1] - g[..., 2]).max() <= 1   # all grey
    assert len(np.unique(g[mesh][:, 0])) > 20                              # shaded, not one flat grey
    bar = (slice(167, 170), slice(60, 180))                                # inside the bar: y 0.05-0.085, x 0.2-0.8
    coloured = lambda img: np.ptp(img, axis=-1) > 30                       # noqa: E731
    assert coloured(f[bar]).mean() > 0.9 and not coloured(g).any()        # the field's picture has its bar
    rows = lambda m: np.flatnonzero(m.any(axis=1))                         # noqa: E731
    sphere_rows_f = rows(painted(f)[: int(0.86 * 180)])
    assert np.ptp(rows(mesh)) > 1.1 * np.ptp(sphere_rows_f)                 # the bar's height goes to the mesh
    r = run("render", bare, tmp_path / "x.png", "--range", "0,1")
    assert r.exit_code == 2 and "no field is drawn" in r.output and not os.path.exists(tmp_path / "x.png")
