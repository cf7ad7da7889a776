"""The per-record limits of a log (navexp.log.bounds; issue 28 item 5): hostile files that stay under every size
cap yet hold hundreds of thousands of tiny messages, more /state messages than their config's episode can write,
a config YAML of megabytes, or 200,000 metadata records.

Each file is written with the ``mcap`` library's own writer from the records of a real navexp log
(``tests/replay/data``), and goes through every tool that reads a log, each in its own process: replay's figures,
``--animate``, ``--verify``, salvage, and the report's log figures (``analysis.logfigures.read_logs``, beside the
good log, which must still be read). Each must end within 10 s and 1 GiB (the child's peak RSS from ``wait4``),
with exit 2 and one line naming the limit.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

GOOD = Path(__file__).resolve().parents[1] / "replay" / "data" / "release2_empty_pd.mcap"


def _records(path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        r = make_reader(fh)
        s = r.get_summary()
        metas = [(m.name, dict(m.metadata)) for m in r.iter_metadata()]
        msgs = [(ch.id, m.log_time, m.publish_time, m.sequence, m.data) for _s, ch, m in r.iter_messages()]
    return s.schemas, s.channels, metas, msgs


def write_log(dst, *, config_extra="", config_sub=None, extra_metadata=0, state_copies=0, empty_state=0):
    """A copy of the good log by the ``mcap`` writer, with its hostile part added."""
    from mcap.writer import CompressionType, IndexType, Writer

    schemas, channels, metas, msgs = _records(GOOD)
    with open(dst, "wb") as out:
        w = Writer(out, chunk_size=1 << 20, compression=CompressionType.ZSTD,
                   index_types=IndexType.CHUNK | IndexType.METADATA)
        w.start(profile="", library="navexp")
        for name, d in metas:
            if name == "navexp.config":
                y = d["config_yaml"] if config_sub is None else d["config_yaml"].replace(*config_sub)
                d = {"config_yaml": y + config_extra}
            if name != "navexp.result":
                w.add_metadata(name, d)
        for i in range(extra_metadata):
            w.add_metadata(f"x{i}", {"k": "v"})
        sid = {k: w.register_schema(v.name, v.encoding, v.data) for k, v in schemas.items()}
        cid = {k: w.register_channel(v.topic, v.message_encoding, sid[v.schema_id], dict(v.metadata))
               for k, v in channels.items()}
        state = next(k for k, v in channels.items() if v.topic == "/state")
        for c, t, pt, seq, data in msgs:
            w.add_message(cid[c], log_time=t, data=data, publish_time=pt, sequence=seq)
        last = [m for m in msgs if m[0] == state][-1]
        for i in range(state_copies):  # real payloads: they compress as a real log does
            t = last[1] + (i + 1) * 5_000_000
            w.add_message(cid[state], log_time=t, data=last[4], publish_time=t, sequence=i)
        for i in range(empty_state):  # 8 equal records in a row: ~30x compression, under the 64x cap
            t = last[1] + (i // 8) * 5_000_000
            w.add_message(cid[state], log_time=t, data=b"", publish_time=t, sequence=0)
        w.add_metadata("navexp.result", {"status": "ok", "reason": "goal reached", "steps": "50"})
        w.finish()
    return dst


CASES = {  # name -> (writer arguments, what the one line names)
    # its config lets the episode run 10,000 s: the per-chunk limit alone refuses it
    "empty-payload-flood": (dict(empty_state=200_000, config_sub=("t_max_s: 0.25", "t_max_s: 10000.0")),
                            "a flood of tiny messages"),
    "more-state-than-its-episode": (dict(state_copies=400), "more than 52 /state messages"),
    "config-yaml-3MB": (dict(config_extra="".join(f"notes_{i}: {i}\n" for i in range(150_000))),
                        "bytes of YAML (limit 1048576)"),
    "100k-metadata-records": (dict(extra_metadata=100_000), "more than 64 metadata records"),
}


@pytest.fixture(scope="module")
def hostile_logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("record-limits")
    out = {}
    for name, (kw, _why) in CASES.items():
        (d / name).mkdir()
        out[name] = write_log(d / name / "run.mcap", **kw)
    return d, out


# The child's peak RSS is measured by a small wrapper that forks it and reads its rusage (wait4): a child forked
# straight from pytest would inherit pytest's own high-water mark at exec (Linux keeps the old image's peak in
# ru_maxrss), which late in the full suite is above 1 GiB by itself.
WAIT4_WRAP = r"""
import os, subprocess, sys
p = subprocess.Popen(sys.argv[2:])
_pid, status, ru = os.wait4(p.pid, 0)
with open(sys.argv[1], "w") as fh:
    fh.write(str(ru.ru_maxrss))
code = os.waitstatus_to_exitcode(status)
sys.exit(code if code >= 0 else 128 - code)
"""


def _measured(argv, cwd, stdout=None):
    """(exit status, stderr, seconds, peak RSS in bytes) of a child (its own peak, through WAIT4_WRAP); its stdout
    into the list ``stdout`` when given."""
    import tempfile

    t0 = time.perf_counter()
    with tempfile.TemporaryFile("w+") as err, tempfile.TemporaryFile("w+") as so, \
            tempfile.TemporaryDirectory() as td:
        rss_file = os.path.join(td, "maxrss")
        p = subprocess.Popen([sys.executable, "-c", WAIT4_WRAP, rss_file, *argv], cwd=cwd, stdout=so, stderr=err,
                             start_new_session=True)
        try:
            p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)  # the wrapper and the tool
            p.wait()
            return "timeout", "", time.perf_counter() - t0, 0
        err.seek(0)
        so.seek(0)
        if stdout is not None:
            stdout.extend(so.read().splitlines())
        with open(rss_file) as fh:
            rss = int(fh.read()) * 1024
        return p.returncode, err.read(), time.perf_counter() - t0, rss


TOOLS = {
    "replay": lambda f, o: ["-m", "navexp.replay", str(f), "-o", str(o)],
    "replay --verify": lambda f, o: ["-m", "navexp.replay", str(f), "--verify", "--no-figures"],
    "salvage": lambda f, o: ["-m", "navexp.log.salvage", str(f), "-o", str(o) + ".mcap"],
}

LOGFIGURES = r"""
import sys, time
from navexp.analysis.logfigures import read_logs
for run in sys.argv[1:]:
    t0 = time.perf_counter()
    logs, notes = read_logs([run], "test", progress=False)
    print(run, time.perf_counter() - t0, len(logs), "|".join(notes))
"""


@pytest.mark.slow
def test_each_hostile_log_is_refused_by_every_tool_in_time_and_memory(hostile_logs):
    d, logs = hostile_logs
    bad = []
    for name, f in logs.items():
        why = CASES[name][1]
        tools = dict(TOOLS)
        if name == "empty-payload-flood":
            tools["replay --animate"] = lambda f, o: ["-m", "navexp.replay", str(f), "--animate", "-o", str(o)]
        for tool, argv in tools.items():
            rc, err, s, rss = _measured([sys.executable, *argv(f, d / f"out-{name}-{tool}")], d)
            lines = [ln for ln in err.splitlines() if ln.strip()]
            if rc != 2 or len(lines) != 1 or why not in lines[0] or s > 10 or rss > 2**30:
                bad.append((name, tool, rc, round(s, 2), rss // 2**20, lines[:3]))
        assert not (d / f"out-{name}-salvage.mcap").exists(), name  # refused: nothing written
    assert not bad, bad


@pytest.mark.slow
def test_the_reports_log_figures_skip_each_hostile_log_with_one_line_and_keep_the_good_one(hostile_logs, tmp_path):
    d, logs = hostile_logs
    good = tmp_path / "good"
    good.mkdir()
    (good / "run.mcap").write_bytes(GOOD.read_bytes())
    runs = [str(good)] + [str(f.parent) for f in logs.values()]
    out = []
    rc, err, s, rss = _measured([sys.executable, "-c", LOGFIGURES, *runs], d, out)
    assert rc == 0, err[-2000:]
    assert rss < 2**30, rss
    rows = {ln.split(" ", 1)[0]: ln.split(" ", 3)[1:] for ln in out}
    assert rows[str(good)][1] == "1" and rows[str(good)][2] == "", rows[str(good)]  # read, no note
    for name, f in logs.items():
        secs, n, note = rows[str(f.parent)]
        assert n == "0" and CASES[name][1] in note and "\n" not in note and float(secs) < 10, (name, rows[str(f.parent)])


def test_the_limit_is_what_the_episode_of_the_stored_config_can_write():
    """The good log's limits from its config by hand: env.t_max_s = 0.25 s at env.T0 = 5 ms is 50 steps (+ 2);
    the scene topics every log.viz_every = 20 steps; the log itself (50 /state, 61 in all) is within them."""
    from navexp.log.bounds import SCENE_TOPICS, SINGLE_MESSAGES, episode_message_limits
    from navexp.log.reader import read_log
    from navexp.log.stored_config import plain_config

    log = read_log(GOOD)
    cfg = plain_config(log.config_yaml)
    assert (cfg["env"]["t_max_s"], cfg["env"]["T0"], cfg["log"]["viz_every"]) == (0.25, 0.005, 20)
    max_state, max_all = episode_message_limits(cfg, log.reference_path())
    assert max_state == 50 + 2
    assert max_all == 52 + SCENE_TOPICS * (52 // 20 + 2) + SINGLE_MESSAGES
    assert len(log.state_raw) == 50 and sum(log.topics.values()) == 61 <= max_all
    # without env.t_max_s the episode's own cap: 2 x the planned path's arrival time + 10 s (navexp.episode.loop)
    cfg["env"]["t_max_s"] = None
    path_len = 2 * 2 ** 0.5  # the logged path: (0, 2) -> (2, 0)
    steps = -(-(2 * path_len / cfg["tracker"]["v_r"] + 10.0) // cfg["env"]["T0"])
    assert episode_message_limits(cfg, log.reference_path())[0] == steps + 2
    assert episode_message_limits(cfg, None) == (None, None)  # nothing bounds it: only the per-chunk limit holds
    cfg["env"]["T0"] = "fast"
    assert episode_message_limits(cfg, log.reference_path()) == (None, None)


def test_a_log_exactly_at_its_episodes_limit_is_read(tmp_path):
    """The limit is not off by one against real logs: the good log plus copies up to 52 /state messages reads."""
    from navexp.log.reader import LogError, read_log

    ok = write_log(tmp_path / "ok.mcap", state_copies=2)
    assert len(read_log(ok).state_raw) == 52
    over = write_log(tmp_path / "over.mcap", state_copies=3)
    with pytest.raises(LogError, match="more than 52 /state messages"):
        read_log(over)
