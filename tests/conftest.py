import os
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# The planner cache defaults to $XDG_CACHE_HOME/navexp: the tests (and the runs they start) share one of
# their own, never the user's.
os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="navexp-test-xdg-cache-")

# A short episode (about 2 s simulated) for tests that exercise the whole app.
SHORT = ["env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]"]


def run_cli(args, cwd, timeout=300, env=None):
    """Run ``python -m navexp.run`` in ``cwd``; returns the CompletedProcess."""
    e = dict(os.environ)
    e.update(env or {})
    e.setdefault("HYDRA_FULL_ERROR", "0")
    return subprocess.run([sys.executable, "-m", "navexp.run", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=e)


@pytest.fixture
def cli(tmp_path):
    def _run(*args, **kw):
        return run_cli(list(args), tmp_path, **kw)
    _run.cwd = tmp_path
    return _run
