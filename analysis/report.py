"""The report: one Markdown file with PNG figures, one section per experiment bundle the runs recorded.

    python -m analysis.report <sweep or run folder>... [-o OUT_DIR] [--no-logs]

Sections are chosen by the experiment bundle each run ran (``experiment`` in its summary): the paper's
bundles get their figure's section (Fig. 10–15) with the paper's claims judged on the data
(:mod:`analysis.claims`); any other bundle, and runs without one (``python -m navexp.run -m
avoider=plain,emotional``), get an ablation section (:mod:`analysis.sections`). Every section lists the
constant overrides once, the factors (the overrides that vary), one row per cell with, per metric, the
number of runs where it is defined beside its mean and 95 % interval, paired comparisons of the factor
levels with effect sizes, and figures (:mod:`analysis.figures`). Numbers come from ``summary.json``; only
the time series of Fig. 13 and the example trajectories are read from a few MCAP logs (the safe reader).
Everything is written under the output folder (default ``<first folder>/report``); nothing else is
touched. No runs found: nothing is written, exit 2.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import shutil
import signal
import sys
import tempfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np
import pandas as pd

from navexp.replay.plots import draw_obstacles, obstacle_arrays, pyplot

from .aggregate import _numeric, _progress, find_runs, load_runs, write_tables
from .claims import ALPHA, CLAIMS, Claim, evaluate_claim
from .figures import _as_list, bar_panels, grid_panels, metric_label, obstacles_of, series_figure, trajectory_panels
from .sections import SECTION_OF_BUNDLE, TITLES, Ablation, ablation, cell_stats, derived, figure_of, section_key, section_title
from .stats import t_ci

__all__ = ["Claim", "CLAIMS", "evaluate_claim", "build_report", "main", "derived"]

_derived = derived  # the old name


def _fmt(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v)).lower()
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return f"{v:.{digits}g}"
    return str(v)


def _cell(values) -> str:
    a = np.asarray(_numeric(pd.Series(values)), dtype=float) if not isinstance(values, np.ndarray) else values
    a = a[np.isfinite(a)]
    m, _sd, n, lo, hi = t_ci(a)
    if n == 0:
        return "– (n = 0)"
    if n == 1:
        return f"{_fmt(m)} (n = 1)"
    if np.all(a == a[0]):
        return f"{_fmt(m)} (identical, n = {n})"
    return f"{_fmt(m)} [{_fmt(lo)}, {_fmt(hi)}] (n = {n})"


def _md_table(header: List[str], rows: List[List[str]]) -> str:
    esc = lambda s: str(s).replace("|", "\\|")  # noqa: E731
    out = ["| " + " | ".join(esc(h) for h in header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(esc(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def _fname(f: str) -> str:
    return {"jump_deg": "jump Δθ [°]"}.get(f, f)


def _cells_tables(ab: Ablation, chunk: int = 5) -> List[str]:
    out = []
    ms = ab.metrics or []
    chunks = [ms[i:i + chunk] for i in range(0, len(ms), chunk)] or [[]]
    for part in chunks:
        header = [_fname(f) for f in ab.factors] or ["cell"]
        header += ["runs", "valid"] + [f"{metric_label(m)}: mean [95 % CI] (n)" for m in part]
        rows = []
        for key, g in ab.cells:
            gv = g[g["valid"]]
            r = list(key) if ab.factors else ["all runs"]
            r += [str(len(g)), str(len(gv))]
            for m in part:
                c = f"metrics.{m}"
                r.append(_cell(_numeric(gv[c]).to_numpy(float)) if c in gv.columns else "– (n = 0)")
            rows.append(r)
        out.append(_md_table(header, rows))
    return out


def _comparisons_table(ab: Ablation) -> str:
    rows = []
    for c in ab.comparisons:
        if c["test"] in ("no pairs", "a group without values"):
            continue  # the metric is undefined at one level (listed below the table)
        ci = f" [{_fmt(c.get('lo'))}, {_fmt(c.get('hi'))}]" if math.isfinite(c.get("lo", math.nan)) else ""
        p = c.get("p", math.nan)
        pw = c.get("p_wilcoxon")
        rows.append([_fname(c["factor"]), f"{c['a']} − {c['b']}", c["metric"], f"{c['design']}, {c['n']}",
                     _fmt(c.get("mean_a")), _fmt(c.get("mean_b")), f"{_fmt(c.get('diff'))}{ci}",
                     c.get("effect") or "–", c["test"],
                     _fmt(p, 3) + (f" (Wilcoxon {_fmt(pw, 3)})" if pw is not None and math.isfinite(pw) else "")])
    return _md_table(["factor", "levels a − b", "metric", "design, n", "mean a", "mean b",
                      "difference a − b [95 % CI]", "effect size", "test", "p"], rows)


def _overall_table(ab: Ablation) -> str:
    rows = [[_fname(o["factor"]), ", ".join(ab.levels[o["factor"]]), o["metric"], str(o.get("n", "")), o["test"],
             _fmt(o.get("p"), 3)] for o in ab.overall]
    return _md_table(["factor", "levels", "metric", "n (blocks or runs)", "test", "p"], rows)


def _read_logs(runs: List[str], label: str, progress: bool = True):
    from navexp.log.reader import LogError, read_log

    logs, notes = {}, []
    for k, r in enumerate(runs, start=1):
        try:
            logs[r] = read_log(Path(r) / "run.mcap", strict=False)
        except LogError as e:
            notes.append(f"log not used: {e}")
        if progress:
            _progress(k, len(runs), f"logs read ({label})")
    return logs, notes


def _layout_of(run_dir) -> Optional[list]:
    """The ``layout`` (generated unknown obstacles) of a run's summary, or None."""
    try:
        lay = json.loads((Path(run_dir) / "summary.json").read_text()).get("layout")
    except (OSError, ValueError, AttributeError):
        return None
    return lay if isinstance(lay, list) else None


def _examples(ab: Ablation, per_cell: int = 1):
    out = []
    for key, g in ab.cells:
        gv = g[g["valid"]].sort_values(["seed", "run_dir"])
        label = ", ".join(f"{_fname(f)} = {v}" for f, v in zip(ab.factors, key)) or "all runs"
        for _, row in gv.head(per_cell).iterrows():
            out.append((label, row["run_dir"], row.to_dict(), _layout_of(row["run_dir"])))
    return out


def _mass_change_figure(ab: Ablation, out: Path, progress: bool, per_cell: int = 2, before=2.0, after=6.0):
    ex = _examples(ab, per_cell)
    if not ex:
        return None, []
    logs, notes = _read_logs([r for _l, r, _row, _lay in ex], "fig13 series", progress)
    curves = []
    for label, r, row, _lay in ex:
        if r not in logs:
            continue
        s = logs[r].state
        tc = row.get("config.env.mass_change.time_s")
        tc = float(tc) if tc is not None and np.isfinite(tc) else 0.0
        err = np.hypot(s["x"] - s["x_ref"], s["y"] - s["y_ref"]) * 1000
        t = np.asarray(s["t"])
        sel = (t >= tc - before) & (t <= tc + after) & (err > 0)
        curves.append((label, t[sel] - tc, err[sel]))
    allv = np.concatenate([c[2] for c in curves]) if curves else np.array([])
    logy = len(allv) > 1 and np.nanmax(allv) / max(np.nanmin(allv[allv > 0]), 1e-12) > 10
    fig = series_figure(curves, "t − t_change [s]", "tracking error |C − reference| [mm]",
                        "Fig. 13: tracking error around the mass change (0.5 → 0.75 kg)"
                        + (" (log scale)" if logy else ""), out, vline=0.0, logy=logy)
    return (out if fig is not None else None), notes


def _plan_figure(d: pd.DataFrame, out: Path) -> Tuple[Optional[Path], str]:
    """Penalty surface and path from ``plan.npz`` (or the summary's ``plan``) of the first run that has one."""
    plt = pyplot()
    for run in d.sort_values("run_dir")["run_dir"]:
        p = Path(run) / "plan.npz"
        grid = path = None
        if p.exists():
            try:
                with np.load(p, allow_pickle=False) as z:
                    arrays = {k: z[k] for k in z.files}
            except (OSError, ValueError) as e:
                return None, f"plan.npz unreadable in {run}: {e}"
            if "net_W1" in arrays:  # the planner's trained penalty net: evaluate C(x, y) on a grid
                try:
                    from navexp.planner.penalty import PenaltyNet

                    row0 = d[d["run_dir"] == run].iloc[0]
                    b0 = _as_list(row0.get("config.env.bounds")) or [-0.2, 2.2, -0.2, 2.2]
                    grid = PenaltyNet.from_arrays(arrays, prefix="net_").penalty_grid(81, 81, b0)[2]
                except Exception:  # noqa: BLE001 - the drawing is optional; fall back to the raw arrays
                    grid = None
            for k, a in arrays.items():
                if k.startswith("net_"):
                    continue
                if a.ndim == 2 and min(a.shape) > 2 and grid is None and re.search(r"pen|grid|surf|c$|cost", k, re.I):
                    grid = a
                elif a.ndim == 2 and a.shape[1] == 2 and path is None and re.search(r"path|via", k, re.I):
                    path = a
            if grid is None:
                grid = next((a for a in arrays.values() if a.ndim == 2 and min(a.shape) > 2), None)
            if path is None:
                path = next((a for a in arrays.values() if a.ndim == 2 and a.shape[1] == 2 and a.shape[0] > 2), None)
        if path is None:
            try:
                s = json.loads((Path(run) / "summary.json").read_text())
                pl = s.get("plan") or {}
                for k in ("path", "via_points", "points"):
                    if isinstance(pl.get(k), list) and len(pl[k]) >= 2:
                        path = np.asarray(pl[k], dtype=float).reshape(-1, 2)
                        break
            except (OSError, ValueError, TypeError):
                pass
        if grid is None and path is None:
            continue
        row = d[d["run_dir"] == run].iloc[0]
        bounds = _as_list(row.get("config.env.bounds")) or [-0.2, 2.2, -0.2, 2.2]
        fig, axes = plt.subplots(1, 2 if grid is not None else 1, figsize=(10 if grid is not None else 5.5, 4.8),
                                 squeeze=False)
        ax = axes[0, -1]
        if grid is not None:
            a0 = axes[0, 0]
            im = a0.imshow(grid, origin="lower", extent=bounds, cmap="viridis")
            fig.colorbar(im, ax=a0, shrink=0.8, label="C(x, y) [–]")
            a0.set_title("(a) collision penalty C(x, y)", fontsize=9)
            ax.imshow(grid, origin="lower", extent=bounds, cmap="Greys", alpha=0.5)
        draw_obstacles(ax, *obstacle_arrays(obstacles_of(row)))
        if path is not None:
            ax.plot(path[:, 0], path[:, 1], "o-", color="k", lw=2, ms=4, label="planned path")
            ax.plot([path[0, 0], path[-1, 0]], [path[0, 1], path[-1, 1]], "--", color="0.3", lw=1,
                    label="initial straight line")
        ax.set_xlim(bounds[0], bounds[1])
        ax.set_ylim(bounds[2], bounds[3])
        ax.set_aspect("equal")
        for a in axes.flat:
            a.set_xlabel("x [m]", fontsize=8)
            a.set_ylabel("y [m]", fontsize=8)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        ax.set_title(f"(b) path, {Path(run).name}", fontsize=9)
        fig.tight_layout()
        fig.savefig(out, dpi=110, bbox_inches="tight")
        plt.close(fig)
        return out, f"from `{run}`"
    return None, "no run folder holds plan.npz or a path in its summary's `plan`"




# -- the report -------------------------------------------------------------------------------------------------
_ORDER = list(SECTION_OF_BUNDLE)


def _section_order(keys) -> List[str]:
    return sorted(set(keys), key=lambda k: (_ORDER.index(k) if k in _ORDER else 100 + (k == "none"), k))


def _disturbance_note(ab: Ablation) -> str:
    if ab.disturbance_only:
        return ("the scene is fixed in every cell: the run seeds vary only the disturbance, so these intervals "
                "measure disturbance noise, not variation across scenes")
    return ""


def _section(lines: List[str], section: str, d: pd.DataFrame, out_dir: Path, verdicts: list, progress: bool,
             draw_logs: bool, slug: str):
    key = figure_of(section)
    lines += [f"## {section_title(section)}", ""]
    ab = ablation(d, key)
    title = (TITLES[key].split(" — ")[0] + f" ({section})" if key in TITLES
             else section_title(section).split(" — ")[0])
    lines.append(f"{len(d)} runs ({int(d['valid'].sum())} valid); repetitions: {ab.repetitions}.")
    if ab.constants:
        lines.append("Constant overrides: " + ", ".join(f"`{k}={v}`" for k, v in ab.constants) + ".")
    lines.append("Factors: " + (", ".join(f"`{_fname(f)}` ({', '.join(ab.levels[f])})" for f in ab.factors)
                                if ab.factors else "none (one cell)") + ".")
    note = _disturbance_note(ab)
    if note:
        lines.append(f"Note: {note}.")
    lines.append("")
    if not ab.metrics:
        lines += ["No metric is defined in these runs.", ""]
    for t in _cells_tables(ab):
        lines += [t, ""]
    if ab.metrics:
        lines.append("Each cell: mean [95 % interval] (n = runs where the metric is defined; a delay or time to "
                     "the goal exists only for runs that reached it). Rates use Wilson's interval, other metrics "
                     "Student's t.")
        lines.append("")
        stats = {tuple(k): cell_stats(g, ab.metrics) for k, g in ab.cells}
        if len(ab.factors) == 2:
            fa, fb = ab.factors
            fig = grid_panels(_fname(fa), ab.levels[fa], _fname(fb), ab.levels[fb], stats, ab.metrics, title,
                              out_dir / f"{slug}_grid.png")
            if fig is not None:
                lines += [f"![{slug} grid]({slug}_grid.png)", ""]
        else:
            cells = [(("\n".join(f"{_fname(f)} = {v}" for f, v in zip(ab.factors, k)) or "all runs"), stats[tuple(k)])
                     for k, _g in ab.cells]
            if len(cells) > MAX_BAR_CELLS:  # unreadable, and slow to lay out: the table has them
                lines += [f"Bar chart not drawn: {len(cells)} cells (more than {MAX_BAR_CELLS}); the table above "
                          "has every cell (and a sensitivity figure, when drawn below, the numeric factors).", ""]
            else:
                fig = bar_panels(cells, ab.metrics, title, out_dir / f"{slug}_metrics.png")
                if fig is not None:
                    lines += [f"![{slug} metrics]({slug}_metrics.png)", ""]
    if ab.metrics:
        from .sensitivity import sensitivity_figure  # noqa: PLC0415

        want = [m for m in ("success", "collided", "time_to_goal_s") if m in ab.metrics] or ab.metrics[:3]
        p, msg = sensitivity_figure(ab.frame, ab.factors, ab.levels, want, title, out_dir / f"{slug}_sensitivity.png")
        if p is not None:
            lines += [f"![{slug} sensitivity]({p.name})", "", f"Sensitivity: {msg}.", ""]
    if ab.comparisons:
        skipped = sorted({f"`{c['metric']}` ({_fname(c['factor'])} = {c['a'] if not np.isfinite(c.get('mean_a', np.nan)) else c['b']})"
                          for c in ab.comparisons if c["test"] in ("no pairs", "a group without values")})
        lines += ["### Comparisons", "",
                  "Levels compared in runs that share the run seed, the layout and the other factors' levels "
                  "(paired: McNemar's exact test for rates, the paired t-test with Wilcoxon's signed-rank test "
                  "beside it for values; effect size Cohen's d_z); unpaired where no such pairs exist (Fisher's "
                  "exact test, Welch's t-test; Hedges' g). p-values are not adjusted for multiple comparisons.",
                  "", _comparisons_table(ab), ""]
        if skipped:
            lines += ["Not compared (the metric is undefined in every run of a level): " + ", ".join(skipped) + ".", ""]
    if ab.overall:
        lines += ["Factors with more than two levels, overall test:", "", _overall_table(ab), ""]
    if draw_logs and key == "fig10":
        p, msg = _plan_figure(d, out_dir / f"{slug}_plan.png")
        lines += ([f"![planned path and penalty]({p.name})", "", f"Planner figure {msg}.", ""] if p
                  else [f"Planner figure not drawn: {msg}.", ""])
    if draw_logs and key == "fig13":
        p, notes = _mass_change_figure(ab, out_dir / f"{slug}_series.png", progress)
        if p:
            lines += [f"![tracking error around the mass change]({p.name})", ""]
        lines += [f"- {n}" for n in notes] + ([""] if notes else [])
    if key == "planner_scenes":
        from .planner_scenes import scene_figure, scene_table  # noqa: PLC0415

        header, rows = scene_table(d)
        lines += ["### Per scene family and planner", "",
                  "Over every run (also those that end `error` because their scene has no path): the scenes the "
                  "exact shortest path solves with the planner's tolerance (`planner.grow_tolerance_m`) from "
                  "obstacles and walls; over those, the paths free of collision and those that keep the tolerance "
                  "from obstacles and walls (Wilson 95 %); the length ratio to that shortest path over the "
                  "collision-free paths; `no_path` on the unsolvable scenes; the planning time of runs that "
                  "trained their net (wall clock).", "", _md_table(header, rows), ""]
        if draw_logs:
            p, msg = scene_figure(d, out_dir / f"{slug}_worst.png")
            lines += ([f"![worst scenes]({p.name})", "", f"Figure: {msg}.", ""] if p
                      else [f"Scene figure not drawn: {msg}.", ""])
    if draw_logs and key not in ("fig10", "fig13", "planner_scenes"):
        ex = _examples(ab)[:8]  # trajectory_panels draws at most 8: read only their logs
        logs, notes = _read_logs([r for _l, r, _row, _lay in ex], "trajectories", progress)
        fig = trajectory_panels(ex, logs, title,
                                out_dir / f"{slug}_trajectories.png",
                                equal_time_s=1.0 if key == "fig14" else None,
                                moving_marks_s=1.0 if key == "fig15" else None)
        if fig is not None:
            extra = (" Dots: the robot every second; circles: the reference point at the same times (the grey "
                     "line joins them: the lag)." if key == "fig14" else
                     " The moving obstacles are drawn along their traces at 1 s intervals (numbers: time in s), "
                     "the robot dotted at the same times." if key == "fig15" else "")
            lines += [f"![example trajectories]({slug}_trajectories.png)", "",
                      f"One example run per cell (the lowest seed), each over its own obstacles.{extra}", ""]
        lines += [f"- {n}" for n in notes] + ([""] if notes else [])
    claims = [c for c in CLAIMS if c.figure == key]
    if claims:
        lines += ["### The paper's claims", "",
                  f"Each claim judged on the metric it names only, at α = {ALPHA}; \"deterministic\": every run "
                  "of each group gives the same value, so the verdict is read off the values.", ""]
        rows = []
        for c in claims:
            for v in evaluate_claim(c, ab.frame, others=ab.factors, note=note and "seeds vary only the disturbance",
                                    fixed_scene=ab.disturbance_only):
                verdicts.append((key, v))
                verdict = f"**{v['verdict']}**" + (" (deterministic)" if v.get("deterministic") else "")
                rows.append([c.text, v["stratum"] or "all", f"`{v['metric']}`", verdict, v["detail"]])
        lines += [_md_table(["claim", "runs", "metric", "verdict", "numbers"], rows), ""]


def build_report(folders: Sequence, out_dir, progress: bool = True, draw_logs: bool = True) -> Path:
    """Aggregate ``folders`` and write ``report.md``, its PNGs and runs.parquet/csv into ``out_dir``.

    Everything is written into a staging folder inside ``out_dir`` first and moved into place at the end
    (signals blocked for those renames; ``report.md`` last), so an exception or a stop signal part-way
    (:func:`main`) leaves the previous report in ``out_dir`` as it was."""
    out_dir = Path(out_dir)
    for f in folders:
        if not Path(f).is_dir():
            raise FileNotFoundError(f"{f}: no such folder")
    if not any(find_runs(f) for f in folders):
        raise ValueError("no runs found (no summary.json or .hydra/ under the folders)")
    df = load_runs(folders, progress=progress)
    df = derived(_dedupe(df))
    out_dir.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=STAGING, dir=out_dir))
    try:
        _build(df, folders, stage, progress, draw_logs)
        return _commit(stage, out_dir)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _dedupe(df: pd.DataFrame) -> pd.DataFrame:
    """One row per run: the same folder found twice, or runs with the same config hash (the same simulation:
    one setting in two one-at-a-time sweeps, a sweep given with its parent folder), counted once — a valid one
    first, then the latest. ``attrs["duplicates"]`` counts the rows dropped."""
    n0 = len(df)
    d = df.drop_duplicates(subset=["run_dir"]) if "run_dir" in df.columns else df
    if "config_hash" in d.columns:
        has = d["config_hash"].notna() & (d["config_hash"].astype(str) != "")
        conf = [c for c in d.columns if c.startswith("config.")]  # the hash claims the configs agree: check it
        sig = pd.Series(["\x1f".join(map(repr, row)) for row in d[conf].itertuples(index=False, name=None)]
                        if conf else "", index=d.index)
        key = d.assign(_v=~d["valid"].astype(bool), _t=d.get("started_at", pd.Series("", index=d.index)).astype(str),
                       _sig=sig)
        key = key.sort_values(["_v", "_t"], ascending=[True, False], kind="stable")
        subset = ["config_hash", "_sig"] + (["experiment"] if "experiment" in key.columns else [])
        keep = key[has.loc[key.index]].drop_duplicates(subset=subset).index.union(d.index[~has])
        d = d.loc[d.index.isin(keep)]
    d = d.copy()
    d.attrs = dict(df.attrs, duplicates=n0 - len(d))
    return d


STAGING = ".report-staging-"
MAX_BAR_CELLS = 24  # a section with more cells gets no bar chart (one bar per cell)


def _commit(stage: Path, out_dir: Path) -> Path:
    """Replace the previous report in ``out_dir`` (its figures, tables, report.md; never anything else) by
    the staged one, with SIGINT/SIGTERM held off for the few renames."""
    held = {signal.SIGINT, signal.SIGTERM}
    old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        old = out_dir / "report.md"
        if old.exists():  # the figures of the previous report in this folder
            for name in re.findall(r"\]\(([A-Za-z0-9_.-]+\.png)\)", old.read_text(errors="replace")):
                (out_dir / name).unlink(missing_ok=True)
        names = sorted(p.name for p in stage.iterdir() if p.name != "report.md")
        for name in names + ["report.md"]:
            os.replace(stage / name, out_dir / name)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
    return out_dir / "report.md"


def _build(df: pd.DataFrame, folders: Sequence, out_dir: Path, progress: bool, draw_logs: bool) -> None:
    write_tables(df, out_dir)
    keys = df["experiment"].map(section_key)
    lines = ["# navexp report", "",
             f"Sweeps: {', '.join(f'`{f}`' for f in folders)}. {len(df)} runs, {int(df['valid'].sum())} valid "
             f"(finished with status ok, collision or timeout), {int((~df['valid']).sum())} failed, unfinished "
             "or unreadable. One section per experiment bundle the runs recorded; `success` = status ok, "
             "`collided` = status collision or any collision. The run table is `runs.parquet` / `runs.csv` "
             "beside this file.", ""]
    if df.attrs.get("duplicates"):
        lines += [f"{df.attrs['duplicates']} more runs had the config hash of a run above (the same simulation: "
                  "one setting in two sweeps, or a folder given twice) and are counted once.", ""]
    bad = df[~df["valid"]]
    lines += ["## Run status", "",
              _md_table(["status", "runs"], [[s, str(n)] for s, n in df["status"].value_counts().items()]), ""]
    if len(bad):
        lines += ["Failed, unfinished or unreadable runs (not in the statistics below):", ""]
        lines += [f"- `{r.run_dir}`: **{r.status}** — {r.reason}" for r in bad.itertuples()][:200]
        if len(bad) > 200:
            lines.append(f"- … and {len(bad) - 200} more (see runs.csv)")
        lines.append("")
    verdicts: list = []
    present = _section_order(keys)
    used_slugs: Dict[str, int] = {}
    for si, key in enumerate(present, start=1):
        d = df[keys == key]
        d.attrs = dict(df.attrs)
        if progress:
            print(f"sections {si}/{len(present)}: {key} ({len(d)} runs)", file=sys.stderr, flush=True)
        slug = re.sub(r"[^A-Za-z0-9_]+", "_", key)
        used_slugs[slug] = used_slugs.get(slug, 0) + 1
        if used_slugs[slug] > 1:
            slug += f"_{used_slugs[slug]}"
        _section(lines, key, d, out_dir, verdicts, progress, draw_logs, slug)
    missing = [f"`{k}` — {TITLES[SECTION_OF_BUNDLE[k]]}" for k in _ORDER if k not in present and k.startswith("fig")]
    if missing:
        lines += ["## Paper bundles without runs here", "",
                  "(no run recorded one of these bundles; `scripts/reproduce_paper.sh` runs them all)", "",
                  *[f"- {t}" for t in missing], ""]
    if verdicts:
        counts = pd.Series([v["verdict"] + (" (deterministic)" if v.get("deterministic") else "")
                            for _k, v in verdicts]).value_counts()
        lines += ["## Claims summary", "", ", ".join(f"{n} {k}" for k, n in counts.items()) + ".", ""]
    (out_dir / "report.md").write_text("\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", help="sweep folders (or run folders)")
    ap.add_argument("-o", "--out", default=None, help="output folder (default: <first folder>/report)")
    ap.add_argument("--no-logs", action="store_true", help="do not read any MCAP (tables and bar charts only)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else Path(args.folders[0]) / "report"
    try:
        with _stop_signals():
            p = build_report(args.folders, out, draw_logs=not args.no_logs)
    except (FileNotFoundError, ValueError) as e:
        print(f"analysis.report: error: {e}", file=sys.stderr)
        return 2
    except Interrupted as e:
        print(f"analysis.report: interrupted by {signal.Signals(e.signum).name}; the previous report in {out} "
              "(if any) is unchanged", file=sys.stderr)
        return 128 + e.signum
    print(f"wrote {p}")
    return 0


class Interrupted(BaseException):
    """SIGINT/SIGTERM during a report (a BaseException: no ``except Exception`` on the way swallows it)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


@contextlib.contextmanager
def _stop_signals():
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread at its next bytecode (within a
    long C call, when it returns); the staged report is then removed (:func:`build_report`)."""
    def raise_(signum, _frame):
        raise Interrupted(signum)

    old = {s: signal.signal(s, raise_) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


if __name__ == "__main__":
    rc = main()
    import gc

    gc.freeze()  # the interpreter's final collection skips what is alive now (pandas, pyarrow, matplotlib)
    sys.exit(rc)
