"""Golden regression: two short paper scenarios against stored metrics.

The stored values and tolerances are in ``tests/golden/golden_metrics.json``; regenerate
them with ``make golden`` (``.venv/bin/python tests/golden/regenerate.py``) only after an
intended change of the simulation results.
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
_spec = importlib.util.spec_from_file_location("golden_regenerate", HERE / "golden" / "regenerate.py")
assert _spec is not None and _spec.loader is not None
regen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(regen)

GOLDEN = json.loads(regen.GOLDEN.read_text())


def test_golden_file_matches_the_cases() -> None:
    assert set(GOLDEN["cases"]) == {c[0] for c in regen.CASES}
    assert GOLDEN["rtol"] == regen.RTOL and GOLDEN["atol"] == regen.ATOL
    for name, config, overrides in regen.CASES:
        assert GOLDEN["cases"][name]["config"] == config
        assert GOLDEN["cases"][name]["overrides"] == list(overrides)


@pytest.mark.parametrize("name", [c[0] for c in regen.CASES])
def test_metrics_match_golden(name: str) -> None:
    expected = GOLDEN["cases"][name]["metrics"]
    got = regen.compute(name)
    rtol, atol = GOLDEN["rtol"], GOLDEN["atol"]
    bad = []
    for key in regen.FLOAT_METRICS:
        e, g = float(expected[key]), float(got[key])
        if math.isnan(e) and math.isnan(g):
            continue
        if not math.isclose(g, e, rel_tol=rtol, abs_tol=atol):
            bad.append(f"{key}: got {g!r}, golden {e!r}")
    for key in regen.INT_METRICS:
        if int(got[key]) != int(expected[key]):
            bad.append(f"{key}: got {got[key]}, golden {expected[key]}")
    assert not bad, (
        f"{name} differs from tests/golden/golden_metrics.json (rtol={rtol}, atol={atol}); "
        "if the change is intended, run `make golden`:\n  " + "\n  ".join(bad)
    )


def test_literal_noisy_spiral_diverges() -> None:
    """The literal noisy spiral diverges early (PAPER_NOTES 8, 11-12); the report shows it.

    Checked loosely: the exact step moves with solver round-off (its last QPs hit the
    iteration limit), so it is not part of the golden values.
    """
    from rovtrack.config import load_scenario
    from rovtrack.sim import metrics
    from rovtrack.sim.loop import run

    s = load_scenario(regen.ROOT / "configs/spiral_random.yaml", ["sim.duration=20"])
    m = metrics.compute(run(s), s.metrics.t_start)
    assert m["diverged"] == 1
    assert 3.0 < m["diverged_time"] < 20.0
    assert m["n_steps"] < m["n_steps_planned"]
    assert math.isfinite(m["err_mean"])  # metrics over what exists
