"""McapBlockWriter files checked by the reference ``mcap`` reader and against ``mcap.writer.Writer``.

Every check reads the bytes with code that is not ours: ``mcap.reader`` (seeking, which uses the
summary and chunk indexes, and non-seeking), ``mcap.records`` record parsers, ``zstandard`` /
``lz4`` decompression, ``zlib.crc32`` and protobuf decoding of the payloads through the schemas
embedded in the file (``mcap_protobuf.decoder.DecoderFactory``).
"""
from __future__ import annotations

import io
import struct
import warnings
import zlib

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer
from mcap_protobuf.decoder import DecoderFactory
from mcap_protobuf.schema import build_file_descriptor_set

from navexp.episode.loop import STATE_DTYPE, STATE_FIELDS
from navexp.log.sink import STATE_MESSAGE, encode_state_block, state_file_descriptor_set
from navexp.log.writer import McapBlockWriter
from testkit import seeking, check_chunk_indexes

COMPRESSIONS = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "": CompressionType.NONE}
T0_NS = 1_000_000  # 1 ms step


# -- content: a script of operations applied identically to both writers --------------------------
def random_block(rng, n, t0):
    block = np.zeros(n, dtype=STATE_DTYPE)
    for name, shape, _ in STATE_FIELDS:
        block[name] = rng.standard_normal((n,) + shape)
    block["t"] = (t0 + np.arange(n)) * 1e-3
    return block


def make_script(rng, n_blocks=6, block=40, flush_every=2, tf_every=10):
    """Operations: ('block', t_ns, [payloads], first_seq), ('one', topic, t_ns, msg, seq),
    ('flush',), ('meta', name, dict). /state in blocks, /tf every ``tf_every`` steps, metadata
    at the start, in the middle and at the end."""
    ops = [("meta", "navexp.config", {"config_yaml": "a: 1\nb: [2, 3]\n"})]
    step = 0
    for b in range(n_blocks):
        blk = random_block(rng, block, step)
        t_ns = np.rint(blk["t"] * 1e9).astype(np.int64)
        ops.append(("block", t_ns, encode_state_block(blk), step))
        for i in range(0, block, tf_every):
            tf = FrameTransform(parent_frame_id="world", child_frame_id="robot")
            tf.timestamp.FromNanoseconds(int(t_ns[i]))
            tf.translation.x, tf.translation.y = float(blk["x"][i]), float(blk["y"][i])
            tf.rotation.w = 1.0
            ops.append(("one", "/tf", int(t_ns[i]), tf, step + i))
        step += block
        if (b + 1) % flush_every == 0:
            ops.append(("flush",))
        if b == n_blocks // 2:
            ops.append(("meta", "navexp.run", {"seed": "7", "ü": "ß ✓"}))
    ops.append(("meta", "navexp.result", {"status": "success", "steps": str(step)}))
    return ops


def state_schema_bytes():
    return state_file_descriptor_set().SerializeToString()


def tf_schema_bytes():
    return build_file_descriptor_set(FrameTransform).SerializeToString()


def write_fast(ops, compression="zstd", **kw):
    buf = io.BytesIO()
    w = McapBlockWriter(buf, profile="", library="navexp", compression=compression, **kw)
    sid = w.register_schema("navexp.State", "protobuf", state_schema_bytes())
    state = w.register_channel("/state", "protobuf", sid, {"unit": "SI"})
    tf_ch = None
    for op in ops:
        if op[0] == "block":
            _, t_ns, payloads, seq = op
            w.add_fixed_messages(state, t_ns, b"".join(payloads), seq)
        elif op[0] == "one":
            _, topic, t, msg, seq = op
            if tf_ch is None:  # registered lazily, after the first chunk may have been written
                tid = w.register_schema("foxglove.FrameTransform", "protobuf", tf_schema_bytes())
                tf_ch = w.register_channel("/tf", "protobuf", tid)
            w.add_message(tf_ch, t, msg.SerializeToString(), publish_time=t, sequence=seq)
        elif op[0] == "flush":
            w.flush_chunk()
        elif op[0] == "meta":
            w.add_metadata(op[1], op[2])
    w.finish()
    return buf.getvalue()


def write_reference(ops, compression="zstd"):
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=1 << 30, compression=COMPRESSIONS[compression])
    w.start(profile="", library="navexp")
    sid = w.register_schema("navexp.State", "protobuf", state_schema_bytes())
    state = w.register_channel("/state", "protobuf", sid, {"unit": "SI"})
    tf_ch = None
    for op in ops:
        if op[0] == "block":
            _, t_ns, payloads, seq = op
            for i, (p, t) in enumerate(zip(payloads, t_ns.tolist())):
                w.add_message(state, log_time=t, data=p, publish_time=t, sequence=seq + i)
        elif op[0] == "one":
            _, topic, t, msg, seq = op
            if tf_ch is None:
                tid = w.register_schema("foxglove.FrameTransform", "protobuf", tf_schema_bytes())
                tf_ch = w.register_channel("/tf", "protobuf", tid)
            w.add_message(tf_ch, log_time=t, data=msg.SerializeToString(), publish_time=t, sequence=seq)
        elif op[0] == "flush":
            w.flush()
        elif op[0] == "meta":
            w.add_metadata(op[1], op[2])
    w.finish()
    return buf.getvalue()


def decoded(reader, **kw):
    """(topic, schema name, log_time, publish_time, sequence, decoded message) in reader order."""
    return [(ch.topic, sc.name if sc else None, m.log_time, m.publish_time, m.sequence, d)
            for sc, ch, m, d in reader.iter_decoded_messages(**kw)]


def nonseeking(data):
    return NonSeekingReader(io.BytesIO(data), validate_crcs=True, decoder_factories=[DecoderFactory()])


def expected_messages(ops):
    """What the script wrote, decoded independently of any MCAP code, in log-time order."""
    out = []
    for op in ops:
        if op[0] == "block":
            _, t_ns, payloads, seq = op
            for i, (p, t) in enumerate(zip(payloads, t_ns.tolist())):
                out.append(("/state", "navexp.State", t, t, seq + i, STATE_MESSAGE.FromString(p)))
        elif op[0] == "one":
            _, topic, t, msg, seq = op
            out.append((topic, "foxglove.FrameTransform", t, t, seq, msg))
    return sorted(out, key=lambda r: r[2])  # stable: file order among equal log times


def canon(rows):
    """Messages of different protobuf classes compare by type name and wire bytes."""
    return [r[:5] + (type(r[5]).DESCRIPTOR.full_name, r[5].SerializeToString(deterministic=True)) for r in rows]


# -- tests -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_same_messages_as_reference_writer(compression):
    rng = np.random.default_rng(1)
    ops = make_script(rng)
    fast, ref = write_fast(ops, compression), write_reference(ops, compression)
    want = canon(expected_messages(ops))
    assert len(want) == 6 * 40 + 6 * 4
    got_seek = canon(decoded(seeking(fast)))
    got_stream = canon(decoded(nonseeking(fast)))
    got_ref = canon(decoded(seeking(ref)))
    assert got_seek == want
    assert got_stream == want
    assert got_ref == want
    # file order (not log-time order) is the write order in both files
    fo = [(r[0], r[2], r[4]) for r in canon(decoded(seeking(fast), log_time_order=False))]
    fo_ref = [(r[0], r[2], r[4]) for r in canon(decoded(seeking(ref), log_time_order=False))]
    assert fo == fo_ref
    # the payload bytes decode to the numbers that were encoded
    st = [r for r in decoded(seeking(fast)) if r[0] == "/state"]
    blk0 = next(op for op in ops if op[0] == "block")
    assert st[0][5].x == pytest.approx(STATE_MESSAGE.FromString(blk0[2][0]).x)


@pytest.mark.parametrize("compression", ["zstd", ""])
def test_summary_schemas_channels_statistics_metadata(compression):
    rng = np.random.default_rng(2)
    ops = make_script(rng)
    fast, ref = write_fast(ops, compression), write_reference(ops, compression)
    s, sr = seeking(fast).get_summary(), seeking(ref).get_summary()
    assert s is not None
    assert {k: (v.name, v.encoding, v.data) for k, v in s.schemas.items()} == \
           {k: (v.name, v.encoding, v.data) for k, v in sr.schemas.items()}
    assert {k: (v.topic, v.message_encoding, v.schema_id, v.metadata) for k, v in s.channels.items()} == \
           {k: (v.topic, v.message_encoding, v.schema_id, v.metadata) for k, v in sr.channels.items()}
    st = s.statistics
    n_state = sum(len(op[2]) for op in ops if op[0] == "block")
    n_tf = sum(1 for op in ops if op[0] == "one")
    by_topic = {s.channels[c].topic: n for c, n in st.channel_message_counts.items()}
    assert by_topic == {"/state": n_state, "/tf": n_tf}
    assert st.message_count == n_state + n_tf
    assert (st.schema_count, st.channel_count, st.metadata_count, st.attachment_count) == (2, 2, 3, 0)
    assert st.chunk_count == len(s.chunk_indexes) == 3 == sr.statistics.chunk_count
    all_t = [r[2] for r in expected_messages(ops)]
    assert (st.message_start_time, st.message_end_time) == (min(all_t), max(all_t))
    assert st.channel_message_counts == sr.statistics.channel_message_counts
    # metadata through the metadata index (seeking) and by scanning (non-seeking)
    want_meta = [(op[1], op[2]) for op in ops if op[0] == "meta"]
    assert [(m.name, m.metadata) for m in seeking(fast).iter_metadata()] == want_meta
    assert [(m.name, m.metadata) for m in nonseeking(fast).iter_metadata()] == want_meta
    # the header
    h = seeking(fast).get_header()
    assert (h.profile, h.library) == ("", "navexp")


@pytest.mark.parametrize("compression", ["zstd", "lz4", ""])
def test_chunk_and_message_indexes_point_at_the_right_bytes(compression):
    rng = np.random.default_rng(3)
    ops = make_script(rng, n_blocks=5, flush_every=2)
    fast = write_fast(ops, compression)
    assert check_chunk_indexes(fast, compression) == len(expected_messages(ops))


def test_message_index_is_in_log_time_order_across_blocks_and_single_messages():
    """Blocks sorted in themselves but overlapping in time, plus single messages, in one chunk."""
    buf = io.BytesIO()
    w = McapBlockWriter(buf, compression="")
    a, b = w.register_channel("/a", "raw", 0), w.register_channel("/b", "raw", 0)
    w.add_fixed_messages(a, np.arange(10, 20), bytes(30), 0)
    w.add_message(a, 15, b"s1")
    w.add_message(b, 3, b"s2")
    w.add_fixed_messages(a, np.arange(0, 10) * 2, bytes(30), 10)  # 0..18: overlaps the first block
    w.add_message(a, 12, b"s3")
    w.add_fixed_messages(b, np.array([1, 2]), bytes(4), 0)
    c = w.register_channel("/c", "raw", 0)  # in time order: block, single, block
    w.add_fixed_messages(c, np.arange(0, 5), bytes(5), 0)
    w.add_message(c, 5, b"s4")
    w.add_fixed_messages(c, np.arange(6, 10), bytes(4), 6)
    w.finish()
    data = buf.getvalue()
    assert check_chunk_indexes(data, "") == 10 + 1 + 1 + 10 + 1 + 2 + 10
    assert len(seeking(data).get_summary().chunk_indexes) == 1
    got = [(c.topic, m.log_time, m.data) for _, c, m in seeking(data).iter_messages(starting_at=12, ending_before=16)]
    want = sorted([("/a", t, bytes(3)) for t in (12, 13, 14, 15)] + [("/a", 15, b"s1"), ("/a", 12, b"s3")]
                  + [("/a", t, bytes(3)) for t in (12, 14)], key=lambda r: r[1])
    assert sorted(got, key=lambda r: (r[1], r[2])) == sorted(want, key=lambda r: (r[1], r[2]))


def test_footer_summary_crc_and_offsets():
    rng = np.random.default_rng(4)
    fast = write_fast(make_script(rng, n_blocks=3), "zstd", data_crc=True)
    assert fast[:8] == fast[-8:] == b"\x89MCAP0\r\n"
    op, length = struct.unpack_from("<BQ", fast, len(fast) - 8 - 29)
    assert (op, length) == (0x02, 20)
    summary_start, offsets_start, crc = struct.unpack_from("<QQI", fast, len(fast) - 8 - 20)
    assert crc == zlib.crc32(fast[summary_start:len(fast) - 8 - 4])
    # the record just before the summary is Data End, with the CRC of everything before it
    op, length = struct.unpack_from("<BQ", fast, summary_start - 13)
    assert (op, length) == (0x0F, 4)
    assert struct.unpack_from("<I", fast, summary_start - 4)[0] == zlib.crc32(fast[:summary_start - 13])
    # summary offsets: each group holds only records of its opcode
    p = offsets_start
    groups = 0
    while p < len(fast) - 8 - 29:
        op, length = struct.unpack_from("<BQ", fast, p)
        assert op == 0x0E
        gop, gstart, glen = struct.unpack_from("<BQQ", fast, p + 9)
        q = gstart
        while q < gstart + glen:
            rop, rlen = struct.unpack_from("<BQ", fast, q)
            assert rop == gop
            q += 9 + rlen
        assert q == gstart + glen
        groups += 1
        p += 9 + length
    assert groups == 5  # schema, channel, statistics, chunk index, metadata index


def test_time_and_topic_filtering():
    rng = np.random.default_rng(5)
    ops = make_script(rng, n_blocks=6, flush_every=1)
    fast = write_fast(ops, "zstd")
    want = canon(expected_messages(ops))
    for a, b in [(0, 10**18), (37 * T0_NS, 121 * T0_NS), (80 * T0_NS, 80 * T0_NS + 1), (500 * T0_NS, 10**12)]:
        sel = [r for r in want if a <= r[2] < b]
        assert canon(decoded(seeking(fast), starting_at=a, ending_before=b)) == sel
        assert canon(decoded(nonseeking(fast), starting_at=a, ending_before=b)) == sel
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            got = [(c.topic, m.log_time, m.sequence) for _, c, m in
                   seeking(fast).iter_messages(start_time=a, end_time=b)]
        assert got == [(r[0], r[2], r[4]) for r in sel]
    got_tf = canon(decoded(seeking(fast), topics=["/tf"]))
    assert got_tf == [r for r in want if r[0] == "/tf"] and len(got_tf) == 24
    rev = canon(decoded(seeking(fast), reverse=True))
    assert [r[2] for r in rev] == sorted((r[2] for r in want), reverse=True)


def _read_until_error(data):
    out, err = [], None
    r = NonSeekingReader(io.BytesIO(data), validate_crcs=True, decoder_factories=[DecoderFactory()])
    try:
        for sc, ch, m, d in r.iter_decoded_messages(log_time_order=False):
            out.append((ch.topic, sc.name, m.log_time, m.publish_time, m.sequence, d))
    except (McapError, struct.error, EOFError, ValueError) as e:  # the truncated tail
        err = e
    return out, err


def test_truncated_file_is_readable_up_to_the_complete_chunks():
    rng = np.random.default_rng(6)
    ops = make_script(rng, n_blocks=6, flush_every=1)
    buf = io.BytesIO()
    # write through a recorder that keeps the file size after each flush_chunk
    w = McapBlockWriter(buf, compression="zstd")
    sid = w.register_schema("navexp.State", "protobuf", state_schema_bytes())
    ch = w.register_channel("/state", "protobuf", sid)
    sizes, per_chunk = [], []
    for op in ops:
        if op[0] == "block":
            w.add_fixed_messages(ch, op[1], b"".join(op[2]), op[3])
            per_chunk.append([("/state", "navexp.State", t, t, op[3] + i, STATE_MESSAGE.FromString(p))
                              for i, (p, t) in enumerate(zip(op[2], op[1].tolist()))])
        elif op[0] == "flush":
            w.flush_chunk()
            sizes.append(len(buf.getvalue()))
    assert len(sizes) == 6
    full = buf.getvalue()
    for k in (1, 3, 5):
        want = canon([m for c in per_chunk[:k] for m in c])
        index_len = 9 + 6 + 16 * 40  # the one Message Index record after chunk k+1
        for cut in (sizes[k - 1], sizes[k - 1] + 5, (sizes[k - 1] + sizes[k]) // 2, sizes[k] - index_len - 1):
            got, err = _read_until_error(full[:cut])
            assert canon(got) == want, (k, cut)
            assert err is not None  # no footer: the reader reports the end it did not find
        # chunk k+1 complete, only its message index cut: its messages are readable too
        got, err = _read_until_error(full[:sizes[k] - 1])
        assert canon(got) == canon([m for c in per_chunk[:k + 1] for m in c]) and err is not None
    # before the first chunk there is nothing, but the head is valid
    got, err = _read_until_error(full[:sizes[0] - 9 - 6 - 16 * 40 - 1])
    assert got == [] and err is not None
    w.finish()


@pytest.mark.parametrize("compression", ["zstd", ""])
def test_empty_files_are_valid(compression):
    # nothing at all
    buf = io.BytesIO()
    McapBlockWriter(buf, compression=compression).finish()
    data = buf.getvalue()
    assert list(seeking(data).iter_messages()) == []
    assert list(nonseeking(data).iter_messages()) == []
    st = seeking(data).get_summary().statistics
    assert (st.message_count, st.chunk_count, st.channel_count) == (0, 0, 0)
    # schema, channel and metadata but no messages
    buf = io.BytesIO()
    w = McapBlockWriter(buf, compression=compression)
    sid = w.register_schema("navexp.State", "protobuf", state_schema_bytes())
    w.register_channel("/state", "protobuf", sid)
    w.add_metadata("navexp.result", {"status": "aborted"})
    w.flush_chunk()  # nothing buffered: no chunk
    w.add_fixed_messages(1, np.zeros(0, dtype=np.int64), b"", 0)
    w.finish()
    data = buf.getvalue()
    s = seeking(data).get_summary()
    assert s.statistics.message_count == 0 and s.chunk_indexes == []
    assert [c.topic for c in s.channels.values()] == ["/state"]
    assert list(seeking(data).iter_messages()) == [] and list(nonseeking(data).iter_messages()) == []
    assert [m.name for m in seeking(data).iter_metadata()] == ["navexp.result"]


def test_finish_is_idempotent_and_closes_for_writing():
    buf = io.BytesIO()
    w = McapBlockWriter(buf, compression="lz4")
    sid = w.register_schema("s", "", b"")
    ch = w.register_channel("/raw", "raw", 0)
    w.add_message(ch, 5, b"abc")
    w.finish()
    once = buf.getvalue()
    w.finish()
    assert buf.getvalue() == once
    with pytest.raises(RuntimeError):
        w.add_message(ch, 6, b"x")
    m = list(seeking(once).iter_messages())
    assert [(c.topic, msg.log_time, msg.publish_time, msg.data) for _, c, msg in m] == [("/raw", 5, 5, b"abc")]
    assert sid == 1


def test_auto_chunking_sequences_and_unsorted_times():
    """chunk_size splits chunks by itself; sequences wrap mod 2**32; out-of-order log times in a
    block are still found by time queries and listed in log-time order."""
    rng = np.random.default_rng(7)
    n, size = 300, 24
    payload = rng.bytes(n * size)
    t = rng.permutation(n).astype(np.int64) * 1000 + 10
    buf = io.BytesIO()
    w = McapBlockWriter(buf, compression="zstd", chunk_size=2000)
    ch = w.register_channel("/raw", "raw", 0)
    for a in range(0, n, 30):
        w.add_fixed_messages(ch, t[a:a + 30], payload[a * size:(a + 30) * size], 2**32 - 45 + a)
    w.finish()
    data = buf.getvalue()
    s = seeking(data).get_summary()
    assert len(s.chunk_indexes) == s.statistics.chunk_count > 1
    msgs = [m for _, _, m in seeking(data).iter_messages()]
    assert [m.log_time for m in msgs] == sorted(t.tolist())
    by_t = {m.log_time: m for m in msgs}
    for i in range(n):
        m = by_t[int(t[i])]
        assert m.data == payload[i * size:(i + 1) * size]
        assert m.sequence == (2**32 - 45 + i) % 2**32
    sel = [m.log_time for _, _, m in seeking(data).iter_messages(starting_at=50_010, ending_before=120_010)]
    assert sel == list(range(50_010, 120_010, 1000))


def test_bad_arguments():
    buf = io.BytesIO()
    with pytest.raises(ValueError, match="^compression"):
        McapBlockWriter(buf, compression="gzip")
    w = McapBlockWriter(buf, compression="")
    with pytest.raises(ValueError, match="^schema_id"):
        w.register_channel("/a", "raw", 3)
    ch = w.register_channel("/a", "raw", 0)
    with pytest.raises(ValueError, match="^channel_id"):
        w.add_message(ch + 1, 0, b"")
    with pytest.raises(ValueError, match="^payload"):
        w.add_fixed_messages(ch, np.arange(3), b"12345678", 0)
    with pytest.raises(ValueError, match="^log_times"):
        w.add_fixed_messages(ch, np.array([-1, 2]), b"1234", 0)
    with pytest.raises(ValueError, match="^log_time"):
        w.add_message(ch, -5, b"")
    with pytest.raises(ValueError, match="^metadata"):
        w.register_channel("/b", "raw", 0, {"k": 1})


def test_numpy_payload_gives_the_same_file_as_bytes():
    """A C-contiguous numpy array of wire rows is accepted without tobytes(); the file is the same."""
    rng = np.random.default_rng(8)
    blk = random_block(rng, 40, 0)
    payload = b"".join(encode_state_block(blk))
    t_ns = np.rint(blk["t"] * 1e9).astype(np.int64)
    files = []
    for p in (payload, np.frombuffer(payload, dtype=np.uint8).reshape(40, -1), bytearray(payload)):
        buf = io.BytesIO()
        w = McapBlockWriter(buf, compression="lz4")
        w.add_fixed_messages(w.register_channel("/raw", "raw", 0), t_ns, p, 0)
        w.finish()
        files.append(buf.getvalue())
    assert files[0] == files[1] == files[2]
    assert [m.data for _, _, m in seeking(files[0]).iter_messages()] == encode_state_block(blk)
    w = McapBlockWriter(io.BytesIO())
    ch = w.register_channel("/raw", "raw", 0)
    with pytest.raises(ValueError, match="^payload"):
        w.add_fixed_messages(ch, t_ns, np.zeros((40, 80))[:, ::2], 0)
