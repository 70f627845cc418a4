"""Mesh -> narrow-band level set (and back) against OpenVDB.

Cases and their targets:

* ``pial -> level set``: nilearn's fsaverage5 left pial surface (20480
  triangles), 256 voxels along the longest side, band half-width 3 voxels.
  Ours: ``meshlevel convert pial.surf.gii pial.npz --resolution 256 --band 3``.
  OpenVDB: ``FloatGrid.createLevelSetFromPolygons(points, triangles=...,
  transform=T, halfWidth=3)`` with T the *same* voxel-to-world map (voxel
  size h and our grid's origin as the translation, so voxel (i, j, k) is the
  same world point on both sides), then ``pyopenvdb.write`` of the grid.
  Both whole processes, target ours <= 1.0x OpenVDB's time.
* ``ico7 -> level set``: ``icosphere(7, 100.0)`` (327680 triangles), same
  settings, target <= 1.0x.
* ``sphere512 -> level set``: ``icosphere(8, 100.0)`` (655362 vertices, 1310720
  triangles) at 512 voxels along the longest side, band 3: target <= 1.0x
  OpenVDB's time and <= 1.5x its peak memory.
* ``... marching cubes back``: ``meshlevel convert X.npz back.ply`` against a
  process that reads OpenVDB's ``.vdb``, runs ``convertToPolygons(isovalue=0)``
  and writes a binary PLY. Target ours <= 2x OpenVDB's time.

Every timed run is one whole process, waited for with ``os.wait4``: its wall time, its CPU time
(user + sys, every thread) and its own peak resident set size (``ru_maxrss``), so that time and
memory of both sides come from the same interleaved runs (best and median of each).

For each mesh the records also hold (untimed, after the timing loop): band
voxel counts of both sides, how many voxels only one side has, the largest
|psi_ours - psi_openvdb| at voxels both have (world units and voxels), the
number of voxels whose signs differ (in the common band, and in the whole
box: OpenVDB's flood-filled background carries a sign too), with our exact
psi as the reference, and an independent check of the reference itself:
libigl's exact generalized winding number at every voxel where the two
signs differ, and libigl's exact point-mesh distance on a sample of band
voxels against our |psi|.

Our convert also extracts the zero level set again and computes the
transfer error; its share of our time (``timings.transfer`` of ``--report``)
is in the record and the notes, with the ratio our time would have without
it. The target is judged on the command as a user runs it.

OpenVDB runs in the *system* Python (``/usr/bin/python3``, Debian package
python3-openvdb); without it the baselines are skipped and the install hint
is printed. OpenVDB is multithreaded (TBB): the records hold the children's
CPU time (user + sys) as well as the wall time.
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time

import _common as C

SYSTEM_PYTHON = "/usr/bin/python3"
RESOLUTION = 256
BAND = 3
VDB_INSTALL_HINT = (
    "OpenVDB's Python module (pyopenvdb) was not found for /usr/bin/python3: the OpenVDB baselines are skipped.\n"
    "  Install it with:  sudo apt-get install python3-openvdb   (Debian/Ubuntu)"
)

# ---------------------------------------------------------------------------- OpenVDB side (system Python)
VDB_BUILD = r'''
"""mesh (.npy pair) -> OpenVDB narrow-band level set, written to a .vdb file."""
import sys
import numpy as np
try:
    import pyopenvdb as vdb
except ImportError:
    import openvdb as vdb
V = np.load(sys.argv[1]).astype(np.float32)
F = np.load(sys.argv[2]).astype(np.int32)
h, ox, oy, oz = (float(x) for x in sys.argv[3:7])
half_width = float(sys.argv[7])
# row-vector convention: world = [i j k 1] @ M, so the translation is the last row
T = vdb.createLinearTransform([[h, 0, 0, 0], [0, h, 0, 0], [0, 0, h, 0], [ox, oy, oz, 1]])
g = vdb.FloatGrid.createLevelSetFromPolygons(V, triangles=F, transform=T, halfWidth=half_width)
g.name = "surface"
vdb.write(sys.argv[8], grids=[g])
'''

VDB_MESH = r'''
"""OpenVDB level set (.vdb) -> convertToPolygons(isovalue=0) -> binary little-endian PLY."""
import sys
import numpy as np
try:
    import pyopenvdb as vdb
except ImportError:
    import openvdb as vdb
g = vdb.read(sys.argv[1], "surface")
P, T, Q = g.convertToPolygons(isovalue=0.0)
P = np.ascontiguousarray(P, dtype="<f4")
faces = []
if len(T):
    t = np.empty(len(T), dtype=[("n", "u1"), ("v", "<i4", 3)]); t["n"] = 3; t["v"] = T; faces.append(t.tobytes())
if len(Q):
    q = np.empty(len(Q), dtype=[("n", "u1"), ("v", "<i4", 4)]); q["n"] = 4; q["v"] = Q; faces.append(q.tobytes())
head = ("ply\nformat binary_little_endian 1.0\nelement vertex %d\nproperty float x\nproperty float y\n"
        "property float z\nelement face %d\nproperty list uchar int vertex_indices\nend_header\n"
        % (len(P), len(T) + len(Q)))
with open(sys.argv[2], "wb") as f:
    f.write(head.encode()); f.write(P.tobytes()); [f.write(b) for b in faces]
print(len(P), len(T), len(Q))
'''

VDB_DUMP = r'''
"""Active voxels of an OpenVDB level set -> .npz (ijk, values), the dense box, and the transform."""
import sys
import numpy as np
try:
    import pyopenvdb as vdb
except ImportError:
    import openvdb as vdb
g = vdb.read(sys.argv[1], "surface")
ijk, val, tiles = [], [], 0
for it in g.iterOnValues():
    if it.count != 1:         # an active tile (never in a level set's band, but do not hide one)
        tiles += 1
        continue
    ijk.append(it.min)
    val.append(it.value)
shape = tuple(int(s) for s in sys.argv[3:6])
dense = np.zeros(shape, dtype=np.float32)
g.copyToArray(dense, ijk=(0, 0, 0))
tr = g.transform
np.savez(sys.argv[2], ijk=np.array(ijk, dtype=np.int64).reshape(-1, 3), value=np.array(val, dtype=np.float64),
         dense=dense, tiles=tiles, background=g.background, active=g.activeVoxelCount(),
         world0=np.array(tr.indexToWorld((0, 0, 0))), world1=np.array(tr.indexToWorld((1, 1, 1))),
         version=np.array(".".join(map(str, getattr(vdb, "LIBRARY_VERSION", ())))))
'''


def openvdb_python() -> str | None:
    """The system Python if it can import pyopenvdb (or openvdb), else None."""
    if not os.path.exists(SYSTEM_PYTHON):
        return None
    for mod in ("pyopenvdb", "openvdb"):
        try:
            ok = subprocess.run([SYSTEM_PYTHON, "-c", f"import {mod}"], capture_output=True, timeout=60).returncode == 0
        except (OSError, subprocess.SubprocessError):
            ok = False
        if ok:
            return SYSTEM_PYTHON
    return None


def openvdb_version(py: str) -> str | None:
    code = ("try:\n import pyopenvdb as v\nexcept ImportError:\n import openvdb as v\n"
            "print('.'.join(map(str, getattr(v, 'LIBRARY_VERSION', ()))))")
    try:
        return subprocess.run([py, "-c", code], capture_output=True, text=True, timeout=60).stdout.strip() or "?"
    except (OSError, subprocess.SubprocessError):
        return None


# ---------------------------------------------------------------------------- timing with CPU time
def _run_cpu(argv: list[str], cwd: str) -> tuple[float, float, int]:
    """(wall s, user+sys CPU s, peak RSS bytes) of one run of ``argv``: the child's own rusage (os.wait4)."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, cwd=cwd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    err = p.stderr.read() if p.stderr else b""
    _, status, usage = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    p.returncode = os.waitstatus_to_exitcode(status)
    if p.returncode != 0:
        raise C.CommandFailed(f"exit {p.returncode}: {' '.join(argv)}\n{err.decode(errors='replace')[-2000:]}")
    return wall, usage.ru_utime + usage.ru_stime, int(usage.ru_maxrss) * 1024


def time_interleaved_cpu(commands: dict, repeats: int, cwd: str, after=None):
    """Like _common.time_interleaved (warm-up round, then A B, B A, ...), also recording CPU times and
    peak memory of every run.

    ``after(name)`` is called after every timed run (e.g. to read the report that run wrote).
    Returns ({name: Timing}, {name: [cpu s]}, {name: [peak RSS bytes]}).
    """
    names = list(commands)
    out = {n: C.Timing(list(commands[n])) for n in names}
    cpu = {n: [] for n in names}
    mem = {n: [] for n in names}
    for n in names:
        C.run_once(commands[n], cwd)
    for k in range(repeats):
        for n in (names if k % 2 == 0 else names[::-1]):
            wall, c, m = _run_cpu(commands[n], cwd)
            out[n].runs.append(wall)
            cpu[n].append(c)
            mem[n].append(m)
            if after is not None:
                after(n)
    return out, cpu, mem


# ---------------------------------------------------------------------------- inputs
def prepare_pial(work: str):
    """pial.surf.gii (decompressed from nilearn) and its .npy pair, or None without nilearn."""
    try:
        import nilearn
    except ImportError:
        return None
    src = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5", "pial_left.gii.gz")
    if not os.path.exists(src):
        return None
    surf = os.path.join(work, "pial.surf.gii")
    C.gunzip(src, surf)
    return _npy_pair(surf, os.path.join(work, "pial"))


def prepare_ico7(work: str):
    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(7, 100.0)
    assert len(F) == 327680, len(F)
    surf = os.path.join(work, "ico7.surf.gii")
    C.write_surf_gii(V, F, surf)
    return _npy_pair(surf, os.path.join(work, "ico7"))


def prepare_sphere8(work: str):
    """``icosphere(8, 100.0)``: 655362 vertices, 1310720 triangles."""
    from meshlevel.geometry.shapes import icosphere

    V, F = icosphere(8, 100.0)
    assert len(V) == 655362, len(V)
    surf = os.path.join(work, "sphere8.surf.gii")
    C.write_surf_gii(V, F, surf)
    return _npy_pair(surf, os.path.join(work, "sphere8"))


def _npy_pair(surf: str, stem: str):
    """Write the mesh *as stored in the file* (float32 coordinates) as stem_V.npy / stem_F.npy for OpenVDB."""
    import nibabel as nib
    import numpy as np

    img = nib.load(surf)
    V = np.asarray(img.darrays[0].data, dtype=np.float64)     # exactly the float32 values our CLI reads
    F = np.asarray(img.darrays[1].data, dtype=np.int64)
    np.save(stem + "_V.npy", V)
    np.save(stem + "_F.npy", F.astype(np.int32))
    return surf, stem + "_V.npy", stem + "_F.npy", V, F


# ---------------------------------------------------------------------------- agreement
def compare_levelsets(ours_npz: str, dump_npz: str, V, F, grid, sample: int = 20000) -> dict:
    """Band counts, max distance difference and sign disagreements (ours exact = reference)."""
    import numpy as np

    from meshlevel.io.levelset import read_levelset

    ls = read_levelset(ours_npz)
    band_index = ls.band_index
    psi_band = ls.psi_band
    psi = ls.psi  # the dense ψ (band values, ±(W+1)h outside with the signs of the band's regions)
    d = np.load(dump_npz)
    h = grid.h
    # OpenVDB voxel -> our voxel through the world position (both transforms are checked, not assumed)
    w0, w1 = d["world0"], d["world1"]
    vdb_h = w1 - w0
    world = w0 + d["ijk"] * vdb_h
    q = grid.world_to_index(world)
    qi = np.rint(q).astype(np.int64)
    off = float(np.abs(q - qi).max()) if len(q) else 0.0
    inside = np.all((qi >= 0) & (qi < np.array(grid.shape)), axis=1)
    flat = grid.ijk_to_flat(qi[inside])
    vval = d["value"][inside]
    order = np.argsort(flat)
    flat, vval = flat[order], vval[order]
    common, ia, ib = np.intersect1d(band_index, flat, assume_unique=True, return_indices=True)
    diff = np.abs(psi_band[ia] - vval[ib])
    so, sv = psi_band[ia] < 0, vval[ib] < 0
    wrong_band = np.flatnonzero(so != sv)
    # whole box: OpenVDB's inactive voxels hold +-background after its sign flood fill
    dense = d["dense"].astype(np.float64)
    box_wrong = int(np.count_nonzero((psi < 0) != (dense < 0)))
    box_wrong_out_band = box_wrong - int(np.count_nonzero(((psi < 0) != (dense < 0)).reshape(-1)[band_index]))
    # independent check of our reference: exact winding number where the signs differ
    import igl

    pts = grid.points(common[wrong_band])
    wn = igl.winding_number(np.ascontiguousarray(V), np.ascontiguousarray(F), pts) if len(pts) else np.zeros(0)
    ours_agrees_wn = int(np.count_nonzero((psi_band[ia][wrong_band] < 0) == (wn > 0.5)))
    # and of our distances: libigl's exact point-mesh distance on a sample of band voxels
    rng = np.random.default_rng(0)
    pick = rng.choice(band_index.size, size=min(sample, band_index.size), replace=False)
    d2, _, _ = igl.point_mesh_squared_distance(grid.points(band_index[pick]), np.ascontiguousarray(V),
                                               np.ascontiguousarray(F))
    dist_err = float(np.abs(np.abs(psi_band[pick]) - np.sqrt(d2)).max())
    rec = {
        "band_voxels_ours": int(band_index.size),
        "band_voxels_openvdb": int(d["active"]),
        "openvdb_active_tiles": int(d["tiles"]),
        "openvdb_voxels_outside_our_grid": int(np.count_nonzero(~inside)),
        "transform_offset_voxels": off,
        "openvdb_voxel_size": vdb_h.tolist(),
        "common_voxels": int(common.size),
        "only_ours": int(band_index.size - common.size),
        "only_openvdb": int(flat.size - common.size),
        "max_abs_diff": float(diff.max()) if diff.size else None,
        "max_abs_diff_voxels": float(diff.max() / h) if diff.size else None,
        "p99_abs_diff_voxels": float(np.percentile(diff, 99) / h) if diff.size else None,
        # the same without the sign flips (|psi| against |psi|): how far OpenVDB's magnitudes are off
        "max_abs_magnitude_diff_voxels": (float(np.abs(np.abs(psi_band[ia]) - np.abs(vval[ib])).max() / h)
                                          if diff.size else None),
        "median_abs_diff_voxels": float(np.median(diff) / h) if diff.size else None,
        "sign_differs_band": int(wrong_band.size),
        "sign_differs_band_max_abs_psi_voxels": (float(np.abs(psi_band[ia][wrong_band]).max() / h)
                                                 if wrong_band.size else None),
        "sign_differs_box": box_wrong,
        "sign_differs_box_outside_band": box_wrong_out_band,
        "winding_number_agrees_with_ours_at_sign_differences": ours_agrees_wn,
        "our_distance_vs_igl_max_abs": dist_err,
        "our_distance_vs_igl_sample": int(pick.size),
    }
    # where do the two disagree by the most? (depth of the worst voxel, for the report)
    if diff.size:
        k = int(np.argmax(diff))
        rec["max_diff_at_psi_ours_voxels"] = float(psi_band[ia][k] / h)
        rec["max_diff_at_psi_openvdb_voxels"] = float(vval[ib][k] / h)
    return rec


# ---------------------------------------------------------------------------- cases
def _grid_of(V, F, resolution: int = RESOLUTION):
    from meshlevel.geometry.grid import grid_for_mesh

    return grid_for_mesh(V, F, resolution=resolution, band=BAND)


def _mb(runs: list[int]) -> str:
    return f"{min(runs) / 2**20:.0f} MB (median {statistics.median(runs) / 2**20:.0f} MB)"


def mesh_case(name: str, label: str, files, ml: str, vdb_py: str | None, repeats: int, work: str,
              resolution: int = RESOLUTION, back: bool = True) -> list[dict]:
    """Two records: mesh -> level set, and (``back``) marching cubes back."""
    import numpy as np

    surf, vnpy, fnpy, V, F = files
    grid = _grid_of(V, F, resolution)
    h = grid.h
    o = grid.origin
    ours_npz = os.path.join(work, f"{name}.npz")
    rep_json = os.path.join(work, f"{name}.report.json")
    vdb_file = os.path.join(work, f"{name}.vdb")
    for p in (ours_npz, rep_json, vdb_file):
        C.remove(p)
    cmds = {"ours": [ml, "convert", surf, ours_npz, "--resolution", str(resolution), "--band", str(BAND),
                     "--report", rep_json, "--quiet"]}
    if vdb_py:
        build = os.path.join(work, "vdb_build.py")
        with open(build, "w") as f:
            f.write(VDB_BUILD)
        cmds["baseline"] = [vdb_py, build, vnpy, fnpy, repr(float(h)), repr(float(o[0])), repr(float(o[1])),
                            repr(float(o[2])), str(BAND), vdb_file]
    reports = []

    def after(n):
        if n == "ours":
            with open(rep_json) as f:
                reports.append(json.load(f))

    t, cpu, mem = time_interleaved_cpu(cmds, repeats, work, after)
    ours, base = t["ours"], t.get("baseline")
    # our report: the grid must be the one given to OpenVDB
    rg = np.array(reports[-1]["conversion"]["grid"]["affine"])
    assert np.allclose(rg, grid.affine, rtol=0, atol=1e-9 * max(1.0, np.abs(grid.affine).max())), (rg, grid.affine)
    tim = [r["conversion"]["timings"] for r in reports]
    walls = [r["wall_seconds"] for r in reports]
    share = [tt["transfer"] / w for tt, w in zip(tim, walls)]
    best = int(np.argmin(ours.runs))
    transfer_best = tim[best]["transfer"]
    timings_best = dict(tim[best], command_wall=walls[best])
    what = (f"{label}: {resolution} voxels along the longest side ({'x'.join(map(str, grid.shape))}, h = {h:.4g}), "
            f"band +-{BAND} voxels; meshlevel convert vs createLevelSetFromPolygons + write .vdb")
    target = "ours <= 1.0x OpenVDB"
    extra = dict(grid_shape=list(grid.shape), voxel_size=h, n_faces=int(len(F)), cpu_ours_s=cpu["ours"],
                 peak_rss_ours_bytes=mem["ours"],
                 ours_timings_best_run=timings_best, transfer_share=share,
                 ours_best_without_transfer_s=ours.best - transfer_best)
    recs = []
    notes = (f"transfer error (extraction + checks) = {transfer_best:.2f} s of our best run "
             f"({100 * share[best]:.0f} % of the command's in-process time); peak RSS ours {_mb(mem['ours'])}")
    if base is None:
        recs.append(C.result(f"{name} -> level set", what=what, ours=ours, target=target, passed=None,
                             notes="baseline skipped: pyopenvdb not installed; " + notes, **extra))
        return recs
    cmpv = compare_levelsets(ours_npz, _dump(vdb_py, vdb_file, grid, work, name), V, F, grid)
    extra.update(cpu_openvdb_s=cpu["baseline"], agreement=cmpv, peak_rss_openvdb_bytes=mem["baseline"],
                 ratio_peak_rss=min(mem["ours"]) / min(mem["baseline"]),
                 ratio_peak_rss_median=statistics.median(mem["ours"]) / statistics.median(mem["baseline"]),
                 ratio_without_transfer=base.best / (ours.best - transfer_best))
    notes += (f"; without it {ours.best - transfer_best:.2f} s = {(ours.best - transfer_best) / base.best:.2f}x OpenVDB"
              f"; band voxels ours {cmpv['band_voxels_ours']} / OpenVDB {cmpv['band_voxels_openvdb']} "
              f"(only ours {cmpv['only_ours']}, only OpenVDB {cmpv['only_openvdb']})"
              f"; max |psi diff| at common voxels {cmpv['max_abs_diff']:.4g} = {cmpv['max_abs_diff_voxels']:.3f} h"
              f" (p99 {cmpv['p99_abs_diff_voxels']:.3f} h; of the magnitudes ||psi|-|psi_vdb|| "
              f"{cmpv['max_abs_magnitude_diff_voxels']:.3f} h)"
              f"; signs differ at {cmpv['sign_differs_band']} common band voxels, {cmpv['sign_differs_box']} in the box"
              f" (winding number sides with ours at {cmpv['winding_number_agrees_with_ours_at_sign_differences']}"
              f"/{cmpv['sign_differs_band']}); our |psi| vs igl exact distance max "
              f"{cmpv['our_distance_vs_igl_max_abs']:.2g}"
              f"; CPU best ours {min(cpu['ours']):.2f} s, OpenVDB {min(cpu['baseline']):.2f} s"
              f"; peak RSS OpenVDB {_mb(mem['baseline'])}, ratio {extra['ratio_peak_rss']:.2f} "
              f"(medians {extra['ratio_peak_rss_median']:.2f})")
    recs.append(C.result(f"{name} -> level set", what=what, ours=ours, baseline=base, target=target,
                         passed=ours.best <= base.best, pass_median=ours.median <= base.median, notes=notes, **extra))
    if back:
        recs.append(marching_cubes_case(name, ours_npz, vdb_file, ml, vdb_py, repeats, work))
    return recs


def _dump(vdb_py: str, vdb_file: str, grid, work: str, name: str) -> str:
    script = os.path.join(work, "vdb_dump.py")
    with open(script, "w") as f:
        f.write(VDB_DUMP)
    out = os.path.join(work, f"{name}.openvdb_dump.npz")
    C.remove(out)
    C.run_once([vdb_py, script, vdb_file, out, *map(str, grid.shape)], work)
    return out


def _ply_counts(path: str) -> tuple[int, int]:
    nv = nf = 0
    with open(path, "rb") as f:
        for raw in f:
            ln = raw.decode(errors="replace").strip()
            if ln.startswith("element vertex"):
                nv = int(ln.split()[2])
            elif ln.startswith("element face"):
                nf = int(ln.split()[2])
            elif ln == "end_header":
                break
    return nv, nf


def marching_cubes_case(name, ours_npz, vdb_file, ml, vdb_py, repeats, work) -> dict:
    ours_ply, vdb_ply = os.path.join(work, f"{name}.back.ply"), os.path.join(work, f"{name}.openvdb.ply")
    C.remove(ours_ply, vdb_ply)
    script = os.path.join(work, "vdb_mesh.py")
    with open(script, "w") as f:
        f.write(VDB_MESH)
    cmds = {"ours": [ml, "convert", ours_npz, ours_ply, "--quiet"], "baseline": [vdb_py, script, vdb_file, vdb_ply]}
    t, cpu, _ = time_interleaved_cpu(cmds, repeats, work)
    ours, base = t["ours"], t["baseline"]
    no, nfo = _ply_counts(ours_ply)
    nb, nfb = _ply_counts(vdb_ply)
    target = "ours <= 2x OpenVDB"
    notes = (f"ours {no} vertices / {nfo} triangles; OpenVDB {nb} vertices / {nfb} polygons (mostly quads); "
             f"CPU best ours {min(cpu['ours']):.2f} s, OpenVDB {min(cpu['baseline']):.2f} s")
    return C.result(f"{name} marching cubes back", what="meshlevel convert X.npz back.ply vs read .vdb + "
                    "convertToPolygons(isovalue=0) + write PLY", ours=ours, baseline=base, target=target,
                    passed=ours.best <= 2 * base.best, pass_median=ours.median <= 2 * base.median, notes=notes,
                    cpu_ours_s=cpu["ours"], cpu_openvdb_s=cpu["baseline"], vertices_ours=no, faces_ours=nfo,
                    vertices_openvdb=nb, faces_openvdb=nfb)


#: The cases of run(): name -> (resolution, marching cubes back too).
CASES = {"pial": (RESOLUTION, True), "ico7": (RESOLUTION, True), "sphere512": (512, False)}


def run(repeats: int = C.REPEATS, cases=tuple(CASES)) -> list[dict]:
    """mesh -> level set (and back), ours vs OpenVDB, on fsaverage5 pial and icosphere(7) at 256, the
    655362-vertex icosphere(8) at 512."""
    ml = C.meshlevel_exe()
    vdb_py = openvdb_python()
    if vdb_py is None:
        print(VDB_INSTALL_HINT)
    else:
        print(f"OpenVDB {openvdb_version(vdb_py)} in {vdb_py}")
    work = C.work_dir("convert")
    rows = []
    if "pial" in cases:
        pial = prepare_pial(work)
        if pial is None:
            rows.append(C.skipped("pial -> level set", "fsaverage5 pial", "ours <= 1.0x OpenVDB",
                                  "nilearn (with its bundled fsaverage5) is not installed"))
        else:
            rows += mesh_case("pial", "fsaverage5 left pial (20480 triangles)", pial, ml, vdb_py, repeats, work,
                              *CASES["pial"])
    if "ico7" in cases:
        rows += mesh_case("ico7", "icosphere(7) r = 100 (327680 triangles)", prepare_ico7(work), ml, vdb_py,
                          repeats, work, *CASES["ico7"])
    if "sphere512" in cases:
        rows += mesh_case("sphere512", "icosphere(8) r = 100 (655362 vertices, 1310720 triangles)",
                          prepare_sphere8(work), ml, vdb_py, repeats, work, *CASES["sphere512"])
    return rows


if __name__ == "__main__":
    # bench_convert.py [REPEATS [CASE,CASE...]]
    chosen = tuple(sys.argv[2].split(",")) if len(sys.argv) > 2 else tuple(CASES)
    unknown = set(chosen) - set(CASES)
    if unknown:
        raise SystemExit(f"unknown case(s) {sorted(unknown)}: choose from {', '.join(CASES)}")
    for r in run(int(sys.argv[1]) if len(sys.argv) > 1 else C.REPEATS, chosen):
        print(json.dumps({k: v for k, v in r.items() if k not in ("ours", "baseline")}, default=str)[:3000])
        print(r["case"], "best (median) s: ours", r["ours"] and (r["ours"]["best_s"], r["ours"]["median_s"]),
              "baseline", r["baseline"] and (r["baseline"]["best_s"], r["baseline"]["median_s"]), "pass", r["pass"])
