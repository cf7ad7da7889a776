"""No chatter in the integrated system (navexp issue 11) on a representative subset of scenes.

The scenes are two where the paper's sharp-edged goal detector makes the avoider's command flip every period
(the vehicle slides along a sector edge): the fixed dead end of Fig. 11 run integrated (avoider_only=false)
and a large-obstacle layout of Fig. 14. Every tracker must stay below 1 % chatter (``chatter_share``,
navexp.episode.metrics.chatter_mask) with the defaults; with the paper's sharp edges and no command lag the same
scenes chatter, so the check can fail. ``benchmarks/study_tracker.py`` runs the whole scene set.
"""
import numpy as np
import pytest

from navexp.config.validate import validate
from navexp.episode.loop import run_episode
from navexp.episode.metrics import chatter_mask

from conftest import compose_config

SCENES = {"fig11_dead_end integrated": ("experiment=fig11_dead_end", "avoider_only=false"),
          "fig14 large layout 8": ("experiment=fig14_rule1", "env.layout.kind=large", "env.layout.seed=8", "seed=8")}
PAPER_EDGES = ("env.sensors.goal_edge_rad=0.0", "tracker.avoid_lag_s=0.0")


def _run(*overrides):
    cfg = compose_config("hydra/launcher=basic", *overrides)
    cfg.log.enabled = False
    cfg.cache_dir = None
    validate(cfg)
    return run_episode(cfg, np.random.default_rng(cfg.seed))


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("tracker", ["pd", "oracle", "rbf_rls", "rbf_lms"])
def test_no_chatter_with_any_tracker(scene, tracker):
    res = _run(*SCENES[scene], f"tracker={tracker}")
    assert res.status in ("ok", "timeout", "collision")
    assert res.metrics["chatter_share"] < 0.01, (scene, tracker, res.metrics["chatter_share"])
    assert np.count_nonzero(res.trace["mode"] == 1) > 200  # the avoider was in charge for > 1 s


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_the_paper_sharp_goal_sectors_chatter_in_the_same_scenes(scene):
    res = _run(*SCENES[scene], "tracker=pd", *PAPER_EDGES)
    tr = res.trace
    assert res.metrics["chatter_share"] > 0.01
    # the mechanism: in the chattering steps the lit goal sector changes every period or every other
    lit = tr["G"].argmax(axis=1)
    chat = chatter_mask(np.append(tr["omega"], res.final["omega"][0]))
    flips = np.concatenate([[False], lit[1:] != lit[:-1]])
    near = flips | np.roll(flips, -1) | np.roll(flips, 1)
    assert near[chat].mean() > 0.8
