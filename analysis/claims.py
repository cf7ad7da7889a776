"""The paper's claims as data, each judged only on the metric it names.

One claim per measurable statement (Rule 1's lag and its delay are two claims; the limiter is judged per
jump angle). A claim selects runs by exact config values (``config.avoider.name`` = ``emotional``, never a
regex over override text), optionally one verdict per level of a stratifying column (``per``).

Every claim is judged over units (:mod:`analysis.units`: the layout, scene or world; the run seed only on a
fixed scene), the runs of a unit averaged first; the section's other factors are strata (one verdict per
level), never replicates. A comparison pairs the units both groups ran (McNemar's exact test for 0/1 per unit,
else Wilcoxon's signed-rank test; Fisher / Mann-Whitney where no units are shared); a bound tests the units'
mean against the threshold (the exact binomial test for 0/1 per unit, else Wilcoxon's signed-rank test of the
differences). p-values are adjusted by Holm's method across the whole report (:class:`analysis.stats.Family`).

Verdicts: ``supported`` (adjusted p < α, the effect and its 95 % interval on the claimed side),
``contradicted`` (adjusted p < α, the interval excludes the claimed side), ``inconclusive`` (anything else:
fewer than ``MIN_N`` units, too few discordant units, an interval across the claimed line), ``baseline (not
judged)`` for a stratum whose device is a baseline (the ``straight`` planner, the ``none`` avoider, the ``pd``
tracker, a yardstick: compared against, never judged as the paper's device) and ``not evaluated`` when the data
lack the runs or the metric. When every run of each group gives the same value on a fixed scene (the seeds
change nothing that the metric sees), the verdict is read off the values and marked ``deterministic``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import List, Sequence, Tuple

import numpy as np
import pandas as pd

from .aggregate import _numeric, _text, as_text
from .stats import MIN_N, SMALL, is_rate, mean_ci, paired, pending, rng_for, unpaired
from .units import _short, strata, unit_means, unit_of

__all__ = ["Claim", "CLAIMS", "evaluate_claim", "ALPHA", "AVOIDER", "TRACKER", "RULE1", "LIMITER", "SIZE",
           "PAIR_KEYS", "BASELINES", "is_baseline", "VERDICTS"]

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


#: variants that are baselines or yardsticks, not the paper's devices: compared against, never judged
BASELINES = {PLANNER: ("straight", "visibility", "astar", "rrt_star", "bit_star"),
             AVOIDER: ("none", "dwa", "apf", "vfh", "orca"),
             TRACKER: ("pd", "oracle", "computed_torque", "nmpc", "slotine_li")}
VERDICTS = ("supported", "contradicted", "inconclusive", "baseline (not judged)", "not evaluated")


def is_baseline(column: str, level: str) -> bool:
    """A baseline or a yardstick (``yardstick=True`` in its registry) of the family of ``column``."""
    if str(level) in BASELINES.get(column, ()):
        return True
    try:
        from navexp.config.variants import REGISTRIES
    except ImportError:
        return False
    fam = {PLANNER: "planner", AVOIDER: "avoider", TRACKER: "tracker"}.get(column)
    if fam is None or str(level) not in REGISTRIES[fam].names():
        return False
    return bool(REGISTRIES[fam][str(level)].yardstick)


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
    ``paired``: pair the groups by unit (False when the factor itself changes the scene)."""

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


def _interval(vals: np.ndarray, runs: int, key=()) -> str:
    """The units' mean with its interval (or why none), n units and the runs they average."""
    m, _sd, n, lo, hi = mean_ci(vals, rng_for("claim", *key))
    of = f"n = {n} units" + (f", {runs} runs" if runs != n else "")
    if n == 0:
        return "– (n = 0)"
    if n > 1 and np.all(vals == vals[0]):
        return f"{_fmt(m)} (identical in all {n} units; {of})"
    if not math.isfinite(lo):
        return f"{_fmt(m)} ({SMALL} for an interval; {of})"
    return f"{_fmt(m)} [{_fmt(lo)}, {_fmt(hi)}] ({of})"


def verdict(direction: str, diff: float, lo: float, hi: float, p_adj: float, small: bool = False,
            discordant=None) -> str:
    """The verdict of a claim that the effect ``diff`` (a − b for a comparison, mean − threshold for a bound) is
    negative (``direction`` "lower") or positive ("higher"), from the Holm-adjusted p and the effect's interval:
    supported / contradicted / inconclusive (see the module docstring)."""
    if small or not math.isfinite(p_adj):
        return "inconclusive"
    if discordant is not None and sum(discordant) < 6:
        # with k <= 5 discordant units McNemar's exact two-sided p is at least 2 * 0.5**5 = 0.0625: no power
        return "inconclusive"
    want = -1.0 if direction == "lower" else 1.0
    if p_adj >= ALPHA or diff == 0 or not math.isfinite(diff):
        return "inconclusive"
    has_ci = math.isfinite(lo) and math.isfinite(hi)
    if np.sign(diff) == want:
        on_side = (hi < 0) if want < 0 else (lo > 0)
        return "supported" if (on_side or not has_ci) else "inconclusive"
    excludes = (lo >= 0) if want < 0 else (hi <= 0)
    return "contradicted" if (excludes or not has_ci) else "inconclusive"


def _judged(direction: str, r: dict, small: bool) -> Tuple[str, str]:
    """(verdict, "p = …, Holm p = …") — placeholders resolved once the report's every p is known."""
    p = r.get("p", math.nan)
    if not math.isfinite(p):
        return "inconclusive", "no test"
    later = pending(p)
    v = later(lambda pa: verdict(direction, r["diff"], r["lo"], r["hi"], pa, small, r.get("discordant")))
    return v, f"p = {_fmt(p, 3)}, Holm p = {later(lambda pa: _fmt(pa, 3))}"


def evaluate_claim(claim: Claim, d: pd.DataFrame, others: Sequence[str] = (), note: str = "",
                   fixed_scene: bool = True) -> List[dict]:
    """Judge ``claim`` on the valid runs of ``d``: one dict per stratum (``per`` and the section's other factors
    ``others``, columns of ``d``) with ``verdict``, ``deterministic``, ``baseline``, ``stratum``, ``metric``,
    ``unit`` and ``detail`` (the numbers). ``note`` is added to the detail. ``fixed_scene``: the runs of a group
    differ only in the run seed (the disturbance); only then do identical values make a verdict
    "deterministic". Call inside :func:`analysis.stats.report_family` (the verdicts are placeholders until the
    report's p-values are adjusted together)."""
    d = d[d["valid"]] if "valid" in d.columns else d
    base = dict(claim=claim, metric=claim.metric, stratum="", deterministic=False, baseline=False, unit="")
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
    f = claim.factor
    if claim.kind == "compare" and f in d.columns:
        for group in (claim.better, claim.worse):
            if not _in(d, f, group).any():  # one row, not one per stratum
                return [dict(base, verdict="not evaluated",
                             detail=f"no valid run with {_short(f)} in {{{', '.join(group)}}}")]

    def _same(o: str, c: str) -> bool:
        return c in (o, f"config.{o}", f"config.{o}.name")

    others = [o for o in others if o in d.columns and not (f and _same(o, f)) and not (claim.per and _same(o, claim.per))]
    split = ([claim.per] if claim.per and claim.per in d.columns else []) + others
    if claim.per and claim.per in d.columns:
        d = d.assign(**{claim.per: d[claim.per].map(
            lambda v: str(int(v)) if isinstance(v, float) and v.is_integer() else _text(v))})
    unit_cols, unit_txt = unit_of(d)
    out = []
    for label, g in sorted(strata(d, split), key=lambda kg: _num_key(kg[0])):
        if claim.per and claim.per in g.columns and is_baseline(claim.per, str(g[claim.per].iloc[0])):
            r = (_bound(claim, g, unit_cols, fixed_scene, judge=False) if claim.kind in ("bound", "ratio")
                 else dict(detail="a baseline: shown for comparison"))
            r.update(verdict="baseline (not judged)", baseline=True)
        elif claim.kind in ("bound", "ratio"):
            r = _bound(claim, g, unit_cols, fixed_scene)
        else:
            # each pair of the groups' variants is its own row (emotional, emotional_progress: not replicates)
            for sub in _variant_pairs(claim, g):
                rr = dict(base, stratum=", ".join(x for x in (label, sub[0]) if x), unit=unit_txt,
                          **_compare(claim, sub[1], sub[2], sub[3], unit_cols, fixed_scene))
                if note and rr["verdict"] != "not evaluated":
                    rr["detail"] += f"; {note}"
                out.append(rr)
            continue
        r = dict(base, stratum=label, unit=unit_txt, **r)
        if note and r["verdict"] != "not evaluated":
            r["detail"] += f"; {note}"
        out.append(r)
    return out


def _variant_pairs(claim: Claim, g: pd.DataFrame):
    """(label, runs, mask better, mask worse) per pair of the groups' variants present in ``g``."""
    col = claim.factor
    if col not in g.columns:
        return [("", g, None, None)]
    ma, mb = _in(g, col, claim.better), _in(g, col, claim.worse)
    va = sorted(as_text(g.loc[ma, col]).unique()) or [None]
    vb = sorted(as_text(g.loc[mb, col]).unique()) or [None]
    out = []
    for a in va:
        for b in vb:
            ka = ma & (as_text(g[col]) == a) if a is not None else ma
            kb = mb & (as_text(g[col]) == b) if b is not None else mb
            lab = f"{_short(col)}: {a} vs {b}" if (len(va) > 1 or len(vb) > 1) else ""
            out.append((lab, g, ka, kb))
    return out


def _num_key(label: str):
    v = label.rpartition("= ")[2]
    try:
        return (0, float(v), label)
    except ValueError:
        return (1, 0.0, label)


def _bound(claim: Claim, g: pd.DataFrame, unit_cols, fixed_scene: bool = True, judge: bool = True) -> dict:
    from scipy import stats  # noqa: PLC0415

    vals = _numeric(g[f"metrics.{claim.metric}"])
    name = claim.metric
    if claim.kind == "ratio":
        vals = vals / _numeric(g[f"metrics.{claim.metric_b}"])
        name = f"{claim.metric}/{claim.metric_b}"
    u = unit_means(g, unit_cols, vals)
    a = u.to_numpy(float)
    T = claim.threshold
    rel = "below" if claim.direction == "lower" else "above"
    if len(a) == 0:
        return dict(metric=name, verdict="not evaluated", detail=f"{name} undefined in all {len(g)} runs (n = 0)")
    runs = int(np.isfinite(vals.to_numpy(float)).sum())
    text = f"{name} = {_interval(a, runs, (claim.text, len(g)))}; claim: {rel} {_fmt(T)}"
    if not judge:
        return dict(metric=name, detail=text + " — a baseline: shown for comparison")
    if fixed_scene and runs > 1 and np.all(vals.dropna() == vals.dropna().iloc[0]):
        ok = (a[0] < T) if claim.direction == "lower" else (a[0] > T)
        return dict(metric=name, verdict="supported" if ok else "contradicted", deterministic=True,
                    detail=text + " — every run gives the same value")
    n = len(a)
    m, _sd, _n, lo, hi = mean_ci(a, rng_for("claim", claim.text, len(g)))
    if n < MIN_N:
        return dict(metric=name, verdict="inconclusive", detail=text + f"; {SMALL} for a test ({n} units < {MIN_N})")
    if is_rate(a) and 0.0 <= T <= 1.0:
        k = int(a.sum())
        p = float(stats.binomtest(k, n, T).pvalue)
        test = f"exact binomial test against {_fmt(T)}"
    else:
        x = a - T
        p = 1.0 if np.all(x == 0) else float(stats.wilcoxon(x, zero_method="wilcox").pvalue)
        test = f"Wilcoxon signed-rank test against {_fmt(T)}"
    r = dict(diff=m - T, lo=lo - T, hi=hi - T, p=p)
    v, ptxt = _judged(claim.direction, r, False)
    return dict(metric=name, verdict=v, detail=text + f"; {test}, {ptxt}")


def _compare(claim: Claim, g: pd.DataFrame, ma, mb, unit_cols, fixed_scene: bool = True) -> dict:
    col = claim.factor
    if col not in g.columns:
        return dict(verdict="not evaluated", detail=f"no column {col}")
    if not ma.any() or not mb.any():
        missing = claim.better if not ma.any() else claim.worse
        return dict(verdict="not evaluated", detail=f"no valid run with {_short(col)} in {{{', '.join(missing)}}}")
    vals = _numeric(g[f"metrics.{claim.metric}"])
    ua, ub = unit_means(g[ma], unit_cols, vals[ma]), unit_means(g[mb], unit_cols, vals[mb])
    la = "/".join(sorted(as_text(g.loc[ma, col]).unique()))
    lb = "/".join(sorted(as_text(g.loc[mb, col]).unique()))
    ra, rb = int(vals[ma].notna().sum()), int(vals[mb].notna().sum())
    key = (claim.text, len(g))
    head = (f"{_short(col)} = {la}: {_interval(ua.to_numpy(float), ra, key + ('a',))}; "
            f"{lb}: {_interval(ub.to_numpy(float), rb, key + ('b',))}")
    if len(ua) == 0 or len(ub) == 0:
        return dict(verdict="not evaluated", detail=head + f"; {claim.metric} undefined in one group")
    want = -1 if claim.direction == "lower" else 1
    a_def, b_def = vals[ma].dropna().to_numpy(float), vals[mb].dropna().to_numpy(float)
    if (fixed_scene and len(a_def) > 1 and len(b_def) > 1 and np.all(a_def == a_def[0])
            and np.all(b_def == b_def[0])):
        diff = float(a_def[0] - b_def[0])  # every seed gives the same outcome in each group
        v = "supported" if np.sign(diff) == want else "contradicted"  # no difference at all: not the claimed one
        return dict(verdict=v, deterministic=True,
                    detail=head + f"; difference {_fmt(diff)} in every run (no spread: "
                                  f"{'no difference' if diff == 0 else 'the seeds change nothing here'}); "
                                  f"claim: {claim.direction}")
    common = ua.index.intersection(ub.index)
    if claim.paired and len(common) >= 2:
        r = paired(ua[common].to_numpy(float), ub[common].to_numpy(float), rng_for("claim", *key, "d"))
        how = f"{r['n_pairs']} units paired"
        unmatched = len(ua) + len(ub) - 2 * len(common)
        how += f" ({unmatched} unmatched)" if unmatched else ""
        small = r["n_pairs"] < MIN_N
    else:
        r = unpaired(ua.to_numpy(float), ub.to_numpy(float), rng_for("claim", *key, "d"))
        how = f"unpaired, {r['n_a']} vs {r['n_b']} units"
        small = min(r["n_a"], r["n_b"]) < MIN_N
    diff = float(r.get("diff", math.nan))
    if small:  # no difference, test or effect size quoted on fewer than MIN_N units
        return dict(verdict="inconclusive", detail=head + f"; {SMALL} for a test or an effect size ({how}; at "
                                                         f"least {MIN_N}); claim: {claim.direction}")
    v, ptxt = _judged(claim.direction, r, False)
    ci = f" [{_fmt(r['lo'])}, {_fmt(r['hi'])}]" if math.isfinite(r.get("lo", math.nan)) else ""
    return dict(verdict=v, detail=head + f"; difference {_fmt(diff)}{ci}, {r.get('effect') or '–'}; "
                                         f"{r['test']}, {ptxt} ({how}); claim: {claim.direction}")
