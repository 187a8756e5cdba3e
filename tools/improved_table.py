"""The table of README's section "Improved controller", from the report's Monte Carlo tables.

    make reproduce   # or: rovtrack reproduce (writes results/mc/ and results/report/)
    .venv/bin/python tools/improved_table.py [results/report] > /tmp/improved.md

One line per case: the paper's average (whole run), then each group's mean ``err_mean`` over
the Monte Carlo window (t >= 30 s) of the seeds that neither diverged nor lost the attitude
(``table_mc_*.csv``: study/montecarlo.py), the improved row with its 95 % BCa interval and
worst seed, the case's Cramer-Rao bound (estimation floor, beside ``|p_hat - p|``) and its
tracking floor (the one-step-ahead bound no causal controller beats, beside ``err_mean``;
study/crb.py); where every run of the case rolled over (the literal noisy sine) the trackable
variant's, marked ``(trackable)``. "x of n div./att. lost": seeds left out.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any

import pandas as pd

from rovtrack.study.montecarlo import MC_TABLES, RowStatus, status_text


def _f(x: Any) -> str:
    return f"{x:.2g}" if isinstance(x, float) and math.isfinite(x) else "–"


def _cell(r: Any, full: bool = False) -> str:
    if r is None:
        return "–"
    status = RowStatus(r.status)
    if status.missing:  # not run, or skipped (do-mpc not installed)
        return status_text(status, getattr(r, "requires", ""))
    if status is RowStatus.PAPER:
        return _f(r.paper_average_m)
    bad = int(r.diverged) + int(r.attitude_lost)
    left = f"{bad} of {int(r.runs)} div./att. lost"
    if not math.isfinite(r.err_mean_mean):
        return left
    s = _f(r.err_mean_mean)
    if full:
        s = (f"**{s}** [{_f(r.err_mean_ci95_low)}, {_f(r.err_mean_ci95_high)}]; "
             f"{_f(r.err_mean_worst)} ({int(r.err_mean_worst_seed)})")
    return s + (f" ({left})" if bad else "")


def _bound(g: pd.DataFrame, noise: str, column: str) -> str:
    """The case's bound (the paper row's); where every run of the case rolled over (none), the
    trackable variant's, marked."""
    if noise != "with" or column not in g:
        return "–"
    value = float(g[column].iloc[0])
    if math.isfinite(value):
        return _f(value)
    variant = g[g.row == "improved (trackable)"]
    if len(variant) and math.isfinite(float(variant[column].iloc[0])):
        return f"{_f(float(variant[column].iloc[0]))} (trackable)"
    return "not computed"


#: the table's columns: (row label of table_mc_*.csv, column header, with CI and worst seed)
COLUMNS = (
    ("paper", "paper (whole run)", False), ("literal", "literal", False), ("honest", "honest", False),
    ("tuned", "tuned", False), ("improved", "**improved**: mean [95 % CI]; worst (seed)", True),
    ("improved (trackable)",
     "improved, `_trackable` (restoring on; random current: also roll/pitch noise / 10)", True),
    ("ideal estimator", "ideal estimator", False), ("pid", "pid", False), ("dompc", "dompc", False),
)


def main(report: Path) -> str:
    rows = ["| case | " + " | ".join(h for _, h, _ in COLUMNS) + " | CRB | tracking floor |",
            "|---" * (len(COLUMNS) + 3) + "|"]
    for traj, stem in MC_TABLES.items():
        df = pd.read_csv(report / f"{stem}.csv")
        for (cur, noise), g in df.groupby(["current", "noise"], sort=False):
            by = {r.row: r for r in g.itertuples()}
            crb, floor = (_bound(g, noise, c) for c in ("crb_mean_m", "crb_track_m"))
            cells = [_cell(by.get(n), full) for n, _, full in COLUMNS]
            rows.append(f"| {traj}, {cur}, {noise} noise | " + " | ".join(cells) + f" | {crb} | {floor} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print(main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results/report")))
