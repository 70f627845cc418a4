"""The names of things, defined once: flows, integrators, schemes, operators and the rest.

Every module that checks or offers one of these choices imports it from
here (the CLI builds its ``click.Choice`` lists from the same tuples), so a
new flow or engine is added in one place.

Words
    backend : where the flow runs. BACKENDS keeps the values users type
        (``--backend explicit|implicit``); prose always says "the mesh
        (explicit) backend" and "the level-set (implicit) backend", with the
        noun, because the same two adjectives also name integrators.
    integrator : how time is advanced (explicit, semi-implicit, chebyshev);
        prose says "the explicit integrator", never the bare adjective.
    scheme : how a level set's surface operator is discretized in space
        (closest-point, projection). Never the integrator.
    operator : which Laplace–Beltrami discretization a mesh uses.

    ============  ============================  ===============================
    value         as a backend                  as an integrator
    ============  ============================  ===============================
    explicit      the mesh (explicit) backend   the explicit integrator (steps)
    implicit      the level-set (implicit) one  (semi-implicit: implicit steps)
    ============  ============================  ===============================
"""

FLOWS = ("heat", "tv", "perona-malik", "beltrami")
PM_KINDS = ("exp", "rational")
INTEGRATORS = ("auto", "explicit", "semi-implicit", "chebyshev")
SCHEMES = ("closest-point", "projection")
OPERATORS = ("cotan", "parametric", "intrinsic-delaunay")  # the mesh operators a user may ask for
DEFAULT_OPERATOR = "cotan"
#: The mesh operators with a Laplacian but no face gradients: they serve the heat flow only.
HEAT_ONLY_OPERATORS = ("parametric", "intrinsic-delaunay", "point-cloud")
#: What a route may name: the operators offered, and the point-cloud Laplacian a mesh without faces gets.
ROUTE_OPERATORS = (*OPERATORS, "point-cloud")
MASSES = ("voronoi", "barycentric")
COLOR_MODES = ("coupled", "chromaticity")
BACKENDS = ("auto", "explicit", "implicit", "both")
DATA_BACKENDS = ("auto", "explicit", "implicit")  # what meshlevel.smooth_data offers: one result per call
ENGINES = ("auto", "octree", "igl", "embree")
SIGN_METHODS = ("auto", "pseudonormal", "winding", "rays", "floodfill")
OUTSIDE = ("keep", "zero", "nan")
INTERPOLATIONS = ("linear", "cubic")
#: The precision a result is kept in (TimeSpec.precision): the heat series is summed to its rounding unit.
PRECISIONS = ("float64", "float32")

#: The flow parameters' defaults, declared once: Flow, meshlevel.smooth_data and the CLI's flags read them.
DEFAULT_BETA = 1.0       # Beltrami's β (the weight of the data against the surface's own coordinates)
DEFAULT_EPSILON = 1e-2   # TV's ε regularizing |∇u|
DEFAULT_KAPPA = 1.0      # Perona–Malik's K
DEFAULT_PM_KIND = "exp"

#: Default narrow-band half-widths (voxels), declared once: the level set a mesh is converted to (and its
#: data smoothed on), and the band along a surface in which volume data are smoothed.
DEFAULT_BAND = 5.0
DEFAULT_VOLUME_BAND = 3.0

#: The flow parameter each flow reads, so that giving one selects its flow (``--beta`` → beltrami).
FLOW_PARAMETERS = {"beta": "beltrami", "epsilon": "tv", "kappa": "perona-malik", "pm_kind": "perona-malik"}
RENDER_VIEWS = ("lateral", "medial", "dorsal", "ventral", "anterior", "posterior")
ANGLE_UNITS = ("radians", "degrees")
VFS_SMOOTHING = ("phases", "gradients")
#: What an eccentricity map holds: a visual angle (a number, in degrees or radians of visual angle), or the
#: phase of a ring stimulus (an angle that wraps, in radians or degrees).
ECCENTRICITY_UNITS = ("degrees", "radians", "phase", "phase-degrees")
