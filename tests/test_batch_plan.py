"""meshlevel batch: one plan for the whole batch, checked before anything runs or is created.

Every file an item writes is compared with every file any item reads (INPUT, side-cars, --region)
and every file another item writes, with symlinks and ``..`` resolved; every output stays inside
DIR. A refused batch exits 2 with one line and leaves every file as it was and no folder made.
"""

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

ML = os.path.join(os.path.dirname(sys.executable), "meshlevel")


def make_mesh(path, k: int = 2, seed: int = 0) -> None:
    """An icosphere (k subdivisions) with a noisy field ``u``."""
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    V, F = icosphere(k)
    u = V[:, 2] + 0.1 * np.random.default_rng(seed).standard_normal(len(V))
    write_surface(Surface(V, F, {"u": u}), str(path))


def tree(folder) -> dict:
    """Every file and folder under ``folder``: relative path -> SHA-256 of its bytes (None: a folder)."""
    out = {}
    for d, dirs, files in os.walk(folder):
        for n in dirs:
            out[os.path.relpath(os.path.join(d, n), folder)] = None
        for n in files:
            p = os.path.join(d, n)
            with open(p, "rb") as f:
                out[os.path.relpath(p, folder)] = hashlib.sha256(f.read()).hexdigest()
    return out


def batch(*args, cwd=None):
    return subprocess.run([ML, "batch", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def refused(p, *words) -> str:
    """The one line of a refused batch (exit 2), which must contain ``words``."""
    assert p.returncode == 2, p.stderr
    assert p.stderr.count("\n") == 1 and "Traceback" not in p.stderr, p.stderr
    for w in words:
        assert w in p.stderr, (w, p.stderr)
    return p.stderr


def test_a_glob_taking_in_an_output_of_another_item_is_refused(tmp_path):
    """y/a.ply and the user's own y/a.smoothed.ply: item a would overwrite item a.smoothed's INPUT."""
    y = tmp_path / "y"
    y.mkdir()
    make_mesh(y / "a.ply", seed=0)
    make_mesh(y / "a.smoothed.ply", seed=1)
    before = tree(y)
    p = batch("smooth", y / "*.ply", "-d", y, "--field", "u", "--fwhm", "0.3")
    line = refused(p, "a.smoothed.ply", "a.smoothed.smoothed.ply", "input")
    assert "item a.smoothed.ply" in line and "item a.smoothed.smoothed.ply" in line
    assert tree(y) == before  # nothing written, no logs/ or records folder made


def test_a_list_row_whose_output_is_another_rows_input_is_refused(tmp_path):
    """--from-list rows: row 1 writes out/b.ply, row 2 reads it through a symlinked folder and a ./
    spelling; out is the user's folder (it exists) and keeps exactly what it held."""
    make_mesh(tmp_path / "a.ply")
    out = tmp_path / "out"
    out.mkdir()
    make_mesh(out / "b.ply", seed=3)
    os.symlink(out, tmp_path / "lnk")
    (tmp_path / "items.csv").write_text("input,output\na.ply,b.ply\nlnk/./b.ply,c.ply\n")
    before = tree(out)
    p = batch("smooth", "--from-list", "items.csv", "-d", "out", "--field", "u", "--fwhm", "0.3", cwd=tmp_path)
    refused(p, "out/b.ply", "item b.ply (of a.ply)", "item c.ply (of lnk/./b.ply)")
    assert tree(out) == before


@pytest.mark.parametrize("option", ["--field-file", "--region"])
def test_an_output_that_is_another_items_side_file_is_refused(tmp_path, option):
    """Item a writes d/a.x.npy, which item a.x reads as its --field-file (or --region)."""
    d = tmp_path / "d"
    d.mkdir()
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.io import write_field

    n = len(icosphere(2)[0])
    for stem in ("a", "a.x"):
        make_mesh(d / f"{stem}.ply")
        write_field(np.ones(n), str(d / f"{stem}.npy"))
    before = tree(d)
    extra = ["--field-file", "u=" + str(d / "{stem}.npy")] if option == "--field-file" else \
        ["--field", "u", "--region", str(d / "{stem}.npy")]
    p = batch("smooth", d / "*.ply", "-d", d, "-o", "{stem}.x.npy", "--fwhm", "0.3", *extra)
    refused(p, str(d / "a.x.npy"), "item a.x.npy", "item a.x.x.npy")
    assert tree(d) == before


def test_a_level_set_field_volume_beside_an_output_counts_as_written(tmp_path):
    """A NIfTI level set OUTPUT a.nii.gz puts a.u.nii.gz beside it: another row's output a.u.nii.gz
    collides with it, before anything runs (DIR is not made)."""
    make_mesh(tmp_path / "m.ply", seed=0)
    make_mesh(tmp_path / "n.ply", seed=1)
    (tmp_path / "items.csv").write_text("input,output\nm.ply,a.nii.gz\nn.ply,a.u.nii.gz\n")
    p = batch("convert", "--from-list", "items.csv", "-d", "ls", "--field", "u", "--resolution", "16", cwd=tmp_path)
    refused(p, "a.u.nii.gz", "a.nii.gz")
    assert not (tmp_path / "ls").exists()


@pytest.mark.parametrize("how", ["dotdot", "absolute", "csv", "symlink"])
def test_outputs_stay_inside_DIR(tmp_path, how):
    """-o '../../escape.ply', an absolute -o, a CSV output column, a symlinked sub-folder of DIR:
    each resolves outside DIR and is refused with one line; nothing is written anywhere."""
    work = tmp_path / "work"
    work.mkdir()
    make_mesh(work / "m.ply")
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    out = work / "sub" / "out"
    args = ["smooth", "m.ply", "-d", out, "--field", "u", "--fwhm", "0.3"]
    if how == "dotdot":
        args += ["-o", "../../../elsewhere/escape.ply"]
    elif how == "absolute":
        args += ["-o", str(outside / "escape.ply")]
    elif how == "csv":
        (work / "items.csv").write_text("input,output\nm.ply,../../../elsewhere/escape.ply\n")
        args = ["smooth", "--from-list", "items.csv", *args[2:]]
    else:
        out.mkdir(parents=True)
        os.symlink(outside, out / "lnk")
        args += ["-o", "lnk/escape.ply"]
    before = tree(tmp_path)
    refused(batch(*args, cwd=work), "outside", "escape.ply")
    assert tree(tmp_path) == before  # no escape.ply, no DIR made


def test_help_says_outputs_stay_inside_DIR():
    p = subprocess.run([ML, "batch", "smooth", "--help"], capture_output=True, text=True)
    assert p.returncode == 0 and "inside it" in p.stdout and "refused" in p.stdout


@pytest.mark.parametrize("spelling", ["[ab].ply", "[[]ab].ply"])
def test_a_file_named_with_glob_characters_can_be_named(tmp_path, spelling):
    """The file [ab].ply beside a.ply and b.ply: its own name (an existing file is itself) or the
    escaped glob names it alone."""
    f = tmp_path / "f"
    f.mkdir()
    for name, seed in (("[ab].ply", 0), ("a.ply", 1), ("b.ply", 2)):
        make_mesh(f / name, seed=seed)
    out = tmp_path / "o"
    p = batch("smooth", f / spelling, "-d", out, "--field", "u", "--fwhm", "0.3", "-q")
    assert p.returncode == 0, p.stderr
    assert sorted(n for n in os.listdir(out) if n.endswith(".ply")) == ["[ab].smoothed.ply"]
    single = tmp_path / "single.ply"
    subprocess.run([ML, "smooth", f / "[ab].ply", single, "--field", "u", "--fwhm", "0.3", "-q"], check=True)
    assert (out / "[ab].smoothed.ply").read_bytes() == single.read_bytes()
