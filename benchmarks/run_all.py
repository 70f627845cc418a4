"""Run every benchmark module, print one table, write benchmarks/_work/results.json.

    .venv/bin/python benchmarks/run_all.py [--repeats N] [--only MODULE] [--strict]

(``make bench`` runs it.)  The ``meshlevel`` timed is the console script next
to the Python that runs this file.  A benchmark module is a file
``bench_*.py`` in this folder listed in MODULES, with a function
``run(repeats) -> list[dict]`` returning records built by ``_common.result``.
Exit status: 0, or with ``--strict`` 1 when a judged case failed.
"""

from __future__ import annotations

import argparse
import datetime
import importlib
import json
import os
import platform
import subprocess
import sys
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
    sys.path.insert(0, HERE)

import _common as C  # noqa: E402

# Add new benchmark modules here.
MODULES = ["bench_explicit", "bench_frames", "bench_convert", "bench_implicit", "bench_operators", "bench_render",
           "bench_batch", "bench_cifti"]


def _fmt(x, spec=".2f", none="—"):
    return none if x is None else format(x, spec)


def _secs(x: float) -> str:
    """Seconds with 2 decimals, or 4 below 0.1 s (the implicit backend's one-step timings are milliseconds)."""
    return f"{x:.2f}" if x >= 0.1 else f"{x:.4f}"


def _verdict(p):
    return {True: "PASS", False: "FAIL", None: "n/a"}[p]


def format_table(rows: list[dict]) -> str:
    head = ["case", "ours (s)", "baseline (s)", "ratio", "target", "result", "Pearson r"]
    body = []
    for r in rows:
        o, b = r.get("ours"), r.get("baseline")
        ours = f"{_secs(o['best_s'])} ({_secs(o['median_s'])})" if o else "—"
        base = f"{_secs(b['best_s'])} ({_secs(b['median_s'])})" if b else "—"
        ratio = f"{r['ratio']:.2f}x" if r.get("ratio") is not None else "—"
        verdict = _verdict(r.get("pass"))
        if r.get("pass_median") is not None and r["pass_median"] != r.get("pass"):
            verdict += f" (median: {_verdict(r['pass_median'])})"
        body.append([r["case"], ours, base, ratio, r["target"], verdict, _fmt(r.get("pearson_r"), ".6f")])
    w = [max(len(str(x)) for x in col) for col in zip(head, *body)]
    line = lambda cells: "  ".join(str(c).ljust(n) for c, n in zip(cells, w)).rstrip()  # noqa: E731
    out = [line(head), line(["-" * n for n in w])] + [line(b) for b in body]
    out.append("times: best of N whole-process runs (median in parentheses); ratio = baseline best / ours best "
               "(> 1: we are faster)")
    notes = [f"  {r['case']}: {r['notes']}" for r in rows if r.get("notes")]
    return "\n".join(out + (["notes:"] + notes if notes else []))


def _environment(repeats: int) -> dict:
    env = {
        "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
        "python": sys.executable,
        "python_version": platform.python_version(),
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "repeats": repeats,
        "meshlevel": None,
        "wb_command": None,
    }
    try:
        from meshlevel.version import __version__

        env["meshlevel"] = __version__
    except ImportError:  # no meshlevel to import (or one older than meshlevel/version.py)
        pass
    try:
        env["git_commit"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True,
                                           text=True).stdout.strip() or None
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "meshlevel", "meshlevel_cli", "pyproject.toml"],
                               cwd=os.path.dirname(HERE), capture_output=True, text=True).stdout.split("\n")
        env["library_uncommitted_files"] = [ln[3:] for ln in dirty if ln.strip()]
    except OSError:
        env["git_commit"] = None
    try:  # OpenVDB (bench_convert's baseline) lives in the system Python
        import bench_convert

        py = bench_convert.openvdb_python()
        env["openvdb"] = bench_convert.openvdb_version(py) if py else None
    except Exception:  # the environment record must not stop the run
        env["openvdb"] = None
    wb = C.wb_command_exe()
    if wb:
        try:
            txt = subprocess.run([wb, "-version"], capture_output=True, text=True, timeout=30).stdout
            env["wb_command"] = next((ln.split(":", 1)[1].strip() for ln in txt.splitlines()
                                      if ln.startswith("Version")), "?")
        except (OSError, subprocess.SubprocessError):
            env["wb_command"] = "?"
    return env


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=C.REPEATS, help="timed runs per command (default %(default)s)")
    ap.add_argument("--only", action="append", choices=MODULES, help="run only this module (repeatable)")
    ap.add_argument("--strict", action="store_true", help="exit 1 when a judged case fails")
    args = ap.parse_args(argv)

    print(f"meshlevel: {C.meshlevel_exe()}")
    # byte-compile the library first: with PYTHONDONTWRITEBYTECODE set (as in some CI shells) every
    # timed process would otherwise compile ~30 modules from source
    root = os.path.dirname(HERE)
    subprocess.run([sys.executable, "-m", "compileall", "-q", os.path.join(root, "meshlevel"),
                    os.path.join(root, "meshlevel_cli")], check=False, capture_output=True)
    if C.wb_command_exe() is None:
        print(C.WB_INSTALL_HINT)
    env = _environment(args.repeats)
    env["load_average_before"] = C.load_average()
    if env.get("library_uncommitted_files"):
        print(f"note: timing a working tree with uncommitted library changes "
              f"({', '.join(env['library_uncommitted_files'])}) on top of {env.get('git_commit')}")

    rows = []
    for name in args.only or MODULES:
        print(f"== {name} ...", flush=True)
        try:
            mod = importlib.import_module(name)
            got = mod.run(args.repeats)
        except Exception as exc:  # one broken module must not hide the others
            traceback.print_exc()
            got = [C.result(name, what="module crashed", ours=None, target="—", passed=False,
                            notes=f"error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")]
        for r in got:
            r.setdefault("module", name)
        rows += got
    env["load_average_after"] = C.load_average()

    print()
    print(format_table(rows))
    os.makedirs(C.WORK, exist_ok=True)
    path = os.path.join(C.WORK, "results.json")
    with open(path, "w") as f:
        json.dump({"environment": env, "results": rows}, f, indent=2)
    print(f"\nresults: {path}")
    failed = [r["case"] for r in rows if r.get("pass") is False]
    if failed:
        print(f"missed targets: {', '.join(failed)}")
    return 1 if (failed and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())
