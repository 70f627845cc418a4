"""meshlevel.smooth_data (numpy in, numpy out) against spherical harmonics and the functions it calls;
the library's shape rules that an audit can check (parameter counts, names)."""

import doctest
import importlib
import pathlib
import subprocess
import sys

import audit
import numpy as np
import pytest
from helpers import sphere_field

import meshlevel
from meshlevel.chain import smooth_surface_implicit
from meshlevel.errors import DataError, ParameterError
from meshlevel.flows import Flow
from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.options import GridSpec, TimeSpec, fwhm_to_time
from meshlevel.smooth import smooth_surface

T = 0.1
ROOT = pathlib.Path(__file__).resolve().parents[1]


def max_rel(u, ref):
    return float(np.abs(u - ref).max() / np.abs(ref).max())


def test_heat_is_the_spherical_harmonic_decay():
    """Degree l harmonics on the unit sphere decay as exp(−l(l+1)t): z (l = 1) and xy (l = 2), scalar
    and as one 3-channel field; the error falls ≈ 4× per subdivision (second order in h)."""
    errs = {}
    for k in (4, 5):
        V, F = icosphere(k)
        x, y, z = V.T
        for name, u, lam in (("z", z, 2), ("xy", x * y, 6)):
            errs[k, name] = max_rel(meshlevel.smooth_data(V, F, u, time=T), np.exp(-lam * T) * u)
        U = np.stack([x, y, x * y], axis=1)
        got = meshlevel.smooth_data(V, F, U, time=T)
        assert got.shape == U.shape
        errs[k, "vector"] = max_rel(got, U * np.exp(-np.array([2, 2, 6]) * T))
    print("must-show smooth_data heat, max relative error:", {f"ico{k} {n}": f"{e:.3g}" for (k, n), e in errs.items()})
    assert errs[5, "z"] < 3e-5 and errs[5, "xy"] < 5e-4 and errs[5, "vector"] < 2e-4  # 1.1e-5, 2.3e-4, 7.7e-5
    for name in ("z", "xy", "vector"):
        assert 3.3 < errs[4, name] / errs[5, name] < 4.8, (name, errs)  # measured 3.9–4.0


def test_fwhm_is_the_heat_time_of_that_gaussian():
    V, F = icosphere(4)
    got = meshlevel.smooth_data(V, F, V[:, 2], fwhm=0.5)
    assert max_rel(got, np.exp(-2 * fwhm_to_time(0.5)) * V[:, 2]) < 2e-4  # measured 3.2e-5
    assert np.array_equal(got, meshlevel.smooth_data(V, F, V[:, 2], time=fwhm_to_time(0.5)))


@pytest.mark.parametrize("flow,kw", [("heat", {}), ("tv", {"epsilon": 0.1}), ("perona-malik", {"kappa": 0.5}),
                                     ("beltrami", {"beta": 2.0})])
def test_equals_smooth_surface_bit_for_bit(flow, kw):
    rng = np.random.default_rng(5)
    V, F = icosphere(3)
    u = sphere_field(V) + 0.1 * rng.standard_normal(len(V))
    U = np.stack([u, V[:, 0]], axis=1)
    for data in (u, U):
        got = meshlevel.smooth_data(V, F, data, time=0.01, flow=Flow(flow, **kw))
        ref, _ = smooth_surface(Surface(V, F, {"f": data.copy()}), ["f"], Flow(flow, **kw), TimeSpec(time=0.01))
        assert got.shape == data.shape and np.array_equal(got, ref.fields["f"])


def test_implicit_backend_equals_smooth_surface_implicit_and_the_harmonic():
    V, F = icosphere(4)
    u = V[:, 0] * V[:, 1]
    got = meshlevel.smooth_data(V, F, u, time=T, backend="implicit")
    ref, _ = smooth_surface_implicit(Surface(V, F, {"f": u.copy()}), ["f"], Flow("heat"), TimeSpec(time=T), GridSpec())
    assert np.array_equal(got, ref.fields["f"])
    err = max_rel(got, np.exp(-6 * T) * u)
    print(f"must-show smooth_data implicit heat on ico4, xy: max relative error {err:.3g}")
    assert err < 5e-3  # measured 2.7e-3


def test_a_single_column_keeps_its_shape():
    V, F = icosphere(2)
    col = V[:, [2]]
    got = meshlevel.smooth_data(V, F, col, time=T)
    assert got.shape == col.shape
    assert np.array_equal(got[:, 0], meshlevel.smooth_data(V, F, V[:, 2], time=T))


@pytest.mark.parametrize("kw,parameter", [
    ({"backend": "both"}, "backend"), ({"flow": "wave"}, "flow"), ({"time": -1.0}, "time"), ({"fwhm": 1.0}, "time"),
])
def test_bad_options_name_the_parameter(kw, parameter):
    V, F = icosphere(1)
    args = {"time": T, **kw}
    with pytest.raises(ParameterError) as err:
        meshlevel.smooth_data(V, F, V[:, 2], **args)
    assert err.value.parameter == parameter


def test_bad_data_is_a_data_error():
    V, F = icosphere(1)
    for data in (V[:-1, 2], np.zeros((len(V), 2, 2)), np.where(np.arange(len(V)) == 3, np.nan, V[:, 2])):
        with pytest.raises(DataError):
            meshlevel.smooth_data(V, F, data, time=T)
    with pytest.raises(ParameterError, match="time"):
        meshlevel.smooth_data(V, F, V[:, 2])


def test_heat_on_a_mesh_imports_no_scipy():
    """The cotangent heat path multiplies with the numpy-only operator: scipy.sparse stays unloaded."""
    code = ("import sys, meshlevel; from meshlevel.geometry.shapes import icosphere; V, F = icosphere(3); "
            "[meshlevel.smooth_data(V, F, V[:, 2], time=0.1) for _ in range(2)]; "
            "from meshlevel.smooth import smooth_surface; from meshlevel.geometry.surface import Surface; "
            "from meshlevel.flows import Flow; from meshlevel.options import TimeSpec; "
            "[smooth_surface(Surface(V, F, {'z': V[:, 2].copy()}), ['z'], Flow('heat'), "
            "TimeSpec(time=0.1, integrator=i)) "
            "for i in ('explicit', 'chebyshev')]; print(sorted(m for m in sys.modules if m.startswith('scipy')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out


def test_lazy_exports():
    code = "import sys, meshlevel; print(sorted(m for m in sys.modules if m.startswith('meshlevel.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "['meshlevel.version']", out  # the package and its version until a name is used
    assert meshlevel.smooth_data is importlib.import_module("meshlevel.api").smooth_data
    assert meshlevel.TimeSpec is TimeSpec and meshlevel.GridSpec is GridSpec
    assert meshlevel.ParameterError is ParameterError


def test_every_public_name_is_where_the_package_says():
    assert set(meshlevel.WHERE) | {"__version__"} == set(meshlevel.__all__)
    for name, module in meshlevel.WHERE.items():
        assert getattr(meshlevel, name) is getattr(importlib.import_module(module), name), name


def test_no_project_import_inside_a_function():
    """Over meshlevel/ and meshlevel_cli/: every import of a project module stands at its module's top
    (audit.local_project_imports), so that what depends on what is read at the top of each file."""
    local = audit.local_project_imports(ROOT)
    print("must-show project imports inside functions:", len(local))
    assert local == [], "\n".join(local)


def test_dir_lists_the_lazy_names():
    """dir(meshlevel) names what the package hands out on first use (a REPL completes them)."""
    names = dir(meshlevel)
    assert set(meshlevel.__all__) <= set(names)
    assert {"smooth_data", "Surface", "LevelSet", "TimeSpec", "GridSpec", "DataError"} <= set(names)


@pytest.mark.parametrize("module", ["meshlevel.api", "meshlevel.integrate", "meshlevel.smooth", "meshlevel.report",
                                    "meshlevel.options", "meshlevel.convert.pipeline", "meshlevel.domain"])
def test_docstring_examples_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0, result


def test_no_function_takes_more_than_ten_parameters():
    """Over meshlevel/ and meshlevel_cli/ (audit.over_ten_parameters; click command functions excepted)."""
    over = audit.over_ten_parameters(ROOT)
    print("must-show functions over ten parameters:", over)
    assert over == {}, over
    for name in ("integrate", "smooth_surface", "smooth_levelset", "smooth_surface_implicit", "mesh_to_levelset",
                 "smooth_volume_along_surface", "smooth_nifti_along_surface", "smooth_data"):
        assert not any(k[1] == name for k in over)


def test_no_timing_figures_in_code():
    """No durations in the comments, docstrings or strings of meshlevel/ and meshlevel_cli/ (.py, .c, .h):
    measurements belong in benchmarks/README.md."""
    found = audit.timing_figures(ROOT)
    print("must-show timing figures in code:", len(found))
    assert found == [], "\n".join(found)


def test_the_audits_find_what_they_look_for(tmp_path):
    """The audits of the two tests above on a made-up tree: each finds its planted case, and only it."""
    (tmp_path / "meshlevel").mkdir()
    (tmp_path / "meshlevel_cli").mkdir()
    eleven = ", ".join(f"a{i}" for i in range(11))
    (tmp_path / "meshlevel" / "m.py").write_text(
        f"def wide({eleven}):\n    pass\n\n\nclass C:\n    def method(self, {', '.join(f'a{i}' for i in range(10))}):\n"
        "        pass\n\n\n# c1s and 3 * s are names; the next line is a measurement\n# this took 0.25 s\n"
    )
    (tmp_path / "meshlevel" / "k.c").write_text("/* 12 ms per call */\n")
    (tmp_path / "meshlevel_cli" / "c.py").write_text(
        "import click\n\n\n@click.command()\n"
        f"def cmd({eleven}):\n    pass\n\n\ndef helper({eleven}):\n    pass\n"
    )
    assert audit.over_ten_parameters(tmp_path) == {("meshlevel/m.py", "wide"): 11, ("meshlevel_cli/c.py", "helper"): 11}
    found = audit.timing_figures(tmp_path)
    assert [f.split(":")[:2] for f in found] == [["meshlevel/k.c", "1"], ["meshlevel/m.py", "11"]], found
