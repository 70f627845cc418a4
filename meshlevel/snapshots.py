"""The evolution of a smoothing as frames: every K steps, the fields as they are then.

smooth_snapshots(surface, fields, flow, timing, every, on_frame, ...) -> (Surface, report)
frame_writer(directory, extension, digits) -> on_frame callback writing numbered files
frame_paths(directory, timing, every, extension) -> the frames' paths (their number checked first)
declare_frames(plan, label, paths) -> the frames declared as outputs of an OutputPlan, checked in linear time

The flow runs in chunks of ``every`` steps of one fixed dt, each chunk a
call of :func:`meshlevel.smooth.smooth_surface` starting from the
previous chunk's result; frame 0 is the input, frame k the fields at time
k·every·dt (the last frame at the final time, after a shorter last chunk
if ``every`` does not divide the steps). Angle fields are carried as unit
vectors (cos, sin) through all chunks and handed to ``on_frame`` as angles,
so the frames equal what one run would give at those times.

See also: meshlevel.angles, meshlevel.render.write_gif (frames → animation),
the thesis's "mkmpg" option.

Known bugs: the explicit integrator's chunks are its steps exactly, and
Chebyshev's heat is exact in time; the semi-implicit BDF2 restarts each
chunk with one backward-Euler step, so its frames differ from one
uninterrupted run by O(dt²) per chunk.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from .angles import from_unit_vectors, to_unit_vectors
from .errors import ParameterError, UsageError
from .fields import field_stats
from .flows import Flow
from .geometry.surface import Surface
from .io import is_data_path, write_field, write_surface
from .io.atomic import check_output_path
from .options import TimeSpec
from .smooth import smooth_surface

#: Most frames one run may write (a typo in ``every`` should not fill a disk).
MAX_FRAMES = 10_000


def fixed_steps(timing: TimeSpec) -> tuple[int, float]:
    """(steps, dt) of a TimeSpec that fixes them: steps with dt, or a time with steps or dt."""
    T = timing.total_time
    if timing.until_std is not None:
        raise ParameterError("until_std", "cannot be used with snapshots (the frames need a fixed number of steps)")
    if timing.steps is not None and timing.dt is not None:
        return timing.steps, timing.dt
    if T is not None and timing.steps is not None:
        return timing.steps, (T / timing.steps if timing.steps else 0.0)
    if T is not None and timing.dt is not None:
        n = max(1, math.ceil(T / timing.dt - 1e-9))
        return n, T / n
    raise ParameterError("steps", "or dt is needed for snapshots: frames are taken every K steps of one dt")


def frame_count(timing: TimeSpec, every: int) -> int:
    """The number of frames of a run (frame 0 and one every ``every`` steps), refused (ParameterError)
    beyond MAX_FRAMES or for an ``every`` that is not an integer ≥ 1."""
    if isinstance(every, bool) or int(every) != every or every < 1:
        raise ParameterError("every", f"must be an integer ≥ 1, got {every}")
    n, _ = fixed_steps(timing)
    n_frames = 1 + math.ceil(n / int(every))
    if n_frames > MAX_FRAMES:
        raise ParameterError("every", f"gives {n_frames} frames (at most {MAX_FRAMES}): take frames less often")
    return n_frames


def frame_paths(directory: str, timing: TimeSpec, every: int, extension: str, digits: int = 4) -> list[str]:
    """``directory/frame_0000<extension>`` … for every frame of the run (:func:`frame_count`)."""
    return [os.path.join(directory, f"frame_{i:0{digits}d}{extension}") for i in range(frame_count(timing, every))]


def declare_frames(plan, label: str, paths: Sequence[str]) -> None:
    """Declare ``paths`` as outputs of ``plan`` (a meshlevel.io.OutputPlan whose other paths are
    declared and checked), refusing (UsageError) a frame that is one of its inputs or outputs.

    The same rule as OutputPlan.check — one resolved path (symlinks, ``..``) or, for files that
    exist, one inode (hard links) — looked up in a table, so thousands of frames cost linear time
    (the plan's pairwise check would cost their square). Frames are distinct names in one folder:
    two frames sharing an inode are two directory entries, each replaced by its own file.
    """
    def identities(path: str) -> list[tuple]:
        ids: list[tuple] = [("path", os.path.realpath(path))]
        try:
            st = os.stat(path)
            ids.append(("inode", st.st_dev, st.st_ino))
        except OSError:
            pass
        return ids

    taken: dict[tuple, tuple[str, str, bool]] = {}
    for kind, pairs in ((True, plan.reads), (False, plan.writes)):
        for lbl, p in pairs:
            for key in identities(p):
                taken.setdefault(key, (lbl, p, kind))
    for path in paths:
        check_output_path(path)
        for key in identities(path):
            if key in taken:
                lbl, p, is_input = taken[key]
                tail = "inputs are never modified" if is_input else "each output needs its own path"
                raise UsageError(f"{label} {path} is the {lbl} {p}: {tail}")
        plan.write(label, path)


def smooth_snapshots(surface: Surface, fields: Sequence[str], flow: Flow, timing: TimeSpec, every: int,
                     on_frame: Callable[[int, float, Surface], None], *, angles: Sequence[str] = (),
                     units: str = "radians", **options) -> tuple[Surface, dict]:
    """Smooth like :func:`meshlevel.smooth.smooth_surface`, calling ``on_frame`` every ``every`` steps.

    Parameters
    ----------
    surface : Surface
    fields : names of the fields to smooth (all if empty)
    flow : Flow
    timing : TimeSpec fixing the steps (steps and dt, or a time with steps or dt)
    every : int ≥ 1, steps between frames
    on_frame : called as on_frame(index, time, surface) for frames 0, 1, ...; the
        surface carries the fields at that time (angles as angles)
    angles : names (among ``fields``) of angle fields, smoothed as unit vectors
    units : {"radians", "degrees"}, of the angle fields
    options : smooth_surface's keyword options (operator, mass, ...)

    Returns
    -------
    out : Surface at the final time
    report : smooth_surface's report of the whole run (:func:`merged_report`: each field's
        integrator with the steps and time of all chunks, the warnings of all chunks said
        once), with "frames", "steps", "dt" and "every"

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(2)
    >>> times = []
    >>> _ = smooth_snapshots(Surface(V, F, {"z": V[:, 2].copy()}), ["z"], Flow("heat"),
    ...                      TimeSpec(dt=0.01, steps=5, integrator="explicit"), 2,
    ...                      lambda i, t, s: times.append(round(t, 6)))
    >>> times
    [0.0, 0.02, 0.04, 0.05]
    """
    n_frames = frame_count(timing, every)
    every = int(every)
    n, dt = fixed_steps(timing)
    names = list(fields) or list(surface.fields)
    angles = list(angles)
    for a in angles:
        if a not in names:
            raise UsageError(f"angle field '{a}' is not among the fields smoothed ({', '.join(names)})")
    work = surface.copy()
    positive = {}
    for a in angles:
        positive[a] = bool(surface.fields[a].min() >= 0)
        work.fields[a] = to_unit_vectors(surface.fields[a], units)
        work.kinds[a] = "vector"

    def shown(s: Surface) -> Surface:
        out = s.copy()
        for a in angles:
            out.fields[a] = from_unit_vectors(s.fields[a], units, positive[a])
            out.kinds.pop(a, None)
            if a in surface.kinds:
                out.kinds[a] = surface.kinds[a]
        return out

    start = work
    on_frame(0, 0.0, shown(work))
    reports, done = [], 0
    while done < n:
        k = min(every, n - done)
        chunk = replace(timing, time=None, fwhm=None, steps=k, dt=dt)
        work, rep = smooth_surface(work, names, flow, chunk, **options)
        reports.append(rep)
        done += k
        on_frame(len(reports), done * dt, shown(work))
    if not reports:  # no steps: one frame, and the report of a run of zero steps
        work, rep = smooth_surface(work, names, flow, replace(timing, time=None, fwhm=None, steps=0, dt=None),
                                   **options)
        reports.append(rep)
    # the fields as smoothed (angles as unit vectors), so that the report is smooth_angles' for one run
    report = merged_report(reports, start, work, timing)
    if angles:
        r = {a: np.hypot(work.fields[a][:, 0], work.fields[a][:, 1]) for a in angles}
        report["angles"] = {a: {"units": units, "resultant_min": float(r[a].min()),
                                "resultant_mean": float(r[a].mean())} for a in angles}
    report.update(frames=n_frames, steps=n, dt=dt, every=every)
    return shown(work), report


def merged_report(reports: Sequence[dict], before: Surface, after: Surface, timing: TimeSpec) -> dict:
    """One report of :func:`meshlevel.smooth.smooth_surface`'s shape for a run made of chunks.

    ``reports`` are the chunks' reports in order; ``before`` and ``after`` carry the smoothed
    fields at the start and the end and ``timing`` is what the caller asked for. Each
    field's integrator entry is the last chunk's with the steps, time, seconds and CG
    iterations of all chunks; warnings are each chunk's, each said once.
    """
    last = reports[-1]
    report = dict(last)
    report.update(timing=timing.describe(), time_requested=timing.requested_time, fwhm_requested=timing.fwhm,
                  mesh=reports[0]["mesh"],
                  warnings=list(dict.fromkeys(w for r in reports for w in r["warnings"])),
                  timings={k: sum(r["timings"][k] for r in reports) for k in last["timings"]})
    fields = {}
    for name, entry in last["fields"].items():
        fields[name] = dict(entry, before=field_stats(before.fields[name]), after=field_stats(after.fields[name]),
                            integrator=merged_integrator([r["fields"][name]["integrator"] for r in reports]),
                            seconds=sum(r["fields"][name]["seconds"] for r in reports))
    report["fields"] = fields
    return report


def merged_integrator(infos: Sequence[dict]) -> dict:
    """The integrator entries of one field's chunks as one: the last one's, with the chunks' sums."""
    last = infos[-1]
    if "integrator" not in last:  # colour by brightness and chromaticity: one entry per part
        return {k: merged_integrator([i[k] for i in infos]) for k in last}
    out = dict(last)
    for key in ("steps", "time", "seconds", "cg_iterations"):
        if key in last:
            out[key] = sum(i[key] for i in infos)
    return out


def frame_writer(directory: str, extension: str = ".ply", digits: int = 4,
                 field: str | None = None) -> Callable[[int, float, Surface], None]:
    """An ``on_frame`` writing ``directory/frame_0000<extension>``, ... atomically.

    Mesh extensions write the surface with its fields; data extensions
    (.npy, .mgh, ...) write the one ``field``.
    """
    if not os.path.isdir(directory):
        raise UsageError(f"snapshot folder '{directory}' does not exist")
    probe = "frame" + extension
    data = is_data_path(probe)
    if data and field is None:
        raise UsageError(f"frames as {extension} files hold one field: name it")

    def write(index: int, time: float, s: Surface) -> None:
        path = os.path.join(directory, f"frame_{index:0{digits}d}{extension}")
        if data:
            write_field(s.fields[field], path)
        else:
            write_surface(s, path)

    return write
