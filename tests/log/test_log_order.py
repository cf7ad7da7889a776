"""run.mcap in time order (issue 16 item 2), checked with the official ``mcap`` reader walking the file front
to back: log time never goes backwards over all channels, within and across chunks; one Schema record per
schema name; the wall line has an identity pose; the package versions are recorded; a salvaged prefix of the
file keeps the order."""
import json

import pytest
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory
from omegaconf import OmegaConf

from navexp.app.execute import execute
from navexp.log.salvage import salvage

from conftest import compose_dictconfig

# moving obstacles: /obstacles at the viz rate too; a viz period that does not divide the block, and one that
# is longer than a block, so viz steps fall anywhere in a block (first row, last row, none)
CASES = {
    "fig15": ["experiment=fig15_moving", "env.t_max_s=4"],
    "viz7_block50": ["experiment=fig15_moving", "env.t_max_s=3", "log.viz_every=7", "log.flush_every=50"],
    "viz130_block40": ["experiment=fig15_moving", "env.t_max_s=3", "log.viz_every=130", "log.flush_every=40",
                       "log.chunk_size=4096"],
}


def run_episode_logged(tmp_path, overrides):
    cfg = compose_dictconfig(*overrides)
    resolved = OmegaConf.to_container(cfg, resolve=True)
    out = tmp_path / "run"
    summary = execute(OmegaConf.to_object(cfg), out, overrides, resolved)
    assert summary["finished"] and summary["status"] != "error", summary["reason"]
    return out / "run.mcap", summary


def walk(path):
    """Records of the file in file order (the stream reader, chunks expanded, CRCs checked)."""
    with open(path, "rb") as fh:
        return list(StreamReader(fh, validate_crcs=True).records)


def data_section(records):
    """Records before the Data End (the summary section repeats Schema and Channel records)."""
    from mcap.records import DataEnd
    out = []
    for r in records:
        if isinstance(r, DataEnd):
            break
        out.append(r)
    return out


def assert_time_ordered(records):
    topics = {r.id: r.topic for r in records if isinstance(r, Channel)}
    last, last_topic, n = -1, None, 0
    for r in records:
        if isinstance(r, Message):
            assert r.log_time >= last, (f"message {n} on {topics[r.channel_id]} at {r.log_time} ns after one on "
                                        f"{last_topic} at {last} ns")
            last, last_topic, n = r.log_time, topics[r.channel_id], n + 1
    return n


@pytest.fixture(scope="module", params=sorted(CASES))
def logged(request, tmp_path_factory):
    return run_episode_logged(tmp_path_factory.mktemp(request.param), CASES[request.param])


def test_messages_in_non_decreasing_log_time_over_all_channels(logged):
    path, summary = logged
    records = walk(path)
    n = assert_time_ordered(records)
    with open(path, "rb") as fh:
        reader = make_reader(fh)
        stats = reader.get_summary().statistics
        chunks = sorted(reader.get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
        # the seeking reader in file order agrees with the stream walk
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert n == stats.message_count == len(times) > 100
    assert times == sorted(times)
    topics = {r.topic for r in records if isinstance(r, Channel)}
    assert {"/state", "/tf", "/reference/pose", "/obstacles", "/sensors", "/robot"} <= topics
    assert stats.channel_message_counts[[r.id for r in records if isinstance(r, Channel)
                                         and r.topic == "/obstacles"][0]] > 1  # moving: at the viz rate
    # across chunks: each chunk starts no earlier than the previous one ends
    assert len(chunks) > 2
    for a, b in zip(chunks, chunks[1:]):
        assert b.message_start_time >= a.message_end_time


def test_one_schema_record_per_schema_name(logged):
    path, _ = logged
    data = data_section(walk(path))
    names = [r.name for r in data if isinstance(r, Schema)]
    assert len(names) == len(set(names)), names
    assert names.count("foxglove.SceneUpdate") == 1
    with open(path, "rb") as fh:
        summ = make_reader(fh).get_summary()
    assert sorted(s.name for s in summ.schemas.values()) == sorted(names)
    by_topic = {c.topic: summ.schemas[c.schema_id].name for c in summ.channels.values()}
    assert {by_topic[t] for t in ("/robot", "/obstacles", "/sensors")} == {"foxglove.SceneUpdate"}


def test_wall_line_has_identity_pose_and_every_primitive_a_unit_quaternion(logged):
    path, _ = logged
    with open(path, "rb") as fh:
        n = 0
        for _, ch, _, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/obstacles", "/robot", "/sensors"]):
            for ent in msg.entities:
                for prims in (ent.lines, ent.cylinders, ent.triangles, ent.arrows):
                    for p in prims:
                        q = p.pose.orientation
                        assert abs(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2 - 1) < 1e-12, (ch.topic, p)
                        n += 1
                if ch.topic == "/obstacles":
                    (line,) = ent.lines
                    q, p = line.pose.orientation, line.pose.position
                    assert (q.x, q.y, q.z, q.w, p.x, p.y, p.z) == (0, 0, 0, 1, 0, 0, 0)
    assert n > 0


def test_package_versions_recorded(logged):
    path, summary = logged
    want = {"pandas", "pyarrow", "matplotlib", "foxglove-schemas-protobuf", "numpy", "mcap", "zstandard"}
    assert want <= set(summary["versions"])
    assert all(summary["versions"][p] for p in want)  # installed, so a version string, not None
    with open(path, "rb") as fh:
        meta = {m.name: m.metadata for m in make_reader(fh).iter_metadata()}
    assert json.loads(meta["navexp.run"]["versions"]) == summary["versions"]


def test_salvaged_prefix_keeps_the_order(logged, tmp_path):
    path, _ = logged
    raw = path.read_bytes()
    records = walk(path)
    total = sum(isinstance(r, Message) for r in records)
    with open(path, "rb") as fh:
        offsets = sorted(c.chunk_start_offset for c in make_reader(fh).get_summary().chunk_indexes)
    cut = offsets[len(offsets) // 2] + 100  # in the middle of a chunk, as a SIGKILL leaves it
    broken = tmp_path / "killed.mcap"
    broken.write_bytes(raw[:cut])
    rep = salvage(broken, tmp_path / "salvaged.mcap")
    assert not rep.complete and 0 < rep.messages < total
    got = walk(tmp_path / "salvaged.mcap")
    assert assert_time_ordered(got) == rep.messages
    names = [r.name for r in data_section(got) if isinstance(r, Schema)]
    assert len(names) == len(set(names)), names
    # the salvaged messages are the first ones of the source, in the same order
    src = [(r.channel_id, r.log_time, r.sequence, r.data) for r in records if isinstance(r, Message)][:rep.messages]
    topics_src = {r.id: r.topic for r in records if isinstance(r, Channel)}
    topics_got = {r.id: r.topic for r in got if isinstance(r, Channel)}
    dst = [(r.channel_id, r.log_time, r.sequence, r.data) for r in got if isinstance(r, Message)]
    assert [(topics_src[c], t, s, d) for c, t, s, d in src] == [(topics_got[c], t, s, d) for c, t, s, d in dst]


def test_writer_reports_whether_log_time_went_backwards(tmp_path):
    """McapBlockWriter.time_ordered tracks the property the reader checks (both ways)."""
    import io

    import numpy as np

    from navexp.log.writer import McapBlockWriter

    for times, single, want in (([0, 5, 5, 9], 9, True), ([0, 5, 5, 9], 4, False), ([3, 2], 9, False)):
        buf = io.BytesIO()
        w = McapBlockWriter(buf, chunk_size=1 << 20)
        sid = w.register_schema("s", "x", b"")
        assert w.register_schema("s", "x", b"") == sid  # identical schema: not written twice
        ch = w.register_channel("/a", "x", sid)
        w.add_fixed_messages(ch, np.array(times, dtype=np.int64), b"\0" * len(times))
        w.add_message(ch, single, b"z")
        w.finish()
        records = list(StreamReader(io.BytesIO(buf.getvalue())).records)
        in_order = all(a <= b for a, b in zip(*(lambda t: (t, t[1:]))([r.log_time for r in records
                                                                     if isinstance(r, Message)])))
        assert w.time_ordered is want is in_order
        assert sum(isinstance(r, Schema) for r in data_section(records)) == 1
        assert not any(isinstance(r, Chunk) for r in records)  # chunks expanded by the stream reader


@pytest.mark.parametrize("compression", ["zstd", ""])
def test_interleaved_inserts_are_placed_by_log_time_and_indexed(compression):
    """McapBlockWriter.add_fixed_messages(inserts=...) against an independent merge: a block's rows and the inserted
    messages end up in the file in log-time order (inserts before rows of the same time), every byte indexed
    right (test_writer's byte-level index check), and the seeking reader returns exactly what was written."""
    import io

    import numpy as np

    from navexp.log.writer import McapBlockWriter
    from testkit import check_chunk_indexes

    rng = np.random.default_rng(7)
    buf = io.BytesIO()
    w = McapBlockWriter(buf, compression=compression, chunk_size=2000)
    a, b, c = (w.register_channel(t, "raw", 0) for t in ("/a", "/b", "/c"))
    want, t0, seq = [], 0, 0
    for blk in range(12):
        n = int(rng.integers(1, 60))
        t = t0 + np.cumsum(rng.integers(0, 3, n))  # non-decreasing, with ties
        rows = rng.bytes(n * 5)
        k = int(rng.integers(0, 6))
        its = sorted(int(x) for x in rng.integers(int(t[0]), int(t[-1]) + 2, k))  # inside and past the block
        ins = [(int(rng.choice([b, c])), x, rng.bytes(int(rng.integers(0, 9)))) for x in its]
        w.add_fixed_messages(a, t, rows, first_sequence=seq, inserts=ins)
        # independent expectation: stable sort by (time, insert-before-row)
        merged = [(int(x), 1, i, (a, int(x), rows[i * 5:(i + 1) * 5], seq + i)) for i, x in enumerate(t)]
        merged += [(x, 0, j, (ch, x, d, 0)) for j, (ch, x, d) in enumerate(ins)]
        want += [m[3] for m in sorted(merged, key=lambda m: m[:3])]
        seq += n
        t0 = max(int(t[-1]), its[-1] if its else 0)
        if blk % 3 == 2:
            w.flush_chunk()
    w.finish()
    assert w.time_ordered
    data = buf.getvalue()
    got = [(r.channel_id, r.log_time, r.data, r.sequence) for r in StreamReader(io.BytesIO(data)).records
           if isinstance(r, Message)]
    assert got == want
    assert check_chunk_indexes(data, compression) == len(want)
    with io.BytesIO(data) as fh:
        rd = make_reader(fh)
        by_index = sorted((c.id, m.log_time, m.data) for _, c, m in rd.iter_messages())
        assert rd.get_summary().statistics.message_count == len(want)
    assert by_index == sorted((ch, t, d) for ch, t, d, _ in want)
    # inserts need rows in time order
    w2 = McapBlockWriter(io.BytesIO())
    ch = w2.register_channel("/a", "raw", 0)
    with pytest.raises(ValueError, match="log_times"):
        w2.add_fixed_messages(ch, np.array([2, 1]), b"xy", inserts=[(ch, 1, b"")])
    with pytest.raises(ValueError, match="inserts"):
        w2.add_fixed_messages(ch, np.array([1, 2]), b"xy", inserts=[(ch, 2, b""), (ch, 1, b"")])
