"""Benchmark: a paper-scale ablation sweep: launcher overhead, steps/s inside the runs, Slurm, aggregation.

    python benchmarks/bench_sweep.py                      # the 600-run sweep (navexp_local, 2 workers)
    python benchmarks/bench_sweep.py --quick              # a 24-run version for a smoke test
    python benchmarks/bench_sweep.py --seeds 2            # 120 runs (2 seeds per cell instead of 10)
    python benchmarks/bench_sweep.py --slurm 300          # also on the Slurm cluster, 300 runs per task
    python benchmarks/bench_sweep.py --launcher joblib    # Hydra's plain joblib plugin, for comparison
    python benchmarks/bench_sweep.py --efficiency --resume  # + 1-vs-2-worker efficiency, interrupted-then-resumed
    python benchmarks/bench_sweep.py --plant              # + the plant alone on the runs' own inputs (its floor)

The sweep is 2 avoiders x 3 trackers x Rule 1 on/off x 5 layouts x 10 seeds on the fig14 scene (a straight
reference with a random unknown obstacle layout across it), through the real CLI (`python -m navexp.run -m`).
Printed:
- overhead = (workers x sweep wall) / sum of the runs' `wall_time_s`; 1.0 would be a launcher that costs
  nothing. A run's `wall_time_s` (summary.json) covers navexp.app.execute.execute from the semantic validation to the
  closed log and the saved plan: the started-summary write, MCAP set-up and close, the planner (cache read),
  the step loop, `plan.npz`; not the launcher's composition of the job, Hydra's `.hydra/` files, the
  skip-completed check, nor the final summary write.
- steps/s inside the runs = sum of steps / sum of `wall_time_s` (the per-run fixed costs lower it).
- CPU of the whole sweep (the launcher and its workers, from getrusage of the finished child) and steps per
  CPU second of it: less sensitive to other jobs on the machine than the wall-clock figures (not zero: two
  busy hyperthreads slow each other's instructions too).
- the load average before and after: this machine is shared; a figure taken with a load above the core count
  is marked UNDER LOAD.
"""
import argparse
import json
import os
import re
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
#: the run layer's log line at the end of an episode (navexp.app.execute):
#: "episode: ...; N steps, T s simulated, W s wall"
EPISODE_LINE = re.compile(r"episode: .*; \d+ steps, [0-9.e+-]+ s simulated, ([0-9.e+-]+) s wall")


def sweep(dir_, grid, n_jobs, launcher="navexp_local", extra=()):
    """Run the sweep; (wall s, runs, sum of wall_time_s, sum of steps, exit code, CPU s of the sweep)."""
    cmd = [sys.executable, "-m", "navexp.run", "-m", *grid, f"hydra.sweep.dir={dir_}", f"hydra/launcher={launcher}",
           *extra]
    if launcher in ("navexp_local", "joblib"):
        cmd.append(f"hydra.launcher.n_jobs={n_jobs}")
    cpu0 = _children_cpu()
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    cpu_s = _children_cpu() - cpu0
    if r.returncode not in (0, 3):
        sys.stderr.write(r.stderr[-3000:])
        raise SystemExit(f"sweep failed ({r.returncode})")
    wall = steps = 0.0
    n = 0
    for f in Path(dir_).glob("*/summary.json"):
        s = json.loads(f.read_text())
        n += 1
        wall += s.get("wall_time_s") or 0.0
        steps += s.get("steps") or 0
    return dt, n, wall, steps, r.returncode, cpu_s


def episode_wall(dir_):
    """The episodes' own wall time summed over the sweep's runs (set-up + step loop, from each run.log's last
    episode line), and how many runs logged one."""
    total, n = 0.0, 0
    for log in Path(dir_).glob("*/run.log"):
        m = EPISODE_LINE.findall(log.read_text())
        if m:
            total += float(m[-1])
            n += 1
    return total, n


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)  # waited-for children and, through them, their workers
    return ru.ru_utime + ru.ru_stime


def load() -> str:
    one, five, _ = os.getloadavg()
    cores = os.cpu_count() or 1
    return f"load {one:.1f}/{five:.1f} on {cores} cores" + (" UNDER LOAD" if one > cores else "")


WALL_TIME_COVERS = ("a run's wall_time_s covers navexp.app.execute.execute from the semantic validation to the "
                    "closed log and the saved plan (started-summary write, MCAP set-up and close, planning, step loop, "
                    "plan.npz); not the job's composition, Hydra's .hydra/ files, the skip-completed check, the "
                    "final summary write")


def report(what, dt, n, wall, steps, workers, before, cpu_s=None, dir_=None):
    cpu = (f"; CPU of the whole sweep {cpu_s:.1f} s = {steps / cpu_s:,.0f} steps per CPU second"
           if cpu_s else "")
    ep_wall, ep_n = episode_wall(dir_) if dir_ is not None else (0.0, 0)
    ep = (f"; the episodes themselves (set-up + step loop, run.log): {steps / ep_wall:,.0f} steps/s, so the "
          f"runs' fixed costs outside the episode are {1000 * (wall - ep_wall) / n:.0f} ms per run"
          if ep_n == n and ep_wall > 0 else "")
    print(f"{what}: {n} runs in {dt:.1f} s on {workers} workers ({n / dt:.2f} runs/s); "
          f"sum of run wall_time_s {wall:.1f} s; overhead (workers x wall) / sum = {workers * dt / wall:.2f}; "
          f"{steps / wall:,.0f} steps/s inside the runs ({steps:,.0f} steps){ep}{cpu} [{before} -> {load()}]")


def interrupted_then_resumed(dir_, grid, n_total):
    """Start the sweep, stop the whole process group (SIGTERM, as a cluster preempts) once half of the runs
    have finished, rerun it into the same folder and check that it completes only the missing runs."""
    cmd = [sys.executable, "-m", "navexp.run", "-m", *grid, f"hydra.sweep.dir={dir_}", "hydra.launcher.n_jobs=2",
           "hydra.launcher.progress=none"]
    p = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)

    def finished():
        n = 0
        for f in Path(dir_).glob("*/summary.json"):
            try:
                n += bool(json.loads(f.read_text()).get("finished"))
            except ValueError:
                pass
        return n

    while p.poll() is None and finished() < n_total // 2:
        time.sleep(0.2)
    os.killpg(p.pid, signal.SIGTERM)
    p.wait()
    done_before = finished()
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    skipped = r.stdout.count("skipped, already finished")
    from navexp.analysis.aggregate import load_runs  # noqa: PLC0415

    df = load_runs([Path(dir_)], progress=False)
    dup = int(df["run_dir"].duplicated().sum()) if "run_dir" in df.columns else int(df.index.duplicated().sum())
    ok = int((df["status"] == "ok").sum()) if "status" in df.columns else -1
    print(f"interrupted at {done_before}/{n_total} finished; resumed in {dt:.1f} s: {skipped} skipped, "
          f"{n_total - skipped} run; table {len(df)} rows, {dup} duplicated, exit {r.returncode}, "
          f"statuses {df['status'].value_counts().to_dict() if 'status' in df.columns else '?'} ({ok} ok)")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="24 runs instead of 600")
    ap.add_argument("--base", nargs="*", default=["experiment=fig14_rule1", "env.layout.kind=field"],
                    help="overrides shared by every run")
    ap.add_argument("--trackers", default="pd,rbf_rls,oracle")
    ap.add_argument("--seeds", type=int, default=10, help="run seeds per cell (10: the 600-run sweep)")
    ap.add_argument("--launcher", default="navexp_local", help="navexp_local (default) or joblib")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--slurm", type=int, default=0, metavar="K",
                    help="also run the sweep on hydra/launcher=slurm with runs_per_task=K (needs a cluster)")
    ap.add_argument("--efficiency", action="store_true", help="also run it on 1 worker (parallel efficiency)")
    ap.add_argument("--resume", action="store_true", help="also interrupt it half-way and resume it")
    ap.add_argument("--plant", action="store_true",
                    help="also replay the plant alone on the sweep's logged inputs (bench_sweep_plant.py): the floor "
                         "of its CPU")
    ap.add_argument("--extra", nargs="*", default=[], metavar="OVERRIDE",
                    help="Hydra overrides of the launcher, e.g. hydra.launcher.lean_jobs=false (Hydra's run_job)")
    a = ap.parse_args()
    seeds = "range(2)" if a.quick else f"range({a.seeds})"
    layouts = "range(1)" if a.quick else "range(5)"
    grid = [*a.base, "avoider=plain,emotional", f"tracker={a.trackers}", "rule1=true,false",
            f"env.layout.seed={layouts}", f"seed={seeds}"]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "sweep"
        before = load()
        print(WALL_TIME_COVERS)
        dt, n, wall, steps, rc, cpu_s = sweep(d, grid, a.workers, a.launcher, a.extra)
        report(f"sweep ({a.launcher}{' ' + ' '.join(a.extra) if a.extra else ''})", dt, n, wall, steps, a.workers,
               before, cpu_s, d)
        local_dt = dt
        if a.plant:
            r = subprocess.run([sys.executable, str(REPO / "benchmarks" / "bench_sweep_plant.py"), str(d)],
                               capture_output=True, text=True)
            sys.stdout.write(r.stdout)
            m = re.search(r"this tree\): ([0-9.]+) CPU s", r.stdout)
            if r.returncode or not m:  # (exit 1: a run's replay was not its logged trajectory bit for bit)
                sys.stderr.write(r.stderr[-3000:])
                raise SystemExit("bench_sweep_plant.py failed")
            plant = float(m.group(1))
            print(f"the plant alone is {100 * plant / cpu_s:.0f} % of the sweep's CPU ({plant:.1f} of {cpu_s:.1f} s); "
                  f"on {a.workers} workers no sweep of these runs takes less than {plant / a.workers:.1f} s")
        before = load()
        rerun, *_ = sweep(d, grid, a.workers, a.launcher, a.extra)
        print(f"rerun of the finished sweep (all skipped): {rerun:.1f} s [{before} -> {load()}]")
        from navexp.analysis.aggregate import load_runs, write_tables  # noqa: PLC0415

        t0 = time.perf_counter()
        df = load_runs([d], progress=False)
        write_tables(df, d)
        print(f"aggregation (summaries -> table -> parquet + csv): {len(df)} rows in "
              f"{time.perf_counter() - t0:.2f} s")
        if a.slurm:
            before = load()
            dt, n, wall, steps, rc, _ = sweep(Path(tmp) / "slurm", grid, a.workers, "slurm",
                                           [f"hydra.launcher.runs_per_task={a.slurm}", "hydra.launcher.timeout_min=60"])
            report(f"Slurm, runs_per_task={a.slurm}", dt, n, wall, steps, a.workers, before, dir_=Path(tmp) / "slurm")
            print(f"Slurm / local sweep time: {dt / local_dt:.2f}")
        if a.efficiency:
            before = load()
            t1, n1, *_ = sweep(Path(tmp) / "one", grid, 1, a.launcher)
            print(f"parallel efficiency on {n1} runs: 1 worker {t1:.1f} s, {a.workers} workers {local_dt:.1f} s; "
                  f"t1 / (workers t2) = {t1 / (a.workers * local_dt):.2f} [{before} -> {load()}]")
        if a.resume:
            interrupted_then_resumed(Path(tmp) / "resumed", grid, n)


if __name__ == "__main__":
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")
    main()
