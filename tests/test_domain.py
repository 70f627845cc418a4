"""Smoothing inside a region of interest (a cortex mask) and around missing data.

On the unit icosphere a constant inside a cap, zeros outside: smoothed inside the cap only it stays
constant (nothing flows across the border), smoothed on the whole sphere it does not; vertices outside
are the input's bit for bit, or zero or NaN as asked; NaN declared missing gives the ROI run's values.
Bad masks and data that leave nothing are one line and exit 1 with no output.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import run

import meshlevel
from meshlevel.domain import DomainSpec, missing_vertices, restrict
from meshlevel.errors import DataError
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_field, write_surface
from meshlevel.options import TimeSpec
from meshlevel.smooth import smooth_surface


@pytest.fixture(scope="module")
def cap():
    V, F = icosphere(4)
    inside = V[:, 2] > -0.3  # everything but a polar cap
    u = np.where(inside, 2.5, 0.0)
    return V, F, inside, u


def test_restrict_keeps_the_triangles_with_three_corners_inside(cap):
    V, F, inside, u = cap
    sub, domain = restrict(Surface(V, F, {"u": u}), inside)
    whole = np.all(inside[F], axis=1)
    assert sub.n_faces == int(whole.sum())
    np.testing.assert_array_equal(sub.vertices, V[domain.kept])
    np.testing.assert_array_equal(domain.kept[sub.faces], F[whole])
    assert domain.isolated == 0 and domain.describe()["outside"] == int((~inside).sum())


def test_a_constant_inside_the_domain_stays_constant(cap):
    V, F, inside, u = cap
    s = Surface(V, F, {"u": u})
    sub, domain = restrict(s, inside)
    out, _ = smooth_surface(sub, ["u"], Flow("heat"), TimeSpec(time=0.02))
    full = domain.extend(out, s, ["u"])
    whole, _ = smooth_surface(s, ["u"], Flow("heat"), TimeSpec(time=0.02))
    dev_roi = np.abs(full.fields["u"][inside] - 2.5).max() / 2.5
    dev_all = np.abs(whole.fields["u"][inside] - 2.5).max() / 2.5
    print(f"\nconstant inside the domain, largest relative change: with the domain {dev_roi:.2e}, "
          f"on the whole sphere {dev_all:.2e}")
    assert dev_roi < 1e-6
    assert dev_all > 0.1  # the zeros flowed in
    assert np.array_equal(full.fields["u"][~inside], u[~inside])


def test_outside_values_and_missing_data_through_the_command(cap, tmp_path):
    V, F, inside, u = cap
    rng = np.random.default_rng(1)
    w = np.where(inside, rng.normal(size=len(V)), 7.0)
    mesh = tmp_path / "s.ply"
    write_surface(Surface(V, F, {"w": w}), str(mesh))
    roi = tmp_path / "roi.npy"
    np.save(roi, inside.astype(np.float64))
    outs = {}
    for mode in ("keep", "zero", "nan"):
        out = tmp_path / f"{mode}.npy"
        code, err = run("smooth", mesh, out, "--field", "w", "--fwhm", 0.2, "--roi", roi, "--outside", mode, "-q")
        assert code == 0, err
        outs[mode] = np.load(out)
    assert np.array_equal(outs["keep"][~inside], w[~inside])
    assert np.all(outs["zero"][~inside] == 0) and np.all(np.isnan(outs["nan"][~inside]))
    assert np.array_equal(outs["keep"][inside], outs["zero"][inside])
    assert np.std(outs["keep"][inside]) < 0.8 * np.std(w[inside])
    # the wall as NaN, declared missing: the ROI run's values inside, NaN outside
    nan_wall = tmp_path / "nanwall.ply"
    write_surface(Surface(V, F, {"w": np.where(inside, w, np.nan)}), str(nan_wall))
    out = tmp_path / "missing.npy"
    code, err = run("smooth", nan_wall, out, "--field", "w", "--fwhm", 0.2, "--missing", "nan", "-q")
    assert code == 0, err
    m = np.load(out)
    assert np.array_equal(m[inside], outs["keep"][inside]) and np.all(np.isnan(m[~inside]))
    # without --missing, NaN is one line naming the flag
    code, err = run("smooth", nan_wall, tmp_path / "no.npy", "--field", "w", "--fwhm", 0.2)
    assert code == 1 and err.strip().endswith("NaN as no data: --missing nan"), err


def test_bad_regions_and_missing_data_that_leave_nothing(cap, tmp_path):
    V, F, inside, u = cap
    mesh = tmp_path / "s.ply"
    write_surface(Surface(V, F, {"u": u}), str(mesh))
    short, far, none, one = (tmp_path / n for n in ("short.npy", "far.txt", "none.npy", "one.txt"))
    np.save(short, inside[:-5].astype(float))  # a mask of another mesh
    write_field(np.arange(10.0) + len(V) - 5, str(far))  # indices past the last vertex
    np.save(none, np.zeros(len(V)))
    write_field(np.array([3.0, 17.0]), str(one))  # two vertex indices: no triangle
    zeros = tmp_path / "zeros.ply"
    write_surface(Surface(V, F, {"u": np.zeros(len(V))}), str(zeros))
    cases = [
        ((mesh, "--roi", short), f"has {len(V) - 5} values but the mesh has {len(V)} vertices"),
        ((mesh, "--roi", far), f"names vertices outside 0..{len(V) - 1}"),
        ((mesh, "--roi", none), "selects no vertex"),
        ((mesh, "--roi", one), "hold no triangle"),
        ((zeros, "--missing", "zero"), "--missing zero: no vertex has data"),
    ]
    for (inp, *flags), words in cases:
        out = tmp_path / "out.npy"
        code, err = run("smooth", inp, out, "--field", "u", "--fwhm", 0.2, *flags)
        lines = err.strip().splitlines()
        assert code == 1 and len(lines) == 1 and words in lines[0], (flags, err)
        assert not out.exists()
    code, err = run("smooth", mesh, tmp_path / "o.npy", "--field", "u", "--fwhm", 0.2, "--outside", "zero")
    assert code == 2 and "--outside" in err


def test_missing_vertices_rules():
    V, F = icosphere(1)
    a = np.ones((len(V), 3))
    a[2, 1] = np.nan
    a[5] = 0.0
    s = Surface(V, F, {"a": a})
    assert np.flatnonzero(missing_vertices(s, ["a"], "nan")).tolist() == [2]
    assert np.flatnonzero(missing_vertices(s, ["a"], "zero")).tolist() == [5]
    with pytest.raises(DataError, match="no vertex is inside"):
        restrict(s, np.zeros(len(V), bool))


def test_the_api_gives_the_commands_values(cap, tmp_path):
    V, F, inside, _ = cap
    w = np.where(inside, np.random.default_rng(2).normal(size=len(V)), np.nan)
    mesh = tmp_path / "s.ply"
    write_surface(Surface(V, F, {"w": w}), str(mesh))
    out = tmp_path / "w.npy"
    code, err = run("smooth", mesh, out, "--field", "w", "--fwhm", 0.2, "--missing", "nan", "--outside", "zero", "-q")
    assert code == 0, err
    api = meshlevel.smooth_data(V, F, w, fwhm=0.2, domain=DomainSpec(missing="nan", outside="zero"))
    assert np.array_equal(api, np.load(out))
    # the wall's zeros kept
    roi_run = meshlevel.smooth_data(V, F, np.nan_to_num(w), fwhm=0.2, domain=DomainSpec(roi=inside))
    assert np.array_equal(roi_run, np.where(inside, api, 0.0))
