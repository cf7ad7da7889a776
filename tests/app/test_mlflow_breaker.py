"""The MLflow mirror's sweep-wide circuit breaker and its naming of a missing database driver (issue 28 item 7;
docs/running.md#run-tracking-breaker).

The half-alive server is our own: a ``http.server`` in a thread that answers ``/health`` and lets every API
call hang (until the test ends), and counts the API calls it was sent: the count, not a clock, says how many
timeouts the jobs paid (before the breaker: 3 attempts of 2 tries for each job)."""
import importlib.util
import json
import threading
import uuid
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from testkit import need_package

SMALL = ["env=empty", "planner=straight", "env.t_max_s=0.5"]


class _HalfAlive(BaseHTTPRequestHandler):
    def _serve(self):
        if self.path.rstrip("/").endswith("/health"):
            self.send_response(200)
            self.send_header("Content-Length", "2")
            self.end_headers()
            self.wfile.write(b"OK")
            return
        with self.server.lock:
            self.server.api_calls.append(self.path)
        self.server.release.wait(120)  # hangs: the client times out first

    do_GET = do_POST = do_PATCH = do_DELETE = _serve

    def log_message(self, *args):
        pass


@pytest.fixture
def half_alive():
    srv = ThreadingHTTPServer(("127.0.0.1", 0), _HalfAlive)
    srv.daemon_threads = True
    srv.api_calls, srv.lock, srv.release = [], threading.Lock(), threading.Event()
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield srv
    srv.release.set()
    srv.shutdown()
    srv.server_close()


def _job(root: Path, i: int, status="ok", **extra) -> Path:
    d = root / f"seed={i}"
    d.mkdir(parents=True)
    s = {"status": status, "reason": "", "finished": status != "interrupted", "steps": 10, "sim_time_s": 0.05,
         "wall_time_s": 0.1, "seed": i, "tags": [], "notes": "", "overrides": [f"seed={i}"], "config": {"seed": i},
         "config_hash": "h", "started_at": "2026-12-24T00:00:00+0000", "metrics": {"path_length_m": 1.0}, **extra}
    (d / "summary.json").write_text(json.dumps(s))
    return d


def test_the_first_timeout_opens_the_breaker_for_the_rest_of_the_sweep(tmp_path, half_alive, monkeypatch):
    need_package("mlflow", "mlflow")
    from navexp.app.mlflow_mirror import DOWN_MARKER, clear_down_marker, mirror_job

    for k in ("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "MLFLOW_HTTP_REQUEST_TIMEOUT", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR"):
        monkeypatch.delenv(k, raising=False)  # the mirror's own settings, not the caller's
    uri = f"http://127.0.0.1:{half_alive.server_address[1]}"
    sweep = tmp_path / "sweep"
    jobs = [_job(sweep, i) for i in range(5)] + [_job(sweep, 5, "interrupted", signal="SIGTERM")]
    notes = [mirror_job(d, uri, "exp", timeout_s=1.0, sweep_dir=str(sweep)) for d in jobs]
    first, rest = notes[0], notes[1:]
    assert first["status"] == "failed" and "timed out" in first["error"], first
    assert len(half_alive.api_calls) == 1, half_alive.api_calls  # one timeout for the whole sweep
    marker = json.loads((sweep / DOWN_MARKER).read_text())
    assert marker["uri"] == uri and marker["job_dir"] == str(jobs[0].resolve())
    for d, n in zip(jobs[1:], rest):  # every later summary says it was skipped, and why
        tk = json.loads((d / "summary.json").read_text())["tracking"]
        assert tk == n and tk["status"] == "skipped" and tk["run_id"] is None
        assert "marked down" in tk["error"] and str(jobs[0].resolve()) in tk["error"] and "timed out" in tk["error"]
    # another store is not affected by this server's marker; a new sweep (the callback clears it) tries again
    other = _job(tmp_path / "other", 0)
    assert mirror_job(other, uri, "exp", timeout_s=1.0, sweep_dir=str(tmp_path / "other"))["status"] == "failed"
    assert len(half_alive.api_calls) == 2
    clear_down_marker(sweep)
    assert mirror_job(jobs[1], uri, "exp", timeout_s=1.0, sweep_dir=str(sweep))["status"] == "failed"
    assert len(half_alive.api_calls) == 3


def test_a_missing_database_driver_is_named_not_mlflow(tmp_path):
    from navexp.app.mlflow_mirror import mirror_job

    # the first module the postgresql:// store needs that this environment lacks, found independently
    missing = [m for m in ("mlflow", "sqlalchemy", "psycopg2") if importlib.util.find_spec(m) is None]
    if not missing:
        pytest.skip("mlflow, SQLAlchemy and psycopg2 are all installed: nothing is missing")
    note = mirror_job(_job(tmp_path, 0), "postgresql://u:p@127.0.0.1:1/db", "exp", timeout_s=1.0)
    assert note["status"] == "failed" and f"No module named '{missing[0]}'" in note["error"], note
    if missing[0] != "mlflow":
        assert "mlflow is not installed" not in note["error"] and "postgresql" in note["error"], note
    if missing[0] == "psycopg2":
        assert "pip install psycopg2-binary" in note["error"]


@pytest.mark.slow
def test_a_sweep_against_a_hanging_server_pays_one_timeout_per_worker(cli, half_alive):
    need_package("mlflow", "mlflow")
    uri = f"http://127.0.0.1:{half_alive.server_address[1]}"
    sweep = cli.cwd / "runs" / "hang"
    r = cli("-m", *SMALL, "seed=0,1,2,3,4,5", "tracking=mlflow", f"tracking.uri={uri}", "tracking.timeout_s=2",
            f"tracking.experiment=x{uuid.uuid4().hex[:6]}", "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}",
            timeout=600)
    assert r.returncode == 0, r.stderr
    got = [json.loads(p.read_text()) for p in sweep.glob("*/summary.json")]
    assert len(got) == 6 and all(s["status"] == "timeout" and s["finished"] for s in got)
    st = sorted(s["tracking"]["status"] for s in got)
    assert set(st) == {"failed", "skipped"} and st.count("failed") <= 2, st
    assert 1 <= len(half_alive.api_calls) <= 2, half_alive.api_calls  # at most one per worker
    assert r.stdout.count("marked down for the rest of this sweep") == 1
