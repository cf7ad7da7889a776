"""Helpers shared by test files of several folders (the conftest holds the fixtures and the run helpers)."""
from __future__ import annotations

import ast
import io
import json
import math
import os
import struct
import zlib
from collections import Counter
from pathlib import Path

from mcap.data_stream import ReadDataStream
from mcap.reader import SeekingReader, make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import get_chunk_data_stream
from mcap_protobuf.decoder import DecoderFactory


def _children(pid: int):
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                if int((d / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    out.append(int(d.name))
            except (OSError, ValueError, IndexError):
                pass
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
        return state != "Z"
    except OSError:
        return False


def seeking(data):
    r = make_reader(io.BytesIO(data), validate_crcs=True, decoder_factories=[DecoderFactory()])
    assert isinstance(r, SeekingReader)
    return r


def _record_at(data, offset):
    op, length = struct.unpack_from("<BQ", data, offset)
    return op, length, ReadDataStream(io.BytesIO(data[offset + 9: offset + 9 + length]))


def check_chunk_indexes(fast, compression):
    """Verify every Chunk Index and Message Index of ``fast`` byte by byte; returns the number of
    messages found in the chunks."""
    summary = seeking(fast).get_summary()
    seen = []
    prev_end = 0
    for ci in summary.chunk_indexes:
        op, length, stream = _record_at(fast, ci.chunk_start_offset)
        assert op == 0x06 and ci.chunk_length == 9 + length
        assert ci.chunk_start_offset >= prev_end
        chunk = Chunk.read(stream)
        assert chunk.compression == ci.compression == compression
        assert len(chunk.data) == ci.compressed_size
        assert chunk.uncompressed_size == ci.uncompressed_size
        raw_stream, raw_len = get_chunk_data_stream(chunk)
        raw = raw_stream.read(raw_len)
        assert len(raw) == chunk.uncompressed_size and zlib.crc32(raw) == chunk.uncompressed_crc
        # the message indexes directly follow the chunk and span message_index_length bytes
        first = min(ci.message_index_offsets.values())
        assert first == ci.chunk_start_offset + ci.chunk_length
        end = first
        n_indexed = 0
        times = []
        for cid, off in ci.message_index_offsets.items():
            op, length, stream = _record_at(fast, off)
            assert op == 0x07
            mi = MessageIndex.read(stream)
            assert mi.channel_id == cid
            ts = [t for t, _ in mi.records]
            assert ts == sorted(ts)
            for t, moff in mi.records:  # each entry is a Message record of that channel and time
                mop, mlen = struct.unpack_from("<BQ", raw, moff)
                ch, seq, lt, pt = struct.unpack_from("<HIQQ", raw, moff + 9)
                assert (mop, ch, lt) == (0x05, cid, t)
                times.append(t)
            n_indexed += len(mi.records)
            end = max(end, off + 9 + length)
        assert end - first == ci.message_index_length
        # every message of the chunk is indexed exactly once
        n_msgs, p = 0, 0
        while p < len(raw):
            rop, rlen = struct.unpack_from("<BQ", raw, p)
            n_msgs += rop == 0x05
            p += 9 + rlen
        assert p == len(raw) and n_msgs == n_indexed
        assert (ci.message_start_time, ci.message_end_time) == (min(times), max(times))
        seen.append(n_msgs)
        prev_end = end
    return sum(seen)


def _run(folder: Path, seed: int, overrides, metrics, config=None, status="ok", experiment="absent", layout_seed=0):
    cfg = {"seed": seed, "env": {"layout": {"kind": None, "seed": layout_seed}}, "tracker": {"name": "pd"}}
    for k, v in (config or {}).items():
        node = cfg
        *path, last = k.split(".")
        for p in path:
            node = node.setdefault(p, {})
        node[last] = v
    s = {"status": status, "reason": "test", "finished": True, "seed": seed, "steps": 10, "sim_time_s": 1.0,
         "wall_time_s": 0.1, "overrides": list(overrides) + [f"seed={seed}"], "config_hash": f"h{seed}",
         "config": cfg, "metrics": metrics}
    if experiment != "absent":
        s["experiment"] = experiment
    (folder / ".hydra").mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(s))


def read_topics(path):
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        counts = Counter()
        states = []
        for _schema, channel, _msg, dec in reader.iter_decoded_messages():
            counts[channel.topic] += 1
            if channel.topic == "/state":
                states.append(dec)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return counts, states, meta


def pids_writing(path: Path):
    """Processes that hold ``path`` open (scan of /proc/*/fd)."""
    target = str(path.resolve())
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            for fd in (d / "fd").iterdir():
                if os.readlink(fd) == target:
                    out.append(int(d.name))
                    break
        except OSError:
            continue
    return out


def string_constants(node) -> set:
    """The string constants an AST node is or holds (a tuple, list or set of them)."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return {node.value}
    if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
        return set().union(*(string_constants(e) for e in node.elts)) if node.elts else set()
    return set()


NAMEISH = ("avoider", "planner", "tracker", "loop", "name", "group", "vehicle", "variant")


def name_dispatches(source: str, names) -> list:
    """(line, code) of each comparison of a variant's name with a string naming one of ``names`` (``x.name ==
    "none"``, ``vehicle in ("nn1", "plain")``, ``tc.name.startswith("rbf")``) and each ``match`` case on one. A
    comparison counts when its other side mentions a family, a name, a group, a vehicle or a variant (a
    variant's name may also be an option of another setting, e.g. ``goal_turn == "none"``)."""
    names = set(names)
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
            for i, op in enumerate(operands):
                if string_constants(op) & names:
                    others = " ".join(ast.unparse(o) for j, o in enumerate(operands) if j != i).lower()
                    if any(k in others for k in NAMEISH):
                        found.append((node.lineno, ast.unparse(node)))
        elif isinstance(node, ast.match_case):
            pats = [n.value for n in ast.walk(node.pattern) if isinstance(n, ast.MatchValue)]
            if any(string_constants(p) & names for p in pats):
                found.append((node.pattern.lineno, ast.unparse(node.pattern)))
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
              and node.func.attr in ("startswith", "endswith")
              and any(any(n.startswith(s) or n.endswith(s) for n in names)
                      for a in node.args for s in string_constants(a))
              and any(k in ast.unparse(node.func.value).lower() for k in NAMEISH)):
            found.append((node.lineno, ast.unparse(node)))
    return found


def need_package(package: str, extra: str = "baselines") -> None:
    """Skip the calling test when ``package`` cannot be imported (a baseline's solver from an extra) — or FAIL when
    CI=true, where .ci/run installs every extra, so CI can never skip a baseline's tests silently."""
    import importlib.util  # noqa: PLC0415

    import pytest  # noqa: PLC0415

    if importlib.util.find_spec(package) is None:
        why = f"{package} is not installed (pip install -e '.[{extra}]')"
        if os.environ.get("CI") == "true":
            pytest.fail(f"{why} (CI=true: this test must not be skipped)")
        pytest.skip(why)


def check_reference_lines(ax, state, v_r: float, T0: float) -> None:
    """A trajectory figure's reference (tests/analysis/test_figures.py, tests/replay/test_replay_figures.py):
    one solid/dashed line holding every logged sample with no step longer than v_r T0 (how far the reference
    moves in one control step), and Rule 1's jumps, found in the logged ref_index (a change other than 0 or
    +1), as that many dotted connectors."""
    import numpy as np  # noqa: PLC0415

    ref = [ln for ln in ax.get_lines() if "reference" in str(ln.get_label()) and ln.get_linestyle() != ":"]
    dotted = [ln for ln in ax.get_lines() if ln.get_linestyle() == ":" and ln.get_marker() == "x"]
    assert len(ref) == 1
    x, y = (np.asarray(v, dtype=float) for v in ref[0].get_data())
    assert np.count_nonzero(np.isfinite(x)) == len(state)  # every sample drawn
    seg = np.hypot(np.diff(x), np.diff(y))
    seg = seg[np.isfinite(seg)]
    assert seg.max() <= v_r * T0 * (1 + 1e-9), seg.max()
    d = np.diff(np.asarray(state["ref_index"], dtype=float))
    n_jumps = int(np.count_nonzero((d != 0) & (d != 1)))
    assert n_jumps >= 1  # this run's Rule 1 re-indexed the reference: the check above is not vacuous
    assert len(dotted) == n_jumps
    lengths = [math.hypot(*np.diff(np.asarray(ln.get_data(), dtype=float), axis=1).ravel()) for ln in dotted]
    assert max(lengths) > 10 * v_r * T0  # a real jump (back by hundreds of samples), drawn dotted
