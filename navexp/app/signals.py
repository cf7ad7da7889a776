"""Stop signals: a run ends ``interrupted`` at its next block of steps, with its log closed properly."""
from __future__ import annotations

import signal
import threading

from navexp.base import interrupt

__all__ = ["STOP_SIGNALS", "StopFlag"]

#: signals that end a run `interrupted` at its next block: SIGTERM (kill, scancel, a time limit), SIGINT
#: (Ctrl-C) and SIGUSR2 (submitit's --signal=USR2@signal_delay_s warning before a Slurm time limit)
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGUSR2)


class StopFlag:
    """A stop signal (STOP_SIGNALS) sets a flag that the episode polls at each block of steps, and a stop
    request (:mod:`navexp.base.interrupt`) that the planner's compiled training and flow loops poll every few ms;
    the log is then closed properly."""

    def __init__(self):
        self.signal = None
        self._old = {}

    def __call__(self) -> bool:
        return self.signal is not None

    def _handler(self, signum, _frame):
        self.signal = signum
        interrupt.request(signum)

    def __enter__(self):
        interrupt.clear()
        if threading.current_thread() is threading.main_thread():
            for s in STOP_SIGNALS:
                self._old[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc):
        for s, h in self._old.items():
            signal.signal(s, h)
        interrupt.clear()
        return False
