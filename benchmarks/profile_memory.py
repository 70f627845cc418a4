"""Resident memory of one ``meshlevel`` command over time, with its stages marked.

    .venv/bin/python benchmarks/profile_memory.py -- smooth IN OUT --field-file F --fwhm 6 [--roi R]

The command runs in this process (click's entry point) while a thread reads
``VmRSS`` from /proc/self/status every 10 ms. Stages are marked by wrapping
library functions (reading the field, restricting to a domain, merging
vertices, the mesh diagnostics, smoothing, the channel blocks, the statistics,
writing): each mark prints the RSS and the seconds since the start. Printed at
the end: the marks, the peak and where it fell, and the samples around it.
Linux only (/proc). The figures of benchmarks/README.md's time-series rows
marked "sampled" come from this.
"""

from __future__ import annotations

import sys
import threading
import time


def rss_mb() -> int:
    """This process's resident set, MB (VmRSS)."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) // 1024
    return -1


def main(argv: list[str]) -> int:
    if "--" not in argv:
        print(__doc__)
        return 2
    args = argv[argv.index("--") + 1:]
    import meshlevel.backend_choice as choice
    import meshlevel.domain as domain
    import meshlevel.geometry.merge_vertices as merge
    import meshlevel.io as io
    import meshlevel.smooth as smooth

    t0 = time.perf_counter()
    samples: list[tuple[float, int]] = []
    marks: list[tuple[str, int, float]] = []
    done = threading.Event()

    def sample() -> None:
        while not done.is_set():
            samples.append((time.perf_counter() - t0, rss_mb()))
            time.sleep(0.01)

    def wrap(module, name: str) -> None:
        fn = getattr(module, name)

        def marked(*a, **k):
            marks.append((name + " >", rss_mb(), time.perf_counter() - t0))
            try:
                return fn(*a, **k)
            finally:
                marks.append(("< " + name, rss_mb(), time.perf_counter() - t0))

        setattr(module, name, marked)

    for module, name in ((io, "read_field_and_header"), (io, "write_field"), (domain, "restrict"),
                         (merge, "merge_surface_vertices"), (choice, "mesh_quality"), (smooth, "smooth_surface"),
                         (smooth, "smooth_by_kind"), (smooth, "field_stats")):
        wrap(module, name)
    threading.Thread(target=sample, daemon=True).start()
    from meshlevel_cli.start import entry

    sys.argv = ["meshlevel", *args]
    try:
        entry()
    except SystemExit:
        pass
    done.set()
    for name, mb, t in marks:
        print(f"{t:7.2f} s  {mb:5d} MB  {name}")
    if samples:
        t_peak, peak = max(samples, key=lambda s: s[1])
        print(f"peak {peak} MB at {t_peak:.2f} s; around it: "
              + ", ".join(f"{t:.2f}:{mb}" for t, mb in samples if t_peak - 0.3 <= t <= t_peak + 0.1))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
