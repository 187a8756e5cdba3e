"""Count columns are written as integers by every CSV writer (metrics, sweep and report tables)."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from rovtrack.sim.metrics import write_csv


def test_counts_are_integers_also_beside_a_missing_value(tmp_path: Path) -> None:
    # a sweep table with a point that raised: its metrics are empty, so pandas holds floats
    df = pd.DataFrame({
        "point": ["a", "b"], "seed": [0, 1], "n_steps": [400.0, math.nan],
        "n_steps_planned": [400.0, 400.0], "qp_failures": [3.0, math.nan],
        "diverged": [1.0, math.nan], "err_mean": [0.5, math.nan], "t_start": [0.0, 0.0],
        "h_max_abs": [300.0, math.nan], "n_extra": [2.0, 5.0], "ratio": [1.5, 2.0],
    })
    text = write_csv(df, tmp_path / "m.csv").read_text().splitlines()
    assert text[0].split(",") == list(df.columns)
    assert text[1] == "a,0,400,400,3,1,0.5,0.0,300.0,2,1.5"
    assert text[2] == "b,1,,400,,,,0.0,,5,2.0"
    back = pd.read_csv(tmp_path / "m.csv")
    assert back.n_steps_planned.dtype.kind == "i" and back.n_steps.iloc[0] == 400
    assert df.n_steps.dtype.kind == "f"  # the frame itself is not changed


def test_non_integral_values_are_left_as_they_are(tmp_path: Path) -> None:
    df = pd.DataFrame({"n": [1.5, 2.0], "runs": [3, 4]})
    assert write_csv(df, tmp_path / "x.csv").read_text().splitlines()[1:] == ["1.5,3", "2.0,4"]
