"""meshlevel batch: the clean-up removes only temporaries of meshlevel, and only once their process
is gone; a user's own files named like temporaries are never touched."""

import hashlib
import os
import socket
import subprocess
import sys

import numpy as np

ML = os.path.join(os.path.dirname(sys.executable), "meshlevel")


def make_mesh(path, seed: int = 0) -> None:
    from meshlevel.geometry.shapes import icosphere
    from meshlevel.geometry.surface import Surface
    from meshlevel.io import write_surface

    V, F = icosphere(2)
    write_surface(Surface(V, F, {"u": V[:, 2] + 0.1 * np.random.default_rng(seed).standard_normal(len(V))}), str(path))


def gone_pid() -> int:
    """The id of a process of this machine that has ended (and was reaped)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_batch_leaves_the_users_tmp_folders_and_removes_what_killed_writers_left(tmp_path):
    """In the output folder lv: the user's .tmp-backup/ (copies of outputs), a
    temporary folder of a killed writer and one of a running process (this one). After the batch
    only the killed writer's is gone."""
    host = hashlib.sha256(socket.gethostname().encode()).hexdigest()[:6]  # the name's machine tag
    make_mesh(tmp_path / "m0.ply")
    lv = tmp_path / "lv"
    backup = lv / ".tmp-backup"
    backup.mkdir(parents=True)
    (backup / "m0.smoothed.ply").write_bytes(b"the user's copy")
    (backup / "m0.smoothed.2023.ply").write_bytes(b"mine")
    dead = lv / f".meshlevel-tmp-{gone_pid()}-{host}-k1ll3d00"
    dead.mkdir()
    (dead / "m0.smoothed.ply").write_bytes(b"half")
    running = lv / f".meshlevel-tmp-{os.getpid()}-{host}-runn1ng0"
    running.mkdir()
    (running / "m0.smoothed.ply").write_bytes(b"being written")
    p = subprocess.run([ML, "batch", "smooth", str(tmp_path / "m0.ply"), "-d", str(lv), "--field", "u", "--fwhm",
                        "0.3"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert (backup / "m0.smoothed.ply").read_bytes() == b"the user's copy"
    assert (backup / "m0.smoothed.2023.ply").read_bytes() == b"mine"
    assert not dead.exists()
    assert (running / "m0.smoothed.ply").read_bytes() == b"being written"
    assert sorted(n for n in os.listdir(lv) if n.startswith(".")) == [".meshlevel-batch", running.name, ".tmp-backup"]
