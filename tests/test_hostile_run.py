"""The hostile-input run (tests/hostile_run.py) as a test: every row keeps its promise and every
category is there. ``pytest -s`` shows the table.

The run refuses writes with tmpfs mounts where it may mount (root), else with a file-size limit and
a folder of mode 0555; the second test runs the full-disk and read-only rows that second way too, so
that both are tested wherever the suite runs as root.
"""

import os
import re
import subprocess
import sys

from hostile_run import CATEGORIES, HEADER

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "hostile_run.py")


def hostile_run(folder, *args: str) -> tuple[subprocess.CompletedProcess, list[str]]:
    """Run the script with its cases in ``folder``; the process and the table's rows (printed)."""
    res = subprocess.run([sys.executable, SCRIPT, "--out", str(folder), "--jobs", "2", *args], capture_output=True,
                         text=True, timeout=900)
    print(res.stdout, res.stderr, sep="\n")
    lines = res.stdout.splitlines()
    assert lines and lines[0] == HEADER, res.stdout[:2000] + res.stderr
    end = next(i for i, ln in enumerate(lines) if re.match(r"\d+ cases, \d+ not as promised", ln))
    return res, lines[1:end]


def summary(res) -> tuple[int, int]:
    m = re.search(r"^(\d+) cases, (\d+) not as promised", res.stdout, re.M)
    assert m, res.stdout[-2000:]
    return int(m.group(1)), int(m.group(2))


def test_every_hostile_case_keeps_its_promise(tmp_path):
    res, rows = hostile_run(tmp_path / "run")
    seen = {c: sum(r.startswith(c + ": ") for r in rows) for c in CATEGORIES}
    assert all(seen.values()), seen
    assert all(len(r.split(" | ")) >= 5 for r in rows)  # case | exit | first stderr line | files left | unchanged
    # the rerun after each refusal of the machine: one per writing command (14) and the batch item's
    assert sum("rerun once" in r for r in rows if r.startswith(("disk full: ", "read-only: "))) == 2 * 15
    total, broken = summary(res)
    assert total == len(rows) and total >= 100, (total, len(rows))
    bad = [r for r in rows if "NOT AS PROMISED" in r]
    assert broken == 0 and res.returncode == 0, "\n".join(bad)


def test_full_disk_and_read_only_rows_without_mounts(tmp_path):
    """A file-size limit of 0 bytes (EFBIG) and a folder of mode 0555 (EACCES, CAP_DAC_OVERRIDE dropped
    for root) stand for the full and the read-only file system: the same promises."""
    res, rows = hostile_run(tmp_path / "run", "--only", "disk full,read-only", "--no-mount")
    assert {r.split(": ", 1)[0] for r in rows} == {"disk full", "read-only"}
    refused = [r for r in rows if "rerun once" not in r]
    assert len(refused) == 2 * 15 and all("(RLIMIT_FSIZE 0)" in r or "(a folder of mode 0555)" in r for r in refused)
    assert sum("File too large" in r for r in refused) == 15 and sum("Permission denied" in r for r in refused) == 15
    total, broken = summary(res)
    bad = [r for r in rows if "NOT AS PROMISED" in r]
    assert total == 60 and broken == 0 and res.returncode == 0, "\n".join(bad)
