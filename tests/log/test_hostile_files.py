"""Hostile MCAP logs and summaries of our own design (issue 17 items 5, 6, 8).

Each file goes through the real command-line entry points (``navexp.replay.replay.main``, ``navexp.log.salvage.main``)
and the safe summary reader, in ONE child process limited to 1 GiB of address space (``resource.setrlimit``
RLIMIT_AS) with a 10 s alarm per file: the command must end in time with exit 2 (replay; salvage may also
recover a partial file, exit 0) and one line on stderr, and the summary reader must refuse with one line.
``analysis.aggregate`` then lists every hostile summary as unreadable and none as valid.
"""
from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import textwrap
import zlib
from pathlib import Path

import pytest


MAGIC = b"\x89MCAP0\r\n"


def rec(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def s(x: str | bytes) -> bytes:
    b = x.encode() if isinstance(x, str) else x
    return struct.pack("<I", len(b)) + b


def smap(d: dict) -> bytes:
    body = b"".join(s(k) + s(v) for k, v in d.items())
    return struct.pack("<I", len(body)) + body


def header():
    return rec(0x01, s("") + s("navexp"))


def chunk(records: bytes, compression="", declared=None, crc=None, data=None) -> bytes:
    if data is None:
        if compression == "zstd":
            import zstandard
            data = zstandard.ZstdCompressor(level=1).compress(records)
        elif compression == "lz4":
            import lz4.frame
            data = lz4.frame.compress(records)
        else:
            data = records
    size = len(records) if declared is None else declared
    c = zlib.crc32(records) if crc is None else crc
    return rec(0x06, struct.pack("<QQQI", 0, 0, size, c) + s(compression) + struct.pack("<Q", len(data)) + data)


def state_schema_fds(bad_type=False) -> bytes:
    from google.protobuf import descriptor_pb2
    fds = descriptor_pb2.FileDescriptorSet()
    fd = fds.file.add(name="navexp/state.proto", package="navexp", syntax="proto3")
    m = fd.message_type.add(name="State")
    for i, n in enumerate(("t", "x", "y", "theta", "x_ref", "y_ref"), start=1):
        f = m.field.add(name=n, number=i, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE)
        if bad_type and n == "x":
            f.type = descriptor_pb2.FieldDescriptorProto.TYPE_INT64
    return fds.SerializeToString()


def schema(sid=1, name="navexp.State", enc="protobuf", data=None):
    d = state_schema_fds() if data is None else data
    return rec(0x03, struct.pack("<H", sid) + s(name) + s(enc) + struct.pack("<I", len(d)) + d)


def channel(cid=1, sid=1, topic="/state"):
    return rec(0x04, struct.pack("<HH", cid, sid) + s(topic) + s("protobuf") + smap({}))


def message(cid=1, t=0, payload=b""):
    return rec(0x05, struct.pack("<HIQQ", cid, 0, t, t) + payload)


def metadata(name, d):
    return rec(0x0C, s(name) + smap(d))


def state_payload(t):
    return b"".join(struct.pack("<B", (i << 3) | 1) + struct.pack("<d", v)
                    for i, v in enumerate((t, 0.0, 2.0, 0.0, 0.0, 2.0), start=1))


GOOD_CONFIG = "env:\n  name: empty\nplanner:\n  name: straight\ntracker:\n  name: pd\n"


def log_file(config=GOOD_CONFIG, body=None, footer=True, extra=b""):
    """A small navexp-shaped log (hand-made, framing per the MCAP spec)."""
    if body is None:
        body = schema() + channel() + chunk(b"".join(message(t=i * 5_000_000, payload=state_payload(i * 0.005))
                                                     for i in range(10)))
    out = MAGIC + header() + metadata("navexp.config", {"config_yaml": config}) + body + extra
    if footer:
        out += rec(0x0F, struct.pack("<I", 0)) + rec(0x02, struct.pack("<QQI", 0, 0, 0)) + MAGIC
    return out


def build_logs(d: Path) -> dict:
    """name -> path of each hostile log (>= 30)."""
    import lz4.frame
    import zstandard

    files = {}

    def w(name, data):
        p = d / f"{name}.mcap"
        p.write_bytes(data)
        files[name] = p

    bomb_records = message(payload=b"") * (255 * 2**20 // 22)
    zb = zstandard.ZstdCompressor(level=1).compress(bomb_records)
    lb = lz4.frame.compress(bomb_records)
    w("empty", b"")
    w("seven-bytes", MAGIC[:7])
    w("bad-magic", b"\x89MCAQ0\r\n" + b"x" * 100)
    w("magic-only", MAGIC)
    w("truncated-half", log_file()[:150])
    w("zeros-after-header", MAGIC + header() + bytes(1 << 20))
    w("record-length-2**64-1", MAGIC + header() + struct.pack("<BQ", 0x03, 2**64 - 1) + b"abc")
    w("record-longer-than-file", MAGIC + header() + struct.pack("<BQ", 0x05, 10**9) + b"abc")
    w("zstd-bomb-8-chunks", log_file(body=schema() + channel() + b"".join(
        chunk(b"", "zstd", declared=len(bomb_records), crc=0, data=zb) for _ in range(8))))
    w("lz4-bomb", log_file(body=schema() + channel() + chunk(b"", "lz4", declared=len(bomb_records), crc=0,
                                                            data=lb)))
    w("lz4-bomb-small-declared", log_file(body=schema() + channel() + chunk(b"", "lz4", declared=1000, crc=0,
                                                                           data=lb)))
    w("zstd-more-than-declared", log_file(body=schema() + channel() + chunk(message() * 100, "zstd",
                                                                           declared=50)))
    w("chunk-crc-mismatch", log_file(body=schema() + channel() + chunk(message() * 3, crc=12345)))
    w("unsupported-compression", log_file(body=schema() + channel() + chunk(message(), "bz2")))
    w("chunk-in-chunk", log_file(body=schema() + channel() + chunk(chunk(message()))))
    w("flood-of-empty-state-messages", log_file(body=schema() + channel() + chunk(
        b"", "zstd", declared=len(bomb_records[:2**26]), crc=0,
        data=zstandard.ZstdCompressor(level=1).compress(bomb_records[:2**26]))))
    w("message-on-unknown-channel", log_file(body=schema() + channel() + chunk(message(cid=9))))
    w("two-state-channels", log_file(body=schema() + channel(1) + channel(2) + chunk(
        message(1, 0, state_payload(0.0)) + message(2, 0, state_payload(0.0)))))
    w("log-time-2**64-1", log_file(body=schema() + channel() + chunk(message(t=2**64 - 1,
                                                                          payload=state_payload(0.0)))))
    w("state-schema-jsonschema", log_file(body=schema(enc="jsonschema", data=b"{}") + channel() +
                                          chunk(message(payload=state_payload(0.0)))))
    w("state-schema-garbage", log_file(body=schema(data=b"\xff" * 64) + channel() +
                                       chunk(message(payload=state_payload(0.0)))))
    w("state-schema-int-field", log_file(body=schema(data=state_schema_fds(bad_type=True)) + channel() +
                                         chunk(message(payload=state_payload(0.0)))))
    w("schema-declares-4-GiB", MAGIC + header() + rec(0x03, struct.pack("<H", 1) + s("navexp.State") +
                                                     s("protobuf") + struct.pack("<I", 2**32 - 1) + b"x"))
    w("no-config-metadata", (MAGIC + header() + schema() + channel() + chunk(message(payload=state_payload(0)))
                             + rec(0x0F, struct.pack("<I", 0)) + rec(0x02, struct.pack("<QQI", 0, 0, 0)) + MAGIC))
    w("config-1MB-nested-brackets", log_file(config="a: " + "[" * (1 << 20)))
    w("config-billion-laughs", log_file(config="a: &a [x, x, x]\nb: &b [*a, *a, *a]\nc: [*b, *b, *b]\n"))
    w("config-python-tag", log_file(config="env: !!python/object/apply:os.system ['true']\n"))
    w("config-interpolation", log_file(config="env:\n  name: '${oc.env:HOME}'\n"))
    w("config-5MB", log_file(config="notes_x: '" + "x" * (5 * 2**20) + "'\n"))
    w("config-invalid-value", log_file(config="env:\n  T0: -1.0\n"))
    w("config-unknown-key", log_file(config="env:\n  T00: 1.0\n"))
    w("config-not-a-mapping", log_file(config="- 1\n- 2\n"))
    body = s("config_yaml") + s(b"\xff\xfe")
    w("metadata-invalid-utf8", log_file(extra=rec(0x0C, s("navexp.config") + struct.pack("<I", len(body)) + body)))
    w("state-payload-undecodable", log_file(body=schema() + channel() + chunk(message(payload=b"\xff" * 9))))
    w("no-footer", log_file(footer=False))
    w("stray-bytes-before-magic", log_file()[:-8] + b"\x00" * 8)
    w("verify-planner-over-budget", log_file(config=(
        "env:\n  name: partially_known\nplanner:\n  name: nn_penalty\n  max_epochs: 10000000\n"
        "  mse_goal: 1.0e-300\n  grid_cells: 1000\n  hidden: 10000\nbudget:\n  time_s: 1.0e+300\n"
        "cache_dir: /etc\n")))
    # a sparse 1.2 GiB file: never read whole
    p = d / "sparse-1.2GiB.mcap"
    with open(p, "wb") as fh:
        fh.write(MAGIC + header())
        fh.truncate(int(1.2 * 2**30))
    files["sparse-1.2GiB"] = p
    # not regular files
    os.mkfifo(d / "fifo.mcap")
    files["fifo"] = d / "fifo.mcap"
    os.symlink("/dev/zero", d / "devzero.mcap")
    files["symlink-to-dev-zero"] = d / "devzero.mcap"
    (d / "dir.mcap").mkdir()
    files["directory"] = d / "dir.mcap"
    os.symlink("loop-b.mcap", d / "loop-a.mcap")
    os.symlink("loop-a.mcap", d / "loop-b.mcap")
    files["symlink-loop"] = d / "loop-a.mcap"
    return files


GOOD_SUMMARY = {"experiment": None, "status": "ok", "reason": "goal reached", "steps": 10, "sim_time_s": 0.05,
                "wall_time_s": 0.1, "seed": 0, "overrides": ["seed=0"], "config": {"log": {"enabled": False}},
                "config_hash": "ab" * 32, "finished": True, "metrics": {"reached_goal": True}}


def build_summaries(d: Path) -> dict:
    """name -> run folder holding one hostile summary.json (>= 20)."""
    out = {}

    def w(name, data):
        f = d / name
        f.mkdir()
        p = f / "summary.json"
        if isinstance(data, (dict, list)):
            data = json.dumps(data)
        p.write_bytes(data.encode() if isinstance(data, str) else data)
        out[name] = f

    def special(name, make):
        f = d / name
        f.mkdir()
        make(f / "summary.json")
        out[name] = f

    g = GOOD_SUMMARY
    special("fifo", os.mkfifo)
    special("symlink-to-dev-zero", lambda p: os.symlink("/dev/zero", p))
    special("directory", lambda p: p.mkdir())
    special("symlink-loop", lambda p: (os.symlink(p.name + ".b", p), os.symlink(p.name, p.with_name(p.name + ".b"))))
    w("200k-deep-arrays", "[" * 200_000 + "]" * 200_000)
    w("deep-object", '{"a":' * 100 + "1" + "}" * 100)
    w("200k-deep-arrays-in-an-object", '{"a":' + "[" * 200_000 + "]" * 200_000 + "}")  # (crashes Arrow's parser)
    w("override-equals", {**g, "overrides": ["="]})
    w("override-key-a-column", {**g, "overrides": ["status=ok", "valid=true"]})
    w("override-not-a-string", {**g, "overrides": [{"a": 1}]})
    w("override-bad-key", {**g, "overrides": ["a b=1"]})
    w("finished-string-false", {**g, "finished": "false"})
    w("finished-one", {**g, "finished": 1})
    w("status-unknown", {**g, "status": "great"})
    w("status-number", {**g, "status": 3})
    w("steps-negative", {**g, "steps": -5})
    w("steps-float", {**g, "steps": 1.5})
    w("nan-constant", json.dumps(g)[:-1] + ', "x": NaN}')
    w("top-level-list", [g])
    w("not-json", "status: ok\n")
    w("invalid-utf8", b'{"status": "\xff"}')
    w("too-large", '{"status": "ok", "pad": "' + "x" * (65 * 2**20) + '"}')
    w("metrics-a-list", {**g, "metrics": [1, 2]})
    w("empty-file", "")
    w("config-hash-number", {**g, "config_hash": 5})
    return out


DRIVER = textwrap.dedent(r"""
    import io, json, os, resource, signal, sys, time, contextlib
    resource.setrlimit(resource.RLIMIT_AS, (1 << 30, 1 << 30))
    logs, sums, work = json.loads(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3]
    from navexp.replay import replay
    from navexp.log import salvage
    from navexp.app.runfolder import SummaryError, read_summary

    class Timeout(BaseException):
        pass

    def alarm(*_):
        raise Timeout()

    signal.signal(signal.SIGALRM, alarm)

    def call(fn, argv):
        err = io.StringIO()
        t0 = time.perf_counter()
        signal.alarm(10)
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                rc = fn(argv)
        except Timeout:
            rc = "timeout"
        except BaseException as e:
            rc = f"raised {type(e).__name__}: {e}"
        finally:
            signal.alarm(0)
        return {"rc": rc, "stderr": err.getvalue(), "s": time.perf_counter() - t0}

    out = {"logs": {}, "salvage": {}, "summaries": {}}
    for name, p in logs.items():
        out["logs"][name] = call(replay.main, [p, "--verify", "-o", os.path.join(work, "r-" + name)])
        out["salvage"][name] = call(salvage.main, [p, "-o", os.path.join(work, "s-" + name + ".mcap")])
    for name, f in sums.items():
        t0 = time.perf_counter()
        signal.alarm(10)
        try:
            read_summary(os.path.join(f, "summary.json"))
            r = {"rc": 0, "stderr": ""}
        except SummaryError as e:
            r = {"rc": 2, "stderr": str(e) + "\n"}
        except BaseException as e:
            r = {"rc": f"raised {type(e).__name__}: {e}", "stderr": ""}
        finally:
            signal.alarm(0)
        r["s"] = time.perf_counter() - t0
        out["summaries"][name] = r
    # this process image's own peak (VmHWM: the high-water mark of its address space since exec); getrusage's
    # ru_maxrss would also count the pages it shared with the pytest process it was forked from
    with open("/proc/self/status") as fh:
        out["maxrss_kib"] = next(int(ln.split()[1]) for ln in fh if ln.startswith("VmHWM:"))
    print(json.dumps(out))
""")


@pytest.fixture(scope="module")
def hostile(tmp_path_factory):
    d = tmp_path_factory.mktemp("hostile")
    (d / "logs").mkdir()
    (d / "sums").mkdir()
    (d / "work").mkdir()
    logs = build_logs(d / "logs")
    sums = build_summaries(d / "sums")
    r = subprocess.run([sys.executable, "-c", DRIVER, json.dumps({k: str(v) for k, v in logs.items()}),
                        json.dumps({k: str(v) for k, v in sums.items()}), str(d / "work")],
                       capture_output=True, text=True, timeout=900, cwd=d)
    assert r.returncode == 0, r.stderr[-3000:]
    return logs, sums, json.loads(r.stdout.strip().splitlines()[-1]), d


@pytest.mark.slow
def test_enough_hostile_files(hostile):
    logs, sums, _res, _d = hostile
    assert len(logs) >= 30 and len(sums) >= 20, (len(logs), len(sums))


@pytest.mark.slow
def test_every_hostile_log_is_refused_in_time_with_one_line(hostile):
    _logs, _sums, res, _d = hostile
    bad = {}
    for name, r in res["logs"].items():
        lines = [ln for ln in r["stderr"].splitlines() if ln.strip()]
        if r["rc"] != 2 or len(lines) != 1 or r["s"] > 10 or "Traceback" in r["stderr"]:
            bad[name] = r
    assert not bad, json.dumps(bad, indent=1)[:4000]
    assert res["maxrss_kib"] < 2**20  # under the 1 GiB address-space limit anyway


@pytest.mark.slow
def test_salvage_of_hostile_logs_is_bounded(hostile):
    _logs, _sums, res, _d = hostile
    bad = {}
    for name, r in res["salvage"].items():
        lines = [ln for ln in r["stderr"].splitlines() if ln.strip()]
        if r["rc"] not in (0, 2) or len(lines) > 1 or r["s"] > 10 or "Traceback" in r["stderr"]:
            bad[name] = r
    assert not bad, json.dumps(bad, indent=1)[:4000]
    for name in ("empty", "fifo", "symlink-to-dev-zero", "directory", "symlink-loop", "bad-magic"):
        assert res["salvage"][name]["rc"] == 2, (name, res["salvage"][name])


@pytest.mark.slow
def test_every_hostile_summary_is_refused_with_one_line(hostile):
    _logs, _sums, res, _d = hostile
    bad = {n: r for n, r in res["summaries"].items()
           if r["rc"] != 2 or r["stderr"].count("\n") != 1 or r["s"] > 10}
    assert not bad, json.dumps(bad, indent=1)[:4000]


def test_the_good_summary_is_accepted(tmp_path):
    from navexp.app.runfolder import read_summary

    p = tmp_path / "summary.json"
    p.write_text(json.dumps(GOOD_SUMMARY))
    assert read_summary(p)["finished"] is True


TABLE_DRIVER = textwrap.dedent(r"""
    import json, os, resource, signal, sys
    resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))  # (pyarrow's allocator reserves address space)
    sums, good = json.loads(sys.argv[1]), json.loads(sys.argv[2])
    from navexp.analysis.table import build_table
    signal.alarm(120)
    def rows(folders):
        t = build_table([(f, os.path.dirname(f)) for f in folders])
        return {r["run_dir"]: {k: r[k] for k in ("status", "valid", "reason")} for r in t.to_pylist()}
    out = {"all": rows(list(sums.values()) + good), "alone": {}}
    for name, f in sums.items():  # each among good ones: the batch of good summaries must not take it
        out["alone"][name] = rows(good + [f])
    print(json.dumps(out))
""")


def test_the_run_table_refuses_every_hostile_summary_as_the_safe_reader_does(hostile, tmp_path):
    """``analysis.aggregate``'s table (its batch reader included: all hostile summaries together, and each
    alone among good ones) makes every hostile summary an ``unreadable`` row whose reason is the safe reader's
    line, in time, and keeps the good ones valid."""
    _logs, sums, res, _d = hostile
    good = []
    for k in range(3):
        f = tmp_path / f"good{k}"
        f.mkdir()
        (f / "summary.json").write_text(json.dumps({**GOOD_SUMMARY, "seed": k}))
        good.append(str(f))
    r = subprocess.run([sys.executable, "-c", TABLE_DRIVER, json.dumps({k: str(v) for k, v in sums.items()}),
                        json.dumps(good)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    for label, rows in [("all", out["all"])] + [(f"{n} alone", rows) for n, rows in out["alone"].items()]:
        for name, f in sums.items():
            if str(f) not in rows:
                continue
            why = res["summaries"][name]["stderr"].strip()
            assert rows[str(f)] == {"status": "unreadable", "valid": False,
                                    "reason": f"summary.json unreadable: {why}"}, (label, name, rows[str(f)])
        assert all(rows[g]["valid"] for g in good), (label, {g: rows[g] for g in good})
