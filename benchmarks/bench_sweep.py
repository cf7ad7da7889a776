"""Benchmark: a paper-scale ablation sweep, parallel efficiency and aggregation time.

    python benchmarks/bench_sweep.py                 # the full 600-run sweep (issue 7), then efficiency
    python benchmarks/bench_sweep.py --quick         # a 24-run version for a smoke test

The sweep is 2 avoiders × 3 trackers × Rule 1 on/off × 5 layouts × 10 seeds
on the fig14 scene (a straight reference with a random unknown obstacle
layout across it). It runs through the real CLI (`python -m navexp.run -m`)
with the joblib launcher. Parallel efficiency compares the same runs on 1
and on 2 workers (by default the whole sweep): efficiency = t(1 worker) / (2 × t(2 workers)).
Aggregation time is that of `analysis.aggregate` over the sweep's summaries.
"""
import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def sweep(dir_, grid, n_jobs, extra=()):
    cmd = [sys.executable, "-m", "navexp.run", "-m", *grid, f"hydra.sweep.dir={dir_}", "hydra/launcher=joblib",
           f"hydra.launcher.n_jobs={n_jobs}", *extra]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if r.returncode != 0:
        sys.stderr.write(r.stderr[-3000:])
        raise SystemExit(f"sweep failed ({r.returncode})")
    n = len(list(Path(dir_).glob("*/summary.json")))
    return dt, n


def interrupted_then_resumed(dir_, grid, n_total):
    """Start the sweep, stop the whole process group (SIGTERM, as a cluster preempts) once half of the runs
    have finished, rerun it into the same folder and check that it completes only the missing runs."""
    cmd = [sys.executable, "-m", "navexp.run", "-m", *grid, f"hydra.sweep.dir={dir_}", "hydra.launcher.n_jobs=2"]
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
    from analysis.aggregate import load_runs  # noqa: PLC0415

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
    ap.add_argument("--efficiency-runs", type=int, default=0,
                    help="runs in the 1-vs-2-worker comparison (0: the whole sweep)")
    a = ap.parse_args()
    seeds = "range(2)" if a.quick else "range(10)"
    layouts = "range(1)" if a.quick else "range(5)"
    grid = [*a.base, "avoider=plain,emotional", f"tracker={a.trackers}", "rule1=true,false",
            f"env.layout.seed={layouts}", f"seed={seeds}"]
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "sweep"
        wall, n = sweep(d, grid, 2)
        print(f"sweep: {n} runs on 2 workers in {wall:.1f} s  ({n / wall:.2f} runs/s)")
        rerun, _ = sweep(d, grid, 2)
        print(f"rerun of the finished sweep (all skipped): {rerun:.1f} s")
        from analysis.aggregate import load_runs, write_tables  # noqa: PLC0415

        t0 = time.perf_counter()
        df = load_runs([d], progress=False)
        write_tables(df, d)
        print(f"aggregation (summaries -> table -> parquet + csv): {len(df)} rows in "
              f"{time.perf_counter() - t0:.2f} s")
        # parallel efficiency: the same sweep on 1 worker (default: the whole paper-scale sweep)
        k = a.efficiency_runs
        if k:
            sub = [*a.base, "avoider=emotional", "tracker=pd", "rule1=true,false",
                   f"env.layout.seed=range({max(1, k // 20)})", "seed=range(10)"]
            t2, _ = sweep(Path(tmp) / "two", sub, 2)
        else:
            sub, t2 = grid, wall
        t1, n1 = sweep(Path(tmp) / "one", sub, 1)
        print(f"parallel efficiency on {n1} runs: 1 worker {t1:.1f} s, 2 workers {t2:.1f} s; "
              f"efficiency t1 / (2 t2) = {t1 / (2 * t2):.2f}")
        interrupted_then_resumed(Path(tmp) / "resumed", grid, n)


if __name__ == "__main__":
    os.environ.setdefault("HYDRA_FULL_ERROR", "1")
    main()
