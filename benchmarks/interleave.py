"""Interleaved whole-process timings of several commands: the same benchmark on two installs.

    python benchmarks/interleave.py REPEATS NAME=COMMAND [NAME=COMMAND ...]

Each COMMAND is a shell command line. After one untimed round (file cache), the commands run in one
loop, in order on even rounds and in reverse order on odd ones, so that a slow moment of the machine
falls on all of them; each prints its best and median wall time and every run. A command that exits
non-zero stops the loop (exit 1, its stderr shown).

Example (the fsaverage5 row, this checkout against another commit's venv)::

    python benchmarks/interleave.py 9 \\
        "now=.venv/bin/meshlevel smooth pial.surf.gii a.func.gii --field-file sulc.func.gii --fwhm 9.4 -q" \\
        "old=../old/.venv/bin/meshlevel smooth pial.surf.gii b.func.gii --field-file sulc.func.gii --fwhm 9.4 -q"
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time


def main(argv: list[str]) -> int:
    if len(argv) < 2 or not argv[0].isdigit() or any("=" not in a for a in argv[1:]):
        print("usage: " + __doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    repeats = int(argv[0])
    variants = [tuple(a.split("=", 1)) for a in argv[1:]]
    times: dict[str, list[float]] = {name: [] for name, _ in variants}
    for rnd in range(repeats + 1):
        order = variants if rnd % 2 == 0 else variants[::-1]
        for name, command in order:
            t0 = time.perf_counter()
            p = subprocess.run(command, shell=True, capture_output=True, text=True)
            dt = time.perf_counter() - t0
            if p.returncode:
                print(f"{name}: exit {p.returncode}\n{p.stderr[-2000:]}", file=sys.stderr)
                return 1
            if rnd:  # round 0 warms the file cache
                times[name].append(dt)
    for name, ts in times.items():
        print(f"{name}: best {min(ts):.3f} s, median {statistics.median(ts):.3f} s, "
              f"runs {' '.join(f'{x:.2f}' for x in ts)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
