"""``/state`` decoded with the schema the log embeds (I/O layer; under :mod:`navexp.log.reader`).

The schema must be a protobuf ``navexp.State`` of doubles (repeated fields allowed) holding at least
``REQUIRED_STATE_FIELDS``; anything else is a :class:`navexp.log.limits.LogError` with a one-line message.
"""
from __future__ import annotations

from typing import Dict, List

import numpy as np

from .limits import LogError

__all__ = ["REQUIRED_STATE_FIELDS", "message_class", "state_layout", "decode_state"]

#: fields of ``/state`` that replay and analysis need (the rest is decoded when present)
REQUIRED_STATE_FIELDS = ("t", "x", "y", "theta", "x_ref", "y_ref")


def message_class(name: str, fds_bytes: bytes):
    """The protobuf message class ``name`` built from the FileDescriptorSet ``fds_bytes`` (nothing is executed)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    fds = descriptor_pb2.FileDescriptorSet()
    fds.ParseFromString(fds_bytes)
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def state_layout(fds_bytes: bytes):
    """(message class, [(name, repeated)]) of the embedded navexp.State schema, or LogError."""
    from google.protobuf import descriptor_pb2

    try:
        cls = message_class("navexp.State", fds_bytes)
    except Exception as e:  # noqa: BLE001 - any parse failure of untrusted bytes
        raise LogError(f"/state schema is not a valid protobuf descriptor of navexp.State "
                       f"({type(e).__name__}: {str(e)[:80]})") from None
    fields = []
    for f in cls.DESCRIPTOR.fields:
        if f.type != descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE:
            raise LogError(f"/state schema field {f.name!r} is not a double (type {f.type}); unsupported schema")
        rep = f.is_repeated if hasattr(f, "is_repeated") else f.label == f.LABEL_REPEATED
        fields.append((f.name, bool(rep)))
    names = {n for n, _ in fields}
    missing = [n for n in REQUIRED_STATE_FIELDS if n not in names]
    if missing:
        raise LogError(f"/state schema lacks required fields {missing}; not a navexp.State log")
    return cls, fields


def decode_state(fds_bytes: bytes, payloads: List[bytes]) -> np.ndarray:
    """Decode ``/state`` payloads with the embedded schema into a structured array.

    Repeated fields take their length from the first message; every message
    must agree (LogError otherwise). Missing scalars read NaN.
    """
    cls, fields = state_layout(fds_bytes)
    n = len(payloads)
    if n == 0:
        return np.zeros(0, dtype=[(name, np.float64) for name, _ in fields])
    cols: Dict[str, list] = {name: [] for name, _ in fields}
    msg = cls()
    for k, raw in enumerate(payloads):
        try:
            msg.Clear()
            msg.ParseFromString(raw)
        except Exception:  # noqa: BLE001 - DecodeError and friends
            raise LogError(f"/state message {k} does not decode as navexp.State") from None
        for name, rep in fields:
            cols[name].append(list(getattr(msg, name)) if rep else getattr(msg, name))
    dtype, arrays = [], {}
    for name, rep in fields:
        if rep:
            lens = {len(v) for v in cols[name]}
            if len(lens) != 1:
                raise LogError(f"/state field {name!r} changes length between messages ({sorted(lens)[:5]})")
            m = lens.pop()
            arr = np.array(cols[name], dtype=np.float64).reshape(n, m)
            dtype.append((name, np.float64, (m,)) if m != 1 else (name, np.float64))
            arrays[name] = arr if m != 1 else arr[:, 0]
        else:
            dtype.append((name, np.float64))
            arrays[name] = np.array(cols[name], dtype=np.float64)
    out = np.zeros(n, dtype=dtype)
    for name in arrays:
        out[name] = arrays[name]
    return out
