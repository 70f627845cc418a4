"""Meshes and exact answers shared by the tests (import as a module: ``from helpers import sphere_field``).

random_mesh(seed, n) -> (V, F)
    A perturbed n by n grid of the unit square: irregular, obtuse triangles, a boundary.
random_sphere(seed, k) -> (V, F)
    icosphere(k) with each vertex's radius scaled by a factor in [0.8, 1.2].
sphere_field(V) -> (#V,)
    z + (x² − y²) + 3xyz: spherical harmonics of degrees 1, 2 and 3 on the unit sphere.
sphere_exact(V, t) -> (#V,)
    Its heat flow on the unit sphere at time t: degree l decays as exp(−l(l+1) t).
default_sigint()
    ``preexec_fn`` for a child that must receive SIGINT as a terminal sends it.
run(*args) -> (exit code, stderr)
    ``meshlevel ARGS`` in process (arguments as strings); an exception the command line does not turn into
    an exit is raised, not hidden.
"""

import signal

import numpy as np


def random_mesh(seed: int = 0, n: int = 12):
    """A perturbed, irregular flat-ish mesh with obtuse triangles and a boundary."""
    from meshlevel.geometry.shapes import grid

    rng = np.random.default_rng(seed)
    V, F = grid(n, n, spacing=1.0 / (n - 1), triangulation="symmetric")
    V = V + np.c_[rng.uniform(-0.3, 0.3, (len(V), 2)) / (n - 1), rng.uniform(-0.2, 0.2, len(V))]
    return V, F


def random_sphere(seed: int = 0, k: int = 2):
    """icosphere(k) with radii scaled by uniform factors in [0.8, 1.2] (seeded)."""
    from meshlevel.geometry.shapes import icosphere

    rng = np.random.default_rng(seed)
    V, F = icosphere(k)
    V = V * rng.uniform(0.8, 1.2, (len(V), 1))
    return V, F


def sphere_field(V):
    """z + (x² − y²) + 3xyz at the rows of V (#V by 3)."""
    x, y, z = V.T
    return z + (x * x - y * y) + 3 * x * y * z


def sphere_exact(V, t):
    """sphere_field under the heat flow on the unit sphere at time t (eigenvalues l(l+1) = 2, 6, 12)."""
    x, y, z = V.T
    return np.exp(-2 * t) * z + np.exp(-6 * t) * (x * x - y * y) + 3 * np.exp(-12 * t) * x * y * z


def default_sigint() -> None:
    """``preexec_fn`` of a child that must see SIGINT as a terminal delivers it: children of a test
    runner may inherit an ignored SIGINT (xdist workers, or a suite started in the background of a
    non-interactive shell; Python then keeps it ignored) and a blocked SIGINT/SIGTERM (an in-process
    CLI run's successful commit blocks them for good): undo both."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})


def run(*args) -> tuple[int, str]:
    """``meshlevel ARGS`` through click's runner: (exit code, stderr); other exceptions propagate."""
    from click.testing import CliRunner

    from meshlevel_cli.main import main

    r = CliRunner().invoke(main, [str(a) for a in args])
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise r.exception
    return r.exit_code, r.stderr
