"""A stop request that long computations poll (numerical core: no I/O, no signal handling here).

The run layer (:mod:`navexp.app.signals`) turns SIGTERM/SIGINT into :func:`request`; the planner's compiled training
and flow loops poll :func:`poll` (through ``numba.objmode``, every few milliseconds of work) and return early,
and the episode's step loop ends at its next block of steps. A result computed after a stop request is never
cached (the planner checks :func:`requested`). Polling touches no arithmetic: results are unchanged.
"""
from __future__ import annotations

__all__ = ["request", "clear", "requested", "poll", "POLL_WORK"]

#: multiply-adds between two polls of a compiled loop (~5-10 ms on this machine)
POLL_WORK = 5_000_000

_STATE = [0]


def request(signum: int = 15) -> None:
    _STATE[0] = int(signum) or 15


def clear() -> None:
    _STATE[0] = 0


def requested() -> bool:
    return _STATE[0] != 0


def poll() -> int:
    """The pending request (a signal number) or 0; called from compiled code through ``numba.objmode``."""
    return _STATE[0]
