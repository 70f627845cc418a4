"""No path a command writes may be a path it reads, or another path it writes — whatever the spelling.

Every command, every written option (OUTPUT, --report) against every read one (INPUT, --field-file,
--region, --surface, --like, --onto) and against each other, spelled as the same name, through
``./``, through a symlink and as a hard link: exit 2, one line naming both, nothing written, the
input unchanged.
"""

import hashlib
import itertools
import os

import numpy as np
import pytest
from click.testing import CliRunner

from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import write_field, write_surface
from meshlevel_cli.main import main


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def digest(path):
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


@pytest.fixture
def files(tmp_path):
    V, F = icosphere(1)
    write_surface(Surface(V, F, {"u": V[:, 2].copy()}), str(tmp_path / "m.ply"))
    write_surface(Surface(V, F), str(tmp_path / "white.ply"))
    write_field(V[:, 0], str(tmp_path / "u.npy"))
    write_field(np.arange(5.0), str(tmp_path / "r.txt"))
    for name in ("ls.npz", "ref.nii.gz", "bold.nii.gz", "o.ply", "o.npz", "rep.json"):
        (tmp_path / name).write_bytes(b"placeholder")
    return tmp_path


# command, its other arguments, {label: (argument template, the file it names)}: reads, then writes
CASES = {
    "smooth": (["--fwhm", "1"],
               {"INPUT": "m.ply", "--field-file": "u.npy", "--region": "r.txt", "--surface": "white.ply"},
               {"OUTPUT": "o.ply", "--report": "rep.json"}),
    "convert": ([], {"INPUT": "m.ply", "--field-file": "u.npy", "--like": "ref.nii.gz"},
                {"OUTPUT": "o.npz", "--report": "rep.json"}),
    "convert-back": ([], {"INPUT": "ls.npz", "--onto": "white.ply"}, {"OUTPUT": "o.ply", "--report": "rep.json"}),
    "noise": (["--field", "u", "--sigma", "0.1"], {"INPUT": "m.ply", "--field-file": "u.npy"}, {"OUTPUT": "o.ply"}),
}


def spell(tmp_path, target, how):
    """Another name for the file ``target`` in tmp_path."""
    if how == "same":
        return str(tmp_path / target)
    if how == "dot":
        return os.path.join(str(tmp_path), ".", "sub", "..", target)
    alias = tmp_path / f"alias-{how}-{target}"
    if not alias.exists():
        if how == "symlink":
            alias.symlink_to(tmp_path / target)
        else:
            os.link(tmp_path / target, alias)
    return str(alias)


def command_line(cmd, extra, reads, writes, tmp_path, override):
    """Arguments of ``cmd`` with each file path, the one in ``override`` (label → path) replaced."""
    def path(label, name):
        return override.get(label, str(tmp_path / name))

    args = ["convert" if cmd == "convert-back" else cmd, path("INPUT", reads["INPUT"]),
            path("OUTPUT", writes["OUTPUT"])]
    for label, name in {**reads, **writes}.items():
        if label not in ("INPUT", "OUTPUT"):
            if label == "--field-file":
                args += [label, "u=" + path(label, name)]
            else:
                args += [label, path(label, name)]
    return args + extra


def pairs():
    for cmd, (_, reads, writes) in CASES.items():
        for w, r in itertools.product(writes, reads):
            yield cmd, w, r
        for w1, w2 in itertools.combinations(writes, 2):
            yield cmd, w1, w2


@pytest.mark.parametrize("how", ["same", "dot", "symlink", "hardlink"])
@pytest.mark.parametrize("cmd,written,other", list(pairs()))
def test_written_path_never_equals_a_read_or_written_one(files, cmd, written, other, how):
    (files / "sub").mkdir(exist_ok=True)
    extra, reads, writes = CASES[cmd]
    target = {**reads, **writes}[other]
    before = {p.name: digest(p) for p in files.iterdir() if p.is_file()}
    args = command_line(cmd, extra, reads, writes, files, {written: spell(files, target, how)})
    if other in writes:  # two outputs: the other keeps its own (real) name, the written one aliases it
        args = command_line(cmd, extra, reads, writes, files,
                            {written: spell(files, target, how), other: str(files / target)})
    r = run(*args)
    err = r.stderr.strip()
    assert r.exit_code == 2, (args, r.output)
    assert "Traceback" not in r.output and len(err.splitlines()) == 1, err
    assert written in err and other in err, err  # names both
    after = {p.name: digest(p) for p in files.iterdir() if p.is_file() and p.name in before}
    assert after == before  # nothing written, nothing changed
    assert not [p for p in os.listdir(files) if p.startswith(".meshlevel-tmp-")]


def test_sidecar_named_as_output_is_never_overwritten(files):
    """OUTPUT u.npy with --field-file u=u.npy: the side-car is refused as OUTPUT."""
    before = digest(files / "u.npy")
    r = run("smooth", files / "m.ply", files / "u.npy", "--field-file", f"u={files / 'u.npy'}", "--fwhm", "1")
    assert r.exit_code == 2 and "--field-file" in r.stderr and "OUTPUT" in r.stderr
    assert digest(files / "u.npy") == before
    r = run("noise", files / "m.ply", files / "u.npy", "--field-file", f"u={files / 'u.npy'}", "--field", "u",
            "--sigma", "1")
    assert r.exit_code == 2 and digest(files / "u.npy") == before


def test_report_onto_output_or_input_is_refused(files):
    before = digest(files / "m.ply")
    r = run("smooth", files / "m.ply", files / "o.ply", "--fwhm", "1", "--report", files / "o.ply")
    assert r.exit_code == 2 and "--report" in r.stderr
    r = run("smooth", files / "m.ply", files / "o.ply", "--fwhm", "1", "--report", files / "m.ply")
    assert r.exit_code == 2 and digest(files / "m.ply") == before


def test_nifti_field_files_beside_the_output_are_checked_and_committed(files):
    """A NIfTI level set writes one STEM.NAME.nii.gz per field beside OUTPUT: they may not be inputs
    either, and they appear (with OUTPUT) only when the command succeeds."""
    import nibabel as nib

    side = files / "ls2.u.nii.gz"
    nib.save(nib.Nifti1Image(np.zeros((16, 16, 16), np.float32), np.diag([0.2, 0.2, 0.2, 1.0])), str(side))
    before = digest(side)
    r = run("convert", files / "m.ply", files / "ls2.nii.gz", "--field", "u", "--like", side)
    assert r.exit_code == 2 and "field file" in r.stderr and "--like" in r.stderr, r.stderr
    assert digest(side) == before
    assert not (files / "ls2.nii.gz").exists()
    r = run("convert", files / "m.ply", files / "ls3.nii.gz", "--field", "u", "--resolution", "24", "-q")
    assert r.exit_code == 0, r.output
    assert (files / "ls3.nii.gz").exists() and (files / "ls3.u.nii.gz").exists()
    assert not [p for p in os.listdir(files) if p.startswith(".meshlevel-tmp-")]
