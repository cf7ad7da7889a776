"""The unit of analysis of a set of runs: what varies independently of the factors compared (docs/outputs.md#report-statistics).

A run's scene is set by its generators' keys: the unknown-obstacle layout (``env.layout.kind``, ``env.layout.seed``)
and the generated known-obstacle scene or BARN world (``env.scene.kind``, ``env.scene.seed``). Where these vary
across the runs, a unit is one scene (their values together) and runs repeated on it with other run seeds are
replicates, averaged within the unit before any interval or test. Only where no scene key varies (one fixed scene)
is the run seed (``seed``: the disturbance) the unit. Pure pandas; no I/O.
"""
from __future__ import annotations

from typing import Iterator, List, Sequence, Tuple

import numpy as np
import pandas as pd

from .aggregate import _numeric, as_text

__all__ = ["SCENE_KEYS", "RUN_SEED", "unit_of", "unit_keys", "unit_means", "strata"]

#: the config keys that set a run's scene, by generator
SCENE_KEYS = (("layout", ("config.env.layout.kind", "config.env.layout.seed")),
              ("scene", ("config.env.scene.kind", "config.env.scene.seed")))
RUN_SEED = "config.seed"


def _used(d: pd.DataFrame, col: str) -> pd.Series:
    t = as_text(d[col]).str.lower()
    return ~t.isin(["none", "nan", "", "null"])


def unit_of(d: pd.DataFrame) -> Tuple[List[str], str]:
    """(columns, description) of the independent unit of the runs ``d``: the scene generators' kind and seed
    columns of the generators that vary across ``d`` (a layout, a scene or world); the run seed where none varies.
    Runs with the same values in these columns are one unit."""
    cols: List[str] = []
    names: List[str] = []
    for name, (kind, seed) in SCENE_KEYS:
        if kind not in d.columns or seed not in d.columns:
            continue
        used = _used(d, kind)
        if used.any() and as_text(d.loc[used, [kind, seed]]).drop_duplicates().shape[0] > 1:
            cols += [kind, seed]
            names.append(f"{name} (`{kind[len('config.'):]}`, `{seed[len('config.'):]}`)")
    if cols:
        return cols, " × ".join(names)
    if RUN_SEED in d.columns:
        return [RUN_SEED], "run seed (`seed`; the scene is the same in every run)"
    return [], "run"


def unit_keys(d: pd.DataFrame, cols: Sequence[str]) -> pd.Series:
    """One text key per run naming its unit (the run's own index where ``cols`` is empty)."""
    cols = list(dict.fromkeys(cols))
    if not len(d):
        return pd.Series([], index=d.index, dtype=object)
    if not cols:
        return pd.Series(d.index.astype(str), index=d.index)
    return as_text(d[cols]).agg(" | ".join, axis=1)


def unit_means(d: pd.DataFrame, cols: Sequence[str], values: pd.Series) -> pd.Series:
    """``values`` (one per run of ``d``) averaged within each unit; units where no run defines it are left out."""
    v = pd.Series(_numeric(values).to_numpy(float), index=d.index)
    k = unit_keys(d, cols)
    ok = np.isfinite(v.to_numpy())
    return v[ok].groupby(k[ok], sort=True).mean()


def strata(d: pd.DataFrame, cols: Sequence[str]) -> Iterator[Tuple[str, pd.DataFrame]]:
    """(label, runs) per combination of the levels of ``cols`` that actually split ``d``; ("", d) when none
    does. A factor not under comparison is stratified, never pooled as replicates."""
    cols = [c for c in dict.fromkeys(cols) if c in d.columns and as_text(d[c]).nunique() > 1]
    if not cols:
        yield "", d
        return
    keys = as_text(d[cols])
    for k, g in d.groupby([keys[c] for c in cols], sort=True):
        k = k if isinstance(k, tuple) else (k,)
        yield ", ".join(f"{_short(c)} = {v}" for c, v in zip(cols, k)), g


def _short(col: str) -> str:
    if col == "jump_deg":
        return "jump Δθ [°]"
    col = col[len("config."):] if col.startswith("config.") else col
    return col[:-len(".name")] if col.endswith(".name") else col
