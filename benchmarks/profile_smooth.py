"""Where the time of one ``meshlevel`` command goes: imports, then the work itself.

    .venv/bin/python benchmarks/profile_smooth.py CASE [--top N]
    .venv/bin/python benchmarks/profile_smooth.py -- smooth IN OUT --field-file F --fwhm 9.4

CASE is one of the bench_explicit cases (fsaverage5, ico7-heat, ico7-beltrami;
run ``run_all.py`` first so their inputs exist in benchmarks/_work/).

1. ``python -X importtime`` of the command in a fresh process, summarized per
   top-level package (cumulative ms, first import wins).
2. The command run in-process twice through click: the first run pays the
   imports (its wall time is printed); the second, profiled with cProfile,
   is the work alone, listed by cumulative time (meshlevel, scipy, numpy,
   nibabel frames).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import re
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _common as C  # noqa: E402

W = C.WORK
CASES = {
    "fsaverage5": (os.path.join(W, "fsaverage5"),
                   ["smooth", "pial.surf.gii", "ours.func.gii", "--field-file", "sulc.func.gii", "--fwhm", "9.4"]),
    "ico7-heat": (os.path.join(W, "ico7"),
                  ["smooth", "ico7.surf.gii", "ours.func.gii", "--field-file", "f.func.gii", "--time", "2.0"]),
    "ico7-beltrami": (os.path.join(W, "ico7"),
                      ["smooth", "ico7.surf.gii", "beltrami.func.gii", "--field-file", "f.func.gii",
                       "--flow", "beltrami", "--beta", "0.1", "--time", "2.0"]),
}


def import_summary(args: list[str], cwd: str, min_ms: float = 5.0) -> list[tuple[float, str]]:
    """Cumulative import time (ms) of each package imported at depth <= 1, from -X importtime."""
    proc = subprocess.run([sys.executable, "-X", "importtime", C.meshlevel_exe(), *args], cwd=cwd,
                          capture_output=True, text=True)
    rows = []
    for ln in proc.stderr.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)", ln)
        if m:
            depth = (len(m[3]) - 1) // 2
            rows.append((depth, int(m[2]) / 1000, m[4]))
    total = sum(c for d, c, _ in rows if d == 0)
    out = [(c, ("  " * d) + n) for d, c, n in rows if d <= 1 and c >= min_ms]
    out.append((total, "TOTAL (all top-level imports)"))
    return out


def run_cli(args: list[str]) -> float:
    from click.testing import CliRunner

    from meshlevel_cli.main import main

    t0 = time.perf_counter()
    res = CliRunner().invoke(main, args, catch_exceptions=False)
    if res.exit_code != 0:
        raise SystemExit(f"meshlevel {' '.join(args)} failed ({res.exit_code}):\n{res.output}")
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", nargs="?", choices=sorted(CASES), help="a bench_explicit case")
    ap.add_argument("--top", type=int, default=30)
    argv = list(sys.argv[1:] if argv is None else argv)
    rest = argv[argv.index("--") + 1:] if "--" in argv else []
    a = ap.parse_args(argv[: argv.index("--")] if "--" in argv else argv)
    if a.case:
        cwd, args = CASES[a.case]
    elif rest:
        cwd, args = os.getcwd(), rest
    else:
        ap.error("give a CASE or -- meshlevel arguments")
    os.chdir(cwd)

    t0 = time.perf_counter()
    C.run_once([C.meshlevel_exe(), *args], cwd)
    print(f"whole process: {time.perf_counter() - t0:.3f} s   (meshlevel {' '.join(args)})")
    t0 = time.perf_counter()
    C.run_once([sys.executable, "-c", "pass"], cwd)
    print(f"bare interpreter start: {time.perf_counter() - t0:.3f} s")

    print("\n== imports (-X importtime, cumulative ms, depth <= 1)")
    for ms, name in import_summary(args, cwd):
        print(f"{ms:9.1f}  {name}")

    t_cold = run_cli(args)
    print(f"\n== in-process: first run (pays the imports) {t_cold:.3f} s")
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    run_cli(args)
    prof.disable()
    print(f"== second run, profiled: {time.perf_counter() - t0:.3f} s (cProfile overhead included)")
    s = io.StringIO()
    st = pstats.Stats(prof, stream=s)
    st.sort_stats("cumulative").print_stats(r"meshlevel|scipy|numpy|nibabel|gzip|click/testing", a.top)
    print("\n".join(ln for ln in s.getvalue().splitlines() if ln.strip()))
    s = io.StringIO()
    pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(15)
    print("\n== by own time")
    print("\n".join(ln for ln in s.getvalue().splitlines()[4:] if ln.strip()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
