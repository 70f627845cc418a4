"""Make the README's pictures with `meshlevel render` (run from the repository root).

    .venv/bin/python docs/pictures/make_pictures.py

1. sphere_flows.png: sample_data/sphere_pattern.ply, noisy | heat | Beltrami | TV
   (the thesis's figure 3.3), smoothed with `meshlevel smooth` as in `make demo`.
2. polar_angle.png: the synthetic polar-angle map on fsaverage5 (computed on
   the white surface, drawn on the inflated one): noisy, smoothed as an angle,
   smoothed as a number.
3. vfs_methods.png: the visual field sign of each method of the synthetic
   comparison (tests/test_retinotopy.py prints its table), on the inflated surface.

The data files go to a temporary folder; the pictures to docs/pictures/.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile

import nibabel as nib
import nilearn
import numpy as np

from meshlevel import retinotopy as rt
from meshlevel.angles import smooth_angles, smooth_with_timing
from meshlevel.flows import Flow
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_field
from meshlevel.options import TimeSpec

HERE = os.path.dirname(os.path.abspath(__file__))
ML = os.path.join(os.path.dirname(sys.executable), "meshlevel")
FS5 = os.path.join(os.path.dirname(nilearn.__file__), "datasets", "data", "fsaverage5")


def ml(*args) -> None:
    subprocess.run([ML, *map(str, args)], check=True)


def gifti(name):
    return [a.data for a in nib.load(os.path.join(FS5, name)).darrays]


def main() -> None:
    tmp = tempfile.mkdtemp()
    sphere = "sample_data/sphere_pattern.ply"
    runs = [("heat", ["--flow", "heat", "--time", "0.001"]),
            ("beltrami", ["--flow", "beltrami", "--beta", "3", "--time", "0.1"]),
            ("tv", ["--flow", "tv", "--epsilon", "0.05", "--time", "0.005"])]
    for name, opts in runs:
        ml("smooth", sphere, f"{tmp}/{name}.ply", "--field", "pattern", *opts, "-q")
    ml("render", sphere, *(f"{tmp}/{n}.ply" for n, _ in runs), f"{HERE}/sphere_flows.png", "--field", "pattern",
       "--grid", "--title", "noisy", "--title", "heat t = 0.001", "--title", "Beltrami β = 3, t = 0.1",
       "--title", "TV ε = 0.05, t = 0.005", "--view", "20,25", "--size", "1200x360", "--range", "-0.2,1.2")

    W, F = gifti("white_left.gii.gz")
    S, _ = gifti("sphere_left.gii.gz")
    infl = os.path.join(FS5, "infl_left.gii.gz")
    res = rt.synthetic_vfs_comparison(W, F, S)
    white = Surface(W, F, {"pa": res["polar_angle"]})
    timing = TimeSpec(time=4.5)  # heat σ = 3 mm
    as_angle, _ = smooth_angles(white, ["pa"], Flow("heat"), timing)
    as_number, _ = smooth_with_timing(white, ["pa"], Flow("heat"), timing)
    for name, v in (("noisy", res["polar_angle"]), ("angle", as_angle.fields["pa"]),
                    ("number", as_number.fields["pa"])):
        write_field(v, f"{tmp}/pa_{name}.npy")
    ml("render", infl, f"{HERE}/polar_angle.png", "--field-file", f"noisy={tmp}/pa_noisy.npy",
       "--field-file", f"angle={tmp}/pa_angle.npy", "--field-file", f"number={tmp}/pa_number.npy",
       "--angle", "noisy", "--angle", "angle", "--angle", "number", "--grid", "--view", "posterior",
       "--title", "noisy polar angle", "--title", "heat σ = 3 mm as an angle", "--title", "as a number",
       "--cmap", "hsv", "--size", "1200x420", "--label", "polar angle (rad)")

    specs, titles = [], []
    truth = np.where(res["scored"], res["truth"], 0.0)
    write_field(truth, f"{tmp}/vfs_truth.npy")
    specs += ["--field-file", f"truth={tmp}/vfs_truth.npy"]
    titles += ["--title", "true sign (scored vertices)"]
    for i, row in enumerate(res["rows"]):
        write_field(res["maps"][row["method"]], f"{tmp}/vfs_{i}.npy")
        specs += ["--field-file", f"m{i}={tmp}/vfs_{i}.npy"]
        titles += ["--title", f"{row['method']}: {100 * row['right_sign']:.1f} %"]
    ml("render", infl, f"{HERE}/vfs_methods.png", *specs, *titles, "--grid", "--columns", "4", "--view", "posterior",
       "--cmap", "RdBu_r", "--range", "-1,1", "--size", "1400x1050", "--label", "visual field sign")


if __name__ == "__main__":
    main()
