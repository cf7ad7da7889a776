"""The compiled encoder of a block's MCAP records (navexp/log/encode_kernel.py, docs/outputs.md#out-log-encoding),
checked with code that is not ours: every record is read back with the ``mcap`` library's reader (CRCs validated)
and decoded with ``google.protobuf`` — ``/state`` through the schema embedded in the file, the Foxglove topics
with ``foxglove_schemas_protobuf`` — and compared with the block's values and with what ``google.protobuf``
serialises for the same message; the general encoder (``McapSink(fast=False)``) writes the same file byte for
byte."""
from __future__ import annotations

import io
import math

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader

from navexp.episode.record import STATE_DTYPE, STATE_FIELDS
from navexp.log import encode_kernel
from navexp.log.sink import McapSink
from navexp.sim.world import ObstacleSpec, World
from testkit import check_chunk_indexes

pytestmark = pytest.mark.skipif(not encode_kernel.AVAILABLE, reason="numba missing or disabled: the sink encodes in Python")


def _blocks(rng, n_steps, B, T0):
    """Episode-like blocks: t = k T0, random fields with zeros, -0.0 and NaN at some rows, sector readings that
    often repeat (so the /sensors shading changes only now and then)."""
    tr = np.zeros(n_steps, dtype=STATE_DTYPE)
    for name, shape, _ in STATE_FIELDS:
        tr[name] = rng.standard_normal((n_steps,) + shape) * 3
    tr["t"] = np.arange(n_steps) * T0
    base = rng.random((n_steps // 50 + 1, 5))
    base[rng.random(base.shape) < 0.1] = np.nan
    tr["S"] = np.repeat(base, 50, axis=0)[:n_steps]
    for name in ("x", "y", "theta", "x_ref", "y_ref", "theta_ref", "tau", "e"):
        col = tr[name]
        col[rng.random(n_steps) < 0.1] = 0.0
        col[rng.random(n_steps) < 0.05] = -0.0
        col[rng.random(n_steps) < 0.03] = np.nan
    return [tr[i:i + B].copy() for i in range(0, n_steps, B)], tr


def _world(moving):
    return World((0.0, 2.0, 0.0, 2.0), [ObstacleSpec(circles=[(0.5, 0.5, 0.1)], known=True),
                                       ObstacleSpec(circles=[(1.5, 1.0, 0.08)], velocity=(0.1 if moving else 0.0, 0.0),
                                                    known=False)], 0.1)


def _write(path, blocks, T0, viz_every, moving=False, **kw):
    sink = McapSink(str(path), "x: 1\n", {"seed": 1}, viz_every, 16384, **kw)
    sink.begin({"world": _world(moving), "reference": None, "path": np.array([[0.0, 0.0], [1.0, 1.0]]), "plan": {},
                "T0": T0})
    for b in blocks:
        sink.write(b)
    sink.close()
    return sink


@pytest.mark.parametrize("moving", [False, True])
def test_the_fast_file_is_the_general_file_byte_for_byte(tmp_path, moving):
    blocks, _ = _blocks(np.random.default_rng(3), 700, 80, 0.005)
    _write(tmp_path / "g.mcap", blocks, 0.005, 20, moving, fast=False)
    _write(tmp_path / "f.mcap", blocks, 0.005, 20, moving, fast=True, batch_bytes=1)  # a chunk per block, as general
    assert (tmp_path / "f.mcap").read_bytes() == (tmp_path / "g.mcap").read_bytes()


def _state_class(schema):
    fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))


def _bits(v):
    return np.asarray(v, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("T0,viz_every,batch", [(0.005, 20, 256 * 1024), (0.37, 1, 20000)])
def test_every_record_decodes_with_mcap_and_protobuf(tmp_path, T0, viz_every, batch):
    # (0.37 s, every step a viz step: Timestamps with seconds 0 .. 295 and nanos of 1 to 5 varint bytes)
    rng = np.random.default_rng(7)
    blocks, tr = _blocks(rng, 800, 80, T0)
    _write(tmp_path / "f.mcap", blocks, T0, viz_every, fast=True, batch_bytes=batch)
    data = (tmp_path / "f.mcap").read_bytes()
    reader = make_reader(io.BytesIO(data), validate_crcs=True)
    summary = reader.get_summary()
    n_chunk_msgs = check_chunk_indexes(data, "zstd")
    assert summary.statistics.chunk_count >= (2 if batch < 100000 else 1)
    msgs = list(reader.iter_messages(log_time_order=False))
    assert n_chunk_msgs == len(msgs) == summary.statistics.message_count
    by_topic = {}
    times = []
    for schema, channel, m in msgs:
        by_topic.setdefault(channel.topic, []).append((schema, m))
        times.append(m.log_time)
    assert times == sorted(times)  # file order is log-time order over all channels

    ns = [int(round(t * 1e9)) for t in tr["t"].tolist()]
    State = _state_class(by_topic["/state"][0][0])
    assert len(by_topic["/state"]) == len(tr)
    for i, (_s, m) in enumerate(by_topic["/state"]):
        assert (m.sequence, m.log_time, m.publish_time) == (i, ns[i], ns[i])
        msg = State.FromString(m.data)
        for name, shape, _ in STATE_FIELDS:
            got = list(getattr(msg, name)) if shape else getattr(msg, name)
            assert np.array_equal(_bits(got), _bits(tr[name][i]).reshape(-1) if shape else _bits(tr[name][i])), name

    viz = [i for i in range(len(tr)) if round(tr["t"][i] / T0) % viz_every == 0]
    assert len(by_topic["/tf"]) == len(by_topic["/reference/pose"]) == len(viz)
    for i, (_s, m), (_s2, m2) in zip(viz, by_topic["/tf"], by_topic["/reference/pose"]):
        x, y, th, xr, yr, thr = (float(tr[c][i]) for c in ("x", "y", "theta", "x_ref", "y_ref", "theta_ref"))
        tf = FrameTransform.FromString(m.data)
        assert (m.log_time, tf.timestamp.ToNanoseconds(), tf.parent_frame_id, tf.child_frame_id) == \
            (ns[i], ns[i], "world", "robot")
        assert np.array_equal(_bits([tf.translation.x, tf.translation.y, tf.translation.z, tf.rotation.x,
                                     tf.rotation.y, tf.rotation.z, tf.rotation.w]),
                              _bits([x, y, 0.0, 0.0, 0.0, math.sin(th / 2), math.cos(th / 2)]))
        ref = FrameTransform(parent_frame_id="world", child_frame_id="robot")  # what upb writes for it
        ref.timestamp.FromNanoseconds(ns[i])
        ref.translation.x, ref.translation.y = x, y
        ref.rotation.z, ref.rotation.w = math.sin(th / 2), math.cos(th / 2)
        assert m.data == ref.SerializeToString()
        pf = PoseInFrame.FromString(m2.data)
        assert (m2.log_time, pf.timestamp.ToNanoseconds(), pf.frame_id) == (ns[i], ns[i], "world")
        p = pf.pose
        assert np.array_equal(_bits([p.position.x, p.position.y, p.position.z, p.orientation.z, p.orientation.w]),
                              _bits([xr, yr, 0.0, math.sin(thr / 2), math.cos(thr / 2)]))
        ref = PoseInFrame(frame_id="world")
        ref.timestamp.FromNanoseconds(ns[i])
        ref.pose.position.x, ref.pose.position.y = xr, yr
        ref.pose.orientation.z, ref.pose.orientation.w = math.sin(thr / 2), math.cos(thr / 2)
        assert m2.data == ref.SerializeToString()

    # /sensors: at the viz steps where the shading round(S * 20) (NaN as 0) changes, brute force
    shade, want = None, []
    for i in viz:
        s = tuple(int(round(0.0 if math.isnan(v) else v * 20)) for v in tr["S"][i].tolist())
        if s != shade:
            shade = s
            want.append(i)
    assert 1 < len(want) < len(viz)
    got = by_topic["/sensors"]
    assert [m.log_time for _s, m in got] == [ns[i] for i in want]
    for i, (_s, m) in zip(want, got):
        su = SceneUpdate.FromString(m.data)
        (ent,) = su.entities
        assert (ent.timestamp.ToNanoseconds(), ent.frame_id, ent.id, ent.frame_locked) == (ns[i], "robot", "sensors", True)
        assert len(ent.triangles) == 5 and all(len(tri.points) == 6 for tri in ent.triangles)
        want_a = [0.1 + 0.7 * (v if math.isfinite(v) else 0.0) for v in tr["S"][i].tolist()]
        assert np.array_equal(_bits([tri.color.a for tri in ent.triangles]), _bits(want_a))
        assert [(tri.color.r, tri.color.g, tri.color.b) for tri in ent.triangles] == [(1.0, 0.0, 0.0)] * 5


def _state_messages_so_far(data):
    """/state messages in the complete records of ``data`` (the mcap library's stream reader, as salvage reads a
    killed run's file: no summary, no footer)."""
    n, topics = 0, {}
    try:
        for r in StreamReader(io.BytesIO(data), skip_magic=False).records:
            if isinstance(r, Channel):
                topics[r.id] = r.topic
            elif isinstance(r, Message):
                n += topics[r.channel_id] == "/state"
    except EndOfFile:  # the file ends after its last complete chunk
        pass
    return n


@pytest.mark.parametrize("threaded", [False, True])
def test_a_block_is_on_disk_within_the_bound(tmp_path, threaded):
    """What a killed run loses: the first block is a chunk at once; with batch_seconds=0 every block is; a
    stream reader (no summary, as salvage sees a killed run's file) reads them before close (with the writer
    thread once it has written the chunk it was handed: ``drain``)."""
    blocks, _ = _blocks(np.random.default_rng(5), 400, 80, 0.005)
    path = tmp_path / "k.mcap"
    for batch_seconds, after in ((10.0, [80, 80, 80]), (0.0, [80, 160, 240])):
        sink = McapSink(str(path), "x: 1\n", {}, 20, 16384, fast=True, batch_seconds=batch_seconds,
                        threaded=threaded)
        sink.begin({"world": _world(False), "reference": None, "path": np.zeros((2, 2)), "plan": {}, "T0": 0.005})
        for b, n_state in zip(blocks, after):
            sink.write(b)
            if threaded:
                sink.drain()
            assert _state_messages_so_far(path.read_bytes()) == n_state
        sink.close()
