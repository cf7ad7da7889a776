"""The report's figures drawn from a real small sweep, checked on their artists (no PNG parsing): the
reference never drawn solid across a Rule 1 jump (the jumps found independently in the logged ref_index),
no reference for the vehicle alone, no bar on a log axis and no interval end clipped, scene panels with
axes in metres and a legend, a unit in every axis label, a caption under every figure of the report."""
from __future__ import annotations

import math
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import numpy as np
import pytest
from matplotlib.container import BarContainer
from matplotlib.collections import LineCollection

from analysis.aggregate import load_runs
from analysis.figures import bar_panels, grid_panels, trajectory_panels
from analysis.logfigures import examples, read_logs
from analysis.planner_scenes import draw_scene_figure
from analysis.report import build_report
from analysis.sections import ablation, cell_stats, derived
from conftest import compose_config
from navexp.app.execute import execute
from testkit import check_reference_lines

UNIT = re.compile(r"\[[^\]]+\]")  # "[m]", "[s]", "[–]", "[fraction of runs]", ...

RULE1 = ["experiment=fig14_rule1", "env.layout.kind=large", "env.layout.seed=0", "rule1=true", "env.t_max_s=6"]
ALONE = ["experiment=fig11_avoider", "avoider=plain", "env.layout.kind=dead_end", "env.layout.seed=0",
         "env.t_max_s=3"]
SCENE = ["experiment=planner_scenes", "planner=straight", "env.scene.kind=blocked", "env.scene.seed=0",
         "env.t_max_s=1"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """Three short real runs (~6 s): Fig. 14's large obstacle with Rule 1 (the detour ends at t = 4.8 s and
    Rule 1 re-indexes the reference), the vehicle alone at a dead end (Fig. 11), the straight planner on a
    blocked scene."""
    root = tmp_path_factory.mktemp("figs") / "sweep"
    for ov in (RULE1, ALONE, SCENE):
        execute(compose_config(*ov), root / ",".join(ov), ov)
    return root


def _run_dir(root: Path, ov) -> str:
    return str(root / ",".join(ov))


def test_trajectory_panels_break_the_reference_at_rule1_jumps_and_draw_none_for_the_vehicle_alone(sweep, tmp_path):
    d = derived(load_runs([sweep], progress=False))
    ab = ablation(d, "ablation")
    ex = [e for e in examples(ab) if e[1] in (_run_dir(sweep, RULE1), _run_dir(sweep, ALONE))]
    ex.sort(key=lambda e: e[1] != _run_dir(sweep, RULE1))
    logs, notes = read_logs([e[1] for e in ex], "t", progress=False)
    assert not notes and len(ex) == 2
    fig = trajectory_panels(ex, logs, "t", tmp_path / "tr.png", equal_time_s=1.0)
    ax_rule1, ax_alone = fig.axes[:2]
    cfg = compose_config(*RULE1)
    check_reference_lines(ax_rule1, logs[ex[0][1]].state, cfg.tracker.v_r, cfg.env.T0)
    # the vehicle alone: no reference line, no reference markers, and the title says why
    assert not [ln for ln in ax_alone.get_lines() if "reference" in str(ln.get_label())]
    assert "no reference" in ax_alone.get_title()
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("Rule 1" in t for t in legend)  # the jump connector is in the legend
    # which seed: the run's and the layout's, named apart
    assert "run seed 0" in ax_rule1.get_title() and "layout large seed 0" in ax_rule1.get_title()
    for ax in (ax_rule1, ax_alone):
        assert UNIT.search(ax.get_xlabel()) and UNIT.search(ax.get_ylabel())


def test_scene_panels_have_axes_in_metres_ticks_and_a_legend(sweep):
    d = derived(load_runs([sweep], progress=False))
    fig, msg = draw_scene_figure(d)
    assert fig is not None, msg
    axs = [a for a in fig.axes if a.axison]
    assert len(axs) == 1
    ax = axs[0]
    assert ax.get_xlabel() == "x [m]" and ax.get_ylabel() == "y [m]"
    assert len(ax.get_xticks()) >= 3 and len(ax.get_yticks()) >= 3
    assert ax.get_aspect() == 1.0
    assert "scene seed 0" in ax.get_title() and "straight" in ax.get_title()
    legend = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"start", "goal", "known obstacle", "planned path"} <= legend


def _bars_on_log_axes(fig) -> list:
    return [ax for ax in fig.axes if ax.get_yscale() == "log" and any(isinstance(c, BarContainer)
                                                                    for c in ax.containers)]


def test_metric_panels_never_put_bars_on_a_log_axis_nor_clip_an_interval(sweep, tmp_path):
    # the real sweep's cells (one per experiment bundle): every axis label with its unit
    d = derived(load_runs([sweep], progress=False))
    ab = ablation(d, "ablation")
    cells = [(f"cell {i}", cell_stats(g, ab.metrics)) for i, (_k, g) in enumerate(ab.cells)]
    fig = bar_panels(cells, ab.metrics, "real", tmp_path / "real.png", max_panels=4)
    assert fig is not None and _bars_on_log_axes(fig) == []
    assert all(UNIT.search(ax.get_ylabel()) for ax in fig.axes if ax.axison)
    assert set(fig.navexp_shown) <= set(ab.metrics) and fig.navexp_shown
    # positive values across four decades: a log axis, drawn as points with whiskers
    pos = [(f"c = {i}", {"lag_after_detour_m": (10.0 ** -i, 0, 5, 0.5 * 10.0 ** -i, 2 * 10.0 ** -i)})
           for i in range(4)]
    fig = bar_panels(pos, ["lag_after_detour_m"], "pos", tmp_path / "pos.png")
    assert fig.axes[0].get_yscale() == "log" and _bars_on_log_axes(fig) == []
    # the same with a negative lower end (a Student-t interval at small n): the axis stays linear and the
    # whisker reaches the negative end (no clipping)
    neg = pos[:3] + [("c = 3", {"lag_after_detour_m": (1e-3, 0, 2, -0.04, 0.05)})]
    fig = bar_panels(neg, ["lag_after_detour_m"], "neg", tmp_path / "neg.png")
    ax = fig.axes[0]
    assert ax.get_yscale() == "linear"
    ends = np.concatenate([seg[:, 1] for lc in ax.collections if isinstance(lc, LineCollection)
                           for seg in lc.get_segments()])  # the whiskers' y
    assert np.isclose(ends.min(), -0.04) and ax.get_ylim()[0] <= -0.04
    st = {(a, b): {"lag_after_detour_m": (10.0 ** -i, 0, 4, 0.5 * 10.0 ** -i, 2 * 10.0 ** -i)}
          for i, (a, b) in enumerate([("x", "p"), ("x", "q"), ("y", "p"), ("y", "q")])}
    fig = grid_panels("a", ["x", "y"], "b", ["p", "q"], st, ["lag_after_detour_m"], "g", tmp_path / "g.png")
    assert fig.axes[0].get_yscale() == "log" and _bars_on_log_axes(fig) == []


@pytest.mark.slow
def test_every_figure_of_the_report_has_a_caption_naming_n_and_the_scenes(sweep, tmp_path):
    text = build_report([sweep], tmp_path / "rep", progress=False).read_text()
    lines = text.split("\n")
    images = [i for i, ln in enumerate(lines) if ln.startswith("![")]
    assert len(images) >= 4  # per bundle: metrics, trajectories; the planners' worst scene
    for k, i in enumerate(images, start=1):
        cap = lines[i + 2]
        assert cap.startswith(f"*Figure {k}.*"), (lines[i], cap)
        assert re.search(r"\b\d+ (valid )?runs?\b", cap), cap  # how many runs
        assert re.search(r"layout|scene", cap), cap  # which scenes
    # "seed" never stands alone: every "seed <n>" says whose
    for m in re.finditer(r"seeds? \d", text):
        before = text[max(0, m.start() - 30):m.start()]
        assert re.search(r"(run|layout|scene)[\w\s]*$", before), before + m.group(0)
    # the panels say which metrics of how many they show
    assert re.search(r"\d+ of the section's \d+ metrics", text)
