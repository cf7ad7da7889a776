"""The user cache folder and numba's on-disk cache in it (docs/architecture.md#arch-numba-cache).

navexp's compiled kernels (``numba.njit(cache=True)``) are compiled once per machine, not once per source
checkout: :func:`setup_numba_cache`, called by ``navexp/__init__.py`` before any navexp module imports numba,
points ``NUMBA_CACHE_DIR`` at ``<user cache>/numba`` (``$XDG_CACHE_HOME/navexp/numba``, else
``~/.cache/navexp/numba``) unless the user set it. Numba writes its index and data files to a temporary name
and renames them, so parallel workers that compile the same kernel at once both succeed (one file wins).
A cache folder that cannot be created or written leaves numba's default. The only file I/O here is that folder's
creation.
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

__all__ = ["user_cache_dir", "setup_numba_cache"]


def user_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/navexp``, else ``~/.cache/navexp`` (the XDG base-directory default; a relative
    ``XDG_CACHE_HOME`` is ignored, as the spec says)."""
    base = os.environ.get("XDG_CACHE_HOME") or ""
    return (Path(base) if os.path.isabs(base) else Path.home() / ".cache") / "navexp"


def setup_numba_cache() -> str:
    """Set ``NUMBA_CACHE_DIR`` to ``<user cache>/numba`` unless it is set (also numba's own setting when numba
    was imported first); returns the folder numba's cache uses."""
    folder = os.environ.get("NUMBA_CACHE_DIR")
    if not folder:
        try:
            folder = str(user_cache_dir() / "numba")
            os.makedirs(folder, exist_ok=True)
        except (RuntimeError, OSError):  # no home folder, or none we may write: numba's default (beside the sources)
            return ""
        if not os.access(folder, os.W_OK | os.X_OK):
            return ""
        os.environ["NUMBA_CACHE_DIR"] = folder
        config = sys.modules.get("numba.core.config")
        if config is not None and not getattr(config, "CACHE_DIR", ""):  # numba imported before navexp, no folder
            config.CACHE_DIR = folder
    return folder
