"""Memory and file size of mesh -> level set against OpenVDB.

Case: a sphere of radius 100 meshed by ``icosphere(8)`` (655 362 vertices,
1 310 720 triangles), 512 and 1024 voxels along the longest side, band
half-width 3 voxels.

* Ours: ``meshlevel convert sphere.surf.gii sphere.npz --resolution N --band 3
  --report R --quiet``, the command as a user runs it (the transfer error and
  its marching cubes included).
* OpenVDB: ``FloatGrid.createLevelSetFromPolygons`` on the same voxel-to-world
  map and half-width, then ``write`` of the .vdb (bench_convert.VDB_BUILD, in
  the system Python with python3-openvdb).

For each whole process: the peak resident set size (``ru_maxrss`` of the
child, from ``os.wait4``) and the wall time; for each file its size; for ours
the band voxels (from the report), the bytes per band voxel, and the
``.npz``'s bytes beyond 32 per band voxel in bits per box voxel (the
bound: at most 32 B per band voxel plus 1 bit per box voxel), and the time
``read_levelset`` takes in this process. Targets: peak memory <= 1.5x
OpenVDB's, mesh -> level set time <= 1.0x.

Run: ``.venv/bin/python benchmarks/bench_memory.py [512 1024]`` (one process
of each side per size, no repeats: a 1024³ run takes minutes and several GB).
The records go to benchmarks/_work/bench_memory.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import _common as C
from bench_convert import VDB_BUILD, VDB_INSTALL_HINT, openvdb_python, openvdb_version

SIZES = (512, 1024)
BAND = 3
SUBDIVISIONS = 8
RADIUS = 100.0


def run_measured(argv: list[str], cwd: str | None = None) -> dict:
    """Run a whole process; its wall time (s) and peak RSS (bytes, the child's own ru_maxrss)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    err = p.stderr.read().decode(errors="replace") if p.stderr else ""
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise C.CommandFailed(f"{' '.join(argv)} exited {p.returncode}: {err.strip()[-2000:]}")
    return {"wall_s": wall, "peak_rss_bytes": int(usage.ru_maxrss) * 1024,
            "cpu_s": usage.ru_utime + usage.ru_stime}


def prepare_sphere(work: str):
    """sphere.surf.gii and its .npy pair (the float32 coordinates the CLI reads) for OpenVDB."""
    import nibabel as nib
    import numpy as np

    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(SUBDIVISIONS, RADIUS)
    surf = os.path.join(work, "sphere.surf.gii")
    C.write_surf_gii(V, F, surf)
    img = nib.load(surf)
    V = np.asarray(img.darrays[0].data, dtype=np.float64)
    F = np.asarray(img.darrays[1].data, dtype=np.int64)
    np.save(os.path.join(work, "sphere_V.npy"), V)
    np.save(os.path.join(work, "sphere_F.npy"), F.astype(np.int32))
    return surf, os.path.join(work, "sphere_V.npy"), os.path.join(work, "sphere_F.npy"), V, F


def case(n: int, files, ml: str, vdb_py: str | None, work: str) -> dict:
    from meshlevel.geometry.grid import grid_for_mesh
    from meshlevel.io.levelset import read_levelset

    surf, vnpy, fnpy, V, F = files
    grid = grid_for_mesh(V, F, resolution=n, band=BAND)
    npz = os.path.join(work, f"sphere{n}.npz")
    rep_json = os.path.join(work, f"sphere{n}.report.json")
    vdb = os.path.join(work, f"sphere{n}.vdb")
    C.remove(npz, rep_json, vdb)
    rec: dict = {"case": f"sphere {len(V)} vertices, {n}³, band {BAND}", "grid": list(grid.shape),
                 "box_voxels": grid.n_voxels, "voxel_size": grid.h}
    ours = run_measured([ml, "convert", surf, npz, "--resolution", str(n), "--band", str(BAND),
                         "--report", rep_json, "--quiet"])
    with open(rep_json) as f:
        rep = json.load(f)
    conv = rep["conversion"]
    band_voxels = int(conv["band"]["voxels"])
    size = os.path.getsize(npz)
    t = time.perf_counter()
    ls = read_levelset(npz)
    t_read = time.perf_counter() - t
    assert ls.n_band == band_voxels
    del ls
    rec["ours"] = dict(ours, npz_bytes=size, band_voxels=band_voxels, bytes_per_band_voxel=size / band_voxels,
                       bits_per_box_voxel_beyond_32B=8.0 * (size - 32 * band_voxels) / grid.n_voxels,
                       read_s=t_read, convert_timings=conv["timings"],
                       transfer_geometry=rep["transfer"]["geometry"])
    if vdb_py:
        build = os.path.join(work, "vdb_build.py")
        with open(build, "w") as f:
            f.write(VDB_BUILD)
        o = grid.origin
        base = run_measured([vdb_py, build, vnpy, fnpy, repr(float(grid.h)), repr(float(o[0])), repr(float(o[1])),
                             repr(float(o[2])), str(BAND), vdb])
        count = subprocess.run(
            [vdb_py, "-c", "import sys\ntry:\n import pyopenvdb as v\nexcept ImportError:\n import openvdb as v\n"
             "g = v.read(sys.argv[1], 'surface')\nprint(g.activeVoxelCount())", vdb],
            capture_output=True, text=True, check=True)
        rec["openvdb"] = dict(base, vdb_bytes=os.path.getsize(vdb), active_voxels=int(count.stdout.split()[-1]))
        rec["ratio_peak_rss"] = ours["peak_rss_bytes"] / base["peak_rss_bytes"]
        rec["ratio_wall"] = ours["wall_s"] / base["wall_s"]
    C.remove(npz, vdb)
    return rec


def table(records: list[dict]) -> str:
    mb = 2**20
    head = (f"{'case':<40} {'peak RSS ours':>14} {'OpenVDB':>9} {'ratio':>6} {'wall ours':>10} {'OpenVDB':>8} "
            f"{'ratio':>6} {'.npz':>9} {'.vdb':>9} {'B/band vx':>10} {'band vx ours':>13} {'OpenVDB':>10} "
            f"{'read':>7}")
    rows = [head, "-" * len(head)]
    for r in records:
        o, b = r["ours"], r.get("openvdb")
        rows.append(
            f"{r['case']:<40} {o['peak_rss_bytes'] / mb:>11.0f} MB "
            + (f"{b['peak_rss_bytes'] / mb:>6.0f} MB {r['ratio_peak_rss']:>6.2f} " if b else f"{'-':>9} {'-':>6} ")
            + f"{o['wall_s']:>8.2f} s "
            + (f"{b['wall_s']:>6.2f} s {r['ratio_wall']:>6.2f} " if b else f"{'-':>8} {'-':>6} ")
            + f"{o['npz_bytes'] / mb:>6.0f} MB "
            + (f"{b['vdb_bytes'] / mb:>6.0f} MB " if b else f"{'-':>9} ")
            + f"{o['bytes_per_band_voxel']:>10.2f} {o['band_voxels']:>13} "
            + (f"{b['active_voxels']:>10} " if b else f"{'-':>10} ")
            + f"{o['read_s']:>5.2f} s")
    return "\n".join(rows)


def main(argv: list[str]) -> int:
    sizes = tuple(int(a) for a in argv) or SIZES
    work = C.work_dir("memory")
    ml = C.meshlevel_exe()
    vdb_py = openvdb_python()
    if vdb_py:
        print(f"OpenVDB {openvdb_version(vdb_py)} in {vdb_py}")
    else:
        print(VDB_INSTALL_HINT)
    files = prepare_sphere(work)
    records = []
    for n in sizes:
        rec = case(n, files, ml, vdb_py, work)
        records.append(rec)
        print(json.dumps(rec), flush=True)
    with open(os.path.join(work, "bench_memory.json"), "w") as f:
        json.dump(records, f, indent=1)
    print(table(records))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
