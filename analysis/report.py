"""The report: one Markdown file with PNG figures, one section per experiment bundle the runs recorded.

    python -m analysis.report <sweep or run folder>... [-o OUT_DIR] [--no-logs]

Sections are chosen by the experiment bundle each run ran (``experiment`` in its summary): the paper's
bundles get their figure's section (Fig. 10–15) with the paper's claims judged on the data
(:mod:`analysis.claims`); any other bundle, and runs without one (``python -m navexp.run -m
avoider=plain,emotional``), get an ablation section (:mod:`analysis.sections`). Every section lists the
constant overrides once, the factors (the overrides that vary), one row per cell with, per metric, the
number of units (layouts, scenes, worlds; see docs/outputs.md#report-statistics) where it is defined beside
its mean and 95 % interval, comparisons of the factor levels paired by unit with effect sizes, every p-value
adjusted by Holm's method across the whole report (:class:`analysis.stats.Family`), and figures (:mod:`analysis.figures`); each section is written by
:mod:`analysis.render`. Numbers come from ``summary.json``; only the time series of Fig. 13 and the example
trajectories are read from a few MCAP logs (the safe reader). Everything is written under the output folder
(default ``<first folder>/report``), with ``report.html`` beside ``report.md``: the same report in one
self-contained file, figures inline (:mod:`analysis.html`); nothing else is touched. No runs found: nothing is
written, exit 2.
"""
from __future__ import annotations

import argparse
import contextlib
import os
import re
import shutil
import signal
import sys
import tempfile
from pathlib import Path
from typing import Dict, Sequence

import pandas as pd

from .aggregate import find_runs, load_runs, write_tables
from .claims import CLAIMS, Claim, evaluate_claim
from .html import write_html
from .markdown import md_table
from .render import MAX_BAR_CELLS, ORDER, section_order, write_section
from .sections import SECTION_OF_BUNDLE, TITLES, derived, section_key
from .stats import family, report_family

__all__ = ["Claim", "CLAIMS", "evaluate_claim", "build_report", "main", "derived", "MAX_BAR_CELLS"]

STAGING = ".report-staging-"


def build_report(folders: Sequence, out_dir, progress: bool = True, draw_logs: bool = True) -> Path:
    """Aggregate ``folders`` and write ``report.md``, ``report.html``, its PNGs and runs.parquet/csv into
    ``out_dir``.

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
        with report_family():  # every p-value of the report, adjusted together (Holm) when it is written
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
              md_table(["status", "runs"], [[s, str(n)] for s, n in df["status"].value_counts().items()]), ""]
    if len(bad):
        lines += ["Failed, unfinished or unreadable runs (not in the statistics below):", ""]
        lines += [f"- `{r.run_dir}`: **{r.status}** — {r.reason}" for r in bad.itertuples()][:200]
        if len(bad) > 200:
            lines.append(f"- … and {len(bad) - 200} more (see runs.csv)")
        lines.append("")
    verdicts: list = []
    present = section_order(keys)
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
        write_section(lines, key, d, out_dir, verdicts, progress, draw_logs, slug)
    from .tuning import find_studies, tuning_section  # noqa: PLC0415 - tuning studies (Optuna): their own section
    for study in find_studies(folders):
        lines += tuning_section(study)
    missing = [f"`{k}` — {TITLES[SECTION_OF_BUNDLE[k]]}" for k in ORDER if k not in present and k.startswith("fig")]
    if missing:
        lines += ["## Paper bundles without runs here", "",
                  "(no run recorded one of these bundles; `scripts/reproduce_paper.sh` runs them all)", "",
                  *[f"- {t}" for t in missing], ""]
    fam = family()
    for _k, v in verdicts:  # the verdicts read the Holm-adjusted p of the whole report (placeholders until now)
        v["verdict"], v["detail"] = fam.resolve(v["verdict"]), fam.resolve(v.get("detail", ""))
    judged = [v for _k, v in verdicts if not v.get("baseline")]
    if judged:
        counts = pd.Series([v["verdict"] + (" (deterministic)" if v.get("deterministic") else "")
                            for v in judged]).value_counts()
        nb = len(verdicts) - len(judged)
        lines += ["## Claims summary", "", ", ".join(f"{n} {k}" for k, n in counts.items()) + "."
                  + (f" ({nb} rows of baselines shown for comparison, not judged.)" if nb else ""), ""]
    if fam.m:
        lines += [f"Multiple comparisons: the p-values of this report are adjusted together by Holm's method over "
                  f"the {fam.m} tests of this report (\"raw / Holm\"; docs/outputs.md#report-statistics)."
                  + (" The rankings against today's methods are not among them: each adjusts over the comparisons "
                     "under its own heading, as it says there (its verdicts are a ranking's, read per heading)."
                     if any(line.startswith("### Ranking of the ") for line in lines) else ""), ""]
    lines[:] = [fam.resolve(line) for line in lines]  # the adjusted p-values and verdicts, now that all are known
    (out_dir / "report.md").write_text("\n".join(lines))
    write_html(out_dir / "report.md")  # report.html: the same report, self-contained (analysis.html)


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
    except OSError as e:  # a full disk, a read-only folder: the staged report removed, the previous one kept
        print(f"analysis.report: error: cannot write the report in {out}: {e.strerror or e}"
              f"{f' ({e.filename})' if e.filename else ''}; the previous report (if any) is unchanged",
              file=sys.stderr)
        return 3
    except Interrupted as e:
        print(f"analysis.report: interrupted by {signal.Signals(e.signum).name}; the previous report in {out} "
              "(if any) is unchanged", file=sys.stderr)
        return 128 + e.signum
    print(f"wrote {p}")
    print(f"wrote {p.with_suffix('.html')}")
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
