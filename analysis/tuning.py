"""The section of a tuning sweep (``hydra/sweeper=navexp_optuna``; docs/tuning.md#tuning-report): its trials
as runs (each trial's parameters, objective and status, best first), the best trial named, and its check on
held-out layouts beside the baseline's.

    python -m analysis.tuning <study folder> [--heldout DIR] [--baseline DIR] [-o OUT.md]

A study folder is a sweep folder holding Optuna's ``optimization_results.yaml``; each trial is a job folder
(``jobs.json``) holding ``trial.json`` (the objective over its episodes, :mod:`navexp.app.task`) or, for a trial
of one episode, its ``summary.json``. The held-out folders are plain sweeps (one episode per job): by default
``heldout_best`` and ``heldout_default`` beside the study folder (what ``scripts/tune_optuna.sh`` writes).
``analysis.report`` appends this section for every study folder among its folders.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Dict, List, Optional, Sequence

from navexp.app.runfolder import SummaryError, read_job_list, read_summary

from .markdown import md_table

__all__ = ["find_studies", "read_study", "goal_rates", "tuning_section", "main"]

RESULTS = "optimization_results.yaml"
TRIAL = "trial.json"


def find_studies(folders: Sequence) -> List[Path]:
    """The study folders among ``folders`` and their subfolders (two levels down)."""
    out = []
    for f in folders:
        f = Path(f)
        for cand in [f, *f.glob("*"), *f.glob("*/*")]:
            if cand.is_dir() and (cand / RESULTS).is_file() and cand not in out:
                out.append(cand)
    return out


def _results(study: Path) -> Dict:
    from omegaconf import OmegaConf  # noqa: PLC0415

    try:
        return dict(OmegaConf.to_container(OmegaConf.load(study / RESULTS)))
    except Exception:  # noqa: BLE001 - a study stopped before its results were written
        return {}


def read_study(study: Path) -> List[Dict]:
    """One row per trial (job) of the study: ``num``, ``dir``, ``params`` (its overrides), ``value`` (None for
    a failed or unfinished trial), ``status``, ``reason``, ``episodes``."""
    study = Path(study)
    try:
        jobs = read_job_list(study)
    except SummaryError:
        jobs = [{"num": i, "dir": p.parent.name, "overrides": []} for i, p in enumerate(sorted(study.glob(f"*/{TRIAL}")))]
    rows = []
    for j in jobs:
        d = study / j["dir"]
        row = {"num": j["num"], "dir": j["dir"], "params": list(j.get("overrides", [])), "value": None,
               "status": "missing", "reason": "no trial.json (never started, or stopped)", "episodes": None}
        if (d / TRIAL).is_file():
            try:
                t = json.loads((d / TRIAL).read_text())
                row.update(value=t.get("value"), status=t.get("status"), reason=t.get("reason"),
                           episodes=t.get("episodes"))
            except (OSError, ValueError) as e:
                row.update(status="unreadable", reason=str(e))
        elif (d / "summary.json").is_file():  # a trial of one episode: the objective is in the summary's result
            try:
                s = read_summary(d / "summary.json")
                row.update(status=s["status"], reason=s.get("reason"), episodes=1)
            except SummaryError as e:
                row.update(status="unreadable", reason=str(e))
        rows.append(row)
    return rows


def goal_rates(folder: Path) -> Dict[str, tuple]:
    """``{kind: (reached, runs)}`` of a plain sweep, by ``env.layout.kind`` (and ``all``), from each run's
    summary; runs that did not end with a result (error, interrupted, unreadable) are left out and counted
    under ``not counted``."""
    out: Dict[str, list] = {}
    bad = 0
    for p in sorted(Path(folder).rglob("summary.json")):
        try:
            s = read_summary(p)
        except SummaryError:
            bad += 1
            continue
        if s["status"] not in ("ok", "collision", "timeout", "diverged") or not s["finished"]:
            bad += 1
            continue
        kind = str(((s.get("config") or {}).get("env") or {}).get("layout", {}).get("kind"))
        for k in (kind, "all"):
            c = out.setdefault(k, [0, 0])
            c[0] += s["status"] == "ok"
            c[1] += 1
    res = {k: tuple(v) for k, v in out.items()}
    if bad:
        res["not counted"] = (0, bad)
    return res


def _short(override: str) -> str:
    """``key=0.7195254015709299`` as ``key=0.7195``."""
    k, _, v = override.partition("=")
    try:
        return f"{k}={float(v):.4g}" if "." in v else override
    except ValueError:
        return override


def _rate(c: Optional[tuple]) -> str:
    if not c or not c[1]:
        return "—"
    return f"{c[0]}/{c[1]} ({c[0] / c[1]:.3f})"


def tuning_section(study: Path, heldout: Optional[Path] = None, baseline: Optional[Path] = None) -> List[str]:
    """Markdown lines of the study's section (see the module doc)."""
    study = Path(study)
    res = _results(study)
    rows = read_study(study)
    heldout = Path(heldout) if heldout else study.parent / "heldout_best"
    baseline = Path(baseline) if baseline else study.parent / "heldout_default"
    done = [r for r in rows if r["value"] is not None]
    failed = [r for r in rows if r["value"] is None]
    objective = res.get("objective", "objective")
    lines = [f"## Tuning: `{study}`", "",
             f"Optuna study, objective `{objective}`: {len(rows)} trials, {len(done)} with a value, "
             f"{len(failed)} failed or unfinished (reported to Optuna as failed, never as a value)."]
    eps = sorted({r["episodes"] for r in done if r["episodes"]})
    if eps:
        lines[-1] += f" Episodes per trial: {', '.join(map(str, eps))}; evaluations (episodes) in all: " \
                     f"{sum(r['episodes'] or 0 for r in done)}."
    lines.append("")
    if res.get("best_params") is not None:
        best = ", ".join(f"`{k}={v:.4g}`" if isinstance(v, float) else f"`{k}={v}`"
                         for k, v in res["best_params"].items())
        lines += [f"**Best trial**: {objective} = {res.get('best_value'):.4g} with {best}"
                  + (f" (folder `{Path(res['best_dir']).name}`)" if res.get("best_dir") else "") + ".", ""]
    order = sorted(rows, key=lambda r: (r["value"] is None, -(r["value"] or 0.0) if res.get("direction", "maximize")
                                        != "minimize" else (r["value"] or 0.0), r["num"]))
    searched = set((res.get("best_params") or {}).keys())
    table = [[str(r["num"]), " ".join(_short(o) for o in r["params"] if not searched or o.split("=", 1)[0] in searched),
              "—" if r["value"] is None else f"{r['value']:.4g}",
              str(r["status"]) + (f": {r['reason']}" if r["value"] is None and r.get("reason") else "")]
             for r in order]
    lines += [md_table(["trial", "parameters", objective, "status"], table), ""]
    if heldout.is_dir():
        hb = goal_rates(heldout)
        hd = goal_rates(baseline) if baseline.is_dir() else {}
        kinds = [k for k in sorted(set(hb) | set(hd)) if k not in ("all", "not counted")] + ["all"]
        lines += [f"**Held-out check** (goal reached, layouts not used by the study): best trial `{heldout}`"
                  + (f" against the baseline `{baseline}`" if hd else "") + ".", "",
                  md_table(["layouts", "best trial", *(["baseline"] if hd else [])],
                           [[k, _rate(hb.get(k)), *([_rate(hd.get(k))] if hd else [])] for k in kinds]), ""]
        for name, h in (("best trial", hb), ("baseline", hd)):
            if h.get("not counted"):
                lines += [f"({name}: {h['not counted'][1]} runs ended error/interrupted or unreadable, not counted)", ""]
    else:
        lines += [f"No held-out check found (`{heldout}`).", ""]
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m analysis.tuning", description=__doc__.splitlines()[0])
    ap.add_argument("study")
    ap.add_argument("--heldout")
    ap.add_argument("--baseline")
    ap.add_argument("-o", "--out")
    a = ap.parse_args(argv)
    if not (Path(a.study) / RESULTS).is_file():
        print(f"analysis.tuning: {a.study}: no {RESULTS} (not an Optuna study folder, or not finished)",
              file=sys.stderr)
        return 2
    text = "\n".join(tuning_section(Path(a.study), a.heldout and Path(a.heldout), a.baseline and Path(a.baseline)))
    if a.out:
        Path(a.out).write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
