"""The paper's claims as data, each judged only on the metric it names.

One claim per measurable statement (Rule 1's lag and its delay are two claims; the limiter is judged per
jump angle). A claim selects runs by exact config values (``config.avoider.name`` = ``emotional``, never a
regex over override text), optionally one verdict per level of a stratifying column (``per``).

Verdicts: ``supported`` / ``not supported`` / ``inconclusive`` at α = 0.05 — a comparison by a paired test
where the runs share seed and layout (McNemar for rates, paired t with Wilcoxon beside it for values), else
Fisher's exact or Welch's test; a bound by the 95 % interval — and ``not evaluated`` when the data lack the
runs or the metric. When every run of each group gives the same value (the seeds change nothing that the
metric sees), the verdict is read off the values and marked ``deterministic``, never "inconclusive".
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Sequence, Tuple

import numpy as np
import pandas as pd

from .aggregate import _numeric, _text, as_text
from .stats import is_rate, paired, t_ci, unpaired

__all__ = ["Claim", "CLAIMS", "evaluate_claim", "ALPHA", "AVOIDER", "TRACKER", "RULE1", "LIMITER", "SIZE",
           "PAIR_KEYS"]

ALPHA = 0.05
AVOIDER = "config.avoider.name"
TRACKER = "config.tracker.name"
PLANNER = "config.planner.name"
RULE1 = "config.rule1"
LIMITER = "config.tracker.limiter"
SIZE = "config.env.layout.kind"
#: what two runs must share to be a pair: the run seed and the layout (kind and seed)
PAIR_KEYS = ("config.seed", "config.env.layout.seed", "config.env.scene.seed")

def members(family: str, group: str) -> Tuple[str, ...]:
    """The variants of ``family`` in the registry group ``group`` (``navexp.config.variants.REGISTRIES``), the
    ``*_paper`` presets left out (the paper's printed parameters are judged as their own variant, not pooled
    with the working ones); ``(group,)`` where the registry is not installed."""
    try:
        from navexp.config.variants import REGISTRIES
    except ImportError:
        return (group,)
    reg = REGISTRIES[family]
    names = tuple(n for n in reg.names() if reg.group_of(n) == group and not reg[n].paper)
    return names or (group,)


NN1, NN2, PLAIN = members("avoider", "nn1"), members("avoider", "nn2"), members("avoider", "plain")
EMOTIONAL, NO_AVOIDER = members("avoider", "emotional"), members("avoider", "none")
RLS, PD = members("tracker", "rbf_rls"), members("tracker", "pd")


@dataclass(frozen=True)
class Claim:
    """kind ``compare``: ``metric`` is ``direction`` ("lower"/"higher") in runs whose ``factor`` is in
    ``better`` than in those in ``worse``. kind ``bound``: the mean of ``metric`` is below/above
    ``threshold``. kind ``ratio``: per run ``metric / metric_b`` is below/above ``threshold``.
    ``within``: restrictions, AND-ed, each (columns separated by "|", allowed values) — a run passes if
    any of the columns holds an allowed value. ``per``: one verdict per level of that column.
    ``paired``: pair runs on seed and layout (False when the factor itself changes the scene)."""

    figure: str
    text: str
    kind: str
    metric: str
    direction: str = "lower"
    factor: str = ""
    better: Tuple[str, ...] = ()
    worse: Tuple[str, ...] = ()
    threshold: float = math.nan
    metric_b: str = ""
    within: Tuple[Tuple[str, Tuple[str, ...]], ...] = ()
    per: str = ""
    paired: bool = True


CLAIMS: List[Claim] = [
    Claim("fig10", "The planner produces a collision-free path (Fig. 10b): in at least 95 % of runs.", "bound",
          "plan_collision_free", "higher", threshold=0.95, per=PLANNER),
    Claim("fig10", "The path is close to the shortest one (Sec. 6.4): length within 10 % of the exact shortest "
          "path.", "bound", "plan_length_ratio", "lower", threshold=1.10, per=PLANNER),
] + [  # the same two claims on the generated scene families (experiment=planner_scenes), one family at a time
    c for fam in ("random", "blocked") for c in (
        Claim("planner_scenes", f"The planner produces a collision-free path (Fig. 10b) on {fam} scenes: in at "
              "least 95 % of runs.", "bound", "plan_collision_free", "higher", threshold=0.95, per=PLANNER,
              within=(("config.env.scene.kind", (fam,)),)),
        Claim("planner_scenes", f"The path is close to the shortest one (Sec. 6.4) on {fam} scenes: length "
              "within 10 % of the exact shortest path.", "bound", "plan_length_ratio", "lower", threshold=1.10,
              per=PLANNER, within=(("config.env.scene.kind", (fam,)),)))
] + [
    Claim("fig11", "NN1 alone collides less often than NN2 alone (Fig. 11a, b).", "compare", "collided", "lower",
          AVOIDER, NN1, NN2),
    Claim("fig11", "NN1+NN2 together avoid the obstacles (Fig. 11c): collision rate below 5 %.", "bound",
          "collided", "lower", threshold=0.05, within=((AVOIDER, PLAIN),)),
    Claim("fig11", "NN1+NN2 does not always reach the goal (\"in some cases the robot did not reach the goal\"): "
          "goal rate below 100 %.", "bound", "success", "lower", threshold=1.0, within=((AVOIDER, PLAIN),)),
    Claim("fig11", "The emotional vehicle reaches the goal more often than NN1+NN2 (Fig. 11d).", "compare",
          "success", "higher", AVOIDER, EMOTIONAL, PLAIN, per=SIZE),
    Claim("fig11", "In dead ends the emotional vehicle gets out where NN1+NN2 does not: it reaches the goal "
          "more often (Sec. 4, 6.2).", "compare", "success", "higher", AVOIDER, EMOTIONAL, PLAIN,
          within=((f"{SIZE}|experiment", ("dead_end", "fig11_dead_end")),)),
    Claim("fig12", "With the velocity limiter the response to a heading jump is slower: settling takes longer "
          "(Fig. 12b).", "compare", "settling_time_lb_s", "higher", LIMITER, ("true",), ("false",), per="jump_deg"),
    Claim("fig12", "The limiter lowers the peak wheel speed (target velocities bounded by 0.4 m/s, 1.57 rad/s).",
          "compare", "peak_wheel_speed_mps", "lower", LIMITER, ("true",), ("false",), per="jump_deg"),
    Claim("fig13", "With the RBF-RLS tracker the tracking after the mass change is almost the same as before "
          "(after/before RMS error below 1.25).", "ratio", "rms_error_after_change_m", "lower", threshold=1.25,
          metric_b="rms_error_before_change_m", within=((TRACKER, RLS),)),
    Claim("fig13", "RBF-RLS tracks better than PD after the mass change (adaptivity, Sec. 6.3).", "compare",
          "rms_error_after_change_m", "lower", TRACKER, RLS, PD),
    Claim("fig14", "Rule 1 reduces the lag behind the reference after a detour (Fig. 14b, d).", "compare",
          "lag_after_detour_m", "lower", RULE1, ("true",), ("false",), per=SIZE),
    Claim("fig14", "Rule 1 reduces the delay: the robot arrives sooner after the reference does (Sec. 5.3).",
          "compare", "delay_s", "lower", RULE1, ("true",), ("false",), per=SIZE),
    Claim("fig14", "Rule 1 makes the robot reach the goal more often (Fig. 14c, d).", "compare", "success",
          "higher", RULE1, ("true",), ("false",), per=SIZE),
    Claim("fig14", "Without Rule 1, large obstacles make failure more likely than small ones (Fig. 14a vs c).",
          "compare", "success", "higher", SIZE, ("small",), ("large",), within=((RULE1, ("false",)),),
          paired=False),
    Claim("fig15", "The emotional avoider passes the moving obstacles without collision (Fig. 15): collision "
          "rate below 5 %.", "bound", "collided", "lower", threshold=0.05, within=((AVOIDER, EMOTIONAL),)),
    Claim("fig15", "The robot with the emotional avoider reaches the goal among moving obstacles in most runs "
          "(above 50 %).", "bound", "success", "higher", threshold=0.5, within=((AVOIDER, EMOTIONAL),)),
]


def _fmt(v, digits=4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    return f"{v:.{digits}g}"


def _in(d: pd.DataFrame, cols: str, values: Sequence[str]) -> pd.Series:
    allowed = {str(v).lower() for v in values}
    m = pd.Series(False, index=d.index)
    for c in cols.split("|"):
        if c in d.columns:
            m |= as_text(d[c]).str.lower().isin(allowed)
    return m


def _interval(vals: np.ndarray) -> str:
    m, _sd, n, lo, hi = t_ci(vals)
    if n == 0:
        return "– (n = 0)"
    if n > 1 and np.all(vals == vals[0]):
        return f"{_fmt(m)} (identical in all {n} runs)"
    if not math.isfinite(lo):
        return f"{_fmt(m)} (n = {n})"
    return f"{_fmt(m)} [{_fmt(lo)}, {_fmt(hi)}] (n = {n})"


def _verdict(claim: Claim, diff: float, p: float) -> str:
    want = -1 if claim.direction == "lower" else 1
    if not math.isfinite(p):
        return "inconclusive"
    if p < ALPHA and np.sign(diff) == want:
        return "supported"
    if p < ALPHA:
        return "not supported"
    return "inconclusive"


def _pairs(d: pd.DataFrame, col: str, a_mask, b_mask, metric_vals: pd.Series, others: List[str]):
    keys = [k for k in PAIR_KEYS if k in d.columns] + [o for o in others if o in d.columns and o != col]
    if not any(k in d.columns for k in PAIR_KEYS):
        return None
    key = as_text(d[keys]).agg("\x1f".join, axis=1) if keys else pd.Series("", index=d.index)
    ka, kb = key[a_mask], key[b_mask]
    if ka.duplicated().any() or kb.duplicated().any():
        return None  # several "better" runs for one seed/layout: not a pairing (e.g. pooled levels)
    common = sorted(set(ka) & set(kb))
    if len(common) < 2:
        return None
    ia = pd.Series(ka.index, index=ka.values)
    ib = pd.Series(kb.index, index=kb.values)
    a = metric_vals.loc[ia[common].values].to_numpy(float)
    b = metric_vals.loc[ib[common].values].to_numpy(float)
    return a, b, len(ka) + len(kb) - 2 * len(common)


def evaluate_claim(claim: Claim, d: pd.DataFrame, others: Sequence[str] = (), note: str = "",
                   fixed_scene: bool = True) -> List[dict]:
    """Judge ``claim`` on the valid runs of ``d``: one dict per stratum (``per``) with ``verdict``,
    ``deterministic``, ``stratum``, ``metric`` and ``detail`` (the numbers). ``others``: the other factor
    columns of the section (pairs share them too). ``note`` is added to the detail (e.g. what seeds vary).
    ``fixed_scene``: the runs of a group differ only in the run seed (the disturbance); only then do
    identical values across them make a verdict "deterministic"."""
    d = d[d["valid"]] if "valid" in d.columns else d
    base = dict(claim=claim, metric=claim.metric, stratum="", deterministic=False)
    for cols, values in claim.within:
        m = _in(d, cols, values)
        if not m.any():
            return [dict(base, verdict="not evaluated",
                         detail=f"no valid run with {' or '.join(cols.split('|'))} in {{{', '.join(values)}}}")]
        d = d[m]
    col = f"metrics.{claim.metric}"
    if col not in d.columns or not _numeric(d[col]).notna().any():
        return [dict(base, verdict="not evaluated", detail=f"metric {claim.metric} not defined in these runs")]
    if claim.kind == "ratio" and f"metrics.{claim.metric_b}" not in d.columns:
        return [dict(base, verdict="not evaluated", detail=f"metric {claim.metric_b} not in the data")]
    strata = [("", d)]
    if claim.per and claim.per in d.columns and as_text(d[claim.per]).nunique() > 1:
        lv = d[claim.per].map(lambda v: str(int(v)) if isinstance(v, float) and v.is_integer() else _text(v))
        strata = [(f"{_short(claim.per)} = {k}", g) for k, g in d.groupby(lv, sort=True)]
        strata.sort(key=lambda kg: _num_key(kg[0]))
    col_f = claim.factor
    others = [o for o in others if col_f not in (f"config.{o}", f"config.{o}.name", o) and o != claim.per]
    out = []
    for label, g in strata:
        r = (_bound(claim, g, fixed_scene) if claim.kind in ("bound", "ratio")
             else _compare(claim, g, others, fixed_scene))
        r = dict(base, stratum=label, **r)
        if note and r["verdict"] != "not evaluated":
            r["detail"] += f"; {note}"
        out.append(r)
    return out


def _short(col: str) -> str:
    return {"jump_deg": "jump Δθ [°]"}.get(col, col[len("config."):] if col.startswith("config.") else col)


def _num_key(label: str):
    v = label.rpartition("= ")[2]
    try:
        return (0, float(v), "")
    except ValueError:
        return (1, 0.0, v)


def _bound(claim: Claim, g: pd.DataFrame, fixed_scene: bool = True) -> dict:
    vals = _numeric(g[f"metrics.{claim.metric}"])
    name = claim.metric
    if claim.kind == "ratio":
        vals = vals / _numeric(g[f"metrics.{claim.metric_b}"])
        name = f"{claim.metric}/{claim.metric_b}"
    a = vals.to_numpy(float)
    a = a[np.isfinite(a)]
    T = claim.threshold
    rel = "below" if claim.direction == "lower" else "above"
    if len(a) == 0:
        return dict(metric=name, verdict="not evaluated", detail=f"{name} undefined in all {len(g)} runs (n = 0)")
    m, _sd, n, lo, hi = t_ci(a)
    text = f"{name} = {_interval(a)} of {len(g)} runs; claim: {rel} {_fmt(T)}"
    if fixed_scene and len(a) > 1 and np.all(a == a[0]):
        ok = (a[0] < T) if claim.direction == "lower" else (a[0] > T)
        return dict(metric=name, verdict="supported" if ok else "not supported", deterministic=True,
                    detail=text + " — every run gives the same value")
    if n < 2 or not math.isfinite(lo):
        return dict(metric=name, verdict="inconclusive", detail=text)
    if claim.direction == "lower":
        v = "supported" if hi < T else ("not supported" if lo >= T else "inconclusive")
    else:
        v = "supported" if lo > T else ("not supported" if hi <= T else "inconclusive")
    return dict(metric=name, verdict=v, detail=text + " (judged by the 95 % interval)")


def _compare(claim: Claim, g: pd.DataFrame, others: List[str], fixed_scene: bool = True) -> dict:
    col = claim.factor
    if col not in g.columns:
        return dict(verdict="not evaluated", detail=f"no column {col}")
    ma, mb = _in(g, col, claim.better), _in(g, col, claim.worse)
    if not ma.any() or not mb.any():
        missing = claim.better if not ma.any() else claim.worse
        return dict(verdict="not evaluated", detail=f"no valid run with {_short(col)} in {{{', '.join(missing)}}}")
    vals = _numeric(g[f"metrics.{claim.metric}"])
    a_all, b_all = vals[ma].to_numpy(float), vals[mb].to_numpy(float)
    a_def, b_def = a_all[np.isfinite(a_all)], b_all[np.isfinite(b_all)]
    la, lb = "/".join(claim.better), "/".join(claim.worse)
    head = (f"{_short(col)} = {la}: {_interval(a_def)} of {len(a_all)} runs; {lb}: {_interval(b_def)} of "
            f"{len(b_all)} runs")
    if len(a_def) == 0 or len(b_def) == 0:
        return dict(verdict="not evaluated", detail=head + f"; {claim.metric} undefined in one group")
    want = -1 if claim.direction == "lower" else 1
    if (fixed_scene and len(a_def) > 1 and len(b_def) > 1 and np.all(a_def == a_def[0])
            and np.all(b_def == b_def[0])):
        # every seed gives the same outcome in each group
        diff = float(a_def[0] - b_def[0])
        v = "supported" if np.sign(diff) == want else "not supported"
        return dict(verdict=v, deterministic=True,
                    detail=head + f"; difference {_fmt(diff)} in every run (no spread: "
                                  f"{'no difference' if diff == 0 else 'the seeds change nothing here'}); "
                                  f"claim: {claim.direction}")
    pr = _pairs(g, col, ma, mb, vals, others) if claim.paired else None
    if pr is not None:
        a, b, unmatched = pr
        r = paired(a, b)
        how = f"{r['n_pairs']} pairs sharing seed and layout" + (f" ({unmatched} runs unmatched)" if unmatched else "")
    else:
        r = unpaired(a_def, b_def)
        how = "unpaired"
    diff, p = float(r.get("diff", math.nan)), float(r.get("p", math.nan))
    if r.get("identical"):
        v = "not supported"
    else:
        v = _verdict(claim, diff, p)
    ci = f" [{_fmt(r['lo'])}, {_fmt(r['hi'])}]" if math.isfinite(r.get("lo", math.nan)) else ""
    extra = f", Wilcoxon p = {_fmt(r['p_wilcoxon'], 3)}" if "p_wilcoxon" in r else ""
    rate = " (rates)" if is_rate(a_def, b_def) else ""
    return dict(verdict=v, detail=head + f"; difference {_fmt(diff)}{ci}{rate}, {r.get('effect') or '–'}; "
                                         f"{r['test']} p = {_fmt(p, 3)}{extra} ({how}); claim: {claim.direction}")
