"""Run every paper bundle's sweep, then the report (the driver behind scripts/reproduce_paper.sh).

    scripts/reproduce_paper.sh [OUT] [--plan] [--markdown]

Each bundle ``conf/experiment/<name>.yaml`` holds its sweep in ``hydra.sweeper.params``; this script reads
them (it passes no sweep of its own), counts the runs of every sweep up front, runs the sweeps one after
another (``python -m navexp.run -m experiment=<name> hydra.sweep.dir=OUT/<name>``) and shows the progress
over all of them: "sweep k of N", runs done of the total, failures, elapsed time and the time left
estimated from the runs finished so far in this invocation. On a terminal the progress is one line that
updates in place; otherwise a line a minute. OUT (default ``runs/paper/<date>_<time>``) is resolved from
the caller's working folder. ``--plan`` prints the sweeps and their run counts and runs nothing
(``--markdown``: as the README's table).

Environment: EXPERIMENTS (names or prefixes, default every fig* bundle), SEEDS (replaces every ``range(..)``
of the bundles' sweeps by ``range(SEEDS)``), JOBS (joblib n_jobs, default -1 = all cores), EXTRA (more
overrides, space separated), NO_REPORT=1 (skip the report), PYTHON (the interpreter; the .sh wrapper).
"""
from __future__ import annotations

import datetime as _dt
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Dict, List, Tuple

REPO = Path(__file__).resolve().parents[1]
CONF = REPO / "conf" / "experiment"


def bundle_params(name: str) -> Dict[str, str]:
    """The ``hydra.sweeper.params`` of ``conf/experiment/<name>.yaml`` (key → sweep text), in file order."""
    import yaml

    d = yaml.safe_load((CONF / f"{name}.yaml").read_text()) or {}
    params = ((d.get("hydra") or {}).get("sweeper") or {}).get("params") or {}
    return {str(k): str(v) if not isinstance(v, bool) else str(v).lower() for k, v in params.items()}


def count_runs(params: Dict[str, str]) -> int:
    """Jobs in the sweep: the product of the number of values of each swept key (Hydra's own parser)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    n = 1
    for k, v in params.items():
        (o,) = parser.parse_overrides([f"{k}={v}"])
        n *= len(list(o.sweep_string_iterator())) if o.is_sweep_override() else 1
    return n


def with_seeds(params: Dict[str, str], seeds: str) -> Dict[str, str]:
    if not seeds:
        return dict(params)
    return {k: (f"range({int(seeds)})" if re.fullmatch(r"\s*range\([^)]*\)\s*", v) else v) for k, v in params.items()}


def plan(experiments: str, seeds: str) -> List[Tuple[str, Dict[str, str], int, Dict[str, str]]]:
    """(bundle, its sweep, runs, the overrides this script adds for SEEDS) per bundle selected."""
    out = []
    names = sorted(p.stem for p in CONF.glob("fig*.yaml"))
    for e in experiments.split():
        sel = [n for n in names if n.startswith(e)]
        if not sel:
            print(f"reproduce_paper: WARNING: no conf/experiment/{e}*.yaml; skipping {e}", file=sys.stderr)
        for n in sel:
            if n in [o[0] for o in out]:
                continue
            base = bundle_params(n)
            p = with_seeds(base, seeds)
            out.append((n, p, count_runs(p), {k: v for k, v in p.items() if base.get(k) != v}))
    return out


def _fmt_s(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    s = int(round(s))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else (f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s")


class Progress:
    """Runs done per sweep folder, from the summaries on disk (each summary parsed once per change)."""

    def __init__(self, t0: float):
        self.t0 = t0
        self.seen: Dict[Path, Tuple[float, bool, bool, bool]] = {}  # path -> (mtime, finished, failed, new)

    def scan(self, sweep: Path) -> Tuple[int, int, int]:
        done = failed = new = 0
        for p in sweep.glob("*/summary.json"):
            try:
                st = p.stat()
            except OSError:
                continue
            old = self.seen.get(p)
            if old is None or old[0] != st.st_mtime:
                try:
                    s = json.loads(p.read_text())
                except (OSError, ValueError):
                    continue
                fin = bool(s.get("finished"))
                bad = fin and s.get("status") not in ("ok", "collision", "timeout")
                self.seen[p] = old = (st.st_mtime, fin, bad, st.st_mtime >= self.t0)
            done += old[1]
            failed += old[2]
            new += old[1] and old[3]
        return done, failed, new


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    show_plan = "--plan" in argv
    markdown = "--markdown" in argv
    args = [a for a in argv if a not in ("--plan", "--markdown")]
    if any(a.startswith("-") for a in args) or len(args) > 1:
        print(f"reproduce_paper: error: unknown argument(s) {' '.join(args)}; usage: "
              "scripts/reproduce_paper.sh [OUT] [--plan] [--markdown]", file=sys.stderr)
        return 2
    seeds = os.environ.get("SEEDS", "")
    if seeds and not seeds.isdigit():
        print(f"reproduce_paper: error: SEEDS={seeds!r} is not a whole number", file=sys.stderr)
        return 2
    sweeps = plan(os.environ.get("EXPERIMENTS", "fig"), seeds)
    total = sum(n for _e, _p, n, _a in sweeps)
    if show_plan:
        if markdown:
            print("| bundle | sweep (`hydra.sweeper.params`) | runs |\n|---|---|---|")
            for e, p, n, _a in sweeps:
                print(f"| `{e}` | " + "<br>".join(f"`{k}={v}`" for k, v in p.items()) + f" | {n} |")
            print(f"| all | | {total} |")
        else:
            for k, (e, p, n, _a) in enumerate(sweeps, start=1):
                print(f"sweep {k} of {len(sweeps)}: {e}: {n} runs: " + " ".join(f"{a}={b}" for a, b in p.items()))
            print(f"total: {total} runs")
        return 0
    if not sweeps:
        print("reproduce_paper: error: no bundle selected (EXPERIMENTS)", file=sys.stderr)
        return 2
    out = Path(os.path.abspath(args[0] if args else
                               REPO / "runs" / "paper" / _dt.datetime.now().strftime("%Y-%m-%d_%H-%M-%S")))
    out.mkdir(parents=True, exist_ok=True)
    py = os.environ.get("PYTHON") or sys.executable
    jobs = os.environ.get("JOBS", "-1")
    extra = os.environ.get("EXTRA", "").split()
    tty = sys.stdout.isatty()
    t0 = time.time()
    prog = Progress(t0)
    status = 0
    done_before = 0  # runs done in the sweeps already finished
    last_line = 0.0
    print(f"reproduce_paper: {len(sweeps)} sweeps, {total} runs, output in {out}", flush=True)

    def line(k, e, n, done, failed, new_total):
        el = time.time() - t0
        all_done = done_before + done
        left = el / new_total * max(0, total - all_done) if new_total else math.nan
        return (f"[sweep {k} of {len(sweeps)}: {e}] runs {done}/{n}, all sweeps {all_done}/{total}, "
                f"{failed_total + failed} failed, elapsed {_fmt_s(el)}, time left ~{_fmt_s(left)}")

    failed_total = new_before = 0
    for k, (e, _p, n, add) in enumerate(sweeps, start=1):
        sweep = out / e
        log = out / f"{e}.log"
        cmd = [py, "-m", "navexp.run", "-m", f"experiment={e}", f"hydra.sweep.dir={sweep}",
               f"hydra.launcher.n_jobs={jobs}", *[f"{a}={b}" for a, b in add.items()], *extra]
        print(f"reproduce_paper: sweep {k} of {len(sweeps)}: {e} ({n} runs) -> {sweep}", flush=True)
        with open(log, "w") as fh:
            proc = subprocess.Popen(cmd, cwd=REPO, stdout=fh, stderr=subprocess.STDOUT)
            try:
                while proc.poll() is None:
                    time.sleep(1.0 if tty else 5.0)
                    done, failed, new = prog.scan(sweep)
                    if tty:
                        sys.stdout.write("\r\033[K" + line(k, e, n, done, failed, new_before + new))
                        sys.stdout.flush()
                    elif time.time() - last_line >= 60:
                        print(line(k, e, n, done, failed, new_before + new), flush=True)
                        last_line = time.time()
            except KeyboardInterrupt:
                proc.send_signal(signal.SIGINT)
                proc.wait()
                print(f"\nreproduce_paper: interrupted during {e}; rerun the same command to resume "
                      "(finished runs are skipped)", file=sys.stderr)
                return 130
        rc = proc.returncode
        done, failed, new = prog.scan(sweep)
        msg = line(k, e, n, done, failed, new_before + new)
        print(("\r\033[K" if tty else "") + msg, flush=True)
        done_before += done
        failed_total += failed
        new_before += new
        if rc != 0:
            print(f"reproduce_paper: {e}: the sweep exited with {rc} (see {log})", file=sys.stderr)
            status = 1
    print(f"reproduce_paper: sweeps finished in {_fmt_s(time.time() - t0)}; output in {out}", flush=True)
    if os.environ.get("NO_REPORT", "0") != "1":
        r = subprocess.run([py, "-m", "analysis.report", str(out), "-o", str(out / "report")], cwd=REPO)
        status = status or (1 if r.returncode else 0)
    return status


if __name__ == "__main__":
    sys.exit(main())
