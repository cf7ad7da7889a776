"""How long a run or a report takes to end after SIGTERM / SIGINT (issue 17: within 1 s).

    python benchmarks/bench_signals.py [--repeat 3]

Three phases, each signalled in the middle of its work, the time from the signal to the process's end
printed per phase and signal (median of ``--repeat``):

- planner training: ``python -m navexp.run planner.max_epochs=10000000 planner.mse_goal=1e-300
  cache_dir=null`` (training that would run for hours), signalled after 2.5 s of its CPU time;
- the step loop: a long episode (``env=empty planner=straight tracker.v_r=0.0002 env.t_max_s=600``),
  signalled once its log holds 50 kB;
- ``analysis.report`` over 6 synthetic bundles (figures), signalled at its "sections 2/" line.

Run it on an idle machine for the figures; under load the numbers grow with the load (say which).
"""
from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def _cpu_s(pid: int) -> float:
    f = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(f[11]) + int(f[12])) / os.sysconf("SC_CLK_TCK")


def _end_after(p: subprocess.Popen, sig) -> float:
    t = time.monotonic()
    p.send_signal(sig)
    p.wait(120)
    return time.monotonic() - t


def planner(tmp: Path, sig) -> float:
    run = tmp / "plan"
    p = subprocess.Popen([sys.executable, "-m", "navexp.run", "planner.max_epochs=10000000",
                          "planner.mse_goal=1e-300", "cache_dir=null", f"hydra.run.dir={run}"],
                         cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not (run / "run.mcap").exists():
        time.sleep(0.05)
    c0 = _cpu_s(p.pid)
    while _cpu_s(p.pid) < c0 + 2.5:
        time.sleep(0.05)
    return _end_after(p, sig)


def steps(tmp: Path, sig) -> float:
    run = tmp / "steps"
    p = subprocess.Popen([sys.executable, "-m", "navexp.run", "env=empty", "planner=straight",
                          "tracker.v_r=0.0002", "env.t_max_s=600", f"hydra.run.dir={run}"],
                         cwd=tmp, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not ((run / "run.mcap").exists() and (run / "run.mcap").stat().st_size > 50_000):
        time.sleep(0.05)
    return _end_after(p, sig)


def report(tmp: Path, sig) -> float:
    sys.path[:0] = [str(REPO), str(REPO / "tests")]
    from test_signals import _slow_report_input  # noqa: PLC0415 - the tests' synthetic bundles

    runs = tmp / "runs"
    if not runs.exists():
        _slow_report_input(runs)
    p = subprocess.Popen([sys.executable, "-m", "analysis.report", str(runs), "-o", str(tmp / "rep"), "--no-logs"],
                         cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    for line in p.stderr:
        if line.startswith("sections 2/"):
            break
    return _end_after(p, sig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    for name, fn in (("planner training", planner), ("step loop", steps), ("analysis.report", report)):
        for sig in (signal.SIGTERM, signal.SIGINT):
            with tempfile.TemporaryDirectory() as d:
                ts = [fn(Path(d), sig) for _ in range(args.repeat)]
            print(f"{name:17s} {sig.name:7s}: signal to exit {statistics.median(ts):.3f} s "
                  f"(median of {len(ts)}; {', '.join(f'{t:.3f}' for t in ts)})", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
