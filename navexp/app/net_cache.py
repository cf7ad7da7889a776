"""The planner's cache of trained penalty nets on disk (run layer: the planner itself does no file I/O).

:func:`navexp.planner.plan.plan` takes any object with ``get_or_create(key, create)``; the run layer hands
it a :class:`PlannerCache` over a folder, by default the user cache folder
``$XDG_CACHE_HOME/navexp`` (``~/.cache/navexp`` when unset), shared by every working folder
(``cache_dir=PATH`` chooses another, ``cache_dir=null`` turns caching off).

Files are written to a temporary name and renamed (a reader never sees half a file), with the mode of a
normal file (``0o666`` less the umask: group-readable under the usual umask 022, so a cache can be shared
in a group), and two jobs that need the same key at once do not both train: the first takes an exclusive
lock on the key, trains and writes; the others wait for the lock and then read its file. A file is read with a
bounded reader (at most :data:`MAX_ENTRY_BYTES`, a regular file only); a corrupt, truncated, foreign or
oversized entry is computed again and replaced, never trusted.

Beside the nets, whole plans (:meth:`PlannerCache.get_or_create_plan`, ``plan_<key>.npz``): the path and its
report, keyed by :func:`navexp.planner.net_key.path_key` and this process's :func:`code_digest` (the planner's
source files and the numerical packages' versions), so a scene planned before is not planned again and a plan
made by other code is never reused (docs/architecture.md#arch-path-cache).
"""
from __future__ import annotations

import fcntl
import functools
import hashlib
import io
import os
import tempfile
from pathlib import Path
from typing import Callable, Optional, Tuple, TypeVar

import numpy as np

from navexp.base.cachedir import user_cache_dir
from navexp.base.files import read_regular
from navexp.planner.base import PlanResult
from navexp.planner.net_key import net_arrays, net_from_arrays, plan_arrays, plan_from_arrays

__all__ = ["PlannerCache", "default_cache_dir", "resolve_cache_dir", "code_digest", "MAX_ENTRY_BYTES",
           "kernels_stamp", "FIRST_COMPILE_S"]

T = TypeVar("T")

#: the largest cache file read (a net is a few kB, a plan's path a few thousand points): anything larger is corrupt
MAX_ENTRY_BYTES = 64 << 20

#: the source folders a plan's numbers come from (navexp/<name>/*.py): the planner, the geometry it checks
#: against, the base helpers
_CODE_FOLDERS = ("planner", "sim", "base")


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/navexp``, else ``~/.cache/navexp`` (the XDG base-directory default)."""
    return user_cache_dir()


def resolve_cache_dir(value: Optional[str]) -> Optional[Path]:
    """The folder named by the ``cache_dir`` config value: ``auto`` = :func:`default_cache_dir`, None = off,
    else the path (``~`` and environment variables expanded, relative to the working folder)."""
    if value is None:
        return None
    if value == "auto":
        return default_cache_dir()
    return Path(os.path.expandvars(os.path.expanduser(value)))


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """sha256 of the source of navexp's planner, sim and base modules and of the numerical packages' versions
    and backend (numba or python): what, besides the key's inputs, a plan's bits depend on. Once per process
    (~1 ms)."""
    import numba  # noqa: PLC0415
    import scipy  # noqa: PLC0415

    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256(f"numpy {np.__version__} scipy {scipy.__version__} numba {numba.__version__} "
                       f"jit {not numba.config.DISABLE_JIT}".encode())
    for folder in _CODE_FOLDERS:
        for f in sorted((root / folder).glob("*.py")):
            h.update(f"{folder}/{f.name}".encode())
            h.update(f.read_bytes())
    return h.hexdigest()


#: a first run's compilation of navexp's kernels into numba's cache, CPU s (the default run: planner training and
#: flow, sensors, plant, tracker, avoider, the compiled period and the log encoder; 41 CPU s for the whole first
#: run measured on 2026-12-24 on a 2-core EPYC VM at load ~2, of which ~0.7 s is the net's training and ~1 s the
#: run itself; docs/benchmarks.md#bench-numba-cache)
FIRST_COMPILE_S = 40


def kernels_stamp() -> Optional[Path]:
    """The file that says a run of this checkout of navexp, with this numba and Python, finished with numba's
    cache in ``NUMBA_CACHE_DIR`` (so its kernels load from there); None when numba is off or has no cache
    folder. Its absence makes a run say, in one line, that it compiles them (navexp.app.execute)."""
    import platform  # noqa: PLC0415

    import numba  # noqa: PLC0415

    folder = os.environ.get("NUMBA_CACHE_DIR")
    if not folder or numba.config.DISABLE_JIT:
        return None
    tag = hashlib.sha256(f"{Path(__file__).resolve().parents[1]} {numba.__version__} "
                         f"{platform.python_version()}".encode()).hexdigest()[:16]
    return Path(folder) / f".navexp-kernels-{tag}"


def _load_npz(path: Path):
    """The arrays of the ``.npz`` file ``path`` read by the bounded reader (raises for a missing, irregular,
    oversized or malformed file)."""
    return np.load(io.BytesIO(read_regular(path, MAX_ENTRY_BYTES)), allow_pickle=False)


def _write_npz(path: Path, prefix: str, arrays) -> None:
    """``arrays`` into ``path`` atomically: a temporary file in the same folder, renamed (a reader never sees
    half a file), with the mode of a normal file."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=prefix, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.chmod(tmp, _file_mode())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class PlannerCache:
    """Trained penalty nets in ``folder``, one ``planner_net_<key>.npz`` per cache key."""

    def __init__(self, folder):
        self.folder = Path(folder)
        self.last_plan_hit: Optional[bool] = None  # of the last get_or_create_plan (None: none asked)

    def _path(self, key: str) -> Path:
        return self.folder / f"planner_net_{key[:24]}.npz"

    def load(self, key: str, hidden: int):
        """The cached (net, snapshot net, TrainInfo) of ``key``, or None (absent, corrupt, foreign, old)."""
        try:
            with _load_npz(self._path(key)) as d:
                return net_from_arrays(d, key, hidden)
        except Exception:  # noqa: BLE001 - corrupt, truncated, foreign or old file: rebuild
            return None

    def save(self, key: str, trained) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        _write_npz(self._path(key), ".planner_net_", net_arrays(key, *trained))

    def get_or_create(self, key: str, hidden: int, create: Callable[[], T]) -> Tuple[T, bool]:
        """``(value, hit)``: the cached value of ``key``, or ``create()``'s, stored for the next caller.

        Jobs asking for one key at once: one creates, the others wait on the key's lock and then read.
        """
        hit = self.load(key, hidden)
        if hit is not None:
            return hit, True
        self.folder.mkdir(parents=True, exist_ok=True)
        lock = self.folder / f".planner_net_{key[:24]}.lock"
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, _file_mode())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)  # released by the kernel if this process dies
            hit = self.load(key, hidden)  # trained by another job while we waited
            if hit is not None:
                return hit, True
            value = create()
            self.save(key, value)
            return value, False
        finally:
            os.close(fd)

    # -- whole plans (navexp.planner.base.Planner.plan) -----------------------------------------------------
    def _plan_key(self, key: str) -> str:
        return hashlib.sha256(f"{key} {code_digest()}".encode()).hexdigest()

    def _plan_path(self, full_key: str) -> Path:
        return self.folder / f"plan_{full_key[:24]}.npz"

    def load_plan(self, key: str):
        """The cached PlanResult of the path key ``key`` made by this code, or None (absent, corrupt, foreign)."""
        full = self._plan_key(key)
        try:
            with _load_npz(self._plan_path(full)) as d:
                fields = plan_from_arrays(d, full)
            return None if fields is None else PlanResult(**fields)
        except Exception:  # noqa: BLE001 - corrupt, truncated, foreign or oversized file: plan again
            return None

    def get_or_create_plan(self, key: str, create: Callable[[], Tuple[T, bool]]) -> Tuple[T, bool]:
        """``(plan, hit)``: the cached plan of the path key ``key``, or the plan of ``create()`` (which returns
        ``(plan, keep)``: stored unless ``keep`` is false, e.g. a plan cut short by a stop request). Jobs asking
        for one key at once: one plans, the others wait on the key's lock and then read. Sets
        :attr:`last_plan_hit`."""
        hit = self.load_plan(key)
        if hit is None:
            full = self._plan_key(key)
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.folder / f".plan_{full[:24]}.lock", os.O_RDWR | os.O_CREAT, _file_mode())
            try:
                fcntl.flock(fd, fcntl.LOCK_EX)  # released by the kernel if this process dies
                hit = self.load_plan(key)  # planned by another job while we waited
                if hit is None:
                    value, keep = create()
                    if keep:
                        _write_npz(self._plan_path(full), ".plan_", plan_arrays(full, value))
                    self.last_plan_hit = False
                    return value, False
            finally:
                os.close(fd)
        self.last_plan_hit = True
        return hit, True

    # -- numbers (the planner's yardstick length: navexp.episode.loop._yardstick_length) -----------------------
    def _value_path(self, key: str) -> Path:
        return self.folder / f"value_{key[:24]}.npz"

    def _load_value(self, key: str):
        try:
            with _load_npz(self._value_path(key)) as d:
                return float(d["value"]) if str(d["key"]) == key else None
        except Exception:  # noqa: BLE001 - absent, corrupt, truncated or foreign: compute again
            return None

    def get_or_create_value(self, key: str, create: Callable[[], float]) -> float:
        """The cached float of ``key``, or ``create()``'s, stored (atomically, under the key's lock as
        :meth:`get_or_create`) for the next caller."""
        hit = self._load_value(key)
        if hit is not None:
            return hit
        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.folder / f".value_{key[:24]}.lock", os.O_RDWR | os.O_CREAT, _file_mode())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            hit = self._load_value(key)
            if hit is not None:
                return hit
            value = float(create())
            _write_npz(self._value_path(key), ".value_", {"key": np.array(key), "value": np.array(value)})
            return value
        finally:
            os.close(fd)
