"""Every stop signal at every phase of a run, and no process left behind (issue 28 item 4; docs/running.md
#run-signal-table).

Each test starts real ``python -m navexp.run`` processes (each in its own session, so that its process group
is its own) and sends one signal at a spread of instants: during the interpreter's start-up and imports, during
Hydra's composition, when the task starts (the run folder's ``.hydra/`` files appear: validation), and during
the episode (its log growing). What must hold, whatever the instant (the table in docs/running.md): the
process ends with 128 + the signal (sent before navexp's handler is installed, as /proc's SigCgt shows, in the
interpreter's first instants, the signal's default action ends it: exit -signal, or 1 for SIGINT's
KeyboardInterrupt, and nothing is written); a run that reached its
folder leaves a summary that says ``interrupted``, names the signal and is not ``finished``; and no process of
its group is left. The sweeps: SIGKILL, SIGUSR2 and SIGHUP to a local sweep's main process leave no worker
behind (before issue 28 both workers stayed blocked forever on each other's pipe ends)."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

LONG_RUN = ["env=empty", "planner=straight", "env.t_max_s=120", "tracker.v_r=0.0002"]  # 24,000 steps
GONE_S = 20.0  # a process (and its group) must be gone this long after its signal


def _default_signals():
    """The child's stop signals at their defaults (a test runner started in the background would hand them
    down ignored, and an ignored signal stays ignored: docs/running.md#run-signal-table)."""
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR2, signal.SIGHUP):
        signal.signal(s, signal.SIG_DFL)


def _start(args, cwd, out=None):
    return subprocess.Popen([sys.executable, "-m", "navexp.run", *args], cwd=cwd, start_new_session=True,
                            preexec_fn=_default_signals, stdout=out or subprocess.DEVNULL,
                            stderr=subprocess.STDOUT if out else subprocess.DEVNULL,
                            env=dict(os.environ, HYDRA_FULL_ERROR="0"))


def group_alive(pgid: int):
    """Live (not zombie) processes of process group ``pgid``, from /proc."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            fields = Path(f"/proc/{d}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid and fields[0] not in ("Z", "X"):
            out.append(int(d))
    return out


def _wait_group_gone(pgid: int, timeout: float):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        left = group_alive(pgid)
        if not left:
            return []
        time.sleep(0.2)
    return group_alive(pgid)


def _kill_group(pgid: int):
    try:
        os.killpg(pgid, signal.SIGKILL)
    except OSError:
        pass


#: (name, when to signal): seconds after the start, or an event in the run folder
INSTANTS = [("interpreter", 0.05), ("imports", 0.4), ("composition", 1.0),
            ("task start", ".hydra/overrides.yaml"), ("episode", "run.mcap")]


def navexp_catches(pid: int) -> bool:
    """Has navexp's handler been installed (``SigCgt`` in /proc: it installs SIGTERM, SIGINT, SIGUSR2, SIGHUP
    in this order, and nothing else in the process catches SIGHUP)?"""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) >> (signal.SIGHUP - 1) & 1)
    except OSError:
        pass
    return False


def _due(p, run: Path, t0: float, when) -> bool:
    if isinstance(when, float):
        return time.monotonic() - t0 >= when
    f = run / when
    return f.exists() and (when != "run.mcap" or f.stat().st_size > 20_000)


STOP = [signal.SIGINT, signal.SIGTERM, signal.SIGUSR2, signal.SIGHUP]


@pytest.mark.slow
def test_each_signal_at_any_phase_of_a_run_ends_it_interrupted_with_no_process_left(tmp_path):
    procs = {}
    for sig in STOP:  # all at once (20 processes): the load spreads the instants further
        for name, when in INSTANTS:
            run = tmp_path / f"{sig.name}-{name.replace(' ', '_')}"
            procs[(sig, name)] = (_start([*LONG_RUN, f"hydra.run.dir={run}"], tmp_path), run, when, time.monotonic())
    sent = {}
    try:
        deadline = time.monotonic() + 180
        while len(sent) < len(procs) and time.monotonic() < deadline:
            for (sig, name), (p, run, when, t0) in procs.items():
                if (sig, name) not in sent and _due(p, run, t0, when):
                    assert p.poll() is None, f"{sig.name} {name}: the run ended before its signal (exit {p.returncode})"
                    caught = navexp_catches(p.pid)
                    p.send_signal(sig)
                    sent[(sig, name)] = caught
            time.sleep(0.01)
        assert len(sent) == len(procs), f"never reached: {set(procs) - set(sent)}"
        for (sig, name), (p, run, _when, _t0) in procs.items():
            what = f"{sig.name} during {name}"
            rc = p.wait(timeout=GONE_S + 30)
            left = _wait_group_gone(p.pid, 2.0)
            assert not left, f"{what}: processes left in its group: {left}"
            summary = run / "summary.json"
            # before navexp's first line runs (the interpreter's own start-up, site packages: its handler not
            # installed yet when the signal was sent) the signal's default action applies: killed by it (for
            # SIGINT, Python's KeyboardInterrupt: exit 1 or -2)
            if not sent[(sig, name)] and rc in (-sig, 1 if sig == signal.SIGINT else -sig):
                assert not summary.exists()
                continue
            assert rc == 128 + sig, f"{what}: exit {rc}"
            s = json.loads(summary.read_text())  # the task always starts: the signal only latched
            assert (s["status"], s["finished"], s.get("signal")) == ("interrupted", False, sig.name), (what, s)
            assert s["steps"] < 24_000
    finally:
        for p, *_ in procs.values():
            _kill_group(p.pid)


def _sweep(tmp_path, name, n_jobs=2):
    sd = tmp_path / name
    sd.mkdir()
    out = open(sd.parent / f"{name}.out", "w")  # not a pipe: a worker left alive would hold it open
    p = _start(["-m", *LONG_RUN, "seed=0,1,2", f"hydra.launcher.n_jobs={n_jobs}", f"hydra.sweep.dir={sd}"],
               tmp_path, out)
    return p, sd, out


def _running(sd: Path, n: int):
    return len([m for m in sd.glob("*/run.mcap") if m.stat().st_size > 20_000]) >= n


@pytest.mark.slow
def test_a_signal_or_kill_of_a_local_sweep_leaves_no_worker(tmp_path):
    sweeps = {sig: _sweep(tmp_path, sig.name) for sig in (signal.SIGKILL, signal.SIGUSR2, signal.SIGHUP)}
    try:
        sent = set()
        deadline = time.monotonic() + 180
        while len(sent) < len(sweeps) and time.monotonic() < deadline:
            for sig, (p, sd, _out) in sweeps.items():
                if sig not in sent and _running(sd, 2):
                    workers = [q for q in group_alive(p.pid) if q != p.pid]
                    assert len(workers) == 2, (sig.name, workers)
                    p.send_signal(sig)
                    sent.add(sig)
                assert p.poll() is None or sig in sent, (tmp_path / f"{sig.name}.out").read_text()[-2000:]
            time.sleep(0.1)
        assert len(sent) == len(sweeps), f"never running: {set(sweeps) - sent}"
        for sig, (p, sd, _out) in sweeps.items():
            rc = p.wait(timeout=GONE_S + 30)
            left = _wait_group_gone(p.pid, GONE_S)
            assert not left, f"processes left after {sig.name} of the sweep: {left}"
            assert rc == (-sig if sig == signal.SIGKILL else 128 + sig), (
                sig.name, rc, (tmp_path / f"{sig.name}.out").read_text()[-2000:])
            got = {f.parent.name: json.loads(f.read_text()) for f in sd.glob("*/summary.json")}
            assert len(got) == 2, (sig.name, got.keys())  # the third job never started
            for s in got.values():  # each worker's run ended at its next block, its log closed
                told = signal.SIGTERM if sig == signal.SIGKILL else sig  # a dead launcher's workers: SIGTERM
                assert (s["status"], s["finished"], s.get("signal")) == ("interrupted", False, told.name), s
    finally:
        for p, _sd, out in sweeps.values():
            out.close()
            _kill_group(p.pid)


def test_a_signal_after_the_run_ended_still_exits_128_plus_it(monkeypatch, tmp_path):
    """The last phase (the summary written, the result line printed, the exit): the result stands, the exit
    code says the process was signalled. In-process: a stand-in for Hydra's main runs a real short run, then
    the signal arrives."""
    from navexp.app import signals
    from navexp.app.execute import execute
    from navexp.app.task import cli
    from conftest import compose_config

    monkeypatch.setattr(sys, "argv", ["navexp"])
    monkeypatch.setenv("HYDRA_FULL_ERROR", "0")
    old = signals.catch_early()
    summary = {}
    try:
        def main():
            summary.update(execute(compose_config(*LONG_RUN[:2], "env.t_max_s=0.2"), tmp_path / "run"))
            os.kill(os.getpid(), signal.SIGHUP)  # latched, not delivered as SIGHUP's default (exit)
            time.sleep(0.05)

        with pytest.raises(SystemExit) as e:
            cli(main)
        assert e.value.code == 128 + signal.SIGHUP
        assert summary["status"] == "timeout" and summary["finished"] is True  # the run had ended: its result
        on_disk = json.loads((tmp_path / "run" / "summary.json").read_text())
        assert (on_disk["status"], on_disk["finished"]) == ("timeout", True)
    finally:
        signals.restore(old)
        signals.reset()
