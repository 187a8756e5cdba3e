"""The tables of a sweep: one row per point, and per grid point the statistics over seeds.

* ``metrics.csv`` (and ``metrics.parquet`` if pyarrow is installed): the tidy table
  (:func:`build_table`), one row per point: the grid parameters as columns (named by their
  dotted key; a list or mapping value as its JSON text), ``point``, ``status``, ``error``, the
  columns of :mod:`rovtrack.sim.metrics`, ``wall_time`` [s].
* ``summary.csv`` (:func:`summarise`): per grid point (every parameter except ``seed``) and
  metric: ``n`` finite values, ``mean``, ``std`` (ddof 1), the 95 % confidence interval of the
  mean ``mean -+ t_{0.975, n-1} std / sqrt(n)`` (NaN for n < 2), and the point's ``runs``,
  ``diverged`` and ``errors`` counts. Diverged runs are included (their ``diverged`` metric
  makes ``mean`` of that row the divergence rate).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rovtrack.experiment import resume
from rovtrack.experiment.sweep.spec import SweepPlan
from rovtrack.sim import metrics

#: the metric of the figure and of the CLI's summary
MAIN_METRIC = "err_mean"
#: metric columns that are not summarised (identifiers, constants, timing; ``interrupted`` is
#: always 0 here: a point is recorded only when its run completed)
_NOT_SUMMARISED = ("name", "seed", "t_start", "n_steps_planned", "interrupted")


def _cell(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, list | dict) else v


def record_path(out_dir: str | Path, key: str) -> Path:
    """Where the record of the point ``key`` is: ``out_dir/points/<key>.json``."""
    return Path(out_dir) / "points" / f"{key}.json"


def build_table(sweep: SweepPlan, out_dir: str | Path) -> pd.DataFrame:
    """The tidy table of the points recorded so far, in grid order."""
    rows = []
    for p in sweep.points:
        rec = resume.read(record_path(out_dir, p.key))
        if rec is None:
            continue
        row: dict[str, Any] = {k: _cell(v) for k, v in p.params.items()}
        row |= {"point": p.key, "status": rec.status, "error": rec.error,
                "name": p.scenario.name, "seed": p.scenario.seed}
        for k, v in rec.data.get("metrics", {}).items():
            row.setdefault(k, v)
        row["wall_time"] = rec.data.get("wall_time", math.nan)
        rows.append(row)
    head = [*sweep.params, "point", "status", "error"]
    cols = head + [c for c in metrics.COLUMNS if c not in head]
    for row in rows:  # metrics beyond metrics.COLUMNS, in their order
        cols += [c for c in row if c not in cols and c != "wall_time"]
    cols.append("wall_time")
    return pd.DataFrame(rows, columns=cols)


def ci95(values: Iterable[float]) -> tuple[int, float, float, float, float]:
    """``(n, mean, std, lo, hi)`` of the finite values: sample std and the t-interval."""
    from scipy import stats

    a = np.asarray([v for v in values if v is not None], dtype=float)
    a = a[np.isfinite(a)]
    n = a.size
    if n == 0:
        return 0, math.nan, math.nan, math.nan, math.nan
    mean = float(a.mean())
    if n < 2:
        return 1, mean, math.nan, math.nan, math.nan
    std = float(a.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return n, mean, std, mean - half, mean + half


def summarise(table: pd.DataFrame, params: list[str]) -> pd.DataFrame:
    """Per grid point (``params`` except seed) and metric: n, mean, std, 95 % CI."""
    groups = [p for p in params if p != "seed"]
    names = [c for c in metrics.COLUMNS if c not in _NOT_SUMMARISED and c in table]
    rows = []
    parts = table.groupby(groups, sort=False, dropna=False) if groups else [((), table)]
    for gkey, df in parts:
        gvals = gkey if isinstance(gkey, tuple) else (gkey,)
        head = dict(zip(groups, gvals, strict=True))
        counts = {"runs": len(df), "diverged": int((df["status"] == "diverged").sum()),
                  "errors": int((df["status"] == "error").sum())}
        for m in names:
            n, mean, std, lo, hi = ci95(pd.to_numeric(df[m], errors="coerce"))
            rows.append(head | {"metric": m, "n": n, "mean": mean, "std": std,
                                "ci95_low": lo, "ci95_high": hi} | counts)
    cols = [*groups, "metric", "n", "mean", "std", "ci95_low", "ci95_high", "runs", "diverged",
            "errors"]
    return pd.DataFrame(rows, columns=cols)
