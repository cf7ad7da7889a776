"""Sweeper (run layer): Hydra's basic sweeper with a cheaper up-front check of a batch.

Hydra's ``BasicSweeper`` composes the config of every job of a batch in the
main process before launching any (to catch composition errors early), and
the launcher composes each one again in its worker: for a 600-run sweep the
serial check alone cost ~0.2 s per job, as much as the episodes themselves.
This sweeper composes, before launching, a covering subset: jobs are taken in
order whenever they contain an override (``key=value``) not composed yet, so
every value of every swept key is checked once up front (a wrong type, key or
option still fails the sweep before any work starts); each job is composed in
full again in its worker, as before.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import List, Sequence

from hydra._internal.core_plugins.basic_sweeper import BasicSweeper, BasicSweeperConf

from .launcher import register_plugin_alias

__all__ = ["NavexpBasicSweeper", "NavexpBasicSweeperConf", "covering_subset"]

PLUGIN_MODULE = "hydra_plugins.navexp_basic_sweeper"


def covering_subset(batch: Sequence[Sequence[str]]) -> List[Sequence[str]]:
    """The jobs of ``batch``, in order, that bring at least one override not seen before."""
    seen, out = set(), []
    for job in batch:
        new = set(job) - seen
        if new or not out:
            out.append(job)
            seen |= new
    return out


class NavexpBasicSweeper(BasicSweeper):
    def validate_batch_is_legal(self, batch: Sequence[Sequence[str]]) -> None:
        super().validate_batch_is_legal(covering_subset(batch))


@dataclass
class NavexpBasicSweeperConf(BasicSweeperConf):
    _target_: str = f"{PLUGIN_MODULE}.NavexpBasicSweeper"


register_plugin_alias(NavexpBasicSweeper, PLUGIN_MODULE)
