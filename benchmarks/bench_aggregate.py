"""Incremental run dataset (`python -m analysis.aggregate ROOT`): from scratch, nothing new, 100 new runs.

    python benchmarks/bench_aggregate.py [--runs 10000] [--sweeps 20] [--summary PATH]

Writes ``--runs`` summary.json files (a real summary, default one produced here by a short episode, with
its seed, overrides and metrics varied per run) into ``--sweeps`` sweep folders plus a folder of single
runs under a temporary root, then times ``analysis.dataset.update_dataset``: from scratch, again with
nothing changed, after 100 new runs in a new sweep, and after 100 changed summaries. Prints the machine
load (the targets: from scratch <= 5 s, 100 new <= 1 s, on the 2-core machine).
"""
from __future__ import annotations

import argparse
import json
import os
import random
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from analysis.dataset import open_dataset  # noqa: E402
from analysis.dataset import update_dataset as _update  # noqa: E402


def update_dataset(root):
    """The update, with the process's CPU time (all threads) beside the wall time."""
    c0 = time.process_time()
    r = _update(root)
    r["seconds"] = f"{r['seconds']:.2f} s wall, {time.process_time() - c0:.2f} s CPU"
    return r


def _real_summary(tmp: Path) -> dict:
    from omegaconf import OmegaConf

    from navexp.app.execute import execute
    from navexp.config.schema import Config

    ov = ["seed=0", "env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]"]
    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), OmegaConf.from_dotlist(ov)))
    execute(cfg, tmp / "one", ov)
    return json.loads((tmp / "one" / "summary.json").read_text())  # as the run layer writes it (strict JSON)


def _write(folder: Path, base: dict, i: int, rng: random.Random, overrides):
    s = dict(base)
    s["seed"] = i
    s["overrides"] = list(overrides) + [f"seed={i}"]
    s["metrics"] = {k: (v * (1 + 0.1 * rng.random()) if isinstance(v, float) else v)
                    for k, v in (base.get("metrics") or {}).items()}
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(s))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--sweeps", type=int, default=20)
    ap.add_argument("--summary", default=None, help="a summary.json to copy (default: run one episode)")
    a = ap.parse_args()
    rng = random.Random(0)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        base = json.loads(Path(a.summary).read_text()) if a.summary else _real_summary(tmp)
        root = tmp / "runs"
        per = a.runs // (a.sweeps + 1)
        k = 0
        for s in range(a.sweeps):
            for j in range(per):
                _write(root / "multirun" / f"sweep{s:03d}" / f"avoider={'plain' if j % 2 else 'emotional'},seed={j}",
                       base, j, rng, [f"avoider={'plain' if j % 2 else 'emotional'}", f"tracker.k1={s + 1}"])
                k += 1
        while k < a.runs:  # single runs: runs/<date>/<time>/
            _write(root / "2026-12-16" / f"10-00-{k:06d}", base, k, rng, [])
            k += 1
        base.setdefault("tags", ["bench"])
        base.setdefault("notes", "")
        size = len(json.dumps(base))
        print(f"{k} summaries of {size / 1024:.1f} KiB in {a.sweeps} sweeps + one folder of single runs")
        print(f"load average before: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} on {os.cpu_count()} cores")
        r = update_dataset(root)
        print(f"from scratch: {r['read']} summaries read, {r['parts_written']} parts, {r['seconds']}")
        r = update_dataset(root)
        print(f"nothing changed: {r['read']} read, {r['parts_written']} parts written, {r['seconds']}")
        for j in range(100):
            _write(root / "multirun" / "new" / f"seed={j}", base, j, rng, ["avoider=plain"])
        r = update_dataset(root)
        print(f"100 new runs (a new sweep): {r['read']} read, {r['parts_written']} parts written, "
              f"{r['seconds']}")
        time.sleep(0.01)
        for j in range(100):
            _write(root / "multirun" / "sweep000" / f"avoider={'plain' if j % 2 else 'emotional'},seed={j}",
                   base, j + 1000, rng, ["avoider=plain", "tracker.k1=1.5"])
        r = update_dataset(root)
        print(f"100 changed summaries in one sweep of {per}: {r['read']} read, {r['parts_written']} parts "
              f"written, {r['seconds']}")
        t0 = time.perf_counter()
        t = open_dataset(root / "_dataset").to_table()
        print(f"read back as one dataset: {t.num_rows} rows x {t.num_columns} columns in "
              f"{time.perf_counter() - t0:.2f} s")
        print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
