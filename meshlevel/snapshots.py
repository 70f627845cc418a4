"""The evolution of a smoothing as frames: every K steps, the fields as they are then.

smooth_snapshots(surface, fields, flow, timing, every, on_frame, ...) -> (Surface, report)
frame_writer(directory, extension, digits) -> on_frame callback writing numbered files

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

from .angles import from_unit_vectors, to_unit_vectors
from .errors import ParameterError, UsageError
from .flows import Flow
from .options import TimeSpec
from .smooth import smooth_surface
from .surface import Surface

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
    report : {"frames", "steps", "dt", "every", "chunks": [the smoother's reports]}

    Examples
    --------
    >>> from meshlevel.shapes import icosphere
    >>> V, F = icosphere(2)
    >>> times = []
    >>> _ = smooth_snapshots(Surface(V, F, {"z": V[:, 2].copy()}), ["z"], Flow("heat"),
    ...                      TimeSpec(dt=0.01, steps=5, integrator="explicit"), 2,
    ...                      lambda i, t, s: times.append(round(t, 6)))
    >>> times
    [0.0, 0.02, 0.04, 0.05]
    """
    if isinstance(every, bool) or int(every) != every or every < 1:
        raise ParameterError("every", f"must be an integer ≥ 1, got {every}")
    every = int(every)
    n, dt = fixed_steps(timing)
    n_frames = 1 + math.ceil(n / every)
    if n_frames > MAX_FRAMES:
        raise ParameterError("every", f"gives {n_frames} frames (at most {MAX_FRAMES}): take frames less often")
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

    on_frame(0, 0.0, shown(work))
    reports, done = [], 0
    while done < n:
        k = min(every, n - done)
        chunk = replace(timing, time=None, fwhm=None, steps=k, dt=dt)
        work, rep = smooth_surface(work, names, flow, chunk, **options)
        reports.append(rep)
        done += k
        on_frame(len(reports), done * dt, shown(work))
    return shown(work), {"frames": len(reports) + 1, "steps": n, "dt": dt, "every": every, "chunks": reports}


def frame_writer(directory: str, extension: str = ".ply", digits: int = 4,
                 field: str | None = None) -> Callable[[int, float, Surface], None]:
    """An ``on_frame`` writing ``directory/frame_0000<extension>``, ... atomically.

    Mesh extensions write the surface with its fields; data extensions
    (.npy, .mgh, ...) write the one ``field``.
    """
    from .io import is_data_path, write_field, write_surface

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
