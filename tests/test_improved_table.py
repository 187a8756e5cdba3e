"""tools/improved_table.py (README's table of the improved controller): rows without results
(a group not run, or skipped because do-mpc is not installed) print their status, not a crash."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import pandas as pd

from rovtrack.study.montecarlo import MC_TABLES


def test_skipped_and_missing_rows_print_their_status(
    tmp_path: Path, load_tool: Callable[[str], ModuleType]
) -> None:
    nan = math.nan
    stats = {"diverged": 1, "attitude_lost": 0, "runs": 20, "err_mean_mean": 0.075,
             "err_mean_ci95_low": 0.069, "err_mean_ci95_high": 0.082, "err_mean_worst": 0.12,
             "err_mean_worst_seed": 112, "paper_average_m": nan}
    missing = {k: nan for k in stats}
    rows = [
        {"row": "paper", "status": "paper", **missing, "paper_average_m": 0.1},
        {"row": "improved", "status": "ok", **stats},
        {"row": "dompc", "status": "skipped", "requires": "do-mpc", **missing},
        {"row": "pid", "status": "not run", **missing},
    ]
    bounds = {"crb_mean_m": 0.067, "crb_track_m": 0.071}
    lost = {"crb_mean_m": nan, "crb_track_m": nan}  # every run of the case rolled over
    for stem in MC_TABLES.values():
        df = pd.DataFrame([{"current": "none", "noise": "with", **bounds, **r} for r in rows]
                          + [{"current": "random", "noise": "with", **lost, **r} for r in rows]
                          + [{"current": "random", "noise": "with", "row": "improved (trackable)",
                              "status": "ok", **stats, "crb_mean_m": 0.09, "crb_track_m": 0.1}])
        df.to_csv(tmp_path / f"{stem}.csv", index=False)
    out = load_tool("improved_table").main(tmp_path)
    lines = [[c.strip() for c in line.strip("|").split("|")] for line in out.splitlines()]
    cell, other = (dict(zip(lines[0], lines[i], strict=True)) for i in (2, 3))
    assert cell["paper (whole run)"] == "0.1"
    assert cell["**improved**: mean [95 % CI]; worst (seed)"] == (
        "**0.075** [0.069, 0.082]; 0.12 (112) (1 of 20 div./att. lost)")
    assert cell["dompc"] == "skipped (do-mpc not installed)" and cell["pid"] == "not run"
    assert cell["CRB"] == "0.067" and cell["tracking floor"] == "0.071" and cell["honest"] == "–"
    # no bound along a rolled-over run: the trackable variant's, marked
    assert other["CRB"] == "0.09 (trackable)" and other["tracking floor"] == "0.1 (trackable)"
