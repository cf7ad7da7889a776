"""The report's sections: one Markdown section per experiment bundle (its runs, cells, figures, comparisons,
and the paper's claims judged on its data), appended to the report's lines."""
from __future__ import annotations

from pathlib import Path
from typing import List

import numpy as np
import pandas as pd

from navexp.replay.plots import has_reference

from .claims import ALPHA, CLAIMS, evaluate_claim
from .stats import MIN_N
from .figures import bar_panels, grid_panels, trajectory_panels
from .logfigures import examples, mass_change_figure, plan_figure, read_logs
from .baselines import baselines_section
from .markdown import cells_tables, comparisons_table, factor_name, md_table, overall_table
from .sections import SECTION_OF_BUNDLE, TITLES, Ablation, ablation, cell_stats, figure_of, section_title

__all__ = ["ORDER", "MAX_BAR_CELLS", "section_order", "write_section"]

ORDER = list(SECTION_OF_BUNDLE)
MAX_BAR_CELLS = 24  # a section with more cells gets no bar chart (one bar per cell)


def section_order(keys) -> List[str]:
    return sorted(set(keys), key=lambda k: (ORDER.index(k) if k in ORDER else 100 + (k == "none"), k))


def _disturbance_note(ab: Ablation) -> str:
    if ab.disturbance_only:
        return ("the scene is fixed in every cell: the run seeds vary only the disturbance, so these intervals "
                "measure disturbance noise, not variation across scenes")
    return ""


def write_section(lines: List[str], section: str, d: pd.DataFrame, out_dir: Path, verdicts: list, progress: bool,
                  draw_logs: bool, slug: str):
    """Append the section of the runs ``d`` (bundle ``section``) to ``lines``, its figures into ``out_dir``
    (named after ``slug``), and its claims' verdicts to ``verdicts``."""
    key = figure_of(section)
    ab = ablation(d, key)
    lines += [f"## {heading(section, ab)}", ""]
    title = (TITLES[key].split(" — ")[0] + f" ({section})" if key in TITLES
             else f"Ablation of {varied(ab)}".replace("`", ""))
    note = _header(lines, d, ab)
    if not ab.metrics:
        lines += ["No metric is defined in these runs.", ""]
    for t in cells_tables(ab):
        lines += [t, ""]
    if ab.metrics:
        _metric_figures(lines, ab, title, out_dir, slug)
    if ab.comparisons:
        _comparisons(lines, ab)
    if ab.overall:
        lines += ["Factors with more than two levels, overall test:", "", overall_table(ab), ""]
    if key == "planner_scenes":
        _planner_scenes(lines, d, out_dir, slug, draw_logs)
    if str(section).startswith("baselines"):
        # every bootstrap of the ranking draws from this Generator: the same runs give the same report
        lines += baselines_section(d, np.random.default_rng(20261223))
    if key == "barn":
        _barn(lines, d)
    if draw_logs:
        _log_figures(lines, key, d, ab, title, out_dir, slug, progress)
    _claims(lines, key, ab, note, verdicts)


def varied(ab: Ablation) -> str:
    """What an ablation varied, in words: its factors joined by ×, or "one cell" (nothing varied)."""
    return " × ".join(f"`{factor_name(f)}`" for f in ab.factors) if ab.factors else "one cell (nothing varied)"


def heading(section: str, ab: Ablation) -> str:
    """The section's title; an ablation's names what was varied (never the bare bundle name ``none``)."""
    t = section_title(section)
    return t + f" of {varied(ab)}" if figure_of(section) == "ablation" else t


def _ints(v) -> List[int]:
    out = []
    for x in v:
        try:
            f = float(x)
        except (TypeError, ValueError):
            continue
        if np.isfinite(f):
            out.append(int(f))
    return sorted(set(out))


def _seed_list(seeds: List[int]) -> str:
    if not seeds:
        return "–"
    if seeds == list(range(seeds[0], seeds[-1] + 1)) and len(seeds) > 2:
        return f"{seeds[0]}–{seeds[-1]}"
    return ", ".join(map(str, seeds))


def scenes_text(d: pd.DataFrame) -> str:
    """The scenes the runs ``d`` ran on, for a caption: the generated layouts (kind and seeds), the generated
    scenes, else the environments' names, with how many distinct ones."""
    parts = []
    for key, what in (("layout", "layout"), ("scene", "scene")):
        kc, sc = f"config.env.{key}.kind", f"config.env.{key}.seed"
        if kc not in d.columns:
            continue
        used = d[d[kc].map(lambda v: isinstance(v, str) and v not in ("", "None"))]
        for kind, g in used.groupby(kc, sort=True):
            seeds = _ints(g[sc]) if sc in g.columns else []
            many = "s" if len(seeds) != 1 else ""
            if kind in ("random", "blocked") or key == "layout":
                parts.append(f"{len(seeds)} {kind} {what}{many} ({what} seed{many} {_seed_list(seeds)})")
            else:  # a scene file, a map, a benchmark's worlds: how many distinct files
                paths = sorted({str(v) for v in g.get(f"config.env.{key}.path", pd.Series(dtype=object)).dropna()})
                parts.append(f"{len(paths) or 'the'} {kind} {what}{'s' if len(paths) != 1 else ''}"
                             + (f" (`{paths[0]}`)" if len(paths) == 1 else ""))
    if not parts and "config.env.name" in d.columns:
        names = sorted({str(v) for v in d["config.env.name"].dropna()})
        parts.append("environment " + ", ".join(f"`{n}`" for n in names) if names else "")
    return "; ".join(p for p in parts if p) or "the default scene"


def figure(lines: List[str], alt: str, name: str, caption: str) -> None:
    """An image and its caption (``*Figure k.* ...``, numbered through the report) below it."""
    k = 1 + sum(1 for ln in lines if ln.startswith("!["))
    lines += [f"![{alt}]({name})", "", f"*Figure {k}.* {caption}", ""]


def _shown(fig, ab: Ablation) -> str:
    shown = list(getattr(fig, "navexp_shown", []))
    have = list(ab.metrics)
    left = [m for m in have if m not in shown]
    return (f"{len(shown)} of the section's {len(have)} metrics ({', '.join(f'`{m}`' for m in shown)})"
            + (f"; not drawn: {', '.join(f'`{m}`' for m in left)} (in the tables)" if left else ""))


def _header(lines: List[str], d: pd.DataFrame, ab: Ablation) -> str:
    """The runs, repetitions, constant overrides and factors of the section; returns its disturbance note."""
    lines.append(f"{len(d)} runs ({int(d['valid'].sum())} valid); repetitions: {ab.repetitions}.")
    if ab.constants:
        lines.append("Constant overrides: " + ", ".join(f"`{k}={v}`" for k, v in ab.constants) + ".")
    lines.append("Factors: " + (", ".join(f"`{factor_name(f)}` ({', '.join(ab.levels[f])})" for f in ab.factors)
                                if ab.factors else "none (one cell)") + ".")
    note = _disturbance_note(ab)
    if note:
        lines.append(f"Note: {note}.")
    lines.append("")
    return note


def _metric_figures(lines: List[str], ab: Ablation, title: str, out_dir: Path, slug: str) -> None:
    """The note under the cells' tables, the grid (two factors) or bar chart of the cells, the sensitivity."""
    lines.append(f"Each cell: mean over units [95 % interval] (n = units where the metric is defined; unit: "
                 f"{ab.unit}; a delay or time to the goal exists only for runs that reached it); intervals as in "
                 "the table's caption (docs/outputs.md#report-statistics).")
    lines.append("")
    stats = {tuple(k): cell_stats(g, ab.metrics) for k, g in ab.cells}
    valid = ab.frame[ab.frame["valid"]] if "valid" in ab.frame.columns else ab.frame
    where = f"{len(valid)} valid runs in {len(ab.cells)} cells, over {scenes_text(valid)}"
    if len(ab.factors) == 2:
        fa, fb = ab.factors
        fig = grid_panels(factor_name(fa), ab.levels[fa], factor_name(fb), ab.levels[fb], stats, ab.metrics, title,
                          out_dir / f"{slug}_grid.png")
        if fig is not None:
            figure(lines, f"{title}: metrics per cell", f"{slug}_grid.png",
                   f"Mean and 95 % interval per cell of {varied(ab)}: {_shown(fig, ab)}. n (above each mean) = "
                   f"the runs of the cell where the metric is defined; {where}.")
    else:
        cells = [(("\n".join(f"{factor_name(f)} = {v}" for f, v in zip(ab.factors, k)) or "all runs"),
                  stats[tuple(k)]) for k, _g in ab.cells]
        if len(cells) > MAX_BAR_CELLS:  # unreadable, and slow to lay out: the table has them
            lines += [f"Bar chart not drawn: {len(cells)} cells (more than {MAX_BAR_CELLS}); the table above "
                      "has every cell (and a sensitivity figure, when drawn below, the numeric factors).", ""]
        else:
            fig = bar_panels(cells, ab.metrics, title, out_dir / f"{slug}_metrics.png")
            if fig is not None:
                figure(lines, f"{title}: metrics per cell", f"{slug}_metrics.png",
                       f"Mean and 95 % interval per cell" + (f" of {varied(ab)}" if ab.factors else "")
                       + f": {_shown(fig, ab)}. n (under each tick) = the runs of the cell where the metric is "
                       f"defined; {where}.")
    from .sensitivity import sensitivity_figure  # noqa: PLC0415

    want = [m for m in ("success", "collided", "time_to_goal_s") if m in ab.metrics] or ab.metrics[:3]
    p, msg = sensitivity_figure(ab.frame, ab.factors, ab.levels, want, title, out_dir / f"{slug}_sensitivity.png")
    if p is not None:
        figure(lines, f"{title}: sensitivity", p.name,
               f"Sensitivity to the numeric factors of `{'`, `'.join(want)}`: {msg}; {where}.")


def _comparisons(lines: List[str], ab: Ablation) -> None:
    skipped = sorted({f"`{c['metric']}` ({factor_name(c['factor'])} = "
                      f"{c['a'] if not np.isfinite(c.get('mean_a', np.nan)) else c['b']})"
                      for c in ab.comparisons if c["test"] in ("no pairs", "a group without values")})
    lines += ["### Comparisons", "",
              f"Unit of analysis: {ab.unit}; the runs of a unit are averaged first. Levels are compared within "
              "each combination of the other factors' levels (one row each: never pooled), paired by unit "
              "(McNemar's exact test for 0/1 per unit, else Wilcoxon's signed-rank test, effect size the "
              "rank-biserial r), unpaired where the levels share no units (Fisher's exact test, Mann-Whitney's "
              "U); the difference's interval is a bootstrap over units. No test or effect size below "
              f"{MIN_N} units. p raw / Holm-adjusted across every test of this report.",
              "", comparisons_table(ab), ""]
    if skipped:
        lines += ["Not compared (the metric is undefined in every run of a level): " + ", ".join(skipped) + ".", ""]


def _planner_scenes(lines: List[str], d: pd.DataFrame, out_dir: Path, slug: str, draw_logs: bool) -> None:
    from .planner_scenes import scene_figure, scene_table  # noqa: PLC0415

    header, rows = scene_table(d)
    lines += ["### Per scene family and planner", "",
              "Over every run (also those that end `error` because their scene has no path): the scenes the "
              "exact shortest path solves with the planner's tolerance (`planner.grow_tolerance_m`) from "
              "obstacles and walls; over those, the paths free of collision and those that keep the tolerance "
              "from obstacles and walls (Wilson 95 %); the length ratio to that shortest path over the "
              "collision-free paths; `no_path` on the unsolvable scenes; the planning time of runs that "
              "trained their net (wall clock).", "", md_table(header, rows), ""]
    if draw_logs:
        p, msg = scene_figure(d, out_dir / f"{slug}_worst.png")
        if p:
            figure(lines, "the planners' worst scenes", p.name,
                   f"Per scene family and planner, the worst run of the solvable scenes (a collision, else the "
                   f"longest path relative to the exact shortest path): its planned path over its known obstacles, "
                   f"axes in metres; {len(d)} runs over {scenes_text(d)}.")
        else:
            lines += [f"Scene figure not drawn: {msg}.", ""]


def _barn(lines: List[str], d: pd.DataFrame) -> None:
    from .barn import barn_table  # noqa: PLC0415

    header, rows = barn_table(d)
    if rows:
        lines += ["### BARN's table (unit of analysis: the world)", "",
                  "Per prior map, planner and avoider, over the worlds (a world's runs averaged first, as BARN's "
                  "report_test.py does): success, collision, timeout and diverged/error rates with Wilson 95 % "
                  "intervals; BARN's score success × t_opt / clip(t, 2 t_opt, 8 t_opt) with t_opt = reference "
                  "path length / env.robot.v_max (0 for every failure), mean over the worlds with a 95 % "
                  "percentile-bootstrap interval; the mean time of the successes (docs/barn.md).", "",
                  md_table(header, rows), ""]


def _log_figures(lines: List[str], key: str, d: pd.DataFrame, ab: Ablation, title: str, out_dir: Path, slug: str,
                 progress: bool) -> None:
    """The figures drawn from run folders: Fig. 10's plan, Fig. 13's series, else example trajectories."""
    if key == "fig10":
        p, msg = plan_figure(d, out_dir / f"{slug}_plan.png")
        if p:
            figure(lines, "planned path and penalty", p.name,
                   f"The collision penalty C(x, y) of the trained net and the planned path of one run ({msg}), "
                   f"of {len(d)} runs over {scenes_text(d)}.")
        else:
            lines += [f"Planner figure not drawn: {msg}.", ""]
        return
    if key == "fig13":
        p, notes = mass_change_figure(ab, out_dir / f"{slug}_series.png", progress)
        if p:
            figure(lines, "tracking error around the mass change", p.name,
                   f"Tracking error |C − reference| against the time from the mass change, the first two runs (lowest "
                   f"run seeds) of each of the {len(ab.cells)} cells, one colour per cell; {len(d)} runs over "
                   f"{scenes_text(d)}.")
        lines += [f"- {n}" for n in notes] + ([""] if notes else [])
        return
    if key == "planner_scenes":
        return
    ex = examples(ab)[:8]  # trajectory_panels draws at most 8: read only their logs
    logs, notes = read_logs([r for _l, r, _row, _lay in ex], "trajectories", progress)
    fig = trajectory_panels(ex, logs, title,
                            out_dir / f"{slug}_trajectories.png",
                            equal_time_s=1.0 if key == "fig14" else None,
                            moving_marks_s=1.0 if key == "fig15" else None)
    if fig is not None:
        extra = (" Dots: the robot every second; circles: the reference point at the same times (the grey "
                 "line joins them: the lag)." if key == "fig14" else
                 " The moving obstacles are drawn along their traces at 1 s intervals (numbers: time in s), "
                 "the robot dotted at the same times." if key == "fig15" else "")
        alone = ("config.avoider_only" in d.columns
                 and d["config.avoider_only"].map(lambda v: not has_reference(v)).any())
        figure(lines, f"{title}: example trajectories", f"{slug}_trajectories.png",
               f"{len(logs)} example runs, one per cell (its lowest run seed), of the {int(d['valid'].sum())} valid "
               f"runs in {len(ab.cells)} cells, each over its own obstacles (panel titles: the run seed and the "
               f"layout's or scene's seed); {len(d)} runs over {scenes_text(d)}."
               + (" Vehicle-alone runs (`avoider_only`) follow no reference: none is drawn." if alone else "")
               + ("" if alone and d["config.avoider_only"].map(lambda v: not has_reference(v)).all() else
                  " Where Rule 1 re-indexed the reference, its line is broken and the jump drawn dotted (× where "
                  "it lands).")
               + extra)
    lines += [f"- {n}" for n in notes] + ([""] if notes else [])


def _claims(lines: List[str], key: str, ab: Ablation, note: str, verdicts: list) -> None:
    claims = [c for c in CLAIMS if c.figure == key]
    if not claims:
        return
    lines += ["### The paper's claims", "",
              f"Each claim judged on the metric it names only, over units ({ab.unit}; the runs of a unit "
              f"averaged first, the other factors as strata), at α = {ALPHA} after Holm's adjustment across this "
              "report: *supported* / *contradicted* (the interval excludes the claimed side) / *inconclusive* "
              f"(also below {MIN_N} units or too few discordant units); baselines are compared against, not "
              "judged; \"deterministic\": every run of each group gives the same value, so the verdict is read "
              "off the values.", ""]
    rows = []
    for c in claims:
        for v in evaluate_claim(c, ab.frame, others=ab.factors, note=note and "seeds vary only the disturbance",
                                fixed_scene=ab.disturbance_only):
            verdicts.append((key, v))
            verdict = f"**{v['verdict']}**" + (" (deterministic)" if v.get("deterministic") else "")
            rows.append([c.text, v["stratum"] or "all", f"`{v['metric']}`", verdict, v["detail"]])
    lines += [md_table(["claim", "runs", "metric", "verdict", "numbers"], rows), ""]
