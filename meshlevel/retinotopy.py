"""Retinotopy on a cortical mesh: intrinsic gradients, the visual field sign, a synthetic case.

vertex_gradient(V, F, u, angle=False) -> #V by 3     tangent gradient per vertex
visual_field_sign(V, F, grad_rho, grad_theta) -> (#V,) in [−1, 1]
visual_field_sign_maps(surface, polar_angle, eccentricity, ...) -> ((#V,), report)
synthetic_retinotopy(sphere_vertices, ...) -> dict of (#V,) maps     (the known case)
add_phase_noise(theta, sigma, dropout, seed) -> (#V,)
eccentricity_as_phase(rho, cycles) -> (#V,)     a ring stimulus's wrapped phase

The gradient of piecewise-linear data is constant on each face,
∇u_f = Σ_i u_i ∇λ_i (meshlevel.explicit.gradient); a vertex takes the
area-weighted mean of its faces' gradients, projected on the tangent plane
of its area-weighted normal. An angle field is differentiated as an angle:
on each face the corners are unwrapped around the first corner (each
difference brought into [−π, π)) before the face gradient is taken, so a
phase passing 2π → 0 has no spurious jump.

The visual field sign (Sereno et al. 1994; thesis §7.1.2) at a vertex is
the sine of the angle from ∇ρ (eccentricity) to ∇θ (polar angle) about the
outward normal n, (∇ρ × ∇θ)·n / (|∇ρ||∇θ|); its sign is sign det(∇ρ, ∇θ, n):
mirror-image and non-mirror-image representations of the visual field
alternate from one visual area to the next. Zero where a gradient vanishes.

Each map declares what it is. The polar angle is always an angle (radians
or degrees). The eccentricity is either a visual angle — a number, smoothed
and differentiated as one — or, in phase-encoded retinotopy (a ring
stimulus), the response's phase: an angle that wraps somewhere inside the
map, smoothed as a unit vector and differentiated from wrapped differences
like the polar angle (``eccentricity_units`` "phase" or "phase-degrees").
A phase read as a number has a 2π jump where it wraps, which smoothing
turns into a ramp the wrong way and the sign map into a band of wrong signs.

See also: meshlevel.angles, meshlevel.explicit.gradient, meshlevel.render.

Known bugs
    * A face whose corners' phases spread over more than half a turn is
      unwrapped the short way on each edge, which need not be consistent
      round the face (noise that large has no meaningful gradient anyway).
    * Degenerate (zero-area) faces contribute nothing to their vertices; a vertex with no other
      face gets a zero gradient. A mesh without triangles (a point cloud) or with no triangle of
      positive area has no gradient at all and is refused (DataError).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from .angles import smooth_angles, wrap
from .errors import DataError, ParameterError, UsageError
from .explicit.gradient import local_gradients
from .flows import Flow
from .geometry.normals import vertex_normals
from .geometry.surface import Surface
from .options import TimeSpec
from .smooth import smooth_surface
from .vocabulary import ANGLE_UNITS, ECCENTRICITY_UNITS, VFS_SMOOTHING


def _check_mesh_field(vertices: np.ndarray, faces: np.ndarray, values: np.ndarray, name: str) -> np.ndarray:
    u = np.asarray(values, dtype=np.float64)
    if u.ndim != 1 or u.shape[0] != len(vertices):
        raise DataError(f"{name} must have one value per vertex ({len(vertices)}), got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise DataError(f"{name} has NaN or inf values at {int(np.count_nonzero(~np.isfinite(u)))} vertices")
    return u


def check_gradient_mesh(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The faces' areas (#F,) after refusing (DataError) a mesh on which no gradient is defined: no
    triangles (a point cloud), or none of positive area."""
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0:
        raise DataError(f"the mesh has {len(V)} vertices and no triangles (a point cloud): a gradient along the "
                        "surface needs its triangles")
    with np.errstate(invalid="ignore", over="ignore"):
        areas = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    if not np.any(np.isfinite(areas) & (areas > 0)):
        raise DataError(f"all {len(F)} triangles of the mesh are degenerate (zero area): the gradient is undefined")
    return areas


def _vertex_face_weights(faces: np.ndarray, areas: np.ndarray, n: int) -> sp.csr_matrix:
    """#V by #F, row v: the areas of v's faces over their sum (area-weighted one-ring mean)."""
    rows = faces.ravel()
    cols = np.repeat(np.arange(len(faces)), 3)
    W = sp.csr_matrix((np.repeat(areas, 3), (rows, cols)), shape=(n, len(faces)))
    total = np.asarray(W.sum(axis=1)).ravel()
    inv = np.divide(1.0, total, out=np.zeros_like(total), where=total > 0)
    return sp.diags(inv) @ W


def vertex_gradient(vertices: np.ndarray, faces: np.ndarray, values: np.ndarray, *, angle: bool = False,
                    units: str = "radians") -> np.ndarray:
    """Intrinsic gradient of a per-vertex field at the vertices.

    Parameters
    ----------
    vertices : #V by 3 float, world units
    faces : #F by 3 int, counter-clockwise
    values : (#V,) float
    angle : bool
        Differentiate as an angle (corners unwrapped per face; see the module header).
    units : {"radians", "degrees"}, of an angle field; the gradient is in those units per world unit

    Returns
    -------
    #V by 3 float : the area-weighted mean of the incident faces' gradients,
        projected on the vertex's tangent plane (orthogonal to :func:`vertex_normals`)

    Examples
    --------
    >>> from meshlevel.geometry.shapes import grid
    >>> V, F = grid(5, 5, spacing=0.25)
    >>> g = vertex_gradient(V, F, 2 * V[:, 0] - V[:, 1])
    >>> np.allclose(g, [2, -1, 0])
    True

    References
    ----------
    .. [1] M. Botsch, L. Kobbelt, M. Pauly, P. Alliez, B. Lévy, *Polygon Mesh
       Processing*, AK Peters, 2010, §3.3 (gradients of piecewise-linear functions).
    """
    V = np.asarray(vertices, dtype=np.float64)
    F = np.asarray(faces, dtype=np.int64)
    if units not in ANGLE_UNITS:
        raise ParameterError("units", f"must be one of {', '.join(ANGLE_UNITS)}, got {units!r}")
    u = _check_mesh_field(V, F, values, "values")
    check_gradient_mesh(V, F)
    with np.errstate(invalid="ignore", divide="ignore"):  # degenerate faces: masked out below
        G, areas = local_gradients(V, F)  # G[f, :, i] = ∇λ_i
    uf = u[F]
    if angle:
        uf = uf[:, :1] + wrap(uf - uf[:, :1], units)
    good = np.isfinite(G).all(axis=(1, 2)) & (areas > 0)
    gf = np.einsum("fdi,fi->fd", np.where(good[:, None, None], G, 0.0), uf)
    g = _vertex_face_weights(F, np.where(good, areas, 0.0), len(V)) @ gf
    n = vertex_normals(V, F)
    return g - n * np.einsum("ij,ij->i", g, n)[:, None]


def visual_field_sign(vertices: np.ndarray, faces: np.ndarray, grad_eccentricity: np.ndarray,
                      grad_polar: np.ndarray) -> np.ndarray:
    """(∇ρ × ∇θ)·n / (|∇ρ||∇θ|) per vertex, n the outward vertex normal; 0 where a gradient is 0.

    Parameters
    ----------
    vertices, faces : the mesh (#V by 3, #F by 3), outward-oriented
    grad_eccentricity, grad_polar : #V by 3 tangent gradients of ρ and θ

    Returns
    -------
    (#V,) float in [−1, 1]

    Examples
    --------
    >>> from meshlevel.geometry.shapes import grid
    >>> V, F = grid(4, 4, spacing=1.0)
    >>> ex, ey = np.tile([1.0, 0, 0], (16, 1)), np.tile([0, 1.0, 0], (16, 1))
    >>> float(visual_field_sign(V, F, ex, ey)[0]), float(visual_field_sign(V, F, ey, ex)[0])
    (1.0, -1.0)
    """
    n = vertex_normals(vertices, faces)
    gr = np.asarray(grad_eccentricity, dtype=np.float64)
    gt = np.asarray(grad_polar, dtype=np.float64)
    if gr.shape != n.shape or gt.shape != n.shape:
        raise DataError(f"the gradients must be #V by 3 ({n.shape}), got {gr.shape} and {gt.shape}")
    det = np.einsum("ij,ij->i", np.cross(gr, gt), n)
    norm = np.linalg.norm(gr, axis=1) * np.linalg.norm(gt, axis=1)
    return np.divide(det, norm, out=np.zeros_like(det), where=norm > 0)


def eccentricity_phase_units(eccentricity_units: str) -> str | None:
    """The angle units of a phase-encoded eccentricity ("radians" or "degrees"), None for a visual angle (a number).

    Examples
    --------
    >>> [eccentricity_phase_units(u) for u in ("phase", "phase-degrees", "degrees")]
    ['radians', 'degrees', None]
    """
    if eccentricity_units not in ECCENTRICITY_UNITS:
        raise ParameterError("eccentricity_units",
                             f"must be one of {', '.join(ECCENTRICITY_UNITS)}, got {eccentricity_units!r}")
    return {"phase": "radians", "phase-degrees": "degrees"}.get(eccentricity_units)


def visual_field_sign_maps(surface: Surface, polar_angle: str, eccentricity: str, *, flow: Flow | None = None,
                           timing: TimeSpec | None = None, smoothing: str = "phases", units: str = "radians",
                           eccentricity_units: str = "degrees", **options) -> tuple[np.ndarray, dict]:
    """The visual field sign of a surface's polar-angle and eccentricity maps, smoothed or raw.

    Parameters
    ----------
    surface : Surface carrying both maps as (#V,) fields
    polar_angle : name of the polar-angle field θ (an angle, in ``units``)
    eccentricity : name of the eccentricity field ρ (a visual angle, or a phase: ``eccentricity_units``)
    flow, timing : Flow and TimeSpec, both or neither (neither: the raw maps)
    smoothing : {"phases", "gradients"}
        "phases": θ smoothed as an angle (:func:`meshlevel.angles.smooth_angles`),
        ρ as an angle too when it is a phase and as a scalar otherwise, then
        differentiated; "gradients": ∇θ and ∇ρ of the raw maps smoothed as
        3-channel tangent vector fields (thesis §7.2.3) and projected back on
        the tangent planes.
    units : {"radians", "degrees"}, of the polar angle
    eccentricity_units : one of vocabulary.ECCENTRICITY_UNITS
        "degrees" or "radians": a visual angle, a number (its unit does not
        change the sign); "phase" or "phase-degrees": the phase of a ring
        stimulus in radians or degrees, an angle (smoothed as a unit vector,
        differentiated from wrapped differences)
    options : keyword options of the smoothing (operator, mass, progress, ...)

    Returns
    -------
    vfs : (#V,) float in [−1, 1]
    report : dict (method, "eccentricity": "phase" or "number", and the smoothing report when there is one)
    """
    if (flow is None) != (timing is None):
        raise UsageError("smoothing needs both a flow and a time (or neither, for the raw maps)")
    if smoothing not in VFS_SMOOTHING:
        raise ParameterError("smoothing", f"must be one of {', '.join(VFS_SMOOTHING)}, got {smoothing!r}")
    for name in (polar_angle, eccentricity):
        if name not in surface.fields:
            raise UsageError(f"no field '{name}' in the input (fields: {', '.join(surface.fields) or 'none'})")
    if units not in ANGLE_UNITS:
        raise ParameterError("units", f"must be one of {', '.join(ANGLE_UNITS)}, got {units!r}")
    ecc_units = eccentricity_phase_units(eccentricity_units)
    V, F = surface.vertices, surface.faces
    check_gradient_mesh(V, F)  # before any smoothing: the gradients at the end need triangles
    report: dict = {"smoothing": None if flow is None else smoothing,
                    "eccentricity": "number" if ecc_units is None else "phase"}
    if ecc_units is not None and ecc_units != units:  # both phases in the polar angle's units
        surface = surface.copy()
        e = surface.fields[eccentricity]
        surface.fields[eccentricity] = np.radians(e) if units == "radians" else np.degrees(e)
    if flow is not None and smoothing == "phases":
        phases = [polar_angle] + ([eccentricity] if ecc_units is not None and eccentricity != polar_angle else [])
        others = [] if ecc_units is not None else [eccentricity]
        s, rep = smooth_angles(surface, phases, flow, timing, units=units, others=others, **options)
        report["smooth"] = rep
    else:
        s = surface
    g_theta = vertex_gradient(V, F, s.fields[polar_angle], angle=True, units=units)
    g_rho = vertex_gradient(V, F, s.fields[eccentricity], angle=ecc_units is not None, units=units)
    if flow is not None and smoothing == "gradients":
        work = Surface(V, F, {"grad_theta": g_theta, "grad_rho": g_rho}, {"grad_theta": "vector", "grad_rho": "vector"})
        out, rep = smooth_surface(work, ["grad_theta", "grad_rho"], flow, timing, **options)
        n = vertex_normals(V, F)
        g_theta, g_rho = (out.fields[k] - n * np.einsum("ij,ij->i", out.fields[k], n)[:, None]
                          for k in ("grad_theta", "grad_rho"))
        report["smooth"] = rep
    return visual_field_sign(V, F, g_rho, g_theta), report


def synthetic_retinotopy(sphere_vertices: np.ndarray, *, center: Sequence[float] = (0.0, -1.0, 0.0),
                         half_width: float = 0.5, half_height: float = 0.75, n_areas: int = 3,
                         max_eccentricity: float = 10.0, seed: int = 0) -> dict:
    """Known retinotopic maps of ``n_areas`` adjacent visual areas, defined on a spherical parameterization.

    On the sphere (fsaverage's ``sphere``: one point per vertex of the
    white/pial/inflated meshes), around the direction ``center``, tangent
    coordinates (a, b) in radians (azimuthal equidistant projection; a
    along the frame's first axis, b along the second). Inside the rectangle
    |a| < half_width, |b| < half_height:

    * eccentricity ρ = max_eccentricity · (a + half_width) / (2 half_width), along a;
    * polar angle θ a triangle wave along b over a half turn [−π/2, π/2]:
      rising in even areas, falling in odd ones, so the visual field sign
      alternates from area to area, with borders at known b.

    Outside the rectangle both maps are uniform noise (no retinotopy).

    Parameters
    ----------
    sphere_vertices : #V by 3 float (any radius, centred at 0)
    center : the direction of the rectangle's centre
    half_width, half_height : radians on the sphere
    n_areas : int ≥ 2
    max_eccentricity : float > 0 (degrees of visual angle)
    seed : of the outside noise

    Returns
    -------
    dict with (#V,) arrays ``polar_angle`` (radians), ``eccentricity``,
    ``area`` (0..n_areas−1, −1 outside), ``border_distance`` (radians on the
    sphere to the nearest area border or rectangle edge, 0 outside) and
    ``parity`` (+1 rising, −1 falling θ, 0 outside: the sign of the VFS up
    to the parameterization's orientation, one constant for the mesh).

    References
    ----------
    .. [1] M. I. Sereno, C. T. McDonald, J. M. Allman, "Analysis of retinotopic
       maps in extrastriate cortex", Cerebral Cortex 4(6), 1994, 601-620.
    """
    if n_areas < 2:
        raise ParameterError("n_areas", f"must be ≥ 2, got {n_areas}")
    P = np.asarray(sphere_vertices, dtype=np.float64)
    P = P / np.linalg.norm(P, axis=1, keepdims=True)
    c = np.asarray(center, dtype=np.float64)
    c = c / np.linalg.norm(c)
    e1 = np.cross(c, [0.0, 0.0, 1.0])
    if np.linalg.norm(e1) < 1e-6:
        e1 = np.cross(c, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(c, e1)
    ang = np.arccos(np.clip(P @ c, -1.0, 1.0))
    t1, t2 = P @ e1, P @ e2
    r = np.hypot(t1, t2)
    scale = np.divide(ang, r, out=np.zeros_like(r), where=r > 0)
    a, b = t1 * scale, t2 * scale
    inside = (np.abs(a) < half_width) & (np.abs(b) < half_height) & (P @ c > 0)
    w = 2 * half_height / n_areas
    pos = (b + half_height) / w
    area = np.where(inside, np.minimum(np.floor(pos), n_areas - 1), -1).astype(np.int64)
    frac = pos - np.floor(pos)
    rising = (area % 2) == 0
    theta = -math.pi / 2 + math.pi * np.where(rising, frac, 1.0 - frac)
    rho = max_eccentricity * (a + half_width) / (2 * half_width)
    rng = np.random.default_rng(seed)
    out = ~inside
    theta[out] = rng.uniform(-math.pi, math.pi, int(out.sum()))
    rho[out] = rng.uniform(0.0, max_eccentricity, int(out.sum()))
    border = np.minimum.reduce([w * np.minimum(frac, 1.0 - frac), half_width - np.abs(a), half_height - np.abs(b)])
    border = np.where(inside, border, 0.0)
    return {"polar_angle": theta, "eccentricity": rho, "area": area, "border_distance": border,
            "parity": np.where(inside, np.where(rising, 1, -1), 0)}


def add_phase_noise(theta: np.ndarray, sigma: float, dropout: float = 0.0, seed: int = 0) -> np.ndarray:
    """θ plus wrapped Gaussian noise of std ``sigma`` (radians), a ``dropout`` fraction replaced by uniform phases.

    The result is in [−π, π).
    """
    if not (math.isfinite(sigma) and sigma >= 0):
        raise ParameterError("sigma", f"must be ≥ 0, got {sigma}")
    if not (0.0 <= dropout <= 1.0):
        raise ParameterError("dropout", f"must be in [0, 1], got {dropout}")
    rng = np.random.default_rng(seed)
    t = np.asarray(theta, dtype=np.float64) + rng.normal(0.0, sigma, np.shape(theta))
    drop = rng.random(np.shape(theta)) < dropout
    t[drop] = rng.uniform(-math.pi, math.pi, int(drop.sum()))
    return wrap(t)


def standard_methods(sigma: float = 3.0) -> list[tuple[str, Flow | None, TimeSpec | None, str]]:
    """The methods of the synthetic comparison: (label, flow, timing, smoothing) for visual_field_sign_maps.

    Every smoothing runs to the heat time of a Gaussian of std ``sigma``
    (world units; t = σ²/2), except the thesis's gradient smoothing
    (dt = 0.1, 10 steps: t = 1, §7.2.3). Beltrami and TV at that time
    smooth less than heat where the data has edges: that is their point.
    """
    t = TimeSpec(time=sigma**2 / 2)
    return [
        ("raw", None, None, "phases"),
        (f"heat σ = {sigma:g} mm", Flow("heat"), t, "phases"),
        ("Beltrami β = 0.1", Flow("beltrami", beta=0.1), t, "phases"),
        ("Beltrami β = 1", Flow("beltrami", beta=1.0), t, "phases"),
        ("Beltrami β = 3", Flow("beltrami", beta=3.0), t, "phases"),
        ("Beltrami β = 10", Flow("beltrami", beta=10.0), t, "phases"),
        ("TV ε = 0.05", Flow("tv", epsilon=0.05), t, "phases"),
        ("gradients, heat dt = 0.1, n = 10", Flow("heat"), TimeSpec(dt=0.1, steps=10), "gradients"),
        (f"gradients, heat σ = {sigma:g} mm", Flow("heat"), t, "gradients"),
    ]


def eccentricity_as_phase(rho: np.ndarray, cycles: float = 1.0, wrap_at: float = 0.4,
                          max_eccentricity: float = 10.0) -> np.ndarray:
    """A ring stimulus's phase for eccentricity ρ: ``cycles`` turns over 0..max_eccentricity, in [−π, π) radians.

    φ = wrap(2π · cycles · ρ / max_eccentricity + δ), with the delay δ chosen
    so that the phase wraps (passes π → −π) at ρ = wrap_at · max_eccentricity:
    inside the map, as the haemodynamic delay puts it in real data. The
    gradient of φ (from wrapped differences) points where ρ increases.

    Examples
    --------
    >>> eccentricity_as_phase(np.array([0.0, 3.99, 4.01, 10.0])).round(2)
    array([ 0.63,  3.14, -3.14,  0.63])
    """
    if not (math.isfinite(cycles) and cycles > 0):
        raise ParameterError("cycles", f"must be > 0, got {cycles}")
    turn = 2 * math.pi * cycles / max_eccentricity
    return wrap(turn * (np.asarray(rho, dtype=np.float64) - wrap_at * max_eccentricity) + math.pi)


def synthetic_vfs_comparison(vertices: np.ndarray, faces: np.ndarray, sphere_vertices: np.ndarray,
                             methods: Sequence[tuple] | None = None, *,
                             sigma: float = 0.7, dropout: float = 0.1, eccentricity_noise: float = 1.0,
                             margin: float = 0.06, seed: int = 0, eccentricity_cycles: float = 0.0) -> dict:
    """The fraction of vertices with the right visual field sign, away from borders, for each method.

    Parameters
    ----------
    vertices, faces : the mesh the maps are computed on (white or pial), #V by 3, #F by 3
    sphere_vertices : #V by 3, its spherical parameterization (defines the maps)
    methods : (label, flow, timing, smoothing) tuples, or (label, flow, timing, smoothing,
        eccentricity_units) to read the eccentricity otherwise than the case declares it (e.g. a
        phase as a number); default :func:`standard_methods`
    sigma : std (radians) of the wrapped Gaussian noise on the polar angle
    dropout : fraction of vertices whose two maps are replaced by uniform noise
    eccentricity_noise : std of the Gaussian noise on the eccentricity (its range is 0..10)
    margin : vertices closer than this (radians on the sphere) to an area border or the
        region's edge are not scored
    seed : of the noise
    eccentricity_cycles : 0: the eccentricity is a visual angle (degrees, a number); > 0: it is
        phase-encoded, the phase of a ring stimulus turning that many times over 0..10
        (:func:`eccentricity_as_phase`, wrapping inside the map), its noise the same noise
        turned into phase (wrapped), its dropouts uniform phases; declared "phase"

    Returns
    -------
    dict with ``rows`` (list of {"method", "right_sign"}), ``maps`` (label -> (#V,)
    sign map), ``truth`` ((#V,) ±1 inside the region, 0 outside), ``scored``
    ((#V,) bool), the noisy ``polar_angle`` and ``eccentricity`` and the case's
    ``eccentricity_units``. The truth's orientation constant is the sign of the
    noise-free maps' VFS (its row ``noise-free`` says how well the mesh resolves them).
    """
    syn = synthetic_retinotopy(sphere_vertices, seed=seed)
    phase = eccentricity_cycles > 0
    declared = "phase" if phase else "degrees"

    def encode(rho: np.ndarray) -> np.ndarray:
        return eccentricity_as_phase(rho, eccentricity_cycles) if phase else rho

    scored = syn["border_distance"] > margin
    if not scored.any():
        raise DataError("no vertex of the synthetic region is farther than the margin from a border")
    numbers = Surface(vertices, faces, {"polar_angle": syn["polar_angle"], "eccentricity": syn["eccentricity"]})
    as_numbers, _ = visual_field_sign_maps(numbers, "polar_angle", "eccentricity")
    orient = 1.0 if np.sum(np.sign(as_numbers[scored]) * syn["parity"][scored]) >= 0 else -1.0
    truth = orient * syn["parity"]
    surface = Surface(vertices, faces, {"polar_angle": syn["polar_angle"], "eccentricity": encode(syn["eccentricity"])})
    clean, _ = visual_field_sign_maps(surface, "polar_angle", "eccentricity", eccentricity_units=declared)
    rng = np.random.default_rng(seed + 1)
    theta = add_phase_noise(syn["polar_angle"], sigma, 0.0, seed=seed + 2)
    rho = syn["eccentricity"] + rng.normal(0.0, eccentricity_noise, len(theta))
    drop = rng.random(len(theta)) < dropout
    theta[drop] = rng.uniform(-math.pi, math.pi, int(drop.sum()))
    rho[drop] = rng.uniform(0.0, 10.0, int(drop.sum()))
    rho = encode(rho)
    noisy = Surface(vertices, faces, {"polar_angle": theta, "eccentricity": rho})

    def right(v: np.ndarray) -> float:
        return float(np.mean(np.sign(v[scored]) == truth[scored]))

    rows = [{"method": "noise-free maps", "right_sign": right(clean)}]
    maps = {"noise-free maps": clean}
    for method in (standard_methods() if methods is None else methods):
        label, flow, timing, smoothing = method[:4]
        units = method[4] if len(method) > 4 else declared
        v, _ = visual_field_sign_maps(noisy, "polar_angle", "eccentricity", flow=flow, timing=timing,
                                      smoothing=smoothing, eccentricity_units=units)
        rows.append({"method": label, "right_sign": right(v)})
        maps[label] = v
    return {"rows": rows, "maps": maps, "truth": truth, "scored": scored, "polar_angle": theta,
            "eccentricity": rho, "eccentricity_units": declared}
