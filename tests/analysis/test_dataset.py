"""The typed run table (analysis.table) and the incremental dataset across sweeps (analysis.dataset)."""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq

from analysis.aggregate import main as aggregate_main
from analysis.dataset import open_dataset, update_dataset
from analysis.table import SCHEMA_VERSION, build_table, find_runs, read_summary, rows_to_table, summary_row, unify


def _summary(seed, overrides, metrics, config=None, status="ok", **top):
    d = {"status": status, "reason": "test", "finished": True, "seed": seed, "steps": 10, "sim_time_s": 0.05,
         "wall_time_s": 0.01, "overrides": list(overrides) + [f"seed={seed}"], "config_hash": f"h{seed}",
         "started_at": "2026-12-16T06:00:00", "metrics": metrics,
         "config": config or {"seed": seed, "tracker": {"name": "pd", "k1": 10.0},
                              "env": {"start": [0.0, 1.0, 0.5], "obstacles": [{"circles": [[1, 1, 0.1]]}]}}}
    d.update(top)
    return d


def _write(folder: Path, summary) -> Path:
    (folder / ".hydra").mkdir(parents=True, exist_ok=True)
    p = folder / "summary.json"
    p.write_text(summary if isinstance(summary, str) else json.dumps(summary, indent=1))
    return p


def _sweep_a(root: Path):
    """avoider sweep: an int-valued metric, a vector metric, a metric null in every run, a count."""
    for s in range(3):
        for av in ("plain", "emotional"):
            _write(root / "a" / f"avoider={av},seed={s}",
                   _summary(s, [f"avoider={av}"], {"time_to_goal_s": 10 + s, "collisions": s % 2,
                                                  "reached_goal": bool(s), "jump_settling_times_s": [None, 0.5],
                                                  "settling_time_s": None, "plan_status": "ok"},
                            experiment=None, tags=["a"], notes="first"))


def _sweep_b(root: Path):
    """rule1 sweep of another bundle: the same metrics as floats, other metrics, no tags recorded."""
    for s in range(2):
        for r1 in ("true", "false"):
            _write(root / "b" / f"rule1={r1},seed={s}",
                   _summary(s, ["experiment=fig14_rule1", f"rule1={r1}"],
                            {"time_to_goal_s": 9.5 + s, "collisions": 0, "delay_s": 0.25 * s,
                             "lag_after_detour_m": None if s else 0.1, "reached_goal": True}))


def test_two_sweeps_read_as_one_dataset(tmp_path):
    _sweep_a(tmp_path)
    _sweep_b(tmp_path)
    files = []
    for name in ("a", "b"):
        t = build_table([(str(r), str(r.parent)) for r in find_runs(tmp_path / name)])
        pq.write_table(t, tmp_path / f"{name}.parquet")
        files.append(tmp_path / f"{name}.parquet")
    sa, sb = (pq.read_schema(f) for f in files)
    for s in (sa, sb):
        assert s.metadata[b"navexp.table.version"] == str(SCHEMA_VERSION).encode()
        assert not any(pa.types.is_null(f.type) for f in s), s
    shared = set(sa.names) & set(sb.names)
    assert {f"metrics.{m}" for m in ("time_to_goal_s", "collisions", "reached_goal")} <= shared
    assert {n: sa.field(n).type for n in shared} == {n: sb.field(n).type for n in shared}
    assert sa.field("metrics.time_to_goal_s").type == pa.float64()  # ints in a, floats in b
    assert sa.field("metrics.collisions").type == pa.int64()
    assert sa.field("metrics.reached_goal").type == pa.bool_()
    assert sa.field("metrics.settling_time_s").type == pa.float64()  # null in every run, still float64
    assert sa.field("metrics.jump_settling_times_s").type == pa.list_(pa.float64())
    assert sa.field("metrics.plan_status").type == pa.string()
    assert sa.field("config.env.start").type == pa.list_(pa.float64())
    assert sa.field("config.env.obstacles").type == pa.string()
    assert sa.field("tags").type == pa.list_(pa.string()) and sa.field("notes").type == pa.string()
    # pyarrow's own dataset over both files, with the unified schema: every row, every column
    t = pads.dataset([str(f) for f in files], schema=unify([sa, sb])).to_table()
    assert t.num_rows == 10
    rows = t.to_pylist()
    assert {r["experiment"] for r in rows} == {None, "fig14_rule1"}
    assert sum(r["delay_s"] is None and r["avoider"] == "plain" for r in
               [{**r, "delay_s": r["metrics.delay_s"]} for r in rows]) == 3
    assert [r["tags"] for r in rows if r["avoider"]][:1] == [["a"]]
    # and without a schema: the first file's columns, no cast error (shared columns agree)
    assert pads.dataset([str(f) for f in files]).to_table().num_rows == 10


def test_arrow_and_python_typing_agree(tmp_path):
    _sweep_a(tmp_path)
    _sweep_b(tmp_path)
    runs = [(str(r), str(r.parent)) for r in find_runs(tmp_path)]
    fast = build_table(runs)
    slow = rows_to_table([summary_row(Path(r), Path(s), read_summary(Path(r)), os.stat(Path(r) / "summary.json"))
                          for r, s in runs])
    assert fast.schema.equals(slow.schema), (fast.schema, slow.schema)
    def norm(rows):  # JSON text compared as data ([[1, 1, 0.1]] and [[1.0, 1.0, 0.1]] are the same)
        return [{k: json.loads(v) if isinstance(v, str) and v[:1] in "[{" else v for k, v in r.items()}
                for r in rows]

    assert norm(fast.to_pylist()) == norm(slow.to_pylist())


def test_incremental_dataset_reads_only_new_or_changed(tmp_path):
    root = tmp_path / "runs"
    _sweep_a(root / "multirun")
    _write(root / "2026-12-16" / "10-00-00", _summary(7, [], {"time_to_goal_s": 3.0}))  # a single run
    r = update_dataset(root)
    assert (r["runs"], r["read"]) == (7, 7)
    assert update_dataset(root)["read"] == 0
    assert update_dataset(root)["parts_written"] == 0
    _sweep_b(root / "multirun")  # a second sweep: only its 4 runs are read, only its part written
    r = update_dataset(root)
    assert (r["runs"], r["read"], r["parts_written"]) == (11, 4, 1)
    # a changed summary: read again, its row replaced (not duplicated)
    p = root / "multirun" / "a" / "avoider=plain,seed=1" / "summary.json"
    d = json.loads(p.read_text())
    d["metrics"]["time_to_goal_s"] = 99.5
    time.sleep(0.01)
    p.write_text(json.dumps(d))
    r = update_dataset(root)
    assert (r["read"], r["parts_written"]) == (1, 1)
    t = open_dataset(root / "_dataset").to_table().to_pylist()
    assert len(t) == 11 and len({x["run_dir"] for x in t}) == 11
    assert [x["metrics.time_to_goal_s"] for x in t if x["run_dir"].endswith("avoider=plain,seed=1")] == [99.5]
    # a corrupt summary is a row with status unreadable; a deleted run leaves the dataset
    (root / "multirun" / "b" / "rule1=true,seed=0" / "summary.json").write_text('{"status": "ok", "metr')
    import shutil

    shutil.rmtree(root / "multirun" / "b" / "rule1=false,seed=1")
    r = update_dataset(root)
    t = open_dataset(root / "_dataset").to_table().to_pylist()
    assert len(t) == 10
    bad = [x for x in t if x["run_dir"].endswith("rule1=true,seed=0")]
    assert bad[0]["status"] == "unreadable" and bad[0]["valid"] is False


def test_a_column_that_widens_rewrites_the_old_part(tmp_path):
    root = tmp_path / "runs"
    _write(root / "s1" / "k=1", _summary(0, ["tracker.k3=1"], {"x": 1.0}, config={"tracker": {"k3": 1}}))
    update_dataset(root)
    _write(root / "s2" / "k=1.5", _summary(0, ["tracker.k3=1.5"], {"x": 1.0}, config={"tracker": {"k3": 1.5}}))
    update_dataset(root)
    ds = open_dataset(root / "_dataset")
    assert ds.schema.field("config.tracker.k3").type == pa.float64()
    for f in (root / "_dataset").glob("part-*.parquet"):
        assert pq.read_schema(f).field("config.tracker.k3").type == pa.float64()
    assert sorted(ds.to_table().column("config.tracker.k3").to_pylist()) == [1.0, 1.5]


def test_aggregate_cli_on_a_root(tmp_path, capsys):
    root = tmp_path / "runs"
    _sweep_a(root)
    _sweep_b(root)
    assert aggregate_main([str(root), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "10 runs, 10 summaries read" in out and (root / "_dataset" / "_schema.json").exists()
    assert aggregate_main([str(root), "--quiet"]) == 0
    assert "10 runs, 0 summaries read" in capsys.readouterr().out
    # a misspelt --by / --metrics: one line naming the valid names, exit 2
    assert aggregate_main([str(root), "--quiet", "--by", "rul1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'rul1'" in err[0] and "rule1" in err[0]
    assert aggregate_main([str(root), "--quiet", "--metrics", "delay"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'delay'" in err[0] and "delay_s" in err[0]
    empty = tmp_path / "empty"
    empty.mkdir()
    assert aggregate_main([str(empty)]) == 2
    assert not any(empty.iterdir())  # nothing written


def test_hostile_types_go_through_the_safe_reader(tmp_path):
    """A summary that parses but has fields of the wrong type never makes a valid row."""
    good = _summary(0, [], {"x": 1.0})
    for i, bad in enumerate(({"finished": "true"}, {"steps": -5}, {"overrides": [3]}, {"metrics": [1, 2]})):
        _write(tmp_path / "s" / f"bad{i}", dict(good, **bad))
    _write(tmp_path / "s" / "good", good)
    t = build_table([(str(r), str(r.parent)) for r in find_runs(tmp_path / "s")]).to_pylist()
    valid = {r["job"]: r["valid"] for r in t}
    assert valid == {"bad0": False, "bad1": False, "bad2": False, "bad3": False, "good": True}, t
