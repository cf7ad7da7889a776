"""Same config and seed → identical logged payloads (issue 8, part 3).

Compared: the raw protobuf bytes and log times of every ``/state`` message (and, as a stronger check,
of every message on every channel), for two runs in one process, two separate processes, and the
basic and joblib launchers. A different seed must change ``/state`` (the disturbance is drawn from
the run's generator), so the comparison is not vacuous.
"""
from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from conftest import run_cli

from navexp.app.execute import execute
from navexp.config.schema import Config

SCENE = ["env.start=[0.0,2.0,0.0]", "env.goal=[0.4,1.9]", "env.obstacles=[{circles:[[0.3,2.15,0.04]]}]"]


def payloads(path: Path):
    """{topic: [(log_time, publish_time, data bytes), ...]} in file order."""
    out = {}
    with open(path, "rb") as fh:
        for _schema, channel, msg in make_reader(fh).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((msg.log_time, msg.publish_time, bytes(msg.data)))
    return out


def _cfg(seed):
    cfg = Config()
    cfg.env.start = [0.0, 2.0, 0.0]
    cfg.env.goal = [0.4, 1.9]
    cfg.seed = seed
    return cfg


def test_same_seed_same_state_bytes_in_one_process(tmp_path):
    a = execute(_cfg(7), tmp_path / "a")
    b = execute(_cfg(7), tmp_path / "b")
    c = execute(_cfg(8), tmp_path / "c")
    assert a["status"] == b["status"] == "ok"
    pa, pb, pc = (payloads(tmp_path / n / "run.mcap") for n in "abc")
    assert len(pa["/state"]) == a["steps"] > 100
    assert pa["/state"] == pb["/state"]
    assert pa == pb  # every channel
    assert pc["/state"] != pa["/state"]  # another seed, another disturbance sequence


def _only(root: Path, pattern: str) -> Path:
    found = sorted(root.glob(pattern))
    assert len(found) == 1, found
    return found[0]


@pytest.mark.slow
def test_same_seed_same_state_bytes_across_processes_and_launchers(tmp_path):
    args = [*SCENE, "seed=11"]
    runs = {}
    for name in ("proc1", "proc2"):
        r = run_cli([*args, f"hydra.run.dir={tmp_path / name}"], tmp_path, timeout=180)
        assert r.returncode == 0, r.stderr
        runs[name] = tmp_path / name / "run.mcap"
    for launcher in ("basic", "joblib", "navexp_local"):
        r = run_cli(["-m", *args, f"hydra/launcher={launcher}", f"hydra.sweep.dir={tmp_path / launcher}"], tmp_path,
                    timeout=180)
        assert r.returncode == 0, r.stderr
        runs[launcher] = _only(tmp_path / launcher, "*/run.mcap")
    summaries = {k: json.loads((p.parent / "summary.json").read_text()) for k, p in runs.items()}
    statuses = {s["status"] for s in summaries.values()}
    assert len(statuses) == 1 and statuses <= {"ok", "timeout", "collision"}, statuses
    assert len({s["config_hash"] for s in summaries.values()}) == 1  # the same resolved config
    ref = payloads(runs["proc1"])
    assert len(ref["/state"]) == summaries["proc1"]["steps"] > 100
    for name in ("proc2", "basic", "joblib", "navexp_local"):
        other = payloads(runs[name])
        assert other["/state"] == ref["/state"], name
        assert other == ref, name  # every channel, every byte
