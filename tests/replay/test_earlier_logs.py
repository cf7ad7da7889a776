"""A log written by the previous release still replays and re-simulates exactly: the log format (its metadata
record names, channels and schemas) is a promise to every run folder already on disk.

``data/release2_empty_pd.mcap`` was written by navexp at commit 6ee8ea3 (before the layout by layer) with
``python -m navexp.run env=empty planner=straight avoider=none tracker=pd env.t_max_s=0.25``: 50 steps."""
import subprocess
import sys
from pathlib import Path

import pytest

LOG = Path(__file__).resolve().parent / "data" / "release2_empty_pd.mcap"


def test_a_previous_release_log_is_read():
    from navexp.log.reader import read_log

    log = read_log(str(LOG), strict=True)
    assert log.config().tracker.name == "pd" and len(log.state_raw) == 50


@pytest.mark.slow
def test_a_previous_release_log_re_simulates_exactly(tmp_path):
    log = tmp_path / "run.mcap"
    log.write_bytes(LOG.read_bytes())
    r = subprocess.run([sys.executable, "-m", "navexp.replay", str(log), "--verify", "--no-figures"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and "EXACT MATCH: 50 /state messages" in r.stdout, (r.stdout, r.stderr)
