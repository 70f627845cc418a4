"""Write the small sample inputs of the README and ``make demo`` (deterministic).

Run ``python sample_data/make_sample_data.py`` (or ``make sample-data``); the
files are written next to this script unless ``--out DIR`` is given.  Each
file gets its own fixed seed, so regenerating one never changes another.

Every noisy field ``X`` comes with the noise-free ``clean`` it was made from,
so that a smoothing result can be scored against the truth (RMS error, edge
sharpness) and not only looked at.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from meshlevel.geometry.shapes import grid, icosphere, torus
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_surface

NOISE_SIGMA = 0.1

# Torus sampling; vertex i * TORUS_MINOR + j sits at angles (u_i, v_j)
# (see meshlevel.geometry.shapes.torus), which the patterns below rely on.
TORUS_R, TORUS_r, TORUS_MAJOR, TORUS_MINOR = 1.0, 0.35, 120, 40

# An odd number of vertices per side puts a vertex at the centre, so the
# "symmetric" grid maps onto itself under the square's symmetries and any
# flow keeps a centred disk's symmetry on it; the "biased" grid keeps only
# the mirror through its diagonal (thesis §5.2.3; see README.md for how much
# each operator feels the difference).
GRID_N = 65


def sphere_pattern(seed: int = 1) -> Surface:
    """Unit icosphere (4 subdivisions) with a piecewise-constant map plus noise.

    Three levels on four patches: 0 on the southern hemisphere, 0.5 on the
    northern one where x < 0, 1 where x >= 0; and a round cap of level 1
    (geodesic radius 0.5 rad) inside the southern hemisphere, so that both
    straight (great-circle) and curved edges are there to be preserved.
    """
    v, f = icosphere(4)
    x, z = v[:, 0], v[:, 2]
    clean = np.where(z >= 0, np.where(x >= 0, 1.0, 0.5), 0.0)
    centre = np.array([0.3, -0.6, -0.74])
    centre /= np.linalg.norm(centre)
    clean[np.arccos(np.clip(v @ centre, -1, 1)) < 0.5] = 1.0
    rng = np.random.default_rng(seed)
    s = Surface(v, f, source="sample_data/make_sample_data.py")
    s.add_field("pattern", clean + NOISE_SIGMA * rng.standard_normal(len(v)), "scalar")
    s.add_field("clean", clean, "scalar")
    return s


def torus_image(seed: int = 2) -> Surface:
    """Torus with a scalar image, a tangent vector field and a colour field.

    ``image``: a smooth pattern 0.2 cos(2u) cos(v) plus a step of 0.5 on
    alternate quarter sectors of the major angle u (sharp edges along the four
    meridians u = k pi/2), plus noise; ``clean`` without the noise.
    ``flow``: unit tangent vectors along the major direction in even sectors
    and turned by 60 degrees towards the minor direction in odd ones (a
    direction discontinuity at the same meridians), plus tangent Gaussian
    noise of 0.1 per tangent component.  ``rgb``: one colour per sector,
    shaded by 0.6 + 0.3 cos(v) (brighter on the outer equator), plus noise of
    0.05 per channel, clipped to [0, 1] and rounded to multiples of 1/255.
    """
    v, f = torus(TORUS_R, TORUS_r, TORUS_MAJOR, TORUS_MINOR)
    i, j = np.divmod(np.arange(len(v)), TORUS_MINOR)
    u = 2 * np.pi * i / TORUS_MAJOR
    w = 2 * np.pi * j / TORUS_MINOR
    sector = (4 * i) // TORUS_MAJOR                     # 0..3, exact on the sampling
    odd = sector % 2 == 1
    clean = 0.2 * np.cos(2 * u) * np.cos(w) + 0.5 * odd
    rng = np.random.default_rng(seed)
    s = Surface(v, f, source="sample_data/make_sample_data.py")
    s.add_field("image", clean + NOISE_SIGMA * rng.standard_normal(len(v)), "scalar")
    s.add_field("clean", clean, "scalar")

    t_u = np.stack([-np.sin(u), np.cos(u), np.zeros_like(u)], axis=1)
    t_v = np.stack([-np.sin(w) * np.cos(u), -np.sin(w) * np.sin(u), np.cos(w)], axis=1)
    theta = np.where(odd, np.pi / 3, 0.0)
    a = np.cos(theta) + NOISE_SIGMA * rng.standard_normal(len(v))
    b = np.sin(theta) + NOISE_SIGMA * rng.standard_normal(len(v))
    # Noise added in the tangent frame keeps the field exactly tangent.
    s.add_field("flow", a[:, None] * t_u + b[:, None] * t_v, "vector")

    palette = np.array([[0.85, 0.15, 0.1], [0.1, 0.6, 0.2], [0.15, 0.3, 0.9], [0.95, 0.8, 0.1]])
    rgb = palette[sector] * (0.6 + 0.3 * np.cos(w))[:, None]
    rgb = np.clip(rgb + 0.05 * rng.standard_normal(rgb.shape), 0.0, 1.0)
    # Colour files store bytes; quantizing here makes the file hold exactly
    # the values this script made, whatever format it is written to.
    rgb = np.round(rgb * 255.0) / 255.0
    s.add_field("rgb", rgb, "rgb")
    return s


def grid_image(triangulation: str, seed: int = 3) -> Surface:
    """The unit square, GRID_N x GRID_N vertices, with a noisy disk.

    ``clean`` is 1 inside the disk of radius 0.3 about the centre and 0
    outside; ``image`` adds noise.  The same seed is used for both
    triangulations: the vertices, and so the fields, are identical, only the
    faces differ.
    """
    v, f = grid(GRID_N, GRID_N, 1.0 / (GRID_N - 1), triangulation)
    clean = (np.hypot(v[:, 0] - 0.5, v[:, 1] - 0.5) <= 0.3).astype(np.float64)
    rng = np.random.default_rng(seed)
    s = Surface(v, f, source="sample_data/make_sample_data.py")
    s.add_field("image", clean + NOISE_SIGMA * rng.standard_normal(len(v)), "scalar")
    s.add_field("clean", clean, "scalar")
    return s


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                        help="output folder (default: next to this script)")
    out = parser.parse_args(argv).out
    out.mkdir(parents=True, exist_ok=True)
    files = {
        "sphere_pattern.ply": sphere_pattern(),
        "torus_image.vtk": torus_image(),
        "grid_biased.ply": grid_image("biased"),
        "grid_symmetric.ply": grid_image("symmetric"),
    }
    for name, surface in files.items():
        path = out / name
        write_surface(surface, str(path))
        print(f"{path}: {surface.n_vertices} vertices, {surface.n_faces} faces, "
              f"fields {', '.join(surface.fields)}; {path.stat().st_size / 1024:.0f} KiB")


if __name__ == "__main__":
    main()
