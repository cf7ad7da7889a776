"""How a run ends: the statuses of ``summary.json`` (and of :class:`navexp.episode.loop.EpisodeResult`), and the
exception a component raises when its numbers diverge."""
from __future__ import annotations

__all__ = ["STATUSES", "COMPLETED", "Diverged"]

#: Every status a run folder's summary can hold, in the order docs/outputs.md#out-statuses lists them.
STATUSES = ("ok", "collision", "timeout", "diverged", "interrupted", "error")
#: A run that finished and would finish the same way again (a sweep rerun skips it).
COMPLETED = ("ok", "collision", "timeout", "diverged")


class Diverged(RuntimeError):
    """A component's divergence guard tripped (e.g. the RLS factor became ill-conditioned); the episode ends
    ``diverged`` with this message as its reason."""
