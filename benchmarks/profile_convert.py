"""Where the time and the memory of one ``meshlevel convert`` (mesh -> level set) go, stage by stage.

    .venv/bin/python benchmarks/profile_convert.py pial 256          # fsaverage5 pial, --resolution 256
    .venv/bin/python benchmarks/profile_convert.py sphere 512        # icosphere(8), 655 362 vertices
    .venv/bin/python benchmarks/profile_convert.py sphere 1024 --band 3 --json out.json

The command (``convert IN OUT.npz --resolution N --band B --quiet``) runs in this process through
click, once, after a warm-up run that pays the imports (``--no-warmup`` skips it; at 1024³ the
warm-up doubles the run). The library functions of each stage are wrapped (wherever a module holds
them, so the wrap survives imports moving between a module's top and its functions) and each call
records its wall time, the process's CPU time (user + system, every thread: the write and the fold
count run on threads of their own beside the transfer error, and OpenMP kernels on both cores), and
the resident memory: at its start, its highest (a sampling thread reads /proc/self/statm every
2 ms) and at its end. The process's peak (ru_maxrss) is printed last: the warm-up's memory is
given back before the measured run, so with a warm-up the peak is the larger of the two runs'.

Stages, in the order the command runs them (indented: inside the stage above):

* read: the mesh file (``meshlevel_cli.loading.load_surface``)
* merge vertices (``merge_duplicate_vertices``), mesh report (``diagnostics.mesh_report``, the sign
  choice), self-intersections (``sign.with_intersection_check``: libigl's CGAL test on closed
  manifold meshes)
* distances and signs (``sign.pseudonormal_band``: the compiled scatter signing each slab's voxels
  by pseudonormals), or distances (``distance.band_distances``: the compiled scatter, then the
  gather) and signs (``sign.sign_band``)
* level set (``LevelSet``)
* transfer error (``transfer.transfer_error``), with inside it the folds (``folds.count_folds``, on a
  second thread), marching cubes (``levelset_to_mesh``), the topology (``diagnostics.topology``), the
  distances back (``transfer.distance_to_input``) and ψ at the input vertices (``trilinear_band``)
* write (``io.levelset.write_levelset``, on a second thread beside the transfer error)
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import _common as C  # noqa: E402

PAGE = os.sysconf("SC_PAGE_SIZE")
MB = 2**20

#: (label, module, attribute, depth): the functions timed, by where they are defined.
STAGES = [
    ("read", "meshlevel_cli.loading", "load_surface", 0),
    ("merge vertices", "meshlevel.geometry.merge_vertices", "merge_duplicate_vertices", 0),
    ("mesh report", "meshlevel.geometry.quality", "mesh_report", 0),
    ("self-intersections", "meshlevel.convert.sign", "with_intersection_check", 0),
    ("distances and signs", "meshlevel.convert.sign", "pseudonormal_band", 0),
    ("distances", "meshlevel.convert.distance", "band_distances", 0),
    ("signs", "meshlevel.convert.sign", "sign_band", 0),
    ("level set", "meshlevel.geometry.levelset", "LevelSet", 0),
    ("transfer error", "meshlevel.convert.transfer", "transfer_error", 0),
    ("folds (thread)", "meshlevel.convert.folds", "count_folds", 1),
    ("marching cubes", "meshlevel.convert.pipeline", "levelset_to_mesh", 1),
    ("topology", "meshlevel.geometry.topology", "topology", 1),
    ("distances back", "meshlevel.convert.transfer", "distance_to_input", 1),
    ("ψ at input vertices", "meshlevel.convert.transfer", "trilinear_band", 1),
    ("write (thread)", "meshlevel.io.levelset", "write_levelset", 0),
]


def rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * PAGE


def cpu() -> float:
    t = os.times()
    return t.user + t.system


class Sampler(threading.Thread):
    """RSS every ``dt`` seconds, as (perf_counter, bytes)."""

    def __init__(self, dt: float = 0.002) -> None:
        super().__init__(daemon=True)
        self.dt, self.samples, self.stop = dt, [], threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            self.samples.append((time.perf_counter(), rss()))
            time.sleep(self.dt)

    def peak(self, t0: float, t1: float) -> int:
        inside = [m for t, m in self.samples if t0 <= t <= t1]
        return max(inside) if inside else 0


def wrap_everywhere(records: list, label: str, module: str, attr: str, depth: int) -> None:
    """Replace ``module.attr`` by a recording wrapper, in every loaded module that holds it."""
    import importlib

    mod = importlib.import_module(module)
    orig = getattr(mod, attr, None)
    if orig is None:  # a stage this version of the code does not have
        return

    def wrapper(*args, **kwargs):
        rec = {"stage": label, "depth": depth, "t0": time.perf_counter(), "cpu0": cpu(), "rss0": rss(),
               "thread": threading.current_thread().name}
        try:
            return orig(*args, **kwargs)
        finally:
            rec.update(t1=time.perf_counter(), cpu1=cpu(), rss1=rss())
            records.append(rec)

    if isinstance(orig, type):  # a class: wrap its construction, keep the class for isinstance
        cls = orig
        init = cls.__init__

        def init_wrapper(self, *args, **kwargs):
            rec = {"stage": label, "depth": depth, "t0": time.perf_counter(), "cpu0": cpu(), "rss0": rss(),
                   "thread": threading.current_thread().name}
            try:
                init(self, *args, **kwargs)
            finally:
                rec.update(t1=time.perf_counter(), cpu1=cpu(), rss1=rss())
                records.append(rec)

        cls.__init__ = init_wrapper
        return
    for m in list(sys.modules.values()):
        name = getattr(m, "__name__", "") or ""
        if not (name.startswith("meshlevel") or name.startswith("meshlevel_cli")):
            continue
        for k, v in list(vars(m).items()):
            if v is orig:
                setattr(m, k, wrapper)


def prepare(case: str, work: str) -> str:
    import bench_convert
    import bench_memory

    if case == "pial":
        files = bench_convert.prepare_pial(work)
        if files is None:
            raise SystemExit("nilearn (with its bundled fsaverage5) is not installed")
        return files[0]
    if case == "sphere":
        cwd = os.getcwd()
        try:
            return bench_memory.prepare_sphere(work)[0]
        finally:
            os.chdir(cwd)
    if case == "ico7":
        return bench_convert.prepare_ico7(work)[0]
    raise SystemExit(f"unknown case {case!r} (pial, sphere, ico7)")


def run_command(argv: list[str]) -> None:
    from meshlevel_cli.main import main

    try:
        main.main(args=argv, prog_name="meshlevel", standalone_mode=False)
    except SystemExit as e:
        if e.code:
            raise


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("case", choices=("pial", "sphere", "ico7"))
    ap.add_argument("resolution", type=int)
    ap.add_argument("--band", default="3")
    ap.add_argument("--no-warmup", action="store_true")
    ap.add_argument("--json", default=None, help="also write the records here")
    a = ap.parse_args(argv)
    work = C.work_dir("profile_convert")
    surf = prepare(a.case, work)
    out = os.path.join(work, f"{a.case}{a.resolution}.npz")
    cmd = ["convert", surf, out, "--resolution", str(a.resolution), "--band", a.band, "--quiet"]
    if not a.no_warmup:
        run_command(cmd)
        C.remove(out)
    import gc

    gc.collect()
    records: list = []
    import meshlevel.convert.pipeline
    import meshlevel.convert.transfer  # noqa: F401
    import meshlevel_cli.convert  # noqa: F401 (the modules whose names are wrapped)
    for st in STAGES:
        wrap_everywhere(records, *st)
    sampler = Sampler()
    sampler.start()
    t0, c0, r0 = time.perf_counter(), cpu(), rss()
    run_command(cmd)
    t1, c1 = time.perf_counter(), cpu()
    sampler.stop.set()
    sampler.join()
    C.remove(out)
    order = {s[0]: i for i, s in enumerate(STAGES)}
    records.sort(key=lambda r: (r["t0"], order[r["stage"]]))
    rows = []
    print(f"{'stage':<28} {'wall s':>7} {'CPU s':>7} {'RSS start':>10} {'peak':>8} {'end':>8}")
    for r in records:
        if r["stage"] == "topology" and r["depth"] == 1 and not any(
                q["stage"] == "transfer error" and q["t0"] <= r["t0"] <= q["t1"] for q in records):
            r["stage"], r["depth"] = "topology (mesh report)", 1
        pk = max(sampler.peak(r["t0"], r["t1"]), r["rss0"], r["rss1"])
        row = dict(stage=r["stage"], wall_s=r["t1"] - r["t0"], cpu_s=r["cpu1"] - r["cpu0"], rss_start=r["rss0"],
                   rss_peak=pk, rss_end=r["rss1"], thread=r["thread"])
        rows.append(row)
        print(f"{'  ' * r['depth'] + r['stage']:<28} {row['wall_s']:>7.2f} {row['cpu_s']:>7.2f} "
              f"{r['rss0'] / MB:>7.0f} MB {pk / MB:>5.0f} MB {r['rss1'] / MB:>5.0f} MB")
    peak = sampler.peak(t0, t1)
    print(f"{'command (in-process)':<28} {t1 - t0:>7.2f} {c1 - c0:>7.2f} {r0 / MB:>7.0f} MB {peak / MB:>5.0f} MB")
    maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
    print(f"process peak RSS (ru_maxrss) {maxrss / MB:.0f} MB; load average {os.getloadavg()[0]:.2f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"case": a.case, "resolution": a.resolution, "band": a.band, "stages": rows,
                       "command_wall_s": t1 - t0, "command_cpu_s": c1 - c0, "command_peak_rss": peak,
                       "ru_maxrss": maxrss}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
