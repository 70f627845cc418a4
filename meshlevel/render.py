"""Pictures of per-vertex fields on triangle meshes, drawn headless.

render_image(panels, ...) -> (H by W by 4 uint8 RGBA, info)
render_png(path, panels, ...) -> info       (the picture written atomically)
write_gif(path, frames, ...)                (frames of an evolution as an animated GIF)

A picture is one or more panels side by side (the same view, one colour
range, one colour bar), each a mesh with one field. The mesh is projected
orthographically along the view direction; front-facing triangles (all
triangles of a mesh with a boundary) are filled far to near (the painter's
algorithm) with their corners' colours interpolated (Gouraud), times the
face's head-light Lambert shading AMBIENT + (1 − AMBIENT)|n·d|. Scalars go through a colour map and a
range; angles through a cyclic map (twilight) over a full turn; RGB fields
(three channels in [0, 1]) are shown as they are, without a colour bar; a
panel without a field (kind "geometry", :func:`panel_of_geometry`) is the
bare surface in one light grey, shaded, without a colour bar.

The renderer is matplotlib's Agg (software, no display, no GPU): the same
input gives the same pixels. It is an optional dependency (the ``render``
extra); without it the functions raise :class:`UsageError` saying what to
install.

See also: meshlevel.angles (angle fields), meshlevel.retinotopy.

Known bugs
    * Depth is resolved per triangle by its centroid, not per pixel: where
      two front-facing sheets overlap (deep sulci seen edge-on, knots), a
      far triangle can show through a near one along their silhouettes.
    * Inside the silhouette, pixels are blends of the colour map's colours
      (the tests invert them); Agg's Gouraud fill blends the silhouette's
      own pixels with the background.
    * Angles: a triangle whose corners straddle the wrap blends colours
      across the cut; the cyclic map has the same colour at both ends, so
      the blend is off only on triangles spanning a large part of a turn.
"""

from __future__ import annotations

import io as _io
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .errors import DataError, ParameterError, UsageError
from .geometry.edges import edges_unique
from .geometry.grid import default_max_memory, format_bytes
from .geometry.surface import Surface
from .io import atomic_output
from .vocabulary import RENDER_VIEWS

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

INSTALL_HINT = "rendering needs matplotlib: pip install 'meshlevel[render]'"
#: Largest picture side in pixels (an RGBA canvas of 8192² is 256 MiB).
MAX_SIDE = 8192
#: Frame rates a GIF can hold: its frame delay is a 16-bit count of hundredths of a second (1 … 65535).
GIF_FPS = (100 / 65535, 100.0)
#: Bytes per pixel an animation holds per frame while it is encoded (RGBA, and the frame's palette image).
GIF_BYTES_PER_PIXEL = 5
AMBIENT = 0.35  # shading = AMBIENT + (1 − AMBIENT)·|n·d|: dark sides stay readable
ANGLE_CMAP = "twilight"
SCALAR_CMAP = "viridis"
FIELD_KINDS = ("scalar", "angle", "rgb", "geometry")
#: The colour of bare geometry (before shading): a light grey.
GEOMETRY_GREY = 0.82


def check_renderer() -> None:
    """Raise UsageError (what to install) unless matplotlib can be imported."""
    _matplotlib()


def _matplotlib():
    """matplotlib, or a UsageError naming the extra to install.

    Figures are built on their own Agg canvas (matplotlib.figure.Figure),
    never through pyplot, so rendering changes no global backend or state.
    """
    try:
        import matplotlib
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: F401
    except ImportError:
        raise UsageError(INSTALL_HINT) from None
    return matplotlib


@dataclass
class Panel:
    """One mesh and the field drawn on it.

    Attributes
    ----------
    vertices : #V by 3 float
    faces : #F by 3 int
    values : (#V,) float, or #V by 3 RGB in [0, 1]; None for kind "geometry"
    kind : {"scalar", "angle", "rgb", "geometry"}
    title : str, shown above the panel ("" for none)
    units : {"radians", "degrees"}, for angles
    """

    vertices: np.ndarray
    faces: np.ndarray
    values: np.ndarray | None
    kind: str = "scalar"
    title: str = ""
    units: str = "radians"

    def __post_init__(self) -> None:
        self.vertices = np.asarray(self.vertices, dtype=np.float64)
        self.faces = np.asarray(self.faces, dtype=np.int64)
        if self.kind not in FIELD_KINDS:
            raise ParameterError("kind", f"must be one of {', '.join(FIELD_KINDS)}, got {self.kind!r}")
        if self.kind == "geometry":
            if self.values is not None:
                raise DataError("a geometry panel carries no values")
            self.values = np.full(len(self.vertices), np.nan)
        elif self.values is None:
            raise DataError(f"a {self.kind} panel needs values (bare geometry: kind 'geometry')")
        self.values = np.asarray(self.values, dtype=np.float64)
        if self.values.ndim == 2 and self.values.shape[1] == 1:
            self.values = self.values[:, 0]
        n = self.vertices.shape[0]
        if self.values.shape[0] != n:
            raise DataError(f"the field has {self.values.shape[0]} values but the mesh has {n} vertices")
        if self.kind == "rgb" and (self.values.ndim != 2 or self.values.shape[1] != 3):
            raise DataError(f"an RGB field has three channels, got shape {self.values.shape}")
        if self.kind != "rgb" and self.values.ndim != 1:
            raise DataError(f"a {self.kind} field has one value per vertex, got shape {self.values.shape} "
                            "(vectors: render one component or the norm)")
        if len(self.faces) == 0:
            raise DataError("the mesh has no triangles to draw")


def panel_from_surface(surface: Surface, field: str, *, kind: str | None = None, title: str | None = None,
                       units: str = "radians") -> Panel:
    """A panel of one field of a :class:`meshlevel.geometry.surface.Surface` (kind from the surface unless given)."""
    if field not in surface.fields:
        raise UsageError(f"no field '{field}' in {surface.source or 'the surface'} "
                         f"(fields: {', '.join(surface.fields) or 'none'})")
    values = surface.fields[field]
    if kind is None:
        kind = surface.kind(field)
        if kind == "vector":
            raise DataError(f"field '{field}' is a vector field: render its norm or one component")
    return Panel(surface.vertices, surface.faces, values, kind, field if title is None else title, units)


def panel_of_geometry(surface: Surface, title: str = "") -> Panel:
    """A panel of the bare surface: no field, one grey, shaded (no colour bar)."""
    return Panel(surface.vertices, surface.faces, None, "geometry", title)


def view_direction(view: str | tuple[float, float], vertices: np.ndarray | None = None) -> np.ndarray:
    """Unit vector from the object towards the viewer.

    ``view`` is one of vocabulary.RENDER_VIEWS in RAS coordinates (x right,
    y anterior, z superior; lateral/medial by the side of x = 0 the mesh's
    centroid is on: a left hemisphere is seen from −x laterally), or
    (azimuth, elevation) in degrees: d = (cos el cos az, cos el sin az, sin el).
    """
    if isinstance(view, str):
        if view not in RENDER_VIEWS:
            raise ParameterError("view", f"must be one of {', '.join(RENDER_VIEWS)} or 'az,el', got {view!r}")
        side = 1.0 if vertices is not None and float(np.mean(vertices[:, 0])) > 0 else -1.0
        d = {
            "lateral": (side, 0, 0), "medial": (-side, 0, 0), "dorsal": (0, 0, 1), "ventral": (0, 0, -1),
            "anterior": (0, 1, 0), "posterior": (0, -1, 0),
        }[view]
        return np.asarray(d, dtype=np.float64)
    az, el = (math.radians(float(a)) for a in view)
    if not (math.isfinite(az) and math.isfinite(el)):
        raise ParameterError("view", f"azimuth and elevation must be finite, got {view}")
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


def camera_frame(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Screen right and up (unit vectors) for a viewer at direction d: right × up = d, up near +z."""
    up = np.array([0.0, 0.0, 1.0])
    if abs(d[2]) > 0.999:  # looking along z: anterior (+y) up from above, and from below
        up = np.array([0.0, 1.0, 0.0])
    up = up - d * (up @ d)
    up /= np.linalg.norm(up)
    return np.cross(up, d), up


def value_range(panels: Sequence[Panel], vrange: tuple[float, float] | None = None) -> tuple[float, float] | None:
    """The one colour range of all panels: ``vrange`` if given, a full turn for angles, else min..max.

    Angles: (−π, π) or (0, 2π) (degrees: ±180 or 0..360) by whether any value is negative.
    RGB and geometry panels take no range (None when every panel is one of them).
    """
    if all(p.kind == "geometry" for p in panels):
        return None                     # bare geometry: nothing to map
    if vrange is not None:
        lo, hi = (float(v) for v in vrange)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ParameterError("vrange", f"must be two finite numbers LO < HI, got {vrange}")
        return lo, hi
    kinds = {p.kind for p in panels} - {"geometry"}
    if kinds <= {"rgb"}:
        return None
    if "angle" in kinds:
        if len(kinds - {"rgb"}) > 1:
            raise UsageError("panels mix angles and other scalars: they cannot share one colour range")
        turn = 360.0 if panels[0].units == "degrees" else 2 * math.pi
        negative = any(float(np.nanmin(p.values)) < 0 for p in panels if p.kind == "angle")
        return (-turn / 2, turn / 2) if negative else (0.0, turn)
    vals = [p.values[np.isfinite(p.values)] for p in panels if p.kind == "scalar"]
    vals = [v for v in vals if v.size]
    if not vals:
        raise DataError("the field has no finite values to draw")
    lo, hi = min(float(v.min()) for v in vals), max(float(v.max()) for v in vals)
    if hi <= lo:  # a constant field: a range around it, so that it takes the map's middle colour
        pad = abs(lo) * 0.5 or 0.5
        lo, hi = lo - pad, hi + pad
    return lo, hi


def vertex_colors(panel: Panel, cmap: Callable[[np.ndarray], np.ndarray],
                  vrange: tuple[float, float] | None) -> np.ndarray:
    """#V by 4 RGBA in [0, 1]: RGB as given, else the value through the map (angles wrapped into the range's turn)."""
    u = panel.values
    if panel.kind == "geometry":
        rgba = np.ones((len(u), 4))
        rgba[:, :3] = GEOMETRY_GREY
        return rgba
    if panel.kind == "rgb":
        rgba = np.ones((len(u), 4))
        rgba[:, :3] = np.clip(np.nan_to_num(u, nan=0.6), 0.0, 1.0)
        return rgba
    lo, hi = vrange
    if panel.kind == "angle":
        u = lo + np.mod(u - lo, hi - lo)  # 2π-periodic: any representative goes to the same colour
    t = (u - lo) / (hi - lo)
    rgba = cmap(np.clip(np.nan_to_num(t, nan=0.0), 0.0, 1.0))
    rgba[~np.isfinite(u)] = (0.6, 0.6, 0.6, 1.0)  # NaN: grey
    return rgba


def _visible_faces(panel: Panel, d: np.ndarray, right: np.ndarray, up: np.ndarray, shading: bool):
    """Screen triangles (#F' by 3 by 2), their shading (#F',) and the face indices, far to near.

    Orthographic: with d = right × up, n·d of a face is the signed area of its
    projection ((a×b)·(r×u) = (a·r)(b·u) − (a·u)(b·r)), so the facing test
    needs only the screen coordinates; |n| is computed for the kept faces.
    """
    V, F = panel.vertices, panel.faces
    S = V @ np.stack([right, up, d], axis=1)  # screen x, screen y, depth per vertex
    Q = S[F]  # #F by 3 corners by (x, y, depth)
    ax, ay = Q[:, 1, 0] - Q[:, 0, 0], Q[:, 1, 1] - Q[:, 0, 1]
    bx, by = Q[:, 2, 0] - Q[:, 0, 0], Q[:, 2, 1] - Q[:, 0, 1]
    facing = ax * by - ay * bx  # = n·d, n = (x1 − x0) × (x2 − x0)
    _, face_edges = edges_unique(F, len(V))
    closed = not np.any(np.bincount(face_edges.ravel()) == 1)
    idx = np.flatnonzero(facing > 0) if closed else np.arange(len(F))  # a mesh with a boundary shows its back
    idx = idx[np.argsort(Q[idx, :, 2].sum(axis=1), kind="stable")]
    tri = Q[idx, :, :2]
    if shading:
        x0 = V[F[idx, 0]]
        e1, e2 = V[F[idx, 1]] - x0, V[F[idx, 2]] - x0
        n2 = ((e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]) ** 2 + (e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]) ** 2
              + (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) ** 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            lam = np.abs(facing[idx]) / np.sqrt(n2)
        shade = AMBIENT + (1.0 - AMBIENT) * np.clip(np.nan_to_num(lam), 0.0, 1.0)
    else:
        shade = np.ones(len(idx))
    return tri, shade, idx


def _triangles_artist():
    """An Artist that fills screen triangles with per-corner colours in one renderer call.

    ``RendererBase.draw_gouraud_triangles`` takes all triangles as one array;
    a PolyCollection builds one Path object per triangle and spends most of
    its time there.
    """
    from matplotlib.artist import Artist

    class Triangles(Artist):
        def __init__(self, tri: np.ndarray, colors: np.ndarray) -> None:
            super().__init__()
            self.tri, self.colors = tri, colors

        def draw(self, renderer) -> None:
            gc = renderer.new_gc()
            gc.set_antialiased(False)
            renderer.draw_gouraud_triangles(gc, self.tri, self.colors, self.axes.transData.frozen())
            gc.restore()

    return Triangles


def _triangles(tri: np.ndarray, colors: np.ndarray):
    """The artist of #F' by 3 by 2 screen triangles and their #F' by 3 by 4 corner colours."""
    return _triangles_artist()(tri, colors)


def _parse_size(size: tuple[int, int]) -> tuple[int, int]:
    w, h = (int(s) for s in size)
    if not (16 <= w <= MAX_SIDE and 16 <= h <= MAX_SIDE):
        raise ParameterError("size", f"must be between 16 and {MAX_SIDE} pixels a side, got {w}x{h}")
    return w, h


def render_figure(panels: Sequence[Panel], *, view: str | tuple[float, float] = "lateral", cmap: str | None = None,
                  vrange: tuple[float, float] | None = None, size: tuple[int, int] = (800, 600),
                  shading: bool = True, colorbar: bool = True, label: str = "",
                  columns: int | None = None) -> tuple[Figure, dict]:
    """A matplotlib Figure of the panels side by side; see :func:`render_image`. Returns (figure, info)."""
    if not panels:
        raise UsageError("nothing to render: give at least one field")
    w, h = _parse_size(size)
    mpl = _matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    rng = value_range(panels, vrange)
    angles = any(p.kind == "angle" for p in panels)
    name = cmap or (ANGLE_CMAP if angles else SCALAR_CMAP)
    try:
        cm = mpl.colormaps[name]
    except KeyError:
        raise ParameterError("cmap", f"is not a matplotlib colour map: {name!r}") from None
    d = view_direction(view, panels[0].vertices)
    right, up = camera_frame(d)

    dpi = 100
    fig = Figure(figsize=(w / dpi, h / dpi), dpi=dpi, facecolor="white")
    FigureCanvasAgg(fig)
    n = len(panels)
    cols = n if columns is None else int(columns)
    if cols < 1:
        raise ParameterError("columns", f"must be ≥ 1, got {columns}")
    cols = min(cols, n)
    rows = -(-n // cols)
    bar = colorbar and rng is not None
    titled = any(p.title for p in panels)
    bottom = 0.14 if bar else 0.01
    top = 0.99
    cell = (top - bottom) / rows
    for i, p in enumerate(panels):
        r, c = divmod(i, cols)
        ax = fig.add_axes((c / cols, bottom + (rows - 1 - r) * cell, 1.0 / cols, cell * (0.92 if titled else 1.0)))
        ax.set_axis_off()
        tri, shade, idx = _visible_faces(p, d, right, up, shading)
        col = vertex_colors(p, cm, rng)[p.faces[idx]]  # #F' by 3 corners by RGBA
        col[:, :, :3] *= shade[:, None, None]
        ax.add_artist(_triangles(tri, col))
        P = np.stack([p.vertices @ right, p.vertices @ up], axis=1)
        lo, hi = P.min(axis=0), P.max(axis=0)
        pad = 0.03 * float((hi - lo).max() or 1.0)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal", adjustable="box")
        if p.title:
            ax.set_title(p.title, fontsize=10)
    if bar:
        from matplotlib.cm import ScalarMappable

        cax = fig.add_axes((0.2, 0.05, 0.6, 0.035))
        cb = fig.colorbar(ScalarMappable(Normalize(*rng), cm), cax=cax, orientation="horizontal")
        cb.ax.tick_params(labelsize=8)
        if label:
            cb.set_label(label, fontsize=9)
    info = {"range": None if rng is None else list(rng), "cmap": None if rng is None else name,
            "view": view if isinstance(view, str) else list(view), "view_direction": d.tolist(),
            "size": [w, h], "panels": [p.title for p in panels]}
    return fig, info


def render_image(panels: Sequence[Panel], **options) -> tuple[np.ndarray, dict]:
    """Draw panels side by side and return the pixels.

    Parameters
    ----------
    panels : sequence of Panel
        Drawn left to right with one view and one colour range.
    view : str or (azimuth, elevation), default "lateral"
        See :func:`view_direction`.
    cmap : str, optional
        A matplotlib colour map (default viridis; twilight for angles).
    vrange : (lo, hi), optional
        The colour range (default: all panels' min..max; a full turn for angles).
    size : (width, height) pixels, default (800, 600)
    columns : int, optional
        Panels per row (default: all in one row); rows fill top to bottom.
    shading : bool, default True
        Head-light Lambert shading; False fills the map's colours unchanged.
    colorbar : bool, default True
    label : str, the colour bar's label

    Returns
    -------
    image : H by W by 4 uint8 RGBA
    info : dict with range, cmap, view, view_direction, size, panels

    Examples
    --------
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(3)
    >>> img, info = render_image([Panel(V, F, V[:, 0])], size=(160, 120))
    >>> img.shape, info["range"]
    ((120, 160, 4), [-1.0, 1.0])

    References
    ----------
    .. [1] J. D. Foley, A. van Dam, S. K. Feiner, J. F. Hughes, *Computer Graphics:
       Principles and Practice*, 2nd ed., §15.5 (the depth-sort algorithm).
    """
    fig, info = render_figure(panels, **options)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy(), info


def render_png(path: str, panels: Sequence[Panel], **options) -> dict:
    """Draw panels (see :func:`render_image`) into a PNG file, written atomically; returns the info."""
    fig, info = render_figure(panels, **options)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, format="png", dpi=100, metadata={"Software": None})
    return info


def check_fps(fps: float) -> None:
    """Refuse (ParameterError) a frame rate outside GIF_FPS."""
    lo, hi = GIF_FPS
    if not (math.isfinite(fps) and lo <= fps <= hi):
        raise ParameterError("fps", f"must be between {lo:.4g} and {hi:g} (a GIF's frame delay is a count of "
                                    f"hundredths of a second, 1 to 65535), got {fps:g}")


def check_gif(n_frames: int, size: tuple[int, int], fps: float, max_memory: int | None = None) -> None:
    """Refuse, before any frame is drawn, an animation a GIF cannot hold or memory cannot: ``fps``
    outside GIF_FPS (ParameterError), or ``n_frames`` frames of ``size`` (W, H) pixels needing more
    than ``max_memory`` bytes (default: geometry.grid.default_max_memory) while encoded (DataError)."""
    check_fps(fps)
    w, h = _parse_size(size)
    need = float(n_frames) * w * h * GIF_BYTES_PER_PIXEL
    limit = default_max_memory() if max_memory is None else int(max_memory)
    if need > limit:
        raise DataError(f"{n_frames} frames of {w}x{h} pixels would need {format_bytes(need)} while the GIF is "
                        f"encoded (limit {format_bytes(limit)}): draw fewer frames or a smaller size")


def write_gif(path: str, frames: Sequence[np.ndarray], *, fps: float = 4.0, loop: bool = True) -> None:
    """Write H by W by 4 (or 3) uint8 frames of one size as an animated GIF, atomically.

    Uses Pillow (a dependency of matplotlib) with one adaptive palette per frame; ``fps`` within
    GIF_FPS.
    """
    if not frames:
        raise UsageError("an animation needs at least one frame")
    check_fps(fps)
    shapes = {f.shape[:2] for f in frames}
    if len(shapes) > 1:
        raise DataError(f"the frames differ in size: {sorted(shapes)}")
    _matplotlib()  # Pillow comes with it
    from PIL import Image

    images = [Image.fromarray(np.ascontiguousarray(f[..., :3])).convert("P", palette=Image.ADAPTIVE)
              for f in frames]
    buf = _io.BytesIO()
    images[0].save(buf, format="GIF", save_all=True, append_images=images[1:],
                   duration=round(1000 / fps), loop=0 if loop else 1)
    with atomic_output(path) as tmp, open(tmp, "wb") as fh:
        fh.write(buf.getvalue())
