"""Sweep job folder names: the overrides (``seed=3,tracker=pd``), shortened with a hash when too long.

File names are limited to 255 bytes (ext4, xfs, tmpfs...): a sweep with many overrides used to crash with
``OSError: [Errno 36] File name too long``. ``conf/config.yaml`` names a sweep's job folders
``${navexp.job_dir:${hydra.job.override_dirname}}``: the override string itself when it fits in
:data:`MAX_BYTES`, else its first bytes (cut at a character boundary) and ``~`` and 12 hex digits of its sha256,
so the name stays readable, unique and the same on every rerun (skip-completed relies on that). The full
overrides stay in the run's ``summary.json`` (``overrides``) and in ``.hydra/overrides.yaml``.
"""
from __future__ import annotations

import hashlib

__all__ = ["job_dir_name", "register_job_dir_resolver", "MAX_BYTES"]

MAX_BYTES = 200  # < 255, leaving room for suffixes other tools add (``.tmp``, ``.salvaged``)
HASH_HEX = 12


#: characters percent-encoded in a job folder's name: a ``/`` in an override value (``env.name='x/../y'``)
#: would make the name a path, out of the sweep folder (docs/running.md#path-safety); ``%`` itself, so the
#: name stays unique; NUL, which no file name may hold
_ENCODE = {"%": "%25", "/": "%2F", "\x00": "%00"}


def job_dir_name(override_dirname: str, max_bytes: int = MAX_BYTES) -> str:
    """One folder name for the overrides ``override_dirname`` (see the module doc)."""
    name = str(override_dirname)
    if any(c in name for c in _ENCODE):
        name = "".join(_ENCODE.get(c, c) for c in name)
    raw = name.encode("utf-8", "surrogateescape")
    if len(raw) <= max_bytes:
        return name
    digest = hashlib.sha256(raw).hexdigest()[:HASH_HEX]
    head = raw[:max_bytes - HASH_HEX - 1].decode("utf-8", errors="ignore")  # drops a cut multi-byte character
    return f"{head}~{digest}"


def register_job_dir_resolver() -> None:
    """Register ``${navexp.job_dir:...}`` (idempotent; in every process that resolves a job's folder)."""
    from omegaconf import OmegaConf  # noqa: PLC0415

    if not OmegaConf.has_resolver("navexp.job_dir"):
        OmegaConf.register_new_resolver("navexp.job_dir", job_dir_name)
