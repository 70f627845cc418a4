"""SIGINT and SIGTERM at any point of a long convert: never a temporary file, never an output
unless the command exited 0 (and then both outputs, complete).

The run is a convert of icosphere(6) (40,962 vertices) at 192 voxels a side with its transfer
error; the signal is sent from 10 % of a clean run's duration to past
its end, so it lands in start-up, the distances, the concurrent write and the commit.
"""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from helpers import default_sigint

from meshlevel.geometry.shapes import icosphere
from meshlevel.geometry.surface import Surface
from meshlevel.io import read_surface, write_surface
from meshlevel.io.levelset import read_levelset

MESHLEVEL = os.path.join(os.path.dirname(sys.executable), "meshlevel")


@pytest.fixture(scope="module")
def big_mesh(tmp_path_factory):
    d = tmp_path_factory.mktemp("signals")
    V, F = icosphere(6)
    p = d / "ico6.ply"
    write_surface(Surface(V, F, {"u": V[:, 2].copy()}), str(p))
    assert read_surface(str(p)).n_vertices == 40_962
    return p


def _convert(mesh, out_dir):
    out, rep = out_dir / "ico6.npz", out_dir / "ico6.json"
    cmd = [MESHLEVEL, "convert", str(mesh), str(out), "--resolution", "192", "--band", "3", "--report", str(rep), "-q"]
    return cmd, out, rep




def _leftovers(folder):
    return [p for p in os.listdir(folder) if p.startswith(".meshlevel-tmp-")]


def test_sigint_and_sigterm_leave_nothing_behind(big_mesh, tmp_path):
    clean = tmp_path / "clean"
    clean.mkdir()
    cmd, out, rep = _convert(big_mesh, clean)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=default_sigint)
    duration = time.perf_counter() - t0
    assert done.returncode == 0, done.stderr
    assert out.exists() and rep.exists() and not _leftovers(clean)
    rows = []
    for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
        for frac in (0.05, 0.15, 0.3, 0.5, 0.8, 1.05):  # four early: a run may be faster than the reference
            folder = tmp_path / f"{sig.name}-{frac}"
            folder.mkdir()
            cmd, out, rep = _convert(big_mesh, folder)
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    preexec_fn=default_sigint)
            time.sleep(frac * duration)
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=120)
            status = proc.returncode
            rows.append((sig.name, frac, status, out.exists(), rep.exists()))
            assert not _leftovers(folder), (sig.name, frac, os.listdir(folder))
            assert "Traceback" not in err, err
            if status == 0:  # finished before the signal: both outputs, complete
                assert out.exists() and rep.exists()
                assert read_levelset(str(out)).n_band > 0 and json.load(open(rep))["command"] == "convert"
            else:
                # handled (130/143), or killed by it before the interpreter installed its handlers,
                # which a shell reports as the same 128 + signal number
                assert status in (code, -sig), (sig.name, frac, status, err)
                assert not out.exists() and not rep.exists(), (sig.name, frac, os.listdir(folder))
    print("\nmust-show signals: signal | at | exit | output | report")
    for row in rows:
        print(f"must-show signals: {row[0]} | {row[1]:.2f} of {duration:.2f} s | {row[2]:d} | {row[3]} | {row[4]}")
    for name in ("SIGINT", "SIGTERM"):  # the signals really landed during runs (how many depends on the load)
        assert sum(1 for r in rows if r[0] == name and r[2] != 0) >= 3


def test_writer_thread_does_not_commit_after_an_interrupt(tmp_path):
    """The level set is written on a second thread: interrupting the transfer error must not let it commit."""
    V, F = icosphere(6)
    mesh = tmp_path / "m.ply"
    write_surface(Surface(V, F, {"u": V[:, 2].copy()}), str(mesh))
    out = tmp_path / "m.npz"
    code = ("import signal, threading, sys\n"
            "import meshlevel.convert.transfer as t\n"
            "orig = t.transfer_error\n"
            "def slow(*a, **k):\n"
            "    signal.raise_signal(signal.SIGINT)\n"
            "    return orig(*a, **k)\n"
            "t.transfer_error = slow\n"
            "from meshlevel_cli.main import main\n"
            f"sys.argv = ['meshlevel', 'convert', {str(mesh)!r}, {str(out)!r}, '--resolution', '96', '-q']\n"
            "main()\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, preexec_fn=default_sigint)
    assert r.returncode == 130, r.stderr
    assert not out.exists() and not _leftovers(tmp_path)


def test_a_signal_that_lands_in_a_weakref_callback_is_not_lost(tmp_path):
    """SIGTERM (or SIGINT) handled while Python runs a weakref callback raises where nothing can catch it:
    it is sent again and ends the command as any other, with no "Exception ignored" traceback."""
    V, F = icosphere(3)
    mesh = tmp_path / "m.ply"
    write_surface(Surface(V, F, {"u": V[:, 2].copy()}), str(mesh))
    for sig, status in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        out = tmp_path / f"m{status}.npz"
        code = ("import signal, weakref\n"
                "import meshlevel.convert.transfer as t\n"
                "orig = t.transfer_error\n"
                "class Thing:\n"
                "    pass\n"
                "def slow(*a, **k):\n"
                "    thing = Thing()\n"
                f"    ref = weakref.ref(thing, lambda r: signal.raise_signal(signal.{sig.name}))\n"
                "    del thing\n"
                "    return orig(*a, **k)\n"
                "t.transfer_error = slow\n"
                "import sys\n"
                "from meshlevel_cli.main import main\n"
                f"sys.argv = ['meshlevel', 'convert', {str(mesh)!r}, {str(out)!r}, '--resolution', '32', '-q']\n"
                "main()\n")
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, preexec_fn=default_sigint)
        assert r.returncode == status, r.stderr
        assert "Traceback" not in r.stderr and "Exception ignored" not in r.stderr, r.stderr
        assert not out.exists() and not _leftovers(tmp_path)


def test_the_signal_mask_is_restored_after_a_commit(tmp_path, monkeypatch):
    """In-process callers (a batch worker, a test runner) keep their signals after a command, and a
    library caller's plan delivers a signal that arrived during the renames once they are all done."""
    from click.testing import CliRunner

    import meshlevel.io.atomic as atomic
    from meshlevel.io import OutputPlan
    from meshlevel_cli.main import main

    V, F = icosphere(2)
    mesh = tmp_path / "m.ply"
    write_surface(Surface(V, F, {"u": V[:, 2].copy()}), str(mesh))
    before = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    r = CliRunner().invoke(main, ["smooth", str(mesh), str(tmp_path / "o.ply"), "--fwhm", "0.1", "-q"])
    assert r.exit_code == 0, r.output
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == before

    plan = OutputPlan()
    outs = [plan.write("OUTPUT", str(tmp_path / f"{k}.txt")) for k in "ab"]
    plan.check()
    real_replace = os.replace

    def replace_then_signal(src, dst):  # SIGINT lands between the two renames
        real_replace(src, dst)
        signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(atomic.os, "replace", replace_then_signal)
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            with plan.commit_on_success():
                for out in outs:
                    with open(plan.temp(out), "w") as f:
                        f.write("x")
    finally:
        signal.signal(signal.SIGINT, old)
    assert all(open(o).read() == "x" for o in outs)  # both renamed before the signal was delivered
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == before


def test_a_signal_during_a_held_block_is_delivered_after_it():
    """meshlevel.threads.held_signals: a held signal raised inside the block (as one landing while a
    thread starts) is not handled there, but as soon as the block ends (SIGALRM with a handler of the
    test's own: a test runner's worker may ignore SIGINT)."""
    import threading

    from meshlevel.threads import HELD, held_signals

    class Landed(Exception):
        pass

    def land(signum, frame):
        raise Landed()

    assert {signal.SIGINT, signal.SIGTERM, signal.SIGALRM} <= HELD
    old = signal.signal(signal.SIGALRM, land)
    seen = []
    try:
        with pytest.raises(Landed):
            with held_signals():
                signal.raise_signal(signal.SIGALRM)
                t = threading.Thread(target=lambda: seen.append(1))
                t.start()
                seen.append("after start")
    finally:
        signal.signal(signal.SIGALRM, old)
    t.join(5)
    assert "after start" in seen and 1 in seen
