"""MCAP log of an episode (I/O layer).

Channels
--------
``/state``            ``navexp.State`` (protobuf), one message per simulated step, every field of
                      :data:`navexp.episode.loop.STATE_FIELDS`.
``/state_final``      ``navexp.State``, one message at the end: the state after the last step (t, posture, v,
                      ω, wheel velocities, clearance, mass, inertia; the other fields NaN), so that every
                      metric can be recomputed from the log alone.
``/tf``               ``foxglove.FrameTransform`` world → robot (point C), every ``viz_every`` steps.
``/reference/pose``   ``foxglove.PoseInFrame``, the time-indexed reference point, every ``viz_every`` steps.
``/reference/path``   ``foxglove.PosesInFrame``, the planned polyline (once).
``/robot``            ``foxglove.SceneUpdate``, the robot disk in the robot frame (once, frame-locked).
``/obstacles``        ``foxglove.SceneUpdate``, known (grey) and unknown (orange) circles; once, and every
                      ``viz_every`` steps when some move.
``/sensors``          ``foxglove.SceneUpdate``, the five obstacle sectors, shaded by their readings (at the viz
                      rate, only when the shading changes).

``log_time`` is simulated time in nanoseconds. The resolved config, the
package versions and, at the end, the result are MCAP metadata records.

The ``/state`` messages are encoded with a fixed-layout numpy record per
message that is byte-for-byte valid protobuf wire format (every field is a
``double`` or a packed ``repeated double`` of fixed length), so a block of
steps is encoded in one vectorised operation; any protobuf reader decodes
them with the schema embedded in the file. With numba, :func:`navexp.log.encode_kernel.encode_block` writes a
block's records (``/state``, ``/tf``, ``/reference/pose``, ``/sensors``) in one compiled call, the same bytes
as the general encoder, into chunks of :data:`BATCH_BYTES` or :data:`BATCH_SECONDS` of wall time
(docs/outputs.md#out-log-encoding). With the sink's writer thread, the fast path's blocks are encoded, and its
chunks checksummed, compressed and written, in that thread while the episode computes the next blocks (at most
:data:`BLOCKS_IN_FLIGHT` blocks waiting, drained at ``end`` and ``close``, its errors raised in the caller's
thread; docs/outputs.md#out-log-thread).
"""
from __future__ import annotations

import json
import math
import os
import struct
import queue
import threading
import time
import weakref
import zlib
from typing import Optional

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

from navexp.episode.record import STATE_DTYPE, STATE_FIELDS
from navexp.sim.geometry import SECTOR_EDGES
from . import encode_kernel
from .mcap_encode import MESSAGE_FIXED_BYTES, MESSAGE_HEAD
from .mcap_format import OP_MESSAGE
from .writer import McapBlockWriter

__all__ = ["McapSink", "STATE_MESSAGE", "state_file_descriptor_set", "encode_state_block", "encode_state_wire"]

STATE_TYPE = "navexp.State"


def _state_file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    fd = descriptor_pb2.FileDescriptorProto(name="navexp/state.proto", package="navexp", syntax="proto3")
    msg = fd.message_type.add(name="State")
    for i, (name, shape, _doc) in enumerate(STATE_FIELDS, start=1):
        f = msg.field.add(name=name, number=i, type=descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE)
        f.label = (descriptor_pb2.FieldDescriptorProto.LABEL_REPEATED if shape
                   else descriptor_pb2.FieldDescriptorProto.LABEL_OPTIONAL)
    return fd


def state_file_descriptor_set() -> descriptor_pb2.FileDescriptorSet:
    fds = descriptor_pb2.FileDescriptorSet()
    fds.file.append(_state_file_descriptor())
    return fds


_pool = descriptor_pool.DescriptorPool()
_pool.Add(_state_file_descriptor())
#: The protobuf class of ``/state`` messages (for readers and tests).
STATE_MESSAGE = message_factory.GetMessageClass(_pool.FindMessageTypeByName(STATE_TYPE))


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def _wire_layout():
    """numpy dtype of one encoded message and the constant bytes of its tags."""
    fields, consts = [], {}
    for i, (name, shape, _doc) in enumerate(STATE_FIELDS, start=1):
        if shape:
            n = int(np.prod(shape))
            key = _varint((i << 3) | 2) + _varint(8 * n)  # length-delimited packed doubles
            fields += [(f"_k{i}", "u1", (len(key),)), (name, "<f8", (n,))]
        else:
            key = _varint((i << 3) | 1)  # 64-bit
            fields += [(f"_k{i}", "u1", (len(key),)), (name, "<f8")]
        consts[f"_k{i}"] = np.frombuffer(key, dtype=np.uint8)
    dt = np.dtype(fields)  # packed: no padding between fields
    template = np.zeros(1, dtype=dt)
    for k, v in consts.items():
        template[k] = v
    return dt, template


_WIRE_DTYPE, _WIRE_TEMPLATE = _wire_layout()


def encode_state_wire(block: np.ndarray) -> np.ndarray:
    """The ``/state`` messages of a ``STATE_DTYPE`` block as one array of fixed-size
    records, each row the protobuf wire bytes of one message."""
    n = len(block)
    wire = np.repeat(_WIRE_TEMPLATE, n)
    for name, shape, _doc in STATE_FIELDS:
        wire[name] = block[name].reshape(n, -1) if shape else block[name]
    return wire


def encode_state_block(block: np.ndarray) -> list:
    """Protobuf wire bytes of each row of a ``STATE_DTYPE`` block."""
    raw = encode_state_wire(block).tobytes()
    size = _WIRE_DTYPE.itemsize
    return [raw[i * size:(i + 1) * size] for i in range(len(block))]


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _state_record_layout():
    """The /state Message record for :func:`encode_kernel.encode_block`: its size, the offsets and values of
    its payload's constant bytes (field tags and lengths), the record offset of each double of a
    ``STATE_DTYPE`` row, and the columns of x, y, theta, x_ref, y_ref, theta_ref."""
    head = 9 + MESSAGE_FIXED_BYTES
    tmpl = _WIRE_TEMPLATE.view(np.uint8)
    tag_off, dbl_off = [], []
    for name, _shape, _doc in STATE_FIELDS:
        key = _WIRE_DTYPE.fields["_k%d" % (1 + [f[0] for f in STATE_FIELDS].index(name))]
        tag_off += range(key[1], key[1] + key[0].itemsize)
        off, k = _WIRE_DTYPE.fields[name][1], STATE_DTYPE.fields[name][0].itemsize // 8
        dbl_off += [head + off + 8 * j for j in range(k)]
    tag_off = np.array(tag_off, dtype=np.int64)
    cols = np.array([STATE_DTYPE.fields[c][1] // 8 for c in ("x", "y", "theta", "x_ref", "y_ref", "theta_ref", "S")],
                    dtype=np.int64)
    assert len(dbl_off) == STATE_DTYPE.itemsize // 8
    return head + _WIRE_DTYPE.itemsize, head + tag_off, tmpl[tag_off].copy(), np.array(dbl_off, dtype=np.int64), cols


_STATE_LAYOUT = _state_record_layout()


def _quat_z(theta: float):
    return {"x": 0.0, "y": 0.0, "z": math.sin(theta / 2), "w": math.cos(theta / 2)}


#: zstd's level for the chunks: -3 (a fast level) compresses navexp's blocks to ~52 % at ~0.3 µs per step,
#: level 1 to ~48 % at ~0.7 µs (docs/outputs.md#out-log-encoding)
ZSTD_LEVEL = -3
#: the fast path's chunk: written once its records reach this many bytes (~500 steps) ...
BATCH_BYTES = 256 * 1024
#: ... or once its first block is this old in wall time (what a killed run can lose at most)
BATCH_SECONDS = 0.25
#: with the writer thread, blocks handed to it and not yet encoded: the caller waits beyond this (a killed run
#: loses these blocks and the pending chunk at most)
BLOCKS_IN_FLIGHT = 8
_NO_INT = np.zeros(0, dtype=np.int64)
_NO_BYTES = np.zeros(0, dtype=np.uint8)


def two_cpus() -> bool:
    """Whether the sink's writer thread can have a CPU of its own: this process may run on two CPUs or more. The
    run layer decides the rest (a sweep's jobs write without it: their workers fill the cores, and there the
    thread only adds its hand-offs; docs/outputs.md#out-log-thread). Not the load average: a 1-minute average
    counts the run itself and what has just stopped, so the same command would write one way or the other by
    chance."""
    try:
        return len(os.sched_getaffinity(0)) > 1
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return False


def _stop_thread(q) -> None:
    """The sink was collected without ``close``: end its writer thread (or let the next block's missing sink
    end it, when the queue is full)."""
    try:
        q.put_nowait(None)
    except queue.Full:
        pass


def _writer_thread(ref, q) -> None:
    """The sink's writer thread: encode each block handed to it, in order (:meth:`McapSink._encode`), set each
    drain's marker, end at ``None`` (``close``, or the sink collected); after an error it encodes nothing more
    (the error is raised in the caller's thread by the next ``write``, ``drain`` or ``close``). It holds the
    sink only while it works on a block."""
    while True:
        item = q.get()
        if item is None:
            return
        if isinstance(item, threading.Event):
            item.set()
            continue
        sink = ref()
        if sink is None:
            return
        try:
            if sink._failed is None:
                sink._encode(*item)
        except BaseException as e:  # noqa: BLE001 - any error: raised in the caller's thread
            sink._failed = e
        del sink, item


class McapSink:
    """Episode sink writing ``run.mcap``; see the module docstring for channels."""

    def __init__(self, path: str, config_yaml: str, metadata: dict, viz_every: int = 10,
                 chunk_size: int = 16384, extra_metadata: Optional[dict] = None, fast: Optional[bool] = None,
                 batch_bytes: int = BATCH_BYTES, batch_seconds: float = BATCH_SECONDS, zstd_level: int = ZSTD_LEVEL,
                 compression: str = "zstd", threaded: Optional[bool] = None, streamed: bool = False):
        self.path = path
        # the compiled encoder of a block's records (navexp.log.encode_kernel) when numba is there; the same bytes
        self.fast = encode_kernel.AVAILABLE if fast is None else bool(fast)
        self._fh = open(path, "wb")
        self._w = McapBlockWriter(self._fh, profile="", library="navexp", compression=compression,
                                  chunk_size=chunk_size, zstd_level=zstd_level)
        self._w.add_metadata("navexp.config", {"config_yaml": config_yaml})
        self._w.add_metadata("navexp.run", {k: (v if isinstance(v, str) else json.dumps(v)) for k, v in metadata.items()})
        for name, record in (extra_metadata or {}).items():  # e.g. navexp.scene: a file scene as it was read
            if record is not None:
                self._w.add_metadata(name, {str(k): str(v) for k, v in record.items()})
        self._channels = {}
        self._schemas = {}  # message type name -> schema id
        self.viz_every = int(viz_every)
        self.messages = {}
        self._closed = False
        fds = state_file_descriptor_set()
        sid = self._w.register_schema(name=STATE_TYPE, encoding="protobuf", data=fds.SerializeToString())
        self._state_ch = self._w.register_channel("/state", "protobuf", sid)
        self._state_sid, self._final_ch = sid, None
        self._step = 0
        self._sector_pts = None
        self._last_shade = None
        self._sensors_tail = None  # /sensors: the entity's bytes after its timestamp, and where the alphas are
        self.batch_bytes, self.batch_seconds = int(batch_bytes), float(batch_seconds)
        # the fast path's pending chunk: its records, their index entries, counts (bytes, /state, viz, /sensors
        # records), the wall time of its first block; the scene channels; the /sensors shading last written
        self._pend = self._pend_words = self._st_idx = self._viz_idx = None
        self._pend_ex = []
        self._cnt = np.zeros(4, dtype=np.int64)
        self._sen_counted = 0
        self._pend_since = 0.0
        self._chans = None
        self._shade = np.full(5, np.nan)
        # the fast path's writer thread (``threaded``; by default with two CPUs, two_cpus), started with the first
        # block: its queue (blocks, at most BLOCKS_IN_FLIGHT waiting; a drain's marker; None to stop), the first
        # error it raised (after which it encodes and writes nothing more)
        if threaded is None:
            threaded = two_cpus()
        self._threaded = bool(self.fast and threaded)
        self._thread = self._queue = self._failed = None
        # ``streamed`` (an option, off by default; zstd only): the pending chunk's records compressed block by
        # block as they come, from the chunk's second block (a chunk of one block is compressed when written, as
        # the general path does), so that the run's end waits for one block's compression, not a chunk's. Not
        # the default, with the thread either: a stream compresses ~10 % slower than one call, and the thread's
        # extra calls per block cost the loop's thread more than the end saves (docs/benchmarks.md#bench-log-unstreamed).
        # The stream, its output so far, the CRC32 of the records fed, how many bytes of the chunk were fed.
        self._streams = bool(streamed) and compression == "zstd"
        self._zs = None
        self._zs_out, self._zs_crc, self._fed = [], 0, 0

    @property
    def threaded(self) -> bool:
        """Whether the blocks are encoded and the chunks written by the writer thread."""
        return self._threaded

    # -- helpers ---------------------------------------------------------------
    def _channel(self, topic, msg):
        ch = self._channels.get(topic)
        if ch is None:
            name = type(msg).DESCRIPTOR.full_name
            self.drain()  # the writer thread is done with the writer: register in this thread
            sid = self._schemas.get(name)
            if sid is None:  # one Schema record per message type (/robot, /obstacles, /sensors share one)
                fds = build_file_descriptor_set(type(msg))
                sid = self._schemas[name] = self._w.register_schema(name=name, encoding="protobuf",
                                                                    data=fds.SerializeToString())
            ch = self._channels[topic] = self._w.register_channel(topic, "protobuf", sid)
        return ch

    def _message(self, topic, msg, t):
        """``(channel id, log time ns, payload)`` of one scene message, counted."""
        self.messages[topic] = self.messages.get(topic, 0) + 1
        return self._channel(topic, msg), _ns(t), msg.SerializeToString()

    def _write(self, topic, msg, t):
        ch, ns, data = self._message(topic, msg, t)
        self._w.add_message(ch, log_time=ns, data=data, publish_time=ns)

    def _obstacles_msg(self, t):
        world = self.world
        circles = world.circles_at(t)
        su = SceneUpdate()
        ent = su.entities.add()
        ent.timestamp.FromNanoseconds(_ns(t))
        ent.frame_id = "world"
        ent.id = "obstacles"
        for (cx, cy, r), known in zip(circles, world.known):
            cyl = ent.cylinders.add()
            cyl.pose.position.x, cyl.pose.position.y, cyl.pose.position.z = cx, cy, 0.05
            cyl.pose.orientation.w = 1.0
            cyl.size.x = cyl.size.y = 2 * r
            cyl.size.z = 0.1
            cyl.bottom_scale = cyl.top_scale = 1.0
            if known:
                cyl.color.r, cyl.color.g, cyl.color.b, cyl.color.a = 0.5, 0.5, 0.5, 1.0
            else:
                cyl.color.r, cyl.color.g, cyl.color.b, cyl.color.a = 1.0, 0.55, 0.0, 1.0
        # workspace walls
        xmin, xmax, ymin, ymax = world.bounds
        line = ent.lines.add()
        line.type = 0  # LINE_STRIP
        line.pose.orientation.w = 1.0  # identity pose: the points are in the world frame
        line.thickness = 0.01
        for px, py in ((xmin, ymin), (xmax, ymin), (xmax, ymax), (xmin, ymax), (xmin, ymin)):
            p = line.points.add()
            p.x, p.y = px, py
        line.color.r = line.color.g = line.color.b = 0.1
        line.color.a = 1.0
        return su

    def _sensors_msg(self, t, S):
        if self._sector_pts is None:
            rr, rng = self.world.robot_radius, self.world.range_m
            self._sector_pts = []
            for lo, hi in SECTOR_EDGES:
                pts = [(rr * math.cos(lo), rr * math.sin(lo)), ((rr + rng) * math.cos(lo), (rr + rng) * math.sin(lo)),
                       ((rr + rng) * math.cos(hi), (rr + rng) * math.sin(hi)), (rr * math.cos(hi), rr * math.sin(hi))]
                self._sector_pts.append([pts[i] for i in (0, 1, 2, 0, 2, 3)])
        su = SceneUpdate()
        ent = su.entities.add()
        ent.timestamp.FromNanoseconds(_ns(t))
        ent.frame_id = "robot"
        ent.id = "sensors"
        ent.frame_locked = True
        for pts, s in zip(self._sector_pts, S):
            tri = ent.triangles.add()
            tri.pose.orientation.w = 1.0
            for px, py in pts:
                p = tri.points.add()
                p.x, p.y = px, py
            s = 0.0 if not math.isfinite(s) else float(s)
            tri.color.r, tri.color.g, tri.color.b, tri.color.a = 1.0, 0.0, 0.0, 0.1 + 0.7 * s
        return su

    # -- sink protocol -----------------------------------------------------------
    def begin(self, scene):
        self.world = scene["world"]
        self.T0 = scene["T0"]
        path = scene["path"]
        pf = PosesInFrame(frame_id="world")
        pf.timestamp.FromNanoseconds(0)
        for (px, py) in np.asarray(path).reshape(-1, 2):
            p = pf.poses.add()
            p.position.x, p.position.y = float(px), float(py)
            p.orientation.w = 1.0
        self._write("/reference/path", pf, 0.0)
        su = SceneUpdate()
        ent = su.entities.add()
        ent.frame_id = "robot"
        ent.id = "robot"
        ent.frame_locked = True
        cyl = ent.cylinders.add()
        cyl.pose.orientation.w = 1.0
        cyl.pose.position.z = 0.03
        cyl.size.x = cyl.size.y = 2 * self.world.robot_radius
        cyl.size.z = 0.06
        cyl.bottom_scale = cyl.top_scale = 1.0
        cyl.color.b, cyl.color.a = 0.9, 0.8
        arrow = ent.arrows.add()
        arrow.pose.orientation.w = 1.0
        arrow.shaft_length, arrow.shaft_diameter = self.world.robot_radius, 0.01
        arrow.head_length, arrow.head_diameter = 0.02, 0.02
        arrow.color.r = arrow.color.g = arrow.color.b = arrow.color.a = 1.0
        self._write("/robot", su, 0.0)
        self._write("/obstacles", self._obstacles_msg(0.0), 0.0)

    def write(self, block):
        """One block of steps (see :meth:`_write_general`); with :attr:`fast` its records are encoded by
        :func:`navexp.log.encode_kernel.encode_block` into one buffer, the same bytes. A block after ``close`` is
        refused (the file is finished: it would be lost)."""
        if self._closed:
            raise RuntimeError("McapSink: write after close: the file is closed")
        if self.fast:
            self._write_fast(block)
        else:
            self._write_general(block)

    def _sensors_template(self):
        """The /sensors entity's bytes after its timestamp (as upb serialises :meth:`_sensors_msg`) and the offsets
        of its five alphas, for :func:`encode_kernel.encode_block`."""
        probe = [0.123456789012345 + i for i in range(len(SECTOR_EDGES))]
        ent = self._sensors_msg(0.0, [(a - 0.1) / 0.7 for a in probe]).entities[0]
        alphas = [tri.color.a for tri in ent.triangles]
        ent.ClearField("timestamp")
        tail = ent.SerializeToString()
        offs = []
        for a in alphas:
            key = struct.pack("<d", a)
            if tail.count(key) != 1:  # pragma: no cover - the probe values are chosen to be unique
                raise RuntimeError("McapSink: the /sensors template's alphas are not unique")
            offs.append(tail.index(key))
        if not (128 <= len(tail) + 2 and len(tail) + 19 < 16384):  # pragma: no cover - a 2-byte length varint
            raise RuntimeError(f"McapSink: /sensors entity of {len(tail)} bytes")
        return np.frombuffer(tail, dtype=np.uint8).copy(), np.array(offs, dtype=np.int64)

    def _write_fast(self, block):
        """:meth:`_write_general`'s records, from :func:`navexp.log.encode_kernel.encode_block`, appended to the
        pending chunk; the chunk is written once it holds :attr:`batch_bytes` or its first block is
        :attr:`batch_seconds` old (wall time), so a killed run loses at most that much (docs/outputs.md#out-log-encoding);
        the run's first block is a chunk of its own, written at once. With the writer thread, the block is handed
        to it (:meth:`_encode` runs there, encoding, checksumming, compressing and writing, while the episode
        computes the next blocks); at most :data:`BLOCKS_IN_FLIGHT` blocks wait for it."""
        n = len(block)
        if n == 0:
            return
        block = np.ascontiguousarray(block)
        if self._chans is None:  # the first block (its first row is a viz step): the scene channels, in the
            self._chans = np.array([self._state_ch, self._topic_channel("/tf", FrameTransform),  # general order
                                    self._topic_channel("/reference/pose", PoseInFrame),
                                    self._topic_channel("/sensors", SceneUpdate)], dtype=np.int64)
            self._sen_tail, self._alpha_off = self._sensors_template()
        extras = self._obstacle_records(block) if self.world.moving else None
        if not self._threaded:
            self._encode(block, extras)
            return
        if self._failed is not None:
            raise self._failed
        if self._thread is None:
            self._queue = queue.Queue(maxsize=BLOCKS_IN_FLIGHT)
            # the thread holds the sink weakly: a sink dropped without close is collected, and its thread ends
            self._thread = threading.Thread(target=_writer_thread, args=(weakref.ref(self), self._queue),
                                            name="navexp-log", daemon=True)
            self._thread.start()
            weakref.finalize(self, _stop_thread, self._queue)
        self._queue.put((block, extras))  # waits while BLOCKS_IN_FLIGHT blocks wait for the thread

    def _obstacle_records(self, block):
        """The /obstacles records of a block's viz steps (moving obstacles: built in Python, in the caller's
        thread) for :func:`encode_kernel.encode_block`: their lengths, starts, rows, bytes, total size."""
        t = block["t"]
        extras, ex_rows = [], []
        for i in np.flatnonzero(np.rint(t / self.T0).astype(np.int64) % self.viz_every == 0).tolist():
            tt = float(t[i])
            ch, ns, data = self._message("/obstacles", self._obstacles_msg(tt), tt)
            extras.append(self._record(ch, ns, data))
            ex_rows.append(i)
        ex_len = np.array([len(e) for e in extras], dtype=np.int64)
        ex_start = np.zeros(len(extras), dtype=np.int64)
        np.cumsum(ex_len[:-1], out=ex_start[1:])
        ex_blob = np.frombuffer(bytearray(b"".join(extras)), dtype=np.uint8)  # writable: one kernel type
        return ex_len, ex_start, np.array(ex_rows, dtype=np.int64), ex_blob, int(ex_len.sum())

    def _encode(self, block, extras):
        """Encode a block into the pending chunk and write the chunk when it is due (:meth:`_write_fast`). Runs in
        the writer thread when there is one: the pending chunk's buffers, counts and the message counts of the
        kernel's topics are that thread's until :meth:`drain`."""
        n = len(block)
        if extras is None:
            ex_len = ex_start = ex_rows = _NO_INT
            ex_blob, n_ex = _NO_BYTES, 0
        else:
            ex_len, ex_start, ex_rows, ex_blob, n_ex = extras
        size, tag_off, tag_val, dbl_off, cols = _STATE_LAYOUT
        need = (n * (size + encode_kernel.TF_MAX + encode_kernel.POSE_MAX + encode_kernel.SENSORS_HEAD + len(self._sen_tail))
                + n_ex + 16)  # every row a viz step with /sensors at most; 16: the last 8-byte store's slack
        cnt = self._cnt
        if cnt[0] and (cnt[0] + need > len(self._pend) or cnt[1] + n > len(self._st_idx)):
            self._flush_pending()
        if self._pend is None or len(self._pend) < need or len(self._st_idx) < n:
            self._pend = np.empty(self.batch_bytes + 2 * need, dtype=np.uint8)
            self._pend_words = encode_kernel.word_view(self._pend)
            rows = self.batch_bytes // size + 2 * n
            self._st_idx = np.empty((rows, 2), dtype=np.uint64)
            self._viz_idx = np.empty((3, rows, 2), dtype=np.uint64)  # /tf, /reference/pose, /sensors
        if not cnt[0]:
            self._pend_since = time.monotonic()
        ex_off = np.empty(len(ex_rows), dtype=np.uint64)
        m0, start = int(cnt[2]), int(cnt[0])  # (start > 0: the chunk had a block before this one)
        vz = self._viz_idx
        encode_kernel.encode_block(
            self._pend, self._pend_words, cnt, block.view(np.uint64).reshape(n, -1),
            block.view(np.float64).reshape(n, -1), self._step, self.T0, self.viz_every, size, tag_off, tag_val,
            dbl_off, cols, self._chans, self._shade, self._sen_tail, self._alpha_off, ex_blob, ex_rows, ex_start,
            ex_len, self._st_idx, vz[0], vz[1], vz[2], ex_off)
        if cnt[0] > len(self._pend) - 16:  # pragma: no cover - `need` bounds every record the kernel writes
            raise RuntimeError(f"McapSink: encoded {int(cnt[0])} bytes into a buffer of {len(self._pend)}")
        if len(ex_rows):
            self._pend_ex.append(np.stack([np.rint(block["t"][ex_rows] * 1e9).astype(np.uint64), ex_off], axis=1))
        self._step += n
        msgs = self.messages
        m = int(cnt[2]) - m0
        msgs["/tf"] = msgs.get("/tf", 0) + m
        msgs["/reference/pose"] = msgs.get("/reference/pose", 0) + m
        n_sen = int(cnt[3]) - self._sen_counted
        if n_sen:
            msgs["/sensors"] = msgs.get("/sensors", 0) + n_sen
            self._sen_counted = int(cnt[3])
        msgs["/state"] = msgs.get("/state", 0) + n
        if self._streams and start:  # from the chunk's second block: its bytes so far, then each block's
            if self._zs is None:
                self._zs, self._zs_out, self._zs_crc, self._fed = self._w.stream_compressor(), [], 0, 0
            piece = self._pend[self._fed:int(cnt[0])]
            self._zs_crc = zlib.crc32(piece, self._zs_crc)
            out = self._zs.compress(piece)
            if out:
                self._zs_out.append(out)
            self._fed = int(cnt[0])
        if (cnt[0] >= self.batch_bytes or time.monotonic() - self._pend_since >= self.batch_seconds
                or self._step == n):  # the first block at once: a run killed early leaves its start
            self._flush_pending()

    def _flush_pending(self):
        """Write the pending records (:meth:`_encode`) as one chunk, handed to the OS (in the writer thread when
        there is one, or in this thread once it is drained); the buffers are reused for the next chunk."""
        cnt = self._cnt
        if not cnt[0]:
            return
        m, ms = int(cnt[2]), int(cnt[3])
        chans = self._chans.tolist()
        index = {chans[1]: self._viz_idx[0, :m], chans[2]: self._viz_idx[1, :m], chans[3]: self._viz_idx[2, :ms]}
        if self._pend_ex:
            index[self._channels["/obstacles"]] = np.concatenate(self._pend_ex)
        index[chans[0]] = self._st_idx[:int(cnt[1])]
        packed = None
        if self._zs is not None:  # the records compressed as they came (_encode)
            if self._fed != int(cnt[0]):  # pragma: no cover - every block is fed before a chunk is written
                raise RuntimeError(f"McapSink: {self._fed} of the chunk's {int(cnt[0])} bytes compressed")
            self._zs_out.append(self._zs.flush())
            packed = (self._zs_crc, b"".join(self._zs_out))
            self._zs, self._zs_out = None, []
        self._w.add_records(self._pend[:int(cnt[0])], index, packed)
        self._w.flush_chunk()  # the writer holds no reference to the buffers after this: they are reused
        cnt[:] = 0
        self._sen_counted = 0
        self._pend_ex = []

    def drain(self):
        """Wait until the writer thread has encoded every block it was handed (and written the chunks that were
        due; the pending chunk is written by ``end``/``close``); raise its error in this thread (again at every
        later call: after a failed write the file gets no more chunks, salvage reads what it has). The thread
        sets a marker put behind the blocks, so an interrupt here leaves nothing to account for: the blocks
        stay in flight and ``close`` waits for them."""
        if self._thread is not None and self._thread.is_alive():
            done = threading.Event()
            self._queue.put(done)
            done.wait()
        if self._failed is not None:
            raise self._failed

    @staticmethod
    def _record(ch: int, ns: int, data: bytes) -> bytes:
        return MESSAGE_HEAD.pack(OP_MESSAGE, MESSAGE_FIXED_BYTES + len(data), ch, 0, ns, ns) + data

    def _topic_channel(self, topic, cls):
        ch = self._channels.get(topic)
        return ch if ch is not None else self._channel(topic, cls())

    def _write_general(self, block):
        """One block of steps: its ``/state`` messages with the scene topics of each viz step
        interleaved by log time (each just before the ``/state`` message of its step, so the file is
        in non-decreasing log time over all channels), then one chunk handed to the OS (a killed run
        loses at most a block)."""
        t_ns = np.rint(block["t"] * 1e9).astype(np.int64)
        k = np.rint(block["t"] / self.T0).astype(np.int64)
        viz = block[k % self.viz_every == 0]
        scene = []  # (channel, log time, payload) of the viz steps, in time order
        if len(viz):  # columns as Python floats once per block (the same values as per-record reads)
            cols = zip(viz["t"].tolist(), viz["x"].tolist(), viz["y"].tolist(), viz["theta"].tolist(),
                       viz["x_ref"].tolist(), viz["y_ref"].tolist(), viz["theta_ref"].tolist(),
                       viz["S"].tolist(), np.round(np.nan_to_num(viz["S"]) * 20).astype(int).tolist())
        else:
            cols = ()
        moving = self.world.moving
        for t, x, y, th, x_ref, y_ref, th_ref, S, shade in cols:
            ns = _ns(t)
            tf = FrameTransform(parent_frame_id="world", child_frame_id="robot")
            tf.timestamp.FromNanoseconds(ns)
            tf.translation.x, tf.translation.y = x, y
            q = _quat_z(th)
            tf.rotation.z, tf.rotation.w = q["z"], q["w"]
            scene.append(self._message("/tf", tf, t))
            pf = PoseInFrame(frame_id="world")
            pf.timestamp.FromNanoseconds(ns)
            pf.pose.position.x, pf.pose.position.y = x_ref, y_ref
            q = _quat_z(th_ref)
            pf.pose.orientation.z, pf.pose.orientation.w = q["z"], q["w"]
            scene.append(self._message("/reference/pose", pf, t))
            # the sector wedges only when their shading changes (the entity persists in Foxglove)
            shade = tuple(shade)
            if shade != self._last_shade:
                self._last_shade = shade
                scene.append(self._message("/sensors", self._sensors_msg(t, S), t))
            if moving:
                scene.append(self._message("/obstacles", self._obstacles_msg(t), t))
        self._w.add_fixed_messages(self._state_ch, t_ns, encode_state_wire(block), first_sequence=self._step,
                                   inserts=scene)
        self._step += len(block)
        self.messages["/state"] = self.messages.get("/state", 0) + len(block)
        self._w.flush_chunk()

    def end(self, result):
        self.drain()
        self._flush_pending()
        final = getattr(result, "final", None)
        if final is not None:  # the state after the last step, same schema (navexp issue 11)
            if self._final_ch is None:
                self._final_ch = self._w.register_channel("/state_final", "protobuf", self._state_sid)
            self._w.add_fixed_messages(self._final_ch, np.rint(final["t"] * 1e9).astype(np.int64),
                                       encode_state_wire(final), first_sequence=0)
            self.messages["/state_final"] = 1
        self._w.add_metadata("navexp.result", {"status": result.status, "reason": result.reason,
                                               "steps": str(result.steps)})

    def close(self):
        """Finish the file (index and footer); safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        try:
            self.drain()
            self._flush_pending()
            self._w.finish()
        finally:
            try:
                if self._thread is not None:  # joined on every path: no chunk is written after the file is closed
                    self._queue.put(None)
                    self._thread.join()
            finally:
                self._fh.flush()
                os.fsync(self._fh.fileno())
                self._fh.close()
