import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent

# The stop signals as a terminal delivers them: a session started in the background of a non-interactive shell
# (`cmd &` ignores SIGINT) or under nohup (SIGHUP ignored) would pass those ignored dispositions to every run
# the tests start, and navexp, by design, leaves an ignored signal ignored (docs/running.md#run-signal-table).
import signal as _signal  # noqa: E402

if _signal.getsignal(_signal.SIGINT) == _signal.SIG_IGN:
    _signal.signal(_signal.SIGINT, _signal.default_int_handler)
if _signal.getsignal(_signal.SIGHUP) == _signal.SIG_IGN:
    _signal.signal(_signal.SIGHUP, _signal.SIG_DFL)
# numba's cache of compiled kernels stays the user's (<user cache>/numba/<digest of the kernels' sources>, set by
# `import navexp`, navexp.base.cachedir), fixed here before XDG_CACHE_HOME moves: the kernels compile once per
# version, not once per test session, and never load another version's callees
import navexp  # noqa: F401,E402
# The planner cache defaults to $XDG_CACHE_HOME/navexp: the tests (and the runs they start) share one of
# their own, never the user's.
os.environ["XDG_CACHE_HOME"] = tempfile.mkdtemp(prefix="navexp-test-xdg-cache-")

# A short episode (about 2 s simulated) for tests that exercise the whole app.
SHORT = ["env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]"]


def compose_config(*overrides, validate=False):
    """The run config (``navexp.config.schema.Config``) the command line would build from ``overrides``, in-process
    (:func:`navexp.app.compose.compose_run_config`); unchecked unless ``validate`` (most tests validate it
    themselves, to see the refusal)."""
    from navexp.app.compose import compose_run_config  # noqa: PLC0415

    return compose_run_config(overrides, validate=validate)


def compose_dictconfig(*overrides, hydra_node=False):
    """Hydra's unresolved DictConfig for ``overrides`` (:func:`navexp.app.compose.compose_dictconfig`), with the
    ``hydra`` node a job sees if ``hydra_node``."""
    from navexp.app.compose import compose_dictconfig as compose  # noqa: PLC0415

    return compose(overrides, hydra_node=hydra_node)


def slow_except(argnames, cases, keep):
    """``cases`` for ``@pytest.mark.parametrize(argnames, ...)`` with every case marked slow except those ``keep``
    accepts (called with the case as given): the fast lane (``-m "not slow"``) runs a representative few, CI runs
    all. Ids are unchanged."""
    one = len([a for a in argnames.split(",") if a.strip()]) == 1
    return [c if keep(c) else pytest.param(*((c,) if one else c), marks=pytest.mark.slow) for c in cases]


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


def wait_for(cond, timeout, what):
    """Poll ``cond`` every 0.1 s until it returns something true (returned); AssertionError after ``timeout`` s."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def signal_single_run(tmp_path, args, sig, log_bytes=50_000):
    """Start ``python -m navexp.run *args`` into ``tmp_path/run``, send ``sig`` once its log holds ``log_bytes``
    and wait for it to end; returns (exit code, run folder)."""
    run = tmp_path / "run"
    p = subprocess.Popen([sys.executable, "-m", "navexp.run", *args, f"hydra.run.dir={run}"], cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: (run / "run.mcap").exists() and (run / "run.mcap").stat().st_size > log_bytes, 120,
                 "logging")
        p.send_signal(sig)
        p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    return p.returncode, run
