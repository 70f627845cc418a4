"""Implicit (narrow-band level set) backend: step cost, a large band, and the chained mesh case.

Cases and their targets:

(a) ``step <flow> <scheme>``: one step of each flow (heat, tv, perona-malik,
    beltrami beta 0.1) on the band of ``icosphere(5)`` (unit radius) at
    ``--resolution 128``, band 5 (``mesh_to_levelset(surface, ['u'],
    GridSpec(like=grid, band=5))``).  Ours: ``Problem.rhs`` on ``projection_discretization(ls)``;
    for the closest-point scheme ``problem.rhs`` + ``project`` from
    ``cpm_problem(ls, flow)``.  Baseline: a bare numpy 7-point Laplacian of
    the same band data, two ways, and the faster one is the baseline:
    *gather* (a precomputed (6, #B) neighbour table, missing neighbours
    pointing at the voxel itself; ``U[nb[0]] + ... + U[nb[5]] - 6 U`` over
    h^2 with in-place adds, 3x faster than ``U[nb].sum(1)``) and *dense*
    (the data kept in the dense box; six shifted slices added with ``np.add``
    into a preallocated output, then the band values taken out).  Building
    the operators (and the baseline's table) is not timed; it is reported.
    In-process, interleaved, best (median) of N.  Target ours <= 3x baseline.
    Memory: band vs box voxels, bytes of our operators vs the baseline's.
(b) ``2.7M band voxels, 20 Beltrami steps``: ``icosphere(6)`` of radius 1,
    band 5, at the resolution that gives about 2.7 million band voxels (the
    thesis's "Ella" case: 3.5 minutes), 20 explicit steps of Beltrami
    beta = 0.1 with ``integrate(problem, U0, TimeSpec(steps=20, dt=problem.dt_stable(),
    integrator='explicit'))`` (SSP-RK2, the default order: 2 rhs per step), on the
    projection scheme and on the closest-point scheme (``project`` after
    every step).  Target: the 20 steps under 10 s; the operator setup is
    reported beside them (and whether setup + steps would also pass).
(c) ``fsaverage5 implicit heat FWHM 9.4``: the chained mesh -> level set ->
    mesh smoothing of nilearn's fsaverage5 left pial sulcal depth, whole
    process.  ``meshlevel smooth pial.surf.gii out.func.gii --field-file
    sulc.func.gii --fwhm 9.4 --backend implicit`` if the CLI has
    ``--backend``; otherwise a small script calling
    ``meshlevel.chain.smooth_surface_implicit(surface, ['sulc'], Flow('heat'),
    TimeSpec(fwhm=9.4), GridSpec())`` (reading and writing with meshlevel.io), run by the same
    Python.  Target under 10 s.  The transfer error lines and the breakdown
    of ``report['timings']`` are in the record.  If the command refuses the
    default band (the closest-point reach check on the folded pial), that is
    a FAIL row with the message, and ``--band 6`` is timed as well so the miss
    can be profiled.  Runs over 40 s are repeated REPEATS_C_SLOW times.

Each case runs in a child process of the Python running this file (so that
its memory is returned and a crash stays contained) that prints one JSON
document.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import _common as C

HERE = os.path.dirname(os.path.abspath(__file__))
FLOWS = ("heat", "tv", "perona-malik", "beltrami")
BETA = 0.1
RES_A, BAND_A = 128, 5
# icosphere(6), radius 1, band 5: band voxels ~ 10.4 x area / h^2; 308 voxels along the longest side
# (h = 2 / 293) gives 2.7 M
RES_B, BAND_B, STEPS_B = 308, 5, 20
FWHM_C = 9.4
FALLBACK_BAND_C = 6.0   # if the default band 5 is refused (the closest-point reach check on the folded pial)
REPEATS_C_SLOW = 3      # timed runs of (c) when one run takes over 40 s
TARGET_STEP = 3.0
TARGET_B = 10.0
TARGET_C = 10.0


# ---------------------------------------------------------------------------- helpers (child side)
def _sphere_levelset(subdiv: int, resolution: int, band: float, seed: int = 0):
    import time

    import numpy as np

    from meshlevel.convert.pipeline import mesh_to_levelset
    from meshlevel.geometry.grid import grid_for_mesh
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.options import GridSpec

    V, F = icosphere(subdiv, 1.0)
    x, y, z = V.T
    rng = np.random.default_rng(seed)
    u = np.sin(3 * x) * np.cos(2 * y) + 0.5 * z + 0.2 * rng.standard_normal(len(V))
    surf = Surface(V, F, fields={"u": u})
    grid = grid_for_mesh(V, F, resolution=resolution, band=band)
    t = time.perf_counter()
    ls, rep = mesh_to_levelset(surf, ["u"], GridSpec(like=grid, band=band))
    return ls, grid, time.perf_counter() - t, rep


def _flow(name: str):
    from meshlevel.flows import Flow

    return Flow(name, beta=BETA) if name == "beltrami" else Flow(name)


def _nbytes(*objs) -> int:
    """Bytes held by numpy arrays and scipy sparse matrices (data, indices, indptr / row, col)."""
    import numpy as np

    n = 0
    for o in objs:
        if o is None:
            continue
        if isinstance(o, np.ndarray):
            n += o.nbytes
            continue
        for attr in ("data", "indices", "indptr", "row", "col", "rows", "cols", "values", "vals"):
            a = getattr(o, attr, None)
            if isinstance(a, np.ndarray):
                n += a.nbytes
    return n


def _maxrss_mb() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _interleaved(fns: dict, rounds: int) -> dict:
    """Call each zero-argument function once per round, order reversed every other round; wall times."""
    import time

    names = list(fns)
    for n in names:              # warm-up (lazy operator construction happens here)
        fns[n]()
    out = {n: [] for n in names}
    for k in range(rounds):
        for n in (names if k % 2 == 0 else names[::-1]):
            t = time.perf_counter()
            fns[n]()
            out[n].append(time.perf_counter() - t)
    return out


def worker_a(rounds: int) -> dict:
    import time

    import numpy as np

    from meshlevel.implicit.closest_point import cpm_problem
    from meshlevel.implicit.projection import projection_discretization
    from meshlevel.integrate import Problem

    ls, grid, t_conv, _ = _sphere_levelset(5, RES_A, BAND_A)
    U = np.ascontiguousarray(ls.fields["u"].reshape(-1, 1))
    nB, nbox = ls.n_band, grid.n_voxels
    h = ls.h
    # baselines: gather over the band list, and shifted slices of the dense box
    t = time.perf_counter()
    ijk = ls.band_ijk()
    shape = np.array(ls.shape)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    nb = np.empty((nB, 6), dtype=np.int64)
    col = 0
    for a in range(3):
        for s in (-1, 1):
            q = ijk.copy()
            q[:, a] += s
            ok = (q[:, a] >= 0) & (q[:, a] < shape[a])
            flat = np.where(ok, q @ strides, 0)
            pos = np.minimum(np.searchsorted(ls.band_index, flat), nB - 1)
            hit = ok & (ls.band_index[pos] == flat)
            nb[:, col] = np.where(hit, pos, np.arange(nB))
            col += 1
    t_gather_setup = time.perf_counter() - t
    inv_h2 = 1.0 / h**2
    u1 = U[:, 0].copy()
    nbT = np.ascontiguousarray(nb.T)      # (6, #B): six contiguous gathers beat U[nb].sum(1) by ~3x

    def gather():
        out = u1[nbT[0]]
        for k in range(1, 6):
            out += u1[nbT[k]]
        out -= 6.0 * u1
        out *= inv_h2
        return out

    dense = np.zeros(ls.shape)
    dense.reshape(-1)[ls.band_index] = u1
    lap = np.empty_like(dense)

    def dense_lap():
        c = lap[1:-1, 1:-1, 1:-1]
        np.add(dense[2:, 1:-1, 1:-1], dense[:-2, 1:-1, 1:-1], out=c)
        c += dense[1:-1, 2:, 1:-1]
        c += dense[1:-1, :-2, 1:-1]
        c += dense[1:-1, 1:-1, 2:]
        c += dense[1:-1, 1:-1, :-2]
        c -= 6.0 * dense[1:-1, 1:-1, 1:-1]
        c *= inv_h2
        return lap.reshape(-1)[ls.band_index]

    # sanity: the two baselines agree where all six neighbours are band voxels
    full = np.all(nb != np.arange(nB)[:, None], axis=1)
    assert np.allclose(gather()[full], dense_lap()[full])

    records = {}
    base_mem = {"gather": _nbytes(nb, u1), "dense": _nbytes(dense, lap)}
    for name in FLOWS:
        fl = _flow(name)
        t = time.perf_counter()
        disc = projection_discretization(ls)
        P = Problem(disc, fl)
        P.rhs(U)                     # first call builds K (heat) or D (the others)
        t_proj_setup = time.perf_counter() - t
        t = time.perf_counter()
        cp, project = cpm_problem(ls, fl)
        cp.rhs(U)
        project(U)
        t_cpm_setup = time.perf_counter() - t
        V = project(U)
        fns = {
            "projection": lambda: P.rhs(U),  # noqa: B023, F821 (called in this iteration)
            "cpm_rhs": lambda: cp.rhs(V),  # noqa: B023, F821 (called in this iteration)
            "cpm_project": lambda: project(V),  # noqa: B023, F821 (called in this iteration)
            "cpm_step": lambda: project(V + 1e-6 * cp.rhs(V)),  # noqa: B023, F821 (called in this iteration)
            "gather": gather,
            "dense": dense_lap,
        }
        times = _interleaved(fns, rounds)
        Ks = [getattr(P, a, None) for a in ("_K", "_Kcsr")]          # heat: its assembled K (COO or CSR)
        Kc = [getattr(cp, a, None) for a in ("_K", "_Kcsr")]
        mem_proj = _nbytes(disc.cols, disc.grad, disc.weights, disc.mass, vars(disc).get("D"), *Ks)
        mem_cpm = _nbytes(cp.disc.cols, cp.disc.grad, cp.disc.weights, cp.disc.mass, vars(cp.disc).get("D"), *Kc,
                          cp.extension)
        records[name] = {"times": times, "setup_projection_s": t_proj_setup, "setup_cpm_s": t_cpm_setup,
                         "memory_bytes": {"projection_operators": mem_proj, "cpm_operators": mem_cpm,
                                          "cpm_extension_matrix": _nbytes(cp.extension),
                                          "extension_nnz": int(cp.extension.nnz)}}
        del P, disc, cp, project
    return {"band_voxels": nB, "box_voxels": nbox, "grid": list(ls.shape), "h": h, "convert_s": t_conv,
            "gather_setup_s": t_gather_setup, "baseline_memory_bytes": base_mem,
            "levelset_memory_bytes": {"psi_dense": ls.psi.nbytes, "band_index": ls.band_index.nbytes,
                                      "field": U.nbytes},
            "flows": records, "maxrss_mb": _maxrss_mb()}


def worker_b(rounds: int) -> dict:
    import time

    import numpy as np

    from meshlevel.implicit.closest_point import cpm_problem
    from meshlevel.implicit.projection import projection_discretization
    from meshlevel.integrate import Problem, integrate
    from meshlevel.options import TimeSpec

    ls, grid, t_conv, crep = _sphere_levelset(6, RES_B, BAND_B)
    U0 = ls.fields["u"].reshape(-1, 1).copy()
    fl = _flow("beltrami")
    out = {"band_voxels": ls.n_band, "box_voxels": grid.n_voxels, "grid": list(ls.shape), "h": ls.h,
           "convert_s": t_conv, "convert_timings": crep["timings"], "schemes": {}}
    t = time.perf_counter()
    disc = projection_discretization(ls)
    P = Problem(disc, fl)
    dtP = P.dt_stable()
    setup_p = time.perf_counter() - t
    t = time.perf_counter()
    cp, project = cpm_problem(ls, fl)
    dtC = cp.dt_stable()
    setup_c = time.perf_counter() - t
    V0 = project(U0)
    runs = {"projection": [], "closest-point": []}
    infos = {}
    for k in range(rounds):
        order = ("projection", "closest-point") if k % 2 == 0 else ("closest-point", "projection")
        for s in order:
            t = time.perf_counter()
            if s == "projection":
                U, info = integrate(P, U0, TimeSpec(steps=STEPS_B, dt=dtP, integrator="explicit"))
            else:
                U, info = integrate(cp, V0, TimeSpec(steps=STEPS_B, dt=dtC, integrator="explicit"), project=project)
            runs[s].append(time.perf_counter() - t)
            infos[s] = {k2: info[k2] for k2 in ("scheme", "order", "dt", "steps", "time") if k2 in info}
            assert np.all(np.isfinite(U))
    # a profile of one run of each: rhs, project and the rest
    prof = {}
    for s, prob, U_, proj in (("projection", P, U0, None), ("closest-point", cp, V0, project)):
        t = time.perf_counter()
        prob.rhs(U_)
        r = time.perf_counter() - t
        t = time.perf_counter()
        if proj is not None:
            proj(U_)
        p = time.perf_counter() - t
        prof[s] = {"one_rhs_s": r, "one_project_s": p if proj is not None else 0.0}
    out["schemes"] = {
        "projection": {"runs_s": runs["projection"], "setup_s": setup_p, "dt": dtP, "info": infos["projection"],
                       **prof["projection"],
                       "operator_bytes": _nbytes(disc.cols, disc.grad, disc.weights, disc.mass, vars(disc).get("D"))},
        "closest-point": {"runs_s": runs["closest-point"], "setup_s": setup_c, "dt": dtC,
                          "info": infos["closest-point"], **prof["closest-point"],
                          "operator_bytes": _nbytes(cp.disc.cols, cp.disc.grad, cp.disc.weights, cp.disc.mass,
                                                    vars(cp.disc).get("D"), cp.extension),
                          "extension_nnz": int(cp.extension.nnz)},
    }
    out["maxrss_mb"] = _maxrss_mb()
    return out


CHAIN_SCRIPT = r'''
"""fsaverage5 pial sulc, implicit heat to FWHM 9.4 through meshlevel.chain.smooth_surface_implicit (whole process)."""
import json, sys
from meshlevel.chain import smooth_surface_implicit
from meshlevel.convert.transfer import format_transfer
from meshlevel.flows import Flow
from meshlevel.io import read_field, read_surface, write_field
from meshlevel.options import GridSpec, TimeSpec
surf_path, field_path, out_path, rep_path, fwhm, band = sys.argv[1:7]
surface = read_surface(surf_path)
surface.add_field("sulc", read_field(field_path, n_vertices=surface.n_vertices))
out, report = smooth_surface_implicit(surface, ["sulc"], Flow("heat"), TimeSpec(fwhm=float(fwhm)),
                                      GridSpec(band=float(band)))
write_field(out.fields["sulc"], out_path)
print(format_transfer(report["transfer"]), file=sys.stderr)
with open(rep_path, "w") as f:
    json.dump({"timings": report["timings"], "conversion_timings": report["conversion"]["timings"],
               "grid": report["conversion"]["grid"]["shape"], "voxel_size": report["conversion"]["grid"]["voxel_size"],
               "band": report["conversion"]["band"], "smoothing": report["smoothing"], "transfer": report["transfer"],
               "warnings": report["warnings"]}, f, default=str)
'''


# ---------------------------------------------------------------------------- parent side
def _child(case: str, rounds: int, timeout: float = 3600) -> dict:
    proc = subprocess.run([sys.executable, os.path.abspath(__file__), "--worker", case, str(rounds)],
                          capture_output=True, text=True, timeout=timeout, cwd=HERE)
    if proc.returncode != 0:
        raise C.CommandFailed(f"worker {case} exit {proc.returncode}\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _timing(label: str, runs: list[float]) -> C.Timing:
    t = C.Timing([label])
    t.runs = list(runs)
    return t


def _mb(n: float) -> str:
    return f"{n / 2**20:.0f} MB"


def case_a(repeats: int) -> list[dict]:
    rounds = max(9, 3 * repeats)
    got = _child("a", rounds)
    nB, nbox = got["band_voxels"], got["box_voxels"]
    rows = []
    gmem = got["baseline_memory_bytes"]
    for name in FLOWS:
        r = got["flows"][name]
        T = {k: _timing(k, v) for k, v in r["times"].items()}
        # the faster bare Laplacian is the baseline (the stricter comparison)
        bname = min(("gather", "dense"), key=lambda k: T[k].best)
        base = T[bname]
        mem = r["memory_bytes"]
        for scheme, key, setup, membytes in (
            ("projection", "projection", r["setup_projection_s"], mem["projection_operators"]),
            ("closest-point", "cpm_step", r["setup_cpm_s"], mem["cpm_operators"]),
        ):
            ours = T[key]
            label = f"beltrami b={BETA}" if name == "beltrami" else name
            case = f"step {label} {scheme}"
            judge = lambda o, b: o <= TARGET_STEP * b  # noqa: E731
            notes = (f"band {nB} of {nbox} box voxels ({100 * nB / nbox:.1f} %); baseline = bare {bname} 7-point "
                     f"Laplacian (gather {T['gather'].best * 1e3:.1f} ms, dense {T['dense'].best * 1e3:.1f} ms); "
                     f"ours {ours.best * 1e3:.1f} ms = {ours.best / base.best:.1f}x")
            if scheme == "closest-point":
                notes += (f" (rhs {T['cpm_rhs'].best * 1e3:.1f} ms + project {T['cpm_project'].best * 1e3:.1f} ms; "
                          f"E has {mem['extension_nnz'] / nB:.0f} nonzeros per row, "
                          f"{_mb(mem['cpm_extension_matrix'])})")
            notes += (f"; setup {setup:.2f} s; operator memory {_mb(membytes)} vs gather table {_mb(gmem['gather'])} "
                      f"/ dense box in+out {_mb(gmem['dense'])}")
            rows.append(C.result(case, what=f"one step, icosphere(5) band {BAND_A} at {RES_A}^3, in-process",
                                 ours=ours, baseline=base, target=f"ours <= {TARGET_STEP:g}x bare 7-point",
                                 passed=judge(ours.best, base.best), pass_median=judge(ours.median, base.median),
                                 notes=notes, band_voxels=nB, box_voxels=nbox, setup_s=setup,
                                 baseline_kind=bname, all_times={k: v.as_dict() for k, v in T.items()},
                                 operator_bytes=membytes, baseline_bytes=gmem,
                                 worker=got if name == FLOWS[0] and scheme == "projection" else None))
    return rows


def case_b(repeats: int) -> list[dict]:
    got = _child("b", repeats)
    rows = []
    for s in ("projection", "closest-point"):
        r = got["schemes"][s]
        ours = _timing(s, r["runs_s"])
        with_setup = ours.best + r["setup_s"]
        notes = (f"{got['band_voxels']} band voxels (box {'x'.join(map(str, got['grid']))} = {got['box_voxels']}), "
                 f"dt {r['dt']:.3g}, {r['info'].get('steps')} SSP-RK2 steps; one rhs {r['one_rhs_s']:.3f} s"
                 + (f", one project {r['one_project_s']:.3f} s" if s == "closest-point" else "")
                 + f"; operator setup {r['setup_s']:.1f} s (setup + steps {with_setup:.1f} s: "
                 f"{'PASS' if with_setup < TARGET_B else 'FAIL'}); operators {_mb(r['operator_bytes'])}; "
                 f"mesh -> level set {got['convert_s']:.1f} s (not counted); worker peak RSS {got['maxrss_mb']:.0f} MB")
        rows.append(C.result(f"2.7M band, 20 Beltrami steps {s}", what=f"icosphere(6) r=1 band {BAND_B} at {RES_B}^3, "
                             f"Beltrami b={BETA}, 20 explicit steps (integrate), in-process", ours=ours,
                             target=f"20 steps < {TARGET_B:g} s", passed=ours.best < TARGET_B,
                             pass_median=ours.median < TARGET_B, notes=notes, setup_s=r["setup_s"],
                             setup_plus_steps_s=with_setup, band_voxels=got["band_voxels"], detail=r,
                             convert_s=got["convert_s"], convert_timings=got["convert_timings"]))
    return rows


def _cli_has_backend(ml: str) -> bool:
    try:
        txt = subprocess.run([ml, "smooth", "--help"], capture_output=True, text=True, timeout=60).stdout
    except (OSError, subprocess.SubprocessError):
        return False
    return "--backend" in txt


def _chain_argv(ml: str, work: str, surf: str, func: str, out: str, rep: str, band: float | None):
    """The command of case (c): the CLI when it has --backend, else the script (same Python)."""
    if _cli_has_backend(ml):
        argv = [ml, "smooth", surf, out, "--field-file", func, "--fwhm", str(FWHM_C), "--backend", "implicit",
                "--report", rep]
        if band is not None:
            argv += ["--band", str(band)]
        return argv, "meshlevel smooth ... --backend implicit" + (f" --band {band:g}" if band is not None else "")
    script = os.path.join(work, "chain_implicit.py")
    with open(script, "w") as f:
        f.write(CHAIN_SCRIPT)
    argv = [sys.executable, script, surf, func, out, rep, str(FWHM_C), str(band if band is not None else 5.0)]
    return argv, ("`meshlevel smooth` has no --backend option: a script calling meshlevel.chain."
                  f"smooth_surface_implicit(..., band={band if band is not None else 5.0:g}) (same Python)")


def _chain_case(case: str, argv: list[str], how: str, work: str, surf: str, func: str, out: str, rep: str,
                repeats: int) -> dict:
    target = f"ours < {TARGET_C:g} s"
    ml = C.meshlevel_exe()
    C.remove(out, rep)
    t0 = time.perf_counter()
    proc = subprocess.run(argv, cwd=work, capture_output=True, text=True)   # untimed probe: stderr and report
    probe = time.perf_counter() - t0
    if proc.returncode != 0:
        err = [ln for ln in proc.stderr.strip().splitlines() if ln.strip()][-1:] or ["?"]
        return C.result(case, what="mesh -> level set -> heat -> vertices, whole process", ours=None, target=target,
                        passed=False, notes=f"{how}: exit {proc.returncode} after {probe:.1f} s: {err[0]}",
                        argv=argv, stderr=proc.stderr[-3000:])
    transfer_lines = [ln for ln in proc.stderr.splitlines() if ln.startswith("transfer")]
    other_lines = [ln for ln in proc.stderr.splitlines() if not ln.startswith("transfer")]
    with open(rep) as f:
        report = json.load(f)
    n = repeats if probe < 4 * TARGET_C else min(repeats, REPEATS_C_SLOW)
    ours = C.time_interleaved({"ours": argv}, n, cwd=work, warmup=False)["ours"]
    try:
        r = C.compare(ml, func, out, surf, cwd=work).get("pearson_r")  # against the input (information)
    except C.CommandFailed:
        r = None
    tm = report.get("timings", {})
    conv = report.get("conversion", {}) if "conversion" in report else {}
    ct = conv.get("timings", report.get("conversion_timings", {}))
    sm = report.get("smoothing", {})
    info = (sm.get("fields", {}).get("sulc", {}) or {}).get("integrator", {})
    band = conv.get("band", report.get("band", {}))
    grid = conv.get("grid", {})
    sulc_s = (sm.get("fields", {}).get("sulc", {}) or {}).get("seconds")
    notes = (f"{how}; {n} timed runs; grid {'x'.join(map(str, grid.get('shape', report.get('grid', []))))}, "
             f"h {max(grid.get('voxel_size', report.get('voxel_size', [0]))):.3g} mm, "
             f"{band.get('voxels')} band voxels; report timings (probe run): "
             + ", ".join(f"{k} {v:.2f} s" for k, v in tm.items() if isinstance(v, (int, float)))
             + "; conversion: " + ", ".join(f"{k} {v:.2f} s" for k, v in ct.items())
             + f"; smoothing: operators {sm.get('timings', {}).get('operators', 0):.2f} s, "
             f"field sulc {sulc_s or 0:.2f} s "
             f"of which integrator {info.get('seconds', 0):.2f} s "
             f"({info.get('integrator')}, {info.get('steps')} steps, "
             f"dt {info.get('dt', 0):.3g}) -> cpm_problem setup about {(sulc_s or 0) - info.get('seconds', 0):.1f} s"
             + "; " + " | ".join(transfer_lines))
    return C.result(case, what="mesh -> level set -> heat (closest point) -> vertices, whole process", ours=ours,
                    target=target, passed=ours.best < TARGET_C, pass_median=ours.median < TARGET_C, notes=notes,
                    how=how, argv=argv, transfer_lines=transfer_lines, stderr_other=other_lines, report_timings=tm,
                    conversion_timings=ct, smoothing_timings=sm.get("timings"), integrator=info, band=band,
                    pearson_r_vs_input=r)


def case_c(repeats: int) -> list[dict]:
    import bench_explicit as E

    case = "fsaverage5 implicit heat FWHM 9.4"
    work = C.work_dir("implicit")
    files = E.prepare_fsaverage5(work)
    if files is None:
        return [C.skipped(case, "fsaverage5 pial sulc", f"ours < {TARGET_C:g} s",
                          "nilearn (with its bundled fsaverage5) is not installed")]
    surf, func = files
    ml = C.meshlevel_exe()
    out = os.path.join(work, "implicit.func.gii")
    rep = os.path.join(work, "implicit.report.json")
    argv, how = _chain_argv(ml, work, surf, func, out, rep, None)
    rows = [_chain_case(case, argv, how, work, surf, func, out, rep, repeats)]
    if rows[0]["ours"] is None:
        # the default band was refused: time the smallest band that runs, so the miss can be profiled
        argv, how = _chain_argv(ml, work, surf, func, out, rep, FALLBACK_BAND_C)
        rows.append(_chain_case(f"{case} --band {FALLBACK_BAND_C:g}", argv, how, work, surf, func, out, rep, repeats))
    return rows


def run(repeats: int = C.REPEATS) -> list[dict]:
    """(a) step cost per flow and scheme, (b) 2.7 M band voxels x 20 Beltrami steps, (c) chained heat on fsaverage5."""
    rows = []
    for fn in (case_a, case_b, case_c):
        try:
            rows += fn(repeats)
        except Exception as exc:  # one broken case must not hide the others
            import traceback

            traceback.print_exc()
            rows.append(C.result(f"implicit {fn.__name__}", what="case crashed", ours=None, target="—", passed=False,
                                 notes=f"error: {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"))
    return rows


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "--worker":
        res = {"a": worker_a, "b": worker_b}[sys.argv[2]](int(sys.argv[3]) if len(sys.argv) > 3 else 5)
        print(json.dumps(res, default=float))
    else:
        which = sys.argv[1] if len(sys.argv) > 1 else "abc"
        reps = int(sys.argv[2]) if len(sys.argv) > 2 else C.REPEATS
        for letter in which:
            for r in {"a": case_a, "b": case_b, "c": case_c}[letter](reps):
                print(r["case"], "|", r["ours"] and round(r["ours"]["best_s"], 4), "|",
                      r["baseline"] and round(r["baseline"]["best_s"], 4), "|", r["pass"], "|", r["notes"])
