"""Statistics of the report: the unit of analysis, intervals that keep their metric's bounds, paired and unpaired
tests over units, and Holm's adjustment across the whole report (docs/outputs.md#report-statistics).

* **Unit.** Runs are averaged within their independent unit first (the scene a run ran on: the generated layout
  ``env.layout.kind/seed``, the generated scene ``env.scene.kind/seed``, the BARN world; the run seed only where it
  is the only thing that varies, see :func:`unit_columns`); every interval and test below is over units.
* **Intervals** (:func:`mean_ci`): Wilson's score interval for a rate measured once per unit (0/1 per unit); for
  any other mean (times, lags, clearances, ratios, rates averaged over repeated runs) the percentile bootstrap over
  units (``scipy.stats.bootstrap``), which stays inside the range of the units' values, so a time >= 0, a ratio
  >= 1, a clearance >= 0 keep their bound. Below ``MIN_N`` units no interval at all ("n too small").
* **Tests** over units: paired by unit (:func:`paired`): McNemar's exact test on the discordant units for 0/1,
  else Wilcoxon's signed-rank test; unpaired (:func:`unpaired`): Fisher's exact test for 0/1, else Mann-Whitney's
  U. Below ``MIN_N`` units no test and no effect size.
* **Adjustment** (:class:`Family`): Holm's step-down over every p-value a report prints, raw and adjusted side by
  side.

``t_ci`` (Student's t, Wilson for rates, per run) is kept for ``analysis.aggregate``'s long table of runs only.
"""
from __future__ import annotations

import contextlib
import contextvars
import math
import re
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

__all__ = ["MIN_N", "ALPHA", "N_BOOT", "SMALL", "t_ci", "is_rate", "wilson", "holm", "boot_ci", "mean_ci",
           "paired", "unpaired", "overall", "cochran_q", "bootstrap_ci", "Family", "family", "report_family",
           "pending", "table_family", "rng_for"]

MIN_N = 5  # fewer units than this: no interval, no test, no effect size ("n too small")
ALPHA = 0.05
N_BOOT = 2000
SEED = 20261223  # the report's bootstraps draw from Generators seeded with this (the same runs: the same report)
SMALL = "n too small"


def rng_for(*keys) -> np.random.Generator:
    """A Generator seeded from SEED and ``keys`` (text): one interval's resamples do not depend on the order in
    which the report computes its intervals."""
    import zlib  # noqa: PLC0415

    return np.random.default_rng([SEED, zlib.crc32("\x1f".join(map(str, keys)).encode())])


def _finite(values) -> np.ndarray:
    a = np.asarray(values, dtype=float).ravel()
    return a[np.isfinite(a)]


def is_rate(*arrays) -> bool:
    vals = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays]) if arrays else np.array([])
    vals = vals[np.isfinite(vals)]
    return bool(len(vals)) and bool(np.all((vals == 0.0) | (vals == 1.0)))


def wilson(k: int, n: int, level: float = 0.95) -> Tuple[float, float]:
    """Wilson's score interval for k successes of n (statsmodels' ``proportion_confint(method="wilson")``)."""
    from scipy import stats  # noqa: PLC0415

    if n == 0:
        return math.nan, math.nan
    z = float(stats.norm.ppf(0.5 + level / 2))
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # exactly 0 (1) when no (every) trial succeeded: the formula's rounding would leave 1e-17 there
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def holm(p: Sequence[float]) -> np.ndarray:
    """Holm's step-down adjusted p-values (statsmodels' ``multipletests(method="holm")``); NaN entries stay NaN
    and are not counted."""
    p = np.asarray(p, dtype=float)
    out = np.full(p.shape, np.nan)
    idx = np.flatnonzero(np.isfinite(p))
    m = len(idx)
    if not m:
        return out
    order = idx[np.argsort(p[idx], kind="mergesort")]
    running = 0.0
    for i, j in enumerate(order):
        running = max(running, min(1.0, (m - i) * p[j]))
        out[j] = running
    return out


def boot_ci(x, rng: np.random.Generator, n_boot: int = N_BOOT, level: float = 0.95) -> Tuple[float, float]:
    """Percentile-bootstrap interval of the mean of the units' values ``x`` (``scipy.stats.bootstrap``, resampling
    units): inside [min(x), max(x)], so the metric's physical bounds hold. (NaN, NaN) below ``MIN_N``."""
    from scipy import stats  # noqa: PLC0415

    x = _finite(x)
    if len(x) < MIN_N:
        return math.nan, math.nan
    if np.all(x == x[0]):
        m = float(x.mean())  # (not x[0]: the mean of equal values can differ from them by an ulp)
        return m, m
    r = stats.bootstrap((x,), np.mean, n_resamples=n_boot, confidence_level=level, method="percentile",
                        vectorized=True, rng=rng)
    lo, hi = float(r.confidence_interval.low), float(r.confidence_interval.high)
    return max(lo, float(x.min())), min(hi, float(x.max()))  # (only rounding of the mean can step outside)


def mean_ci(values, rng: Optional[np.random.Generator] = None, level: float = 0.95):
    """(mean, sd, n, lo, hi) over the units' values: Wilson's interval for 0/1 values, else the percentile
    bootstrap (:func:`boot_ci`); lo = hi = NaN below ``MIN_N`` values (the report prints "n too small")."""
    a = _finite(values)
    n = len(a)
    if n == 0:
        return math.nan, math.nan, 0, math.nan, math.nan
    m = float(a.mean())
    sd = float(a.std(ddof=1)) if n > 1 else math.nan
    if n < MIN_N:
        return m, sd, n, math.nan, math.nan
    if is_rate(a):
        lo, hi = wilson(int(a.sum()), n, level)
        return m, sd, n, lo, hi
    lo, hi = boot_ci(a, rng if rng is not None else rng_for("mean_ci", n, m), level=level)
    return m, sd, n, min(lo, m), max(hi, m)  # the interval holds the mean (error bars: never negative)


def t_ci(values, level: float = 0.95):
    """(mean, std, n, lo, hi) per run, Student's t (Wilson's interval for 0/1 values); lo = hi = NaN below two
    values. Only ``analysis.aggregate``'s long table of runs uses it; the report uses :func:`mean_ci` over units."""
    from scipy import stats

    a = _finite(values)
    n = len(a)
    if n == 0:
        return math.nan, math.nan, 0, math.nan, math.nan
    m = float(a.mean())
    if n < 2:
        return m, math.nan, 1, math.nan, math.nan
    sd = float(a.std(ddof=1))
    if np.all((a == 0.0) | (a == 1.0)):
        lo, hi = wilson(int(a.sum()), n, level)
        return m, sd, n, min(m, lo), max(m, hi)
    h = float(stats.t.ppf(0.5 + level / 2, n - 1) * sd / math.sqrt(n))
    return m, sd, n, m - h, m + h


def bootstrap_ci(values, level: float = 0.95, n_boot: int = 10_000, seed: int = 0):
    """(mean, n, lo, hi): the mean of ``values`` with a percentile bootstrap interval (``n_boot`` resamples with
    replacement, drawn by a Generator seeded with ``seed``, so the interval is reproducible); lo = hi = NaN below
    ``MIN_N`` values. For a mean of values bounded and skewed (BARN's score: 0 for every failure, at most 0.5)."""
    a = _finite(values)
    n = len(a)
    if n == 0:
        return math.nan, 0, math.nan, math.nan
    m = float(a.mean())
    if n < MIN_N:
        return m, n, math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = np.empty(n_boot)
    for i in range(0, n_boot, 1000):  # blocks of 1000 resamples: bounded memory for large n
        k = min(1000, n_boot - i)
        means[i:i + k] = a[rng.integers(0, n, size=(k, n))].mean(axis=1)
    lo, hi = np.quantile(means, [0.5 - level / 2, 0.5 + level / 2])
    return m, n, float(lo), float(hi)


def _rank_biserial(d: np.ndarray) -> float:
    """The matched-pairs rank-biserial correlation of the differences ``d`` (zeros dropped): (W+ - W-) / (W+ + W-),
    in [-1, 1], Wilcoxon's own effect size."""
    from scipy.stats import rankdata  # noqa: PLC0415

    d = d[d != 0]
    if not len(d):
        return 0.0
    r = rankdata(np.abs(d))
    return float((r[d > 0].sum() - r[d < 0].sum()) / r.sum())


def paired(a: Sequence[float], b: Sequence[float], rng: Optional[np.random.Generator] = None,
           level: float = 0.95) -> Dict[str, object]:
    """Paired comparison of a against b over units (same length, pair i = one unit; each value the mean of the
    unit's runs). ``diff`` = mean of a - b; ``lo``/``hi`` its percentile-bootstrap interval over units.

    0/1 per unit: McNemar's exact test (binomial on the discordant units, ``discordant`` = (a better: a=1, b=0,
    b better)); else Wilcoxon's signed-rank test, effect size the rank-biserial correlation. Below ``MIN_N``
    pairs: ``test`` = "n too small", no p, no interval, no effect size."""
    from scipy import stats

    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    n = len(a)
    out: Dict[str, object] = {"n_pairs": n, "mean_a": float(a.mean()) if n else math.nan,
                              "mean_b": float(b.mean()) if n else math.nan, "p": math.nan, "lo": math.nan,
                              "hi": math.nan, "effect": "", "discordant": None}
    if n == 0:
        return dict(out, test="no pairs", diff=math.nan)
    d = a - b
    out["diff"] = float(d.mean())
    if n < MIN_N:
        return dict(out, test=f"{SMALL} ({n} pairs)")
    out["lo"], out["hi"] = boot_ci(d, rng if rng is not None else rng_for("paired", n, out["diff"]), level=level)
    if is_rate(a, b):
        n10, n01 = int(np.sum((a == 1) & (b == 0))), int(np.sum((a == 0) & (b == 1)))
        p = float(stats.binomtest(n10, n10 + n01, 0.5).pvalue) if n10 + n01 else 1.0
        return dict(out, test=f"McNemar exact ({n10} vs {n01} discordant)", p=p, discordant=(n10, n01),
                    effect=f"rate difference {out['diff']:+.3g}")
    if np.all(d == 0):
        return dict(out, test="Wilcoxon signed-rank (identical in every pair)", p=1.0, effect="r = +0.00")
    p = float(stats.wilcoxon(a, b, zero_method="wilcox").pvalue)
    return dict(out, test="Wilcoxon signed-rank", p=p, effect=f"r = {_rank_biserial(d):+.2f}")


def unpaired(a: Sequence[float], b: Sequence[float], rng: Optional[np.random.Generator] = None,
             level: float = 0.95) -> Dict[str, object]:
    """Unpaired comparison over units: Fisher's exact test for 0/1 per unit, else Mann-Whitney's U (effect size
    its rank-biserial correlation 2U/(n_a n_b) - 1); ``lo``/``hi``: the bootstrap interval of the difference of
    means resampling each group's units. Below ``MIN_N`` units in a group: no test, interval or effect size."""
    from scipy import stats

    a, b = _finite(a), _finite(b)
    na, nb = len(a), len(b)
    out: Dict[str, object] = {"n_a": na, "n_b": nb, "mean_a": float(a.mean()) if na else math.nan,
                              "mean_b": float(b.mean()) if nb else math.nan, "p": math.nan, "lo": math.nan,
                              "hi": math.nan, "effect": "", "discordant": None}
    if na == 0 or nb == 0:
        return dict(out, test="a group without values", diff=math.nan)
    out["diff"] = float(a.mean() - b.mean())
    if min(na, nb) < MIN_N:
        return dict(out, test=f"{SMALL} ({na} vs {nb} units)")
    r = stats.bootstrap((a, b), lambda x, y, axis=-1: x.mean(axis=axis) - y.mean(axis=axis), n_resamples=N_BOOT,
                        confidence_level=level, method="percentile", vectorized=True,
                        rng=rng if rng is not None else rng_for("unpaired", na, nb, out["diff"]))
    out["lo"], out["hi"] = float(r.confidence_interval.low), float(r.confidence_interval.high)
    if not np.isfinite(out["lo"]):  # every resample equal (no spread in either group)
        out["lo"] = out["hi"] = out["diff"]
    if is_rate(a, b):
        ka, kb = int(a.sum()), int(b.sum())
        p = float(stats.fisher_exact([[ka, na - ka], [kb, nb - kb]])[1])
        return dict(out, test="Fisher exact", p=p, effect=f"rate difference {out['diff']:+.3g}")
    if np.all(np.concatenate([a, b]) == a[0]):
        return dict(out, test="Mann-Whitney U (identical values)", p=1.0, effect="r = +0.00")
    u = stats.mannwhitneyu(a, b, alternative="two-sided")
    return dict(out, test="Mann-Whitney U", p=float(u.pvalue), effect=f"r = {2 * u.statistic / (na * nb) - 1:+.2f}")


def cochran_q(x: np.ndarray) -> tuple:
    """Cochran's Q for a blocks × levels 0/1 matrix: (Q, p) with k − 1 degrees of freedom."""
    from scipy import stats

    x = np.asarray(x, dtype=float)
    n, k = x.shape
    col = x.sum(axis=0)
    row = x.sum(axis=1)
    total = x.sum()
    den = k * total - float((row ** 2).sum())
    if den == 0:
        return 0.0, 1.0
    q = (k - 1) * (k * float((col ** 2).sum()) - total ** 2) / den
    return float(q), float(stats.chi2.sf(q, k - 1))


def overall(groups: Sequence[Sequence[float]], blocks: Optional[np.ndarray] = None) -> Dict[str, object]:
    """Overall test across more than two levels, over units.

    ``blocks``: a complete units × levels matrix (paired designs) → Friedman's test (values) or Cochran's Q
    (0/1); else Kruskal–Wallis (values) or the χ² test of the levels × outcome table (0/1). Below ``MIN_N``
    units: no test."""
    from scipy import stats

    if blocks is not None and len(blocks) >= 2:
        x = np.asarray(blocks, dtype=float)
        if len(x) < MIN_N:
            return {"test": f"{SMALL} ({len(x)} units)", "p": math.nan, "n": len(x)}
        if np.all(x == x[:, :1]):
            return {"test": "identical across levels in every unit", "p": 1.0, "n": len(x)}
        if is_rate(x):
            q, p = cochran_q(x)
            return {"test": f"Cochran Q = {q:.3g}", "p": p, "n": len(x)}
        r = stats.friedmanchisquare(*x.T)
        return {"test": f"Friedman χ² = {r.statistic:.3g}", "p": float(r.pvalue), "n": len(x)}
    gs = [_finite(g) for g in groups]
    gs = [g for g in gs if len(g)]
    if len(gs) < 2:
        return {"test": "fewer than two levels with values", "p": math.nan, "n": sum(map(len, gs))}
    if min(map(len, gs)) < MIN_N:
        return {"test": f"{SMALL} ({min(map(len, gs))} units at a level)", "p": math.nan, "n": sum(map(len, gs))}
    if is_rate(*gs):
        table = np.array([[g.sum(), len(g) - g.sum()] for g in gs])
        if np.any(table.sum(axis=0) == 0):
            return {"test": "every unit has the same outcome", "p": 1.0, "n": int(table.sum())}
        chi2, p, _dof, _e = stats.chi2_contingency(table)
        return {"test": f"χ² = {chi2:.3g}", "p": float(p), "n": int(table.sum())}
    allv = np.concatenate(gs)
    if np.all(allv == allv[0]):
        return {"test": "identical values", "p": 1.0, "n": len(allv)}
    r = stats.kruskal(*gs)
    return {"test": f"Kruskal–Wallis H = {r.statistic:.3g}", "p": float(r.pvalue), "n": len(allv)}


# -- Holm's adjustment across a whole report ----------------------------------------------------------------------
_TOKEN = re.compile(r"\x00(\d+)\x00")


class Family:
    """Every p-value a report prints, adjusted together by Holm's method at the end. A section registers a raw p
    and gets a placeholder (:meth:`later`) for text that depends on the adjusted p (the adjusted p itself, a
    verdict); :meth:`resolve` replaces the placeholders once every p of the report is known."""

    def __init__(self):
        self.p: List[float] = []
        self._later: List[Tuple[int, Callable[[float], str]]] = []
        self._adj: Optional[np.ndarray] = None

    def add(self, p: float) -> int:
        self.p.append(float(p) if p is not None else math.nan)
        self._adj = None
        return len(self.p) - 1

    def later(self, i: int, fn: Callable[[float], str]) -> str:
        """A placeholder for ``fn(adjusted p of test i)``."""
        self._later.append((i, fn))
        return f"\x00{len(self._later) - 1}\x00"

    @property
    def m(self) -> int:
        return int(np.isfinite(np.asarray(self.p, float)).sum()) if self.p else 0

    def adjusted(self, i: int) -> float:
        if self._adj is None:
            self._adj = holm(self.p)
        return float(self._adj[i])

    def resolve(self, text: str) -> str:
        return _TOKEN.sub(lambda mt: self._later[int(mt.group(1))][1](self.adjusted(self._later[int(mt.group(1))][0])),
                          text)


_FAMILY: contextvars.ContextVar = contextvars.ContextVar("navexp_report_family", default=None)


def family() -> Optional[Family]:
    """The report's family of tests, or None outside :func:`report_family`."""
    return _FAMILY.get()


class report_family:
    """``with report_family() as fam:`` — the tests registered inside are adjusted together."""

    def __enter__(self) -> Family:
        self._fam = Family()
        self._tok = _FAMILY.set(self._fam)
        return self._fam

    def __exit__(self, *exc):
        _FAMILY.reset(self._tok)
        return False


def pending(p: float) -> Callable[[Callable[[float], str]], str]:
    """Register the raw ``p`` with the report's family; returns ``later``: ``later(fn)`` is a placeholder for
    ``fn(adjusted p)``. Outside a report (:func:`report_family`) the test is its own family: ``fn(p)`` at once."""
    fam = family()
    if fam is None:
        return lambda fn: fn(float(p))
    i = fam.add(p)
    return lambda fn: fam.later(i, fn)


@contextlib.contextmanager
def table_family():
    """The report's family inside a report; else a family of this table alone, resolved by the caller with
    ``fam.resolve`` (``own`` is True then)."""
    fam = family()
    if fam is not None:
        yield fam, False
        return
    with report_family() as own:
        yield own, True
