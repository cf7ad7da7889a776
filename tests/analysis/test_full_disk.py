"""A full disk (issue 28 item 8): aggregate and report end with one line and exit 3, leave no staging folder or
temporary file, and keep the previous dataset, report and summaries as they were; a summary write that meets a
full disk leaves no ``.summary.json.<pid>.tmp``. On a real 4 MiB tmpfs (mounting one needs root: skipped
otherwise, failed under CI=true), filled to a spread of levels."""
from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import re
import subprocess
import sys
import contextlib
from pathlib import Path

import pytest

from testkit import _run

LEVELS = (0, 65536)  # bytes left free when the tool starts
PROGRESS = re.compile(r"^(runs read|summaries read|sections) \d+/\d+")  # the tools' progress lines on stderr


@pytest.fixture
def tmpfs(tmp_path):
    mnt = tmp_path / "small"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        if os.environ.get("CI") == "true":
            pytest.fail(f"cannot mount a tmpfs under CI: {r.stderr.strip()}")
        pytest.skip(f"cannot mount a tmpfs (needs root): {r.stderr.strip()}")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def _fill(mnt: Path, leave: int) -> Path:
    """Fill the file system of ``mnt`` with one file until ``leave`` bytes are free (0: until ENOSPC)."""
    filler = mnt / "filler"
    with open(filler, "ab") as fh:
        while True:
            st = os.statvfs(mnt)
            free = st.f_bavail * st.f_frsize
            if free <= leave:
                break
            try:
                fh.write(b"\0" * min(1 << 20, max(4096, free - leave)))
                fh.flush()
            except OSError as e:
                assert e.errno == errno.ENOSPC
                break
    return filler


def _tree(folder: Path) -> dict:
    """Every file under ``folder`` (the filler excepted) -> sha256 of its bytes."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file() and p.name != "filler"}


def _leftovers(folder: Path) -> list:
    return [str(p) for p in folder.rglob("*") if p.name.startswith(".report-staging-") or ".tmp" in p.name]


def _call(main, argv):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        rc = main(argv)
    return rc, err.getvalue()


def _sweep(root: Path, n: int = 4) -> Path:
    sweep = root / "sw"
    for k in range(n):
        _run(sweep / f"seed={k}", k, [], {"time_to_goal_s": 10.0 + k, "path_length_m": 3.0 + 0.1 * k})
    return sweep


@pytest.mark.slow
def test_aggregate_and_report_on_a_full_disk(tmpfs):
    from analysis.aggregate import main as aggregate
    from analysis.report import main as report

    sweep = _sweep(tmpfs)
    assert _call(aggregate, [str(sweep), "--quiet"])[0] == 0  # a previous dataset and report to keep
    assert _call(report, [str(sweep), "--no-logs"])[0] == 0
    _run(sweep / "seed=9", 9, [], {"time_to_goal_s": 19.0, "path_length_m": 3.9})  # new work for both tools
    before = _tree(sweep)
    outcomes = []
    for leave in LEVELS:
        filler = _fill(tmpfs, leave)
        for name, tool, argv in (("aggregate", aggregate, [str(sweep), "--quiet"]),
                                 ("report", report, [str(sweep), "--no-logs"])):
            rc, err = _call(tool, argv)
            lines = [ln for ln in err.splitlines() if ln.strip() and not PROGRESS.match(ln)]
            outcomes.append((leave, name, rc))
            if rc != 0:  # (with room left, the tool may succeed: then it wrote a complete result)
                assert rc == 3, (leave, name, rc, err[-2000:])
                assert len(lines) == 1 and "No space left on device" in lines[0], (leave, name, err[-2000:])
                assert "Traceback" not in err
                assert _tree(sweep) == before, (leave, name)  # previous dataset, report, summaries intact
            assert not _leftovers(tmpfs), (leave, name, _leftovers(tmpfs))
            before = _tree(sweep)
        filler.unlink()
    assert any(rc == 3 for _l, _n, rc in outcomes if _n == "aggregate"), outcomes
    assert any(rc == 3 for _l, _n, rc in outcomes if _n == "report"), outcomes
    # room again: both complete, the new run counted
    assert _call(aggregate, [str(sweep), "--quiet"])[0] == 0
    assert _call(report, [str(sweep), "--no-logs"])[0] == 0
    from analysis.dataset import read_dataset
    assert len(read_dataset(sweep / "_dataset")) == 5


def test_a_summary_write_on_a_full_disk_leaves_no_temporary_file(tmpfs):
    from navexp.app.jsonio import write_json_atomic

    p = tmpfs / "summary.json"
    write_json_atomic(p, {"status": "ok", "n": 1})
    old = p.read_bytes()
    _fill(tmpfs, 0)
    with pytest.raises(OSError) as e:
        write_json_atomic(p, {"status": "ok", "big": "x" * 200_000})
    assert e.value.errno == errno.ENOSPC
    assert p.read_bytes() == old
    assert sorted(q.name for q in tmpfs.iterdir()) == ["filler", "summary.json"]
