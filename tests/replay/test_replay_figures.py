"""Replay's figures from real logs, checked on their artists: the reference never drawn solid across a Rule 1
jump (found independently in the logged ref_index; every solid step at most v_r T0), the jump a dotted connector
in the legend, no reference for the vehicle alone (avoider_only), e1/e2 [m] and e3 [rad] on separate axes and a
unit in every axis label of the signals."""
from __future__ import annotations

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest

from conftest import compose_config
from navexp.app.execute import execute
from navexp.log.reader import read_log
from testkit import check_reference_lines

UNIT = re.compile(r"\[[^\]]+\]")
RULE1 = ["experiment=fig14_rule1", "env.layout.kind=large", "env.layout.seed=0", "rule1=true", "env.t_max_s=6"]
ALONE = ["experiment=fig11_avoider", "avoider=plain", "env.layout.kind=dead_end", "env.layout.seed=0",
         "env.t_max_s=3"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """Two short real runs: Fig. 14's large obstacle with Rule 1 (it re-indexes the reference at t = 4.8 s),
    the vehicle alone at a dead end (Fig. 11)."""
    root = tmp_path_factory.mktemp("replayfigs")
    for ov in (RULE1, ALONE):
        execute(compose_config(*ov), root / ",".join(ov), ov)
    return root


def _run_dir(root: Path, ov) -> str:
    return str(root / ",".join(ov))


def test_replay_trajectory_and_signals_figures(sweep):
    from navexp.replay.replay import _scene, signals_figure, trajectory_figure

    log = read_log(Path(_run_dir(sweep, RULE1)) / "run.mcap")
    cfg, world = _scene(log)
    fig = trajectory_figure(log, cfg, world)
    ax = fig.axes[0]
    check_reference_lines(ax, log.state, cfg.tracker.v_r, cfg.env.T0)
    assert any("Rule 1" in t.get_text() for t in ax.get_legend().get_texts())
    sig = signals_figure(log.state, cfg)
    labels = [a.get_ylabel() for a in sig.axes]
    assert all(UNIT.search(lb) for lb in labels), labels
    e12 = [lb for lb in labels if "e1, e2" in lb]
    e3 = [lb for lb in labels if "e3" in lb]
    assert len(e12) == 1 and e12[0].endswith("[m]") and len(e3) == 1 and e3[0].endswith("[rad]")
    # the vehicle alone: no reference in either figure (its logged x_ref is the unused time-indexed point)
    log = read_log(Path(_run_dir(sweep, ALONE)) / "run.mcap")
    cfg, world = _scene(log)
    ax = trajectory_figure(log, cfg, world).axes[0]
    assert not [ln for ln in ax.get_lines() if "reference" in str(ln.get_label()) or "planned" in str(ln.get_label())]
    assert not [a for a in signals_figure(log.state, cfg).axes if "|C − ref|" in a.get_ylabel()]


