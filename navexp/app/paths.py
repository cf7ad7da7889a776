"""Where navexp finds its configs (run layer; the numerical core never imports this).

The repository keeps the configs in ``conf/`` at its top level; the installed
package carries the same files as ``navexp/conf`` (``pyproject.toml`` maps
``conf/`` onto ``navexp.conf``). :func:`config_dir` returns whichever this
copy of navexp has, so ``python -m navexp.run`` and the ``navexp`` command work
from a checkout (editable install) and from a wheel alike, in any folder.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["config_dir"]

_PACKAGE = Path(__file__).resolve().parent.parent  # navexp/


def config_dir() -> str:
    """Absolute path of the primary config folder (the one holding ``config.yaml``)."""
    for d in (_PACKAGE / "conf", _PACKAGE.parent / "conf"):  # installed wheel, then the repository
        if (d / "config.yaml").is_file():
            return str(d)
    raise FileNotFoundError(f"navexp: no config folder with config.yaml at {_PACKAGE / 'conf'} "
                            f"or {_PACKAGE.parent / 'conf'}; the installation is incomplete")
