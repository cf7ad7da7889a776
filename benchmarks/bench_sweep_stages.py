"""Benchmark: where a sweep job's time goes, stage by stage, inside navexp_local's worker (CPU and wall per job).

    python benchmarks/bench_sweep_stages.py              # 48 jobs of the bench_sweep.py grid on 1 worker
    python benchmarks/bench_sweep_stages.py --seeds 1    # 24 jobs
    python benchmarks/bench_sweep_stages.py --skipped    # + the same jobs rerun, all skipped

Runs ``python -m navexp.run -m ...`` in this process with timers wrapped around the stages of a job in every
forked worker (the launcher's composition, navexp's lean ``run_job``, the task, ``execute`` and its parts, the
episode's set-up and its step loop) and prints each stage's CPU and wall milliseconds per job, summed over the
workers. Stages nest (``run_job_lean`` holds the task, which holds ``execute``...); ``outside the step loop``
is the worker's time less the step loop's (``_run_compiled`` / ``_run_general``; in a tree whose loop is inline in
``run_episode``: the episode less its set-up, ``_world_and_path`` and ``_period_parts``). Works on any navexp tree whose functions carry these names (a stage
that a tree does not have is left out), so the same script times an older checkout:
``cd OLD && OLD_PYTHON /path/to/bench_sweep_stages.py``.
"""
import argparse
import collections
import functools
import json
import multiprocessing.process as mpp
import os
import runpy
import sys
import tempfile
import time
from pathlib import Path

ACC = collections.defaultdict(lambda: [0, 0.0, 0.0])
OUT = None


def _timed(name, f):
    @functools.wraps(f)
    def w(*a, **k):
        c0, w0 = time.process_time(), time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            r = ACC[name]
            r[0] += 1
            r[1] += time.process_time() - c0
            r[2] += time.perf_counter() - w0
    return w


def _patch(obj, attr, name=None):
    if hasattr(obj, attr):
        setattr(obj, attr, _timed(name or attr, getattr(obj, attr)))


_run_process = mpp.BaseProcess.run


def _worker_run(self):
    """A forked worker's run, with the stage timers put in first (the launcher's own module: its target's)."""
    g = self._target.__globals__
    c0, w0 = time.process_time(), time.perf_counter()
    try:
        import navexp.app.execute as ex  # noqa: PLC0415
        import navexp.app.task as task  # noqa: PLC0415
        import navexp.episode.loop as loop  # noqa: PLC0415

        for a in ("compose", "compose_pair"):
            _patch(g["JobComposer"], a, "launcher: compose")
        run_ = g["_run"]
        _patch(run_, "run_job_lean", "launcher: run_job_lean")
        _patch(run_, "task_config", "launcher: task config copy")
        _patch(run_, "to_yaml", "launcher: .hydra/*.yaml text")
        _patch(run_, "configure_log", "launcher: job logging set-up")
        for a in ("_checked_input", "_run_in_folder", "completed_summary"):
            _patch(task, a, f"task: {a}")
        task.execute = _timed("execute", task.execute)
        for a in ("_validated", "_mark_started", "_open_log", "_run_episode", "write_json_atomic"):
            _patch(ex, a, f"execute: {a}")
        for a in ("run_episode", "_world_and_path", "layout_obstacles", "_plan", "_period_parts", "_run_compiled",
                  "_run_general"):
            _patch(loop, a, f"episode: {a}")
        _run_process(self)
    finally:
        ACC["worker"] = [1, time.process_time() - c0, time.perf_counter() - w0]
        with open(os.path.join(OUT, f"stages_{os.getpid()}.json"), "w") as f:
            json.dump(dict(ACC), f)


def main():
    global OUT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--layouts", type=int, default=2)
    ap.add_argument("--skipped", action="store_true", help="also rerun the finished jobs (all skipped)")
    a = ap.parse_args()
    grid = ["experiment=fig14_rule1", "env.layout.kind=field", "avoider=plain,emotional", "tracker=pd,rbf_rls,oracle",
            "rule1=true,false", f"env.layout.seed=range({a.layouts})", f"seed=range({a.seeds})",
            "hydra.launcher.n_jobs=1", "hydra.launcher.progress=none"]
    tmp = tempfile.mkdtemp(prefix="navexp-stages-")
    passes = ["fresh"] + (["skipped"] if a.skipped else [])
    import navexp  # noqa: PLC0415

    print(f"navexp from {Path(navexp.__file__).parent}; {os.cpu_count()} cores; load {os.getloadavg()[0]:.1f}",
          flush=True)
    mpp.BaseProcess.run = _worker_run
    for what in passes:
        OUT = os.path.join(tmp, what)
        os.makedirs(OUT)
        pid = os.fork()  # each pass in its own process: Hydra runs once per process
        if pid == 0:
            sys.argv = ["navexp.run", "-m", *grid, f"hydra.sweep.dir={tmp}/sweep"]
            sys.stdout = open(os.devnull, "w")
            try:
                runpy.run_module("navexp.run", run_name="__main__", alter_sys=True)
            except SystemExit:
                pass
            os._exit(0)
        os.waitpid(pid, 0)
        acc = collections.defaultdict(lambda: [0, 0.0, 0.0])
        for f in Path(OUT).glob("stages_*.json"):
            for k, v in json.loads(f.read_text()).items():
                for i in range(3):
                    acc[k][i] += v[i]
        n = acc["launcher: run_job_lean"][0] or acc["execute"][0] or 1
        if "episode: _run_compiled" in acc or "episode: _run_general" in acc:
            loop = [acc["episode: _run_compiled"][i] + acc["episode: _run_general"][i] for i in (1, 2)]
        else:  # a tree whose step loop is inline in run_episode: the episode less its set-up
            loop = [acc["episode: run_episode"][i] - acc["episode: _world_and_path"][i]
                    - acc["episode: _period_parts"][i] for i in (1, 2)]
        acc["step loop"] = [n, *loop]
        loop_cpu, loop_wall = loop
        acc["outside the step loop"] = [n, acc["worker"][1] - loop_cpu, acc["worker"][2] - loop_wall]
        print(f"\n{what}: {n} jobs, load {os.getloadavg()[0]:.1f}; ms per job")
        print(f"| {'stage':36s} | {'CPU':>7s} | {'wall':>7s} |\n|---|---:|---:|")
        for k, v in sorted(acc.items(), key=lambda kv: -kv[1][1]):
            print(f"| {k:36s} | {1000 * v[1] / n:7.1f} | {1000 * v[2] / n:7.1f} |")


if __name__ == "__main__":
    main()
