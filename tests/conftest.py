"""Test configuration: BLAS threads, the ``needs_kernels`` marker, and skips that fail in CI.

* ``@pytest.mark.needs_kernels``: the test compares a compiled kernel with its
  numpy fallback, so it needs every extension; it is skipped when
  :func:`meshlevel._kernels.status` reports one missing (or
  ``MESHLEVEL_NO_KERNELS=1``).  The fallback pass of ``make test`` deselects
  these with ``-m "not needs_kernels"`` instead.
* When ``CI`` is set (to anything but "" / "0" / "false") or
  ``MESHLEVEL_NO_SKIPS=1``, a skipped test -- or a test module skipped at
  collection, e.g. by ``pytest.importorskip`` -- is reported as a failure:
  a missing dependency, kernel or data set must not let the run pass.
  Expected failures (xfail) are not skips and are left alone.

Shared meshes and exact answers are in ``helpers.py``.
"""

import os

# one BLAS thread, as the CLI runs: OpenBLAS threads spin on CG's small dot products on busy cores
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pytest


def skips_fail() -> bool:
    """Whether a skip must fail the run (CI, or MESHLEVEL_NO_SKIPS=1)."""
    ci = os.environ.get("CI", "").strip().lower()
    return ci not in ("", "0", "false", "no") or os.environ.get("MESHLEVEL_NO_SKIPS", "") == "1"


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "needs_kernels: compares the compiled kernels with their numpy fallbacks (needs every extension)"
    )


def pytest_collection_modifyitems(config, items):
    from meshlevel._kernels import status

    missing = [name for name, ok in status().items() if not ok]
    if not missing:
        return
    skip = pytest.mark.skip(reason=f"compiled kernels not loaded: {', '.join(missing)}")
    for item in items:
        if "needs_kernels" in item.keywords:
            item.add_marker(skip)


def _as_failure(report, what: str) -> None:
    reason = report.longrepr[2] if isinstance(report.longrepr, tuple) else str(report.longrepr)
    report.outcome = "failed"
    report.longrepr = (
        f"{what} skipped, and skips fail this run (CI / MESHLEVEL_NO_SKIPS=1): {reason}\n"
        "Install what it needs, or deselect it explicitly (-m / -k / --deselect)."
    )


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and not hasattr(report, "wasxfail") and skips_fail():
        _as_failure(report, item.nodeid)


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if report.skipped and skips_fail():
        _as_failure(report, f"module {collector.nodeid}")


@pytest.fixture
def fsaverage5():
    nilearn = pytest.importorskip("nilearn")
    d = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")
    return d
