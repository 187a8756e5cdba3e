"""tools/current_floor.py and tools/sine_tolerance.drawn_current (docs/improved.md, "Large
horizontal currents"): the seed screen draws the loop's own current, and the Munk mode it
reports is unstable for a horizontal relative flow, not for a vertical one."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

import rovtrack
from rovtrack.sim.loop import build
from rovtrack.study.sine_mode import mode_series

ROOT = Path(__file__).resolve().parents[1]
IMPROVED = ROOT / "configs" / "improved"


def _tool(name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, ROOT / "tools" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def test_drawn_current_is_the_loops() -> None:
    """The screen's current equals the series the loop builds (its own random stream)."""
    drawn_current = _tool("sine_tolerance").drawn_current
    cases = (("spiral_random.yaml", 44), ("spiral_random.yaml", 519), ("sine_random_trackable.yaml", 118),
             ("spiral_constant.yaml", 3), ("spiral_none.yaml", 3))
    for f, seed in cases:
        s = rovtrack.load_scenario(IMPROVED / f, overrides=[f"seed={seed}"])
        np.testing.assert_array_equal(drawn_current(s), build(s).current[0, :3])
    s = rovtrack.load_scenario(IMPROVED / "spiral_random.yaml", overrides=["seed=519"])
    np.testing.assert_allclose(drawn_current(s), [0.33, -0.92, 0.08], atol=0.005)  # docs/improved.md


def test_horizontal_flow_makes_the_munk_mode_unstable_a_vertical_one_does_not() -> None:
    """Along the spiral (R = 0), 1 m/s of current across the path (horizontal) gives an unstable
    mode and an attitude the best filter cannot pin down; 1 m/s vertical (the axis of the largest
    added mass, Z_wdot) none, and a filter floor like still water's."""
    s = rovtrack.load_scenario(IMPROVED / "spiral_random.yaml", overrides=["sim.duration=100"])
    m = None
    out: dict[str, tuple[float, float]] = {}
    flows = (("none", [0.0, 0.0, 0.0]), ("horizontal", [0.0, -1.0, 0.0]), ("horizontal x", [1.0, 0.0, 0.0]),
             ("vertical", [0.0, 0.0, 1.0]))
    for name, vc in flows:
        ms = mode_series(s, np.array(vc))
        m = ms.t >= 30.0
        out[name] = (float(np.median(ms.rate_d[m])), float(np.median(np.sqrt(ms.P[m, 3, 3] + ms.P[m, 4, 4]))))
    assert m is not None
    assert out["horizontal"][0] > 0.1 and out["horizontal x"][0] > 0.3  # [1/s] (0.15, 0.48 measured)
    assert out["vertical"][0] < 0.02 and out["none"][0] < 0.02
    # [rad]: the 0.2-0.4 rad noise is not averaged away (0.04, 0.2 measured)
    assert out["horizontal"][1] > 0.03 and out["horizontal x"][1] > 0.1
    assert out["vertical"][1] < 0.01 and out["none"][1] < 0.01
