"""No file outside the run or sweep folder, whatever a config value holds (run layer).

The config values that reach a path inside the run or sweep folder:

- ``hydra.sweep.subdir`` (a job's folder): the shipped template names it after the overrides
  (:func:`navexp.app.jobdir.job_dir_name`), whose ``/``, ``%`` and NUL are percent-encoded there, so an
  override value such as ``env.name='x/../../ESCAPED'`` names one folder, never a path. Any template's result
  is checked by :func:`job_dir_problem` before a job starts (the launcher refuses the sweep, exit 2).
- ``hydra.job.name`` (the run log ``<name>.log``) and ``hydra.output_subdir`` (``.hydra``): checked on the
  command line by :func:`unsafe_override` before Hydra writes anything (exit 2, one line naming the key).

``hydra.run.dir``, ``hydra.sweep.dir`` and ``cache_dir`` are the user's choice of folder (absolute paths
allowed); only a NUL byte or a component over 255 bytes is refused in them. docs/running.md#path-safety.
"""
from __future__ import annotations

import os
from typing import Optional, Sequence

__all__ = ["MAX_NAME_BYTES", "name_problem", "relative_path_problem", "job_dir_problem", "unsafe_override"]

MAX_NAME_BYTES = 255  # a file name's limit on ext4, xfs, tmpfs, btrfs

_NAME_KEYS = ("hydra.job.name",)  # a single file name
_RELATIVE_KEYS = ("hydra.output_subdir", "hydra.sweep.subdir")  # a relative path that stays inside the folder
_FOLDER_KEYS = ("hydra.run.dir", "hydra.sweep.dir", "cache_dir")


def _long_component(path: str) -> Optional[str]:
    for part in path.split("/"):
        if len(part.encode("utf-8", "surrogateescape")) > MAX_NAME_BYTES:
            n = len(part.encode("utf-8", "surrogateescape"))
            return f"a path component of {n} bytes (limit {MAX_NAME_BYTES})"
    return None


def name_problem(value: str) -> Optional[str]:
    """Why ``value`` cannot be one file name in a folder (empty, ``.``/``..``, a ``/`` or NUL, too long), or None."""
    if value in ("", ".", ".."):
        return f"{value!r} is not a file name"
    if "/" in value or "\x00" in value:
        return "must be a single file name (no '/' or NUL)"
    return _long_component(value)


def relative_path_problem(value: str) -> Optional[str]:
    """Why ``value`` is not a relative path that stays inside its folder, or None."""
    if "\x00" in value:
        return "must not contain a NUL byte"
    if os.path.isabs(value):
        return "must be a relative path inside the run or sweep folder, not an absolute one"
    if ".." in value.split("/"):
        return "must stay inside the run or sweep folder (no '..')"
    return _long_component(value)


def job_dir_problem(rel: str) -> Optional[str]:
    """Why a job folder ``rel`` (``hydra.sweep.subdir`` resolved) is not a folder strictly inside the sweep
    folder, or None."""
    return relative_path_problem(rel)  # ("" is the sweep folder itself: Hydra's behaviour for an empty subdir)


def unsafe_override(argv: Sequence[str]) -> Optional[str]:
    """``key: problem`` for the first command-line override whose value would put a file outside the run or
    sweep folder (or cannot be a path at all), else None. Values holding an interpolation (``${...}``) are
    left to the checks of the resolved value (:func:`job_dir_problem`)."""
    for a in argv:
        k, eq, v = str(a).partition("=")
        key = k.lstrip("+~")
        if not eq:
            continue
        v = v.strip()
        if len(v) >= 2 and v[0] == v[-1] and v[0] in "'\"":
            v = v[1:-1]
        if "${" in v:
            continue
        why = None
        if key in _NAME_KEYS:
            why = name_problem(v)
        elif key in _RELATIVE_KEYS:
            why = relative_path_problem(v)
        elif key in _FOLDER_KEYS:
            why = "must not contain a NUL byte" if "\x00" in v else _long_component(v)
        if why:
            return f"{key}: {why}"
    return None
