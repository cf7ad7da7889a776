"""Benchmark: simulated steps per second of the default episode, logging on and off.

    python benchmarks/bench_episode.py [--repeat N] [overrides ...]

Composes the same config as ``python -m navexp.run [overrides]`` and runs it
in-process (one core), once with the MCAP log written to a temporary folder
and once with logging off; prints steps/s for each and their ratio.
"""
import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("overrides", nargs="*")
    a = ap.parse_args()
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    from navexp import app  # noqa: F401
    from navexp.config import validate

    with initialize_config_dir(config_dir=str(REPO / "conf"), version_base="1.3"):
        cfg = compose("config", overrides=a.overrides)
    base = OmegaConf.to_object(cfg)
    validate(base)
    rows = {}
    for log in (False, True):
        best = None
        for _ in range(a.repeat):
            c = OmegaConf.to_object(cfg)
            c.log.enabled = log
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                s = app.execute(c, Path(tmp), a.overrides)
                dt = time.perf_counter() - t0
            rate = s["steps"] / dt
            best = rate if best is None or rate > best else best
        rows[log] = (s["steps"], best, s["status"])
    print(f"episode: overrides={a.overrides or '(default)'} steps={rows[True][0]} status={rows[True][2]}")
    print(f"steps/s logging off : {rows[False][1]:10.0f}")
    print(f"steps/s logging on  : {rows[True][1]:10.0f}")
    print(f"logging overhead    : {rows[False][1] / rows[True][1] - 1:10.1%}  (wall time on / off - 1)")


if __name__ == "__main__":
    sys.exit(main())
