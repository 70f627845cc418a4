"""The numpy-level entry point: smooth an array of per-vertex data on a mesh.

smooth_data(vertices, faces, data, *, fwhm=None, time=None, flow="heat", ...) -> array
    What ``meshlevel smooth`` computes for the same options, from and to
    plain arrays: no files, no Surface, no report. For reports, warnings
    or the other options (integrator, steps, colours, the level set's
    grid) use :func:`meshlevel.smooth.smooth_surface` and
    :func:`meshlevel.chain.smooth_surface_implicit`, which this calls.

See also: meshlevel.smooth, meshlevel.chain, meshlevel.options (TimeSpec,
GridSpec), meshlevel.flows.

References
----------
M. López-Pérez, *Regularisation of images defined on non-flat surfaces*,
PhD thesis, 2006.
M. Meyer, M. Desbrun, P. Schröder and A. H. Barr, "Discrete
differential-geometry operators for triangulated 2-manifolds",
Visualization and Mathematics III, 2003 (the explicit backend's operator).
S. J. Ruuth and B. Merriman, "A simple embedding method for solving
partial differential equations on surfaces", J. Comput. Phys. 227, 2008
(the implicit backend's scheme).
"""

from __future__ import annotations

import numpy as np

from .backend_choice import choose_route, mesh_quality
from .chain import smooth_surface_implicit
from .errors import DataError, ParameterError
from .flows import Flow
from .geometry.merge_vertices import merge_surface_vertices
from .geometry.surface import Surface
from .options import GridSpec, TimeSpec
from .smooth import smooth_surface
from .vocabulary import DATA_BACKENDS, DEFAULT_BETA, DEFAULT_EPSILON, DEFAULT_KAPPA, FLOWS


def smooth_data(
    vertices: np.ndarray,
    faces: np.ndarray,
    data: np.ndarray,
    *,
    fwhm: float | None = None,
    time: float | None = None,
    flow: str = "heat",
    beta: float = DEFAULT_BETA,
    epsilon: float = DEFAULT_EPSILON,
    kappa: float = DEFAULT_KAPPA,
    backend: str = "auto",
) -> np.ndarray:
    """Smooth per-vertex data on a triangle mesh with a PDE flow.

    Parameters
    ----------
    vertices : (#V, 3) float
        Vertex positions (world units, e.g. mm).
    faces : (#F, 3) int
        Triangles, counter-clockwise.
    data : (#V,) or (#V, C) float
        The values at the vertices; C channels are smoothed jointly (one
        gradient norm, one Beltrami metric), as ``meshlevel smooth`` does.
        float32 data are smoothed to float32's precision (heat's series stops
        at its rounding unit, TimeSpec.precision), as the CLI smooths for a
        float32 output file.
    fwhm : float ≥ 0, optional
        Heat-equivalent smoothing as a Gaussian's full width at half
        maximum in world units (t = FWHM² / (16 ln 2)); excludes ``time``.
    time : float ≥ 0, optional
        The flow's time in world units² (heat: σ² = 2t).
    flow : one of vocabulary.FLOWS
    beta : float ≥ 0
        Beltrami's aspect ratio.
    epsilon : float > 0
        Total variation's regularization of |∇u|.
    kappa : float > 0
        Perona–Malik's contrast.
    backend : one of vocabulary.DATA_BACKENDS ("auto", "explicit" or "implicit")
        The mesh's cotangent operator, or the mesh's level set on a grid
        with the Closest Point Method (results sampled back at the vertices);
        "auto" (the default) takes the route ``meshlevel smooth --backend
        auto`` takes (backend_choice.choose_route: the mesh operator its
        quality asks for, e.g. the intrinsic-Delaunay one for heat on a
        non-Delaunay mesh, or the level set).

    Returns
    -------
    (#V,) or (#V, C) float64
        The smoothed data, of ``data``'s shape.

    Raises ParameterError (naming the parameter) for a bad option and
    DataError for data that do not fit the mesh or are not finite.

    Examples
    --------
    The z coordinate on the unit sphere is a degree-1 spherical harmonic:
    heat damps it by exp(−2t).

    >>> import meshlevel
    >>> from meshlevel.geometry.shapes import icosphere
    >>> V, F = icosphere(4)
    >>> u = meshlevel.smooth_data(V, F, V[:, 2], time=0.1)
    >>> bool(np.abs(u - np.exp(-0.2) * V[:, 2]).max() < 1e-3)
    True

    References
    ----------
    .. [1] M. López-Pérez, *Regularisation of images defined on non-flat
       surfaces*, PhD thesis, 2006.
    """
    if backend not in DATA_BACKENDS:
        raise ParameterError("backend", f"must be one of {', '.join(DATA_BACKENDS)}, got {backend!r}")
    if flow not in FLOWS:
        raise ParameterError("flow", f"must be one of {', '.join(FLOWS)}, got {flow!r}")
    precision = "float32" if np.asarray(data).dtype == np.float32 else "float64"
    timing = TimeSpec(time=time, fwhm=fwhm, precision=precision)
    fl = Flow(flow, beta=beta, epsilon=epsilon, kappa=kappa)
    surface = Surface(np.asarray(vertices), np.asarray(faces))
    values = np.asarray(data, dtype=np.float64)
    if values.ndim not in (1, 2) or values.shape[0] != surface.n_vertices:
        raise DataError(f"data must be (#V,) or (#V, C) with #V = {surface.n_vertices}, got shape {values.shape}")
    surface.add_field("data", values)
    operator = "cotan"
    if backend == "auto":
        whole = merge_surface_vertices(surface)[0]  # the mesh the operators will see, as the CLI does
        backend, route_operator, _ = choose_route(mesh_quality(whole.vertices, whole.faces), linear=fl.linear)
        operator = route_operator if route_operator in ("cotan", "intrinsic-delaunay") else "cotan"
    if backend == "explicit":
        out, _ = smooth_surface(surface, ["data"], fl, timing, operator=operator)
    else:
        out, _ = smooth_surface_implicit(surface, ["data"], fl, timing, GridSpec())
    return np.asarray(out.fields["data"], dtype=np.float64).reshape(values.shape)
