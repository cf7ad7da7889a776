"""Stop signals: a run ends ``interrupted`` at its next block of steps, with its log closed properly.

Two layers (docs/running.md#run-signal-table has the table of outcomes):

- :func:`catch_early`, called first thing by the command line (``navexp/run.py``, before Hydra is imported),
  and by each sweep worker: from then on a stop signal never kills the process nor raises anything
  asynchronously (a ``KeyboardInterrupt`` raised in the middle of an import or of Hydra's composition was
  swallowed by some callers, turned into "invalid input" by others); it only *latches* the signal
  (:func:`received`). The run checks the latch at its phase boundaries: :class:`StopFlag` takes a latched
  signal when the episode starts (the run then ends ``interrupted`` with 0 steps and a summary), the command
  line exits 128 + the signal at its end whatever came before.
- :class:`StopFlag`, around the episode: the signal sets a flag that the episode polls at each block of
  steps, and a stop request (:mod:`navexp.base.interrupt`) that the planner's compiled loops poll.

A signal that the process inherited as ignored (``nohup`` ignores SIGHUP; a shell's background job SIGINT)
stays ignored.
"""
from __future__ import annotations

import signal
import threading
from typing import Optional

from navexp.base import interrupt

__all__ = ["STOP_SIGNALS", "StopFlag", "catch_early", "restore", "received", "reset"]

#: signals that end a run `interrupted` at its next block: SIGTERM (kill, scancel, a time limit), SIGINT
#: (Ctrl-C), SIGUSR2 (submitit's --signal=USR2@signal_delay_s warning before a Slurm time limit) and SIGHUP
#: (the terminal went away)
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGUSR2, signal.SIGHUP)

_RECEIVED: list = [None]  # the first stop signal this process received (latched), or None
_IGNORED: set = set()  # stop signals inherited as SIG_IGN: left ignored


def _latch(signum, _frame=None) -> None:
    if _RECEIVED[0] is None:
        _RECEIVED[0] = signum
    interrupt.request(signum)


def catch_early() -> dict:
    """From now on a stop signal only latches (see the module doc); main thread only. Returns the handlers it
    replaced (for :func:`restore`, when a command runs inside another program, e.g. a test)."""
    old = {}
    if threading.current_thread() is not threading.main_thread():
        return old
    for s in STOP_SIGNALS:
        if s in _IGNORED:
            continue
        if signal.getsignal(s) == signal.SIG_IGN:
            _IGNORED.add(s)
            continue
        old[s] = signal.signal(s, _latch)
    return old


def restore(old: dict) -> None:
    """The handlers :func:`catch_early` replaced, back."""
    for s, h in old.items():
        signal.signal(s, h)


def received() -> Optional[int]:
    """The first stop signal latched by this process, or None."""
    return _RECEIVED[0]


def reset() -> None:
    """Forget the latched signal (a forked sweep worker starts clean)."""
    _RECEIVED[0] = None
    interrupt.clear()


class StopFlag:
    """A stop signal (STOP_SIGNALS) sets a flag that the episode polls at each block of steps, and a stop
    request (:mod:`navexp.base.interrupt`) that the planner's compiled training and flow loops poll every few ms;
    the log is then closed properly. A signal latched before (:func:`catch_early`, during start-up) is taken
    at once: the run stops at its first block."""

    def __init__(self):
        self.signal = None
        self._old = {}

    def __call__(self) -> bool:
        return self.signal is not None

    def _handler(self, signum, _frame):
        if self.signal is None:
            self.signal = signum
        _latch(signum)

    def request(self, signum: int) -> None:
        """Stop this run as the signal would, without latching it for the process (any thread: it only sets
        flags; ``replay --verify``'s time budget)."""
        if self.signal is None:
            self.signal = signum
        interrupt.request(signum)

    def __enter__(self):
        interrupt.clear()
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                if s in _IGNORED or signal.getsignal(s) == signal.SIG_IGN:
                    continue
                self._old[s] = signal.signal(s, self._handler)
        if _RECEIVED[0] is not None:  # arrived during start-up: the run stops at its first block
            self.request(_RECEIVED[0])
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        interrupt.clear()
        return False
