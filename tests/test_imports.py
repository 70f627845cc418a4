"""Every module of meshlevel and meshlevel_cli imports on its own, and the package has no import cycle.

Each module is imported first in a fresh interpreter (one subprocess per module, batched in
parallel): an import cycle shows up as an ImportError ("partially initialized module") for the
module that enters the cycle at the wrong end, which an import of the whole package in the usual
order hides.  A second test builds the graph of the imports between the packages' modules (from
the source, ``ast``, deferred imports inside functions included) and asserts it has no cycle.
The library never imports click (the CLI's job).
"""

import importlib.util
import os
import pkgutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import audit
import pytest

import meshlevel
import meshlevel_cli

PACKAGES = {"meshlevel": meshlevel, "meshlevel_cli": meshlevel_cli}


def _modules() -> list[str]:
    names = []
    for pkg_name, pkg in PACKAGES.items():
        names.append(pkg_name)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg_name + "."):
            names.append(info.name)
    return sorted(names)


MODULES = _modules()


def _import_alone(name: str) -> tuple[str, int, str]:
    code = f"import importlib, sys; importlib.import_module({name!r}); print('click' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return name, proc.returncode, (proc.stdout + proc.stderr).strip()


@pytest.fixture(scope="module")
def imported() -> dict[str, tuple[int, str]]:
    with ThreadPoolExecutor(max_workers=2) as pool:
        return {name: (rc, out) for name, rc, out in pool.map(_import_alone, MODULES)}


def test_the_module_list_is_complete():
    # the packages' own listing: an empty or truncated walk would make the next tests vacuous
    assert "meshlevel.convert.distance" in MODULES and "meshlevel.geometry.band_index" in MODULES
    assert "meshlevel_cli.main" in MODULES
    assert len(MODULES) >= 40, MODULES


@pytest.mark.parametrize("name", [m for m in MODULES if m.startswith("meshlevel.") or m == "meshlevel"])
def test_library_module_imports_alone_without_click(imported, name):
    rc, out = imported[name]
    assert rc == 0, f"importing {name} first fails:\n{out}"
    assert out.splitlines()[-1] == "False", f"{name} imports click (the library must not)"


@pytest.mark.parametrize("name", [m for m in MODULES if m.startswith("meshlevel_cli")])
def test_cli_module_imports_alone(imported, name):
    rc, out = imported[name]
    assert rc == 0, f"importing {name} first fails:\n{out}"


def test_cycle_finder_finds_a_cycle():
    assert audit.cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert audit.cycles({"a": {"b"}, "b": set()}) == []


def test_no_import_cycles_in_the_source_audit():
    """The same graph read from the files alone (audit.import_graph, what ``python tests/audit.py`` counts)."""
    g = audit.import_graph()
    installed = {m for m in MODULES if importlib.util.find_spec(m).origin.endswith(".py")}
    assert set(g) == installed, "the audit and the installed packages list different modules"
    cycles = audit.cycles(g)
    print("must-show import cycles:", len(cycles))
    assert cycles == [], cycles


# ---------------------------------------------------------------- private names (rule: audit.private_name_uses)
def test_no_private_name_used_across_modules():
    """No ``from m import _x``, ``m._x`` or another module's ``obj._x`` in meshlevel/ and meshlevel_cli/.

    A leading underscore makes a name private to the module that defines it, and a private module
    (``_kernels``, ``io/_common``, the compiled ``convert/_pointtri`` ...) private to its package,
    sub-packages included: the rule as audit.private_name_uses states it.
    """
    found = audit.private_name_uses()
    print("must-show private names used across modules:", len(found))
    assert found == [], "\n".join(found)


def test_the_private_name_audit_finds_each_kind(tmp_path):
    pkg = tmp_path / "meshlevel"
    (pkg / "sub").mkdir(parents=True)
    (tmp_path / "meshlevel_cli").mkdir()
    for d in (pkg, pkg / "sub", tmp_path / "meshlevel_cli"):
        (d / "__init__.py").write_text("")
    (pkg / "_priv.py").write_text("def load(name):\n    return name\n")
    (pkg / "_kern.c").write_text("")
    (pkg / "a.py").write_text(
        "_HIDDEN = 1\n\n\nclass Base:\n    def __init__(self):\n        self._cache = None\n"
        "\n    def _helper(self):\n        return self._cache\n"
    )
    (pkg / "sub" / "b.py").write_text(
        "from .. import a\nfrom .._priv import load  # a private module of the package: allowed\n"
        "from ..a import _HIDDEN, Base\n\n_k = load('meshlevel._kern')\n\n\n"
        "class Child(Base):\n    def f(self):\n        self._cache = 2\n        return a._HIDDEN\n\n\n"
        "def g(obj):\n    return obj._helper(), _k\n"
    )
    (tmp_path / "meshlevel_cli" / "c.py").write_text("from meshlevel._priv import load\nfrom meshlevel import _kern\n")
    found = [f.split(": ", 1)[1] for f in audit.private_name_uses(tmp_path)]
    assert sorted(found) == sorted([
        "from meshlevel.a import _HIDDEN",
        "self._cache (defined by a base class in another module)",
        "a._HIDDEN (meshlevel.a)",
        "obj._helper",
        "from meshlevel._priv import ...",
        "from meshlevel import _kern",
    ]), found


# ---------------------------------------------------------------- kernel loading (meshlevel/_kernels.py)
def test_kernel_switches(monkeypatch):
    from meshlevel import _kernels as K

    missing = "meshlevel._no_such_kernel"
    monkeypatch.setattr(K, "EXTENSIONS", K.EXTENSIONS + (missing,))
    monkeypatch.delenv("MESHLEVEL_NO_KERNELS", raising=False)
    monkeypatch.delenv("MESHLEVEL_REQUIRE_KERNELS", raising=False)
    assert K.load(missing) is None  # optional: the fallback runs
    monkeypatch.setenv("MESHLEVEL_REQUIRE_KERNELS", "1")
    with pytest.raises(ImportError, match="_no_such_kernel does not import .* MESHLEVEL_REQUIRE_KERNELS=1"):
        K.load(missing)
    monkeypatch.setenv("MESHLEVEL_NO_KERNELS", "1")  # wins over REQUIRE: the fallback pass sets both
    assert K.load(missing) is None
    assert not any(K.status().values())
    with pytest.raises(ValueError, match="not a compiled extension"):
        K.load("meshlevel.implicit._stencill")


@pytest.mark.needs_kernels
def test_every_extension_loads_when_required():
    """Under MESHLEVEL_REQUIRE_KERNELS=1 (make test's first pass) every extension setup.py builds imports."""
    code = "from meshlevel._kernels import status; s = status(); print(sum(s.values()), len(s))"
    env = {**os.environ, "MESHLEVEL_REQUIRE_KERNELS": "1"}
    env.pop("MESHLEVEL_NO_KERNELS", None)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["6", "6"]


def test_no_kernels_means_the_fallbacks_run():
    code = ("import meshlevel.convert.distance as d, meshlevel.implicit.stencil as s, "
            "meshlevel.convert.marching_cubes as m; print(d.KERNELS, s.KERNELS, m._marching)")
    env = {**os.environ, "MESHLEVEL_NO_KERNELS": "1"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["False", "False", "None"]
