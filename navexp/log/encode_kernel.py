"""The compiled encoder of a block's MCAP records (docs/outputs.md#out-log-encoding).

:func:`encode_block` writes, for one block of ``STATE_DTYPE`` rows, every Message record of the block into the
pending chunk's buffer in file order: at each viz step its ``/tf`` (``foxglove.FrameTransform``),
``/reference/pose`` (``foxglove.PoseInFrame``) and, when the sector shading changed, ``/sensors``
(``foxglove.SceneUpdate``, from a template of its constant bytes) records, then any complete records built in
Python for that step (``/obstacles`` of moving obstacles, rare); then every row's ``/state`` record (header +
the fixed-layout protobuf wire bytes of :func:`navexp.log.sink.encode_state_wire`). It notes every record's
Message Index entry. No per-row Python, no second copy of the rows.

The ``/tf``, ``/reference/pose`` and ``/sensors`` payloads are byte for byte what ``google.protobuf`` (upb) serialises for
the message the general sink builds (fields in number order, a double left out when its bits are zero — so
``-0.0`` is kept —, the Timestamp's seconds/nanos as varints, left out when 0; the /sensors alphas 0.1 + 0.7 S are always written,
as upb does for readings S >= 0): the file's message bytes do
not depend on which encoder ran (``tests/log/test_encode_kernel.py`` checks both against ``google.protobuf``
and the independent ``mcap`` reader).

With numba missing or ``NUMBA_DISABLE_JIT=1`` the sink does not call this module (its per-row loops would be
slow in Python); it keeps the general encoder (:meth:`navexp.log.sink.McapSink.write`), same bytes.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["AVAILABLE", "encode_block", "word_view", "TF_MAX", "POSE_MAX"]

try:
    import numba as _numba

    AVAILABLE = not _numba.config.DISABLE_JIT
except ImportError:  # pragma: no cover
    _numba = None
    AVAILABLE = False

if AVAILABLE:
    _jit = _numba.njit(cache=True, error_model="numpy", nogil=True)
    _inl = _numba.njit(cache=True, error_model="numpy", inline="always")
else:  # the functions stay plain Python (not called by the sink then; tests may call them)
    def _jit(f):
        return f

    _inl = _jit

#: upper bounds of one /tf and one /reference/pose Message record (31-byte header + payload)
TF_MAX = 31 + 2 + 17 + 7 + 7 + 2 + 18 + 2 + 18
POSE_MAX = 31 + 2 + 17 + 7 + 2 + 2 + 18 + 2 + 18
#: a /sensors record's bytes beyond its entity's template: header 31, SceneUpdate tag and 2-byte length 3, Timestamp 19
SENSORS_HEAD = 31 + 3 + 19
_HEAD = 31  # opcode 1, length 8, channel 2, sequence 4, log_time 8, publish_time 8


@_inl
def _put_w(o64, p, w):
    """The 8 bytes of ``w`` (uint64, little-endian on the machine's order) at byte ``p`` of the buffer,
    through its 8-way strided uint64 view (``o64[k, q]`` = bytes ``k + 8 q``..: one store, unaligned)."""
    o64[p & 7, p >> 3] = w


@_inl
def _put_varint(out, p, v):
    while v >= 0x80:
        out[p] = (v & 0x7F) | 0x80
        v >>= 7
        p += 1
    out[p] = v
    return p + 1


@_inl
def _put_double(out, o64, p, tag, v, scratch, sw):
    """The protobuf field ``tag`` (64-bit wire type) with value ``v``, left out when its bits are all zero
    (proto3 implicit presence, as upb serialises it: -0.0 is written)."""
    if v == 0.0 and math.copysign(1.0, v) > 0.0:
        return p
    out[p] = tag
    scratch[0] = v
    _put_w(o64, p + 1, sw[0])
    return p + 9


@_inl
def _put_timestamp(out, p, ns):
    """``google.protobuf.Timestamp`` as field 1 (``FromNanoseconds(ns)``, ``ns`` >= 0)."""
    sec = ns // 1000000000
    nanos = ns - sec * 1000000000
    out[p] = 0x0A
    q = p + 2
    if sec != 0:
        out[q] = 0x08
        q = _put_varint(out, q + 1, sec)
    if nanos != 0:
        out[q] = 0x10
        q = _put_varint(out, q + 1, nanos)
    out[p + 1] = q - p - 2
    return q


@_inl
def _put_str5(out, p, tag, c0, c1, c2, c3, c4):
    """The string field ``tag`` with the 5 characters ``c0``..``c4``."""
    out[p] = tag
    out[p + 1] = 5
    out[p + 2] = c0
    out[p + 3] = c1
    out[p + 4] = c2
    out[p + 5] = c3
    out[p + 6] = c4
    return p + 7


@_inl
def _put_xy(out, o64, p, tag, x, y, scratch, sw):
    """A ``foxglove.Vector3`` field ``tag`` with x, y set (z = 0)."""
    out[p] = tag
    q = _put_double(out, o64, p + 2, 0x09, x, scratch, sw)
    q = _put_double(out, o64, q, 0x11, y, scratch, sw)
    out[p + 1] = q - p - 2
    return q


@_inl
def _put_quat_z(out, o64, p, tag, theta, scratch, sw):
    """A ``foxglove.Quaternion`` field ``tag``: the rotation by ``theta`` about z (x = y = 0)."""
    out[p] = tag
    q = _put_double(out, o64, p + 2, 0x19, math.sin(theta / 2), scratch, sw)
    q = _put_double(out, o64, q, 0x21, math.cos(theta / 2), scratch, sw)
    out[p + 1] = q - p - 2
    return q


@_inl
def _put_head(out, o64, p, end, channel, seq, ns):
    """The Message record header at ``p`` for the payload ``out[p + 31:end]``."""
    out[p] = 0x05
    _put_w(o64, p + 1, np.uint64(end - p - 9))
    out[p + 9] = channel & 0xFF
    out[p + 10] = (channel >> 8) & 0xFF
    out[p + 11] = seq & 0xFF
    out[p + 12] = (seq >> 8) & 0xFF
    out[p + 13] = (seq >> 16) & 0xFF
    out[p + 14] = (seq >> 24) & 0xFF
    _put_w(o64, p + 15, np.uint64(ns))
    _put_w(o64, p + 23, np.uint64(ns))


@_jit
def encode_block(out, o64, cnt, words, vals, seq0, T0, viz_every, size, tag_off, tag_val, dbl_off, cols, chans,
                 shade, sen_tail, alpha_off, ex_blob, ex_row, ex_start, ex_len, st_idx, tf_idx, pose_idx, sen_idx,
                 ex_off):
    """Append the block's Message records to ``out`` (uint8); ``cnt`` (int64[4]): the bytes, /state, viz and
    /sensors records written so far, updated.

    ``o64``: ``out`` as its 8-way strided uint64 view (:func:`word_view`); ``words``: the block as (n, fields)
    uint64 (its doubles' bits), ``vals`` the same as float64; ``seq0``: the first row's sequence; a row is a viz
    step when ``rint(t / T0) % viz_every == 0``; its log time is ``rint(t * 1e9)`` ns; ``size``: the /state
    record's bytes; ``tag_off``, ``tag_val``: its constant bytes (field tags and lengths) by offset; ``dbl_off``:
    the record offset of each double of the row; ``cols``: the columns of x, y, theta, x_ref, y_ref, theta_ref,
    S in ``vals``; ``chans``: the channel ids of /state, /tf, /reference/pose, /sensors; ``shade``: the
    /sensors shading last written (5 floats, updated), a /sensors message is written at a viz step whose
    ``rint(S * 20)`` (NaN as 0) differs; ``sen_tail``: that message's entity bytes after its timestamp, with
    the five alphas at ``alpha_off``; ``ex_*``: complete records to write at the viz step of row ``ex_row[k]``
    (non-decreasing) after its /sensors, ``ex_blob[ex_start[k]:ex_start[k] + ex_len[k]]``. The Message Index
    entries (log time, offset from the start of ``out``) go into ``st_idx``, ``tf_idx``, ``pose_idx``,
    ``sen_idx`` (rows from ``cnt[1..3]``), the extras' offsets into ``ex_off``. ``out`` needs 16 bytes beyond
    the last record."""
    scratch = np.empty(1, dtype=np.float64)
    sw = scratch.view(np.uint64)
    n = words.shape[0]
    nd = dbl_off.shape[0]
    nt = tag_off.shape[0]
    nex = ex_row.shape[0]
    nsen = sen_tail.shape[0]
    pos = cnt[0]
    ns_ = cnt[1]
    m = cnt[2]
    ms = cnt[3]
    k = 0
    for i in range(n):
        t = vals[i, 0]
        ns = np.int64(np.rint(t * 1e9))
        if np.int64(np.rint(t / T0)) % viz_every == 0:
            tf_idx[m, 0] = ns
            tf_idx[m, 1] = pos  # foxglove.FrameTransform world -> robot
            q = _put_timestamp(out, pos + _HEAD, ns)
            q = _put_str5(out, q, 0x12, 119, 111, 114, 108, 100)  # parent_frame_id "world"
            q = _put_str5(out, q, 0x1A, 114, 111, 98, 111, 116)  # child_frame_id "robot"
            q = _put_xy(out, o64, q, 0x22, vals[i, cols[0]], vals[i, cols[1]], scratch, sw)
            q = _put_quat_z(out, o64, q, 0x2A, vals[i, cols[2]], scratch, sw)
            _put_head(out, o64, pos, q, chans[1], 0, ns)
            pos = q
            pose_idx[m, 0] = ns
            pose_idx[m, 1] = pos  # foxglove.PoseInFrame: the reference point
            q = _put_timestamp(out, pos + _HEAD, ns)
            q = _put_str5(out, q, 0x12, 119, 111, 114, 108, 100)  # frame_id "world"
            out[q] = 0x1A  # pose
            r = _put_xy(out, o64, q + 2, 0x0A, vals[i, cols[3]], vals[i, cols[4]], scratch, sw)
            r = _put_quat_z(out, o64, r, 0x12, vals[i, cols[5]], scratch, sw)
            out[q + 1] = r - q - 2
            _put_head(out, o64, pos, r, chans[2], 0, ns)
            pos = r
            m += 1
            same = True  # the sector wedges only when their shading changes
            for j in range(5):
                s = vals[i, cols[6] + j]
                z = np.rint((0.0 if math.isnan(s) else s) * 20)
                if z != shade[j]:
                    same = False
                shade[j] = z
            if not same:  # foxglove.SceneUpdate: one entity, its timestamp first, then the template
                sen_idx[ms, 0] = ns
                sen_idx[ms, 1] = pos
                ms += 1
                e = _put_timestamp(out, pos + _HEAD + 3, ns)
                for j in range(nsen):
                    out[e + j] = sen_tail[j]
                for j in range(5):
                    s = vals[i, cols[6] + j]
                    scratch[0] = 0.1 + 0.7 * (s if math.isfinite(s) else 0.0)
                    _put_w(o64, e + alpha_off[j], sw[0])
                e += nsen
                L = e - (pos + _HEAD + 3)  # the entity's length, a 2-byte varint (128 .. 16383 bytes: the sink checks)
                out[pos + _HEAD] = 0x12
                out[pos + _HEAD + 1] = (L & 0x7F) | 0x80
                out[pos + _HEAD + 2] = L >> 7
                _put_head(out, o64, pos, e, chans[3], 0, ns)
                pos = e
            while k < nex and ex_row[k] == i:
                ex_off[k] = pos
                a = ex_start[k]
                for j in range(ex_len[k]):
                    out[pos + j] = ex_blob[a + j]
                pos += ex_len[k]
                k += 1
        st_idx[ns_, 0] = ns
        st_idx[ns_, 1] = pos
        ns_ += 1
        _put_head(out, o64, pos, pos + size, chans[0], (seq0 + i) & 0xFFFFFFFF, ns)
        for j in range(nt):
            out[pos + tag_off[j]] = tag_val[j]
        for j in range(nd):
            _put_w(o64, pos + dbl_off[j], words[i, j])
        pos += size
    cnt[0] = pos
    cnt[1] = ns_
    cnt[2] = m
    cnt[3] = ms
    return k


def word_view(out: np.ndarray) -> np.ndarray:
    """``out`` (uint8, C-contiguous) as the (8, len // 8 - 1) uint64 array whose ``[k, q]`` is the 8 bytes from
    byte ``k + 8 q``: any 8 bytes of ``out`` but its last 15 as one element."""
    return np.ndarray(shape=(8, out.size // 8 - 1), dtype=np.uint64, buffer=out, offset=0, strides=(1, 8))
