"""Invalid input on the command line: the exceptions caused by the user's input, each as one line naming the
key (the command line then exits 2; anything else is a crash, exit 1)."""
from __future__ import annotations

from navexp.config.schema import ConfigError
from .execute import RunFolderError

__all__ = ["input_error_message", "mark_task_started"]

_TASK_STARTED = False  # set when run_task begins: an OSError before it is about the run folder Hydra creates


def mark_task_started() -> None:
    """The Hydra task has begun: an OSError from now on is not about the run folder Hydra creates."""
    global _TASK_STARTED
    _TASK_STARTED = True


def _first_line(s: str) -> str:
    for line in str(s).splitlines():
        if line.strip():
            return line.strip()
    return ""


def input_error_message(e: BaseException, task_started: bool | None = None) -> str | None:
    """One line naming the key for an exception caused by the user's input (composition, override syntax,
    type, value, interpolation, run folder); None for anything else (a crash)."""
    from hydra.errors import (ConfigCompositionException, MissingConfigException,  # noqa: PLC0415
                              OverrideParseException)
    from omegaconf.errors import OmegaConfBaseException  # noqa: PLC0415

    started = _TASK_STARTED if task_started is None else task_started
    if isinstance(e, ConfigError):
        return str(e)
    if isinstance(e, RunFolderError):
        return e.strerror
    if isinstance(e, MissingConfigException) and e.options:
        missing = str(e.missing_cfg_file or "")
        group, _, name = missing.rpartition("/")
        if group:
            return (f"{group}={name}: no such option; choose one of {', '.join(sorted(e.options))}"
                    f"{_did_you_mean(name, e.options)}")
        return f"{_first_line(e)}; choose one of {', '.join(sorted(e.options))}"
    if isinstance(e, OverrideParseException):
        return f"cannot parse the override {e.override!r}: {_first_line(e.message)}"
    om = e if isinstance(e, OmegaConfBaseException) else None
    cause = e.__cause__ if e.__cause__ is not None else e.__context__
    if om is None and isinstance(cause, OmegaConfBaseException):
        om = cause
    if isinstance(e, ConfigCompositionException) or om is not None:
        head = _first_line(e)
        if om is not None:
            key = getattr(om, "full_key", None) or ""
            what = _first_line(str(om).split("\n    full_key:")[0])
            if om is not e:
                return f"{key + ': ' if key else ''}{what} ({head})"
            return f"{key + ': ' if key else ''}{what}"
        lines = [ln.strip() for ln in str(e).splitlines() if ln.strip()]
        return "; ".join(lines[:2])[:400]
    if isinstance(e, OSError) and not started:
        return f"cannot create or write the run folder: {e}"
    if isinstance(e, RecursionError) and not started:  # os.makedirs of a folder thousands of levels deep
        return "cannot create the run folder: nested too deep"
    if not started and isinstance(e, (ValueError, TypeError, KeyError)) and _raised_in(e, ("hydra", "omegaconf")):
        # Hydra's own checks of an override that its grammar accepted (e.g. `=1`: "Config group override
        # must be a string or a list")
        return f"invalid override: {_first_line(e) or type(e).__name__}"
    return None


def _did_you_mean(name: str, options) -> str:
    """``"; did you mean X?"`` for the closest option to a mistyped ``name`` (difflib), else ``""``."""
    import difflib  # noqa: PLC0415

    close = difflib.get_close_matches(name, sorted(options), n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


def _raised_in(e: BaseException, packages) -> bool:
    """Was ``e`` raised inside one of ``packages`` (its innermost frame)?"""
    tb = e.__traceback__
    if tb is None:
        return False
    while tb.tb_next is not None:
        tb = tb.tb_next
    mod = tb.tb_frame.f_globals.get("__name__", "")
    return any(mod == p or mod.startswith(p + ".") for p in packages)
