"""The names of things, defined once: flows, integrators, schemes, operators and the rest.

Every module that checks or offers one of these choices imports it from
here (the CLI builds its ``click.Choice`` lists from the same tuples), so a
new flow or engine is added in one place.

Words
    integrator : how time is advanced (explicit, semi-implicit, chebyshev).
    scheme : how a level set's surface operator is discretized in space
        (closest-point, projection). Never the integrator.
    operator : which Laplace–Beltrami discretization a mesh uses.
"""

FLOWS = ("heat", "tv", "perona-malik", "beltrami")
PM_KINDS = ("exp", "rational")
INTEGRATORS = ("auto", "explicit", "semi-implicit", "chebyshev")
SCHEMES = ("closest-point", "projection")
OPERATORS = ("cotan", "parametric", "intrinsic-delaunay")
MASSES = ("voronoi", "barycentric")
COLOR_MODES = ("coupled", "chromaticity")
BACKENDS = ("auto", "explicit", "implicit", "both")
DATA_BACKENDS = ("auto", "explicit", "implicit")  # what meshlevel.smooth_data offers: one result per call
ENGINES = ("auto", "octree", "igl", "embree")
SIGN_METHODS = ("auto", "pseudonormal", "winding", "rays", "floodfill")
OUTSIDE = ("keep", "zero", "nan")
INTERPOLATIONS = ("linear", "cubic")

#: The flow parameter each flow reads, so that giving one selects its flow (``--beta`` → beltrami).
FLOW_PARAMETERS = {"beta": "beltrami", "epsilon": "tv", "kappa": "perona-malik", "pm_kind": "perona-malik"}
RENDER_VIEWS = ("lateral", "medial", "dorsal", "ventral", "anterior", "posterior")
ANGLE_UNITS = ("radians", "degrees")
VFS_SMOOTHING = ("phases", "gradients")
#: What an eccentricity map holds: a visual angle (a number, in degrees or radians of visual angle), or the
#: phase of a ring stimulus (an angle that wraps, in radians or degrees).
ECCENTRICITY_UNITS = ("degrees", "radians", "phase", "phase-degrees")
