"""The user cache folder and numba's on-disk cache in it (docs/architecture.md#arch-numba-cache).

navexp's compiled kernels (``numba.njit(cache=True)``) are compiled once per machine, not once per source
checkout: :func:`setup_numba_cache`, called by ``navexp/__init__.py`` before any navexp module imports numba,
points ``NUMBA_CACHE_DIR`` at ``<user cache>/numba`` (``$XDG_CACHE_HOME/navexp/numba``, else
``~/.cache/navexp/numba``) unless the user set it. Numba writes its index and data files to a temporary name
and renames them, so parallel workers that compile the same kernel at once both succeed (one file wins).
A cache folder that cannot be created or written leaves numba's default. The only file I/O here is that folder's
creation and the reading of navexp's kernel sources for :func:`kernel_sources_digest`.

The folder is one per version of the kernels' sources (``<user cache>/numba/<digest>``): numba keys a cached
function by its own file's timestamp only, so a kernel that calls kernels of other files (the compiled period
calls the plant's, the RBF nets', the sensors') would otherwise keep running their old machine code after an
update that changed only those files. A new digest compiles everything once, as on a fresh machine (and says
so); folders of other digests unused for :data:`PRUNE_AFTER_DAYS` days are removed.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import sys
import time
from pathlib import Path

__all__ = ["user_cache_dir", "setup_numba_cache", "kernel_sources_digest", "KERNEL_PACKAGES"]

#: navexp's packages whose modules hold numba kernels or functions they inline
KERNEL_PACKAGES = ("base", "sim", "scenario", "planner", "avoider", "tracker", "episode", "log")
PRUNE_AFTER_DAYS = 30


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/navexp``, else ``~/.cache/navexp`` (the XDG base-directory default; a relative
    ``XDG_CACHE_HOME`` is ignored, as the spec says)."""
    base = os.environ.get("XDG_CACHE_HOME") or ""
    return (Path(base) if os.path.isabs(base) else Path.home() / ".cache") / "navexp"


def kernel_sources_digest(root: Path | None = None) -> str:
    """sha256 (16 hex digits) of the relative paths and contents of every ``.py`` file of
    :data:`KERNEL_PACKAGES` under navexp's folder ``root``."""
    root = Path(root) if root is not None else Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for pkg in KERNEL_PACKAGES:
        for path in sorted((root / pkg).rglob("*.py")):
            try:
                data = path.read_bytes()
            except OSError:
                continue
            h.update(str(path.relative_to(root)).encode() + b"\0" + len(data).to_bytes(8, "little") + data)
    return h.hexdigest()[:16]


def _prune(parent: Path, keep: Path) -> None:
    """Remove the digest folders beside ``keep`` whose last use (modification time) is older than
    :data:`PRUNE_AFTER_DAYS`; best effort. A folder is first renamed away (atomic: a process starting with that
    digest then makes a fresh one instead of loading from a folder being deleted), its time checked again, and
    only then removed (put back if it was used in between)."""
    cutoff = time.time() - PRUNE_AFTER_DAYS * 86400
    try:
        entries = list(parent.iterdir())
    except OSError:
        return
    for d in entries:
        name = d.name
        if d == keep or len(name) != 16 or any(c not in "0123456789abcdef" for c in name):
            continue
        try:
            if d.is_symlink() or not d.is_dir() or d.stat().st_mtime >= cutoff:
                continue
            trash = parent / f".{name}.{os.getpid()}.old"
            os.rename(d, trash)
            if trash.stat().st_mtime >= cutoff:  # used between the check and the rename: put back
                os.rename(trash, d)
                continue
            shutil.rmtree(trash, ignore_errors=True)
        except OSError:
            continue


def setup_numba_cache() -> str:
    """Set ``NUMBA_CACHE_DIR`` to ``<user cache>/numba/<kernel sources digest>`` unless it is set (also numba's
    own setting when numba was imported first); returns the folder numba's cache uses."""
    folder = os.environ.get("NUMBA_CACHE_DIR")
    if not folder:
        try:
            parent = user_cache_dir() / "numba"
            keep = parent / kernel_sources_digest()
            folder = str(keep)
            os.makedirs(folder, exist_ok=True)
            os.utime(folder)  # its last use, for the pruning of unused versions
            _prune(parent, keep)
        except (RuntimeError, OSError):  # no home folder, or none we may write: numba's default (beside the sources)
            return ""
        if not os.access(folder, os.W_OK | os.X_OK):
            return ""
        os.environ["NUMBA_CACHE_DIR"] = folder
        config = sys.modules.get("numba.core.config")
        if config is not None and not getattr(config, "CACHE_DIR", ""):  # numba imported before navexp, no folder
            config.CACHE_DIR = folder
    return folder
