"""Faults survived (issue 8, part 1): SIGKILL in a sweep + salvage, SIGTERM, unwritable folder, full disk."""
from __future__ import annotations

import errno
import hashlib
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from conftest import SHORT, run_cli, signal_single_run, wait_for
from testkit import pids_writing

import navexp.app.jsonio
import navexp.log.sink
from navexp.app.execute import RunFolderError, execute
from navexp.config.schema import Config
from navexp.log.sink import STATE_MESSAGE


# -- helpers --------------------------------------------------------------------------------------
def tree_digest(root: Path) -> dict:
    """{relative path: sha256} of every file below root."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def summary(run: Path) -> dict:
    return json.loads((run / "summary.json").read_text())


class _NonSeekable:
    def __init__(self, fh):
        self._fh = fh

    def read(self, n=-1):
        return self._fh.read(n)

    def seekable(self):
        return False


def stream_read(path: Path):
    """Read every message with the standard reader on a non-seeking stream: [(topic, msg)], metadata."""
    with open(path, "rb") as fh:
        reader = make_reader(_NonSeekable(fh))
        msgs = [(ch.topic, m) for _s, ch, m in reader.iter_messages()]
    with open(path, "rb") as fh:
        meta = {m.name: dict(m.metadata) for m in make_reader(_NonSeekable(fh)).iter_metadata()}
    return msgs, meta


def indexed_summary(path: Path):
    """The seeking reader's summary section (None or an exception for a file without one)."""
    with open(path, "rb") as fh:
        return make_reader(fh).get_summary()


LONG = "tracker.v_r=0.0002"  # 0.5 m at 0.2 mm/s: 2500 s simulated (the loop runs ~50k steps/s), a run that is still going when killed


# -- (a) SIGKILL of a joblib worker -----------------------------------------------------------------
@pytest.mark.slow
def test_sigkill_worker_in_sweep_then_salvage(tmp_path):
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "navexp.run", "-m", *SHORT, "env.t_max_s=5000", "hydra/launcher=joblib",
           "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={sweep}", "tracker.v_r=0.0002,0.25,0.24,0.23"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # the three short jobs run on the second worker while the long one runs on the first
        wait_for(lambda: len([s for s in sweep.glob("*/summary.json") if summary(s.parent)["finished"]]) == 3,
                 120, "the three short runs")
        killed = next(d for d in sweep.iterdir() if d.name.endswith("tracker.v_r=0.0002"))
        mcap = killed / "run.mcap"
        wait_for(lambda: mcap.exists() and mcap.stat().st_size > 200_000, 120, "the long run to log")
        pids = wait_for(lambda: pids_writing(mcap), 10, "the worker holding run.mcap")
        assert len(pids) == 1 and pids[0] != p.pid
        os.kill(pids[0], signal.SIGKILL)
        _out, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    # loky reports the dead worker and the sweep exits non-zero (a crash is not hidden)
    assert p.returncode != 0 and "SIGKILL" in err
    runs = sorted(d for d in sweep.iterdir() if (d / "summary.json").exists())
    assert len(runs) == 4
    for d in runs:
        s = summary(d)
        if d == killed:
            assert s["finished"] is False and s["status"] == "interrupted"  # recognisably not finished
        else:
            assert s["finished"] is True and s["status"] == "ok"
            assert indexed_summary(d / "run.mcap").statistics.channel_message_counts  # complete, indexed
    # the killed run's MCAP has no summary section: the seeking reader cannot index it
    try:
        broken = indexed_summary(mcap)
    except Exception:  # noqa: BLE001 - any refusal is fine
        broken = None
    assert broken is None

    out = tmp_path / "salvaged.mcap"
    size_before = mcap.stat().st_size
    r = subprocess.run([sys.executable, "-m", "navexp.log.salvage", str(mcap), "-o", str(out)], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "truncated file" in r.stdout
    assert mcap.stat().st_size == size_before  # the source is left alone
    # the salvaged file is complete: both the seeking reader (summary, index) and a stream reader open it
    summ = indexed_summary(out)
    msgs, meta = stream_read(out)
    assert summ.statistics.message_count == len(msgs)
    assert {"navexp.config", "navexp.run", "navexp.salvage"} <= set(meta)
    assert "navexp.result" not in meta  # a killed run never looks finished
    assert meta["navexp.salvage"]["complete_source"] == "false"
    states = [m for t, m in msgs if t == "/state"]
    n = len(states)
    assert n > 500  # > 200 kB of log, about 30 steps per 16 KiB chunk... at least several chunks
    assert [m.sequence for m in states] == list(range(n))  # every step up to the last complete chunk
    # the schema went along: decode with the file's own embedded descriptor and check the time axis
    T0 = 0.005
    decoded = [STATE_MESSAGE.FromString(m.data) for m in states]
    assert [round(d.t / T0) for d in decoded] == list(range(n))
    # independent check: a fresh run of the same config and seed logs the same bytes for those steps
    r = run_cli([*SHORT, "tracker.v_r=0.0002", f"env.t_max_s={(n + 5) * T0}", f"hydra.run.dir={tmp_path / 'rerun'}"],
                tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    with open(tmp_path / "rerun" / "run.mcap", "rb") as fh:
        ref = [bytes(m.data) for _s, ch, m in make_reader(fh).iter_messages() if ch.topic == "/state"]
    assert [bytes(m.data) for m in states] == ref[:n]


@pytest.mark.slow
def test_sigkill_worker_others_still_finish(tmp_path):
    """hydra/launcher=navexp_local (the default): a killed worker costs only its own job; exit 3 names it."""
    sweep, p, out, err, killed_dir, busy, pid = _sweep_killing_long_run(tmp_path)
    others = [d for d in sweep.iterdir() if d.is_dir() and not d.name.endswith("tracker.v_r=0.0002")]
    assert len(others) == 3 and all(summary(d)["status"] == "ok" for d in others)
    assert all(summary(d)["finished"] is True for d in others)
    assert busy in others  # the job running alongside was not disturbed
    killed = summary(killed_dir)
    assert killed["finished"] is False and killed["status"] == "interrupted"  # recognisably not finished
    assert p.returncode == 3, err  # a job ended interrupted: documented exit 3, after every other job ran
    warning = next(ln for ln in (out + err).splitlines() if "worker died" in ln)
    assert f"pid {pid} killed by SIGKILL" in warning and "tracker.v_r=0.0002" in warning
    # the closing summary lists it with its reason and folder
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("interrupted: job #"))
    assert "tracker.v_r=0.0002" in line and "killed by SIGKILL" in line and str(killed_dir) in line
    assert "1 interrupted" in out and "3 ok" in out


def _sweep_killing_long_run(tmp_path: Path, *extra):
    """Run a 4-job sweep (one long job) on 2 workers, SIGKILL the long job's worker while the other worker is
    busy, wait for the sweep to end: (sweep, process, stdout, stderr, killed run, busy run, killed pid)."""
    sweep = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "navexp.run", "-m", *SHORT, "env.t_max_s=5000", "hydra.launcher.n_jobs=2", *extra,
           f"hydra.sweep.dir={sweep}", "tracker.v_r=0.0002,0.001,0.25,0.24"]
    p = subprocess.Popen(cmd, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        killed, busy, pid = _kill_long_run_when_other_busy(sweep)
        out, err = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
    return sweep, p, out, err, killed, busy, pid


def _kill_long_run_when_other_busy(sweep: Path):
    """SIGKILL the worker of the ``tracker.v_r=0.0002`` job once it logs and the other worker runs a job too."""
    mcap = wait_for(lambda: next((d / "run.mcap" for d in sweep.glob("*tracker.v_r=0.0002")
                                  if (d / "run.mcap").exists() and (d / "run.mcap").stat().st_size > 100_000),
                                 None), 120, "the long run to log")
    busy = wait_for(lambda: [d.parent for d in sweep.glob("*/summary.json") if d.parent != mcap.parent
                             and not summary(d.parent)["finished"]], 60, "a job running in the other worker")
    pid = wait_for(lambda: pids_writing(mcap), 10, "its worker")[0]
    os.kill(pid, signal.SIGKILL)
    return mcap.parent, busy[0], pid


def test_navexp_local_conf_validates():
    from hydra_plugins.navexp_launcher.navexp_launcher import NavexpLauncher
    with pytest.raises(ValueError, match=r"^hydra.launcher.n_jobs: "):
        NavexpLauncher(n_jobs=0)
    with pytest.raises(ValueError, match=r"^hydra.launcher.progress: "):
        NavexpLauncher(progress="fancy")


# -- (b) SIGTERM ---------------------------------------------------------------------------------------
def test_sigterm_single_run_log_complete_and_salvage_is_lossless(tmp_path):
    rc, run = signal_single_run(tmp_path, [*SHORT, LONG, "env.t_max_s=5000"], signal.SIGTERM)
    assert rc == 128 + signal.SIGTERM
    s = summary(run)
    assert s["finished"] is False and s["status"] == "interrupted" and s["signal"] and "SIGTERM" in s["reason"]
    summ = indexed_summary(run / "run.mcap")
    assert summ.statistics.channel_message_counts[1] == s["steps"]  # channel 1 is /state
    # salvage of a complete file loses nothing
    r = subprocess.run([sys.executable, "-m", "navexp.log.salvage", str(run / "run.mcap")], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0 and "complete file" in r.stdout, r.stderr
    a, _ = stream_read(run / "run.mcap")
    b, meta = stream_read(run / "run.salvaged.mcap")
    assert [(t, m.log_time, bytes(m.data)) for t, m in a] == [(t, m.log_time, bytes(m.data)) for t, m in b]
    assert meta["navexp.result"]["status"] == "interrupted"


def test_salvage_refuses_what_is_not_mcap(tmp_path):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    r = subprocess.run([sys.executable, "-m", "navexp.log.salvage", str(junk)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2 and "not an MCAP file" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "junk.salvaged.mcap").exists()


# -- (c) folders that cannot be written, full disk ------------------------------------------------
@pytest.fixture
def earlier_run(tmp_path):
    """A finished run whose folder must stay byte-identical whatever happens later."""
    d = tmp_path / "runs" / "earlier"
    cfg = Config()
    cfg.env.start, cfg.env.goal = [0.0, 2.0, 0.0], [0.3, 2.0]
    assert execute(cfg, d)["status"] == "ok"
    return d, tree_digest(d)


def test_run_folder_under_a_regular_file(tmp_path, earlier_run):
    d, digest = earlier_run
    blocker = tmp_path / "runs" / "not_a_dir"
    blocker.write_text("x")
    r = run_cli([*SHORT, f"hydra.run.dir={blocker / 'run'}"], tmp_path, timeout=120)
    assert r.returncode != 0
    assert "Not a directory" in r.stderr and str(blocker) in r.stderr
    assert tree_digest(d) == digest


def test_execute_refuses_unwritable_folder_in_process(tmp_path, monkeypatch, earlier_run):
    d, digest = earlier_run

    def denied(*_a, **_k):
        raise PermissionError(errno.EACCES, "Permission denied")

    monkeypatch.setattr(navexp.app.jsonio, "open", denied, raising=False)  # the summary's writer opens it
    with pytest.raises(RunFolderError) as ei:
        execute(Config(), tmp_path / "runs" / "new")
    msg = str(ei.value)
    assert "cannot write the summary" in msg and "Permission denied" in msg and "runs/new" in msg
    monkeypatch.undo()
    assert not (tmp_path / "runs" / "new" / "run.mcap").exists()
    assert tree_digest(d) == digest


def test_disk_full_during_mcap_write_in_process(tmp_path, monkeypatch, earlier_run):
    d, digest = earlier_run
    real_open = open

    class FullDisk:
        """A file whose writes fail with ENOSPC once 100 kB have been written."""

        def __init__(self, fh):
            self._fh, self.n = fh, 0

        def write(self, b):
            if self.n + len(b) > 100_000:
                raise OSError(errno.ENOSPC, "No space left on device")
            self.n += len(b)
            return self._fh.write(b)

        def __getattr__(self, name):
            return getattr(self._fh, name)

    monkeypatch.setattr(navexp.log.sink, "open", lambda *a, **k: FullDisk(real_open(*a, **k)), raising=False)
    cfg = Config()
    cfg.tracker.v_r = 0.05  # long enough to produce far more than 100 kB of log
    s = execute(cfg, tmp_path / "runs" / "full")
    assert s["status"] == "error" and s["finished"] is True
    assert "No space left on device" in s["reason"].split(";")[0]  # the first cause is kept
    assert summary(tmp_path / "runs" / "full")["status"] == "error"  # on disk too: never looks successful
    assert tree_digest(d) == digest


def _mount_tmpfs(path: Path, size: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True)
    return r.returncode == 0


@pytest.fixture
def small_tmpfs(tmp_path):
    mnt = tmp_path / "small"
    if os.geteuid() != 0 or not _mount_tmpfs(mnt, "1m"):
        pytest.skip("cannot mount a tmpfs here (needs root/CAP_SYS_ADMIN)")
    yield mnt
    subprocess.run(["umount", "-l", str(mnt)], check=False)


@pytest.mark.slow
def test_full_disk_cli(tmp_path, small_tmpfs):
    before = small_tmpfs / "earlier"
    cfg = Config()
    cfg.env.start, cfg.env.goal = [0.0, 2.0, 0.0], [0.3, 2.0]
    assert execute(cfg, before)["status"] == "ok"
    digest = tree_digest(before)
    # 0.5 m at 1 cm/s: 50 s simulated, about 2.5 MB of log for a 1 MiB filesystem
    r = run_cli([*SHORT, "tracker.v_r=0.01", f"hydra.run.dir={small_tmpfs / 'new'}"], tmp_path, timeout=180)
    assert r.returncode != 0
    assert "No space left on device" in r.stderr
    assert r.stderr.lstrip().startswith("navexp:") or "navexp: error" in r.stderr  # our line, not only a traceback
    assert tree_digest(before) == digest
    s = small_tmpfs / "new" / "summary.json"
    if s.exists():  # written if there was room: it must say error
        assert json.loads(s.read_text())["status"] in ("error", "interrupted")


@pytest.mark.slow
def test_read_only_filesystem_cli(tmp_path, small_tmpfs):
    before = small_tmpfs / "earlier"
    cfg = Config()
    cfg.env.start, cfg.env.goal = [0.0, 2.0, 0.0], [0.3, 2.0]
    assert execute(cfg, before)["status"] == "ok"
    digest = tree_digest(before)
    r = subprocess.run(["mount", "-o", "remount,ro", str(small_tmpfs)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot remount read-only")
    res = run_cli([*SHORT, f"hydra.run.dir={small_tmpfs / 'new'}"], tmp_path, timeout=120)
    assert res.returncode != 0 and "Read-only file system" in res.stderr
    assert tree_digest(before) == digest
