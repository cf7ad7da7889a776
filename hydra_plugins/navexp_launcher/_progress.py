"""Progress of a sweep (n/N, failures, time left) and its closing summary; shared by every navexp launcher."""
from __future__ import annotations

import os
import shlex
import signal
import sys
import time
from collections import Counter
from typing import Dict, Optional, Sequence

__all__ = ["Progress", "job_result", "summarise", "signal_name", "FAILED_STATUSES", "EXIT_FAILED_JOBS",
           "SweepInterrupted"]

#: statuses that make the sweep exit EXIT_FAILED_JOBS (collision, timeout, diverged are results, not failures)
FAILED_STATUSES = ("error", "interrupted")
EXIT_FAILED_JOBS = 3


def signal_name(signum: int) -> str:
    """``SIGTERM`` for 15; ``signal 99`` for a number that names no signal."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


class SweepInterrupted(SystemExit):
    """SIGINT/SIGTERM stopped a sweep: exit 128 + signal (a SystemExit, so Hydra's error handler lets it pass)."""

    def __init__(self, signum: int, results):
        super().__init__(128 + signum)
        self.signum = signum
        self.results = results


def job_result(ret) -> Dict:
    """navexp's outcome of a job (a dict whatever happened): what a navexp launcher's JobReturn carries beside
    the contract (``NavexpJobReturn.navexp``), else derived from a plain Hydra JobReturn."""
    from hydra.core.utils import JobStatus  # noqa: PLC0415

    if ret is None:
        return {"status": "interrupted", "reason": "not started", "finished": False}
    side = getattr(ret, "navexp", None)
    if isinstance(side, dict):
        return side
    if ret.status == JobStatus.FAILED:
        return {"status": "error", "reason": f"{type(ret._return_value).__name__}: {ret._return_value}",
                "out_dir": ret.working_dir}
    v = ret._return_value
    if isinstance(v, dict) and "status" in v:
        return v
    # another application's task (or a number): it completed; navexp has no run status for it
    return {"status": "completed", "reason": f"the task returned {v!r}", "out_dir": ret.working_dir}


def _fmt_s(s: float) -> str:
    s = max(0, int(round(s)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}" if s >= 3600 else f"{s // 60}:{s % 60:02d}"


class Progress:
    """n/N done, failures so far, time left: a tqdm bar on a terminal, else a plain line at most every 10 s.

    ``mode``: ``auto`` (bar if stderr is a terminal), ``bar``, ``plain`` or ``none``.
    """

    def __init__(self, total: int, mode: str = "auto", every_s: float = 10.0, stream=None):
        self.total, self.done, self.failed, self.skipped = total, 0, 0, 0
        self.stream = stream or sys.stderr
        self.every_s = every_s
        self.t0 = time.monotonic()
        self._last = self.t0
        if mode == "auto":
            mode = "bar" if getattr(self.stream, "isatty", lambda: False)() else "plain"
        self._bar = None
        if mode == "bar":
            try:
                from tqdm import tqdm  # noqa: PLC0415
                self._bar = tqdm(total=total, file=self.stream, unit="run", dynamic_ncols=True, desc="sweep")
            except ImportError:
                mode = "plain"
        self.mode = mode

    def update(self, result: Dict) -> None:
        self.done += 1
        self.failed += result.get("status") in FAILED_STATUSES
        self.skipped += bool(result.get("skipped"))
        if self._bar is not None:
            self._bar.set_postfix_str(f"failed {self.failed}", refresh=False)
            self._bar.update(1)
            return
        now = time.monotonic()
        if self.mode == "plain" and (now - self._last >= self.every_s or self.done == self.total):
            self._last = now
            self.stream.write(self.line() + "\n")
            self.stream.flush()

    def eta_s(self) -> Optional[float]:
        ran = self.done - self.skipped
        if ran <= 0:
            return None
        return (time.monotonic() - self.t0) / self.done * (self.total - self.done)

    def line(self) -> str:
        eta = self.eta_s()
        left = f", about {_fmt_s(eta)} left" if eta is not None and self.done < self.total else ""
        return (f"navexp sweep: {self.done}/{self.total} done, {self.failed} failed"
                f"{f', {self.skipped} skipped' if self.skipped else ''}, "
                f"{_fmt_s(time.monotonic() - self.t0)} elapsed{left}")

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def summarise(results: Sequence[Dict], overrides: Sequence[Sequence[str]], sweep_dir: str,
              wall_s: Optional[float] = None, stream=None, signal_name: Optional[str] = None) -> int:
    """Print the closing summary (on stderr when stdout's reader went away); return the number of jobs that
    ended error or interrupted."""
    from navexp.app.console import output_gone  # noqa: PLC0415

    stream = stream or (sys.stderr if output_gone() else sys.stdout)
    counts = Counter(r.get("status", "error") for r in results if r.get("reason") != "not started")
    n_not_started = sum(r.get("reason") == "not started" for r in results)
    skipped = sum(bool(r.get("skipped")) for r in results)
    order = ["ok", "collision", "timeout", "diverged", "interrupted", "error"]
    parts = [f"{counts[s]} {s}" for s in order if counts.get(s)] + \
            [f"{n} {s}" for s, n in sorted(counts.items()) if s not in order] + \
            ([f"{n_not_started} not started"] if n_not_started else [])
    took = f" in {wall_s:.1f} s" if wall_s is not None else ""
    lines = [f"navexp sweep{' stopped by ' + signal_name if signal_name else ''}: {len(results)} jobs{took}: "
             f"{', '.join(parts) or 'none'}{f' ({skipped} of them skipped as already finished)' if skipped else ''}"]
    bad = [(i, r) for i, r in enumerate(results) if r.get("status") in FAILED_STATUSES]
    not_started = [(i, r) for i, r in bad if r.get("reason") == "not started"]
    shown = [(i, r) for i, r in bad if r.get("reason") != "not started"]
    for i, r in shown[:50]:
        lines.append(f"  {r.get('status')}: job #{i} ({' '.join(overrides[i])}): {r.get('reason', '')}"
                     f"{'; folder ' + str(r['out_dir']) if r.get('out_dir') else ''}")
    if len(shown) > 50:
        lines.append(f"  ... and {len(shown) - 50} more (see their summary.json)")
    if not_started:
        lines.append(f"  {len(not_started)} jobs not started")
    if bad:
        lines.append(f"  to redo only these {len(bad)} jobs, rerun the sweep with "
                     f"hydra.sweep.dir={shlex.quote(os.path.abspath(sweep_dir))}")
    # the report (tables, verdicts, figures), not the aggregate's long table; by its installed module name, which
    # works from any folder, editable install or wheel (`analysis.report`, the README's, only from the repository
    # root)
    lines.append(f"next: python -m navexp.analysis.report {shlex.quote(os.path.abspath(sweep_dir))}")
    stream.write("\n".join(lines) + "\n")
    stream.flush()
    return len(bad)
