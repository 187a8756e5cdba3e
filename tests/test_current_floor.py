"""tools/current_floor.py and tools/sine_tolerance.drawn_current (docs/improved.md, "Large
horizontal currents"): the seed screen draws the loop's own current, and the Munk mode it
reports is unstable for a horizontal relative flow, not for a vertical one."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

import rovtrack
from rovtrack.sim.loop import build
from rovtrack.study.sine_mode import mode_series

ROOT = Path(__file__).resolve().parents[1]
IMPROVED = ROOT / "configs" / "improved"


def test_drawn_current_is_the_loops(load_tool: Callable[[str], ModuleType]) -> None:
    """The screen's current equals the series the loop builds (its own random stream)."""
    drawn_current = load_tool("sine_tolerance").drawn_current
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


def test_trackable_random_sine_needs_both_changes() -> None:
    """configs/improved/sine_random_trackable.yaml (docs/improved.md, "The random-current file: a
    second change"): with a 0.85 m/s head current (validation seed 4091's) Table 1's z_b alone
    leaves the Munk mode unstable and the best filter's pitch ~0.1 rad off; the file's roll/pitch
    noise / 10 pins it down ~6x better; without z_b the mode is the R = 0 one (~1 1/s at the peaks)."""
    vc = np.array([-0.85, -0.14, 0.16])
    new = rovtrack.load_scenario(IMPROVED / "sine_random_trackable.yaml")
    assert new.plant.restoring
    np.testing.assert_allclose(new.noise.F, [0.4, 0.3, 0.3, 0.02, 0.04, 0.3])
    old = rovtrack.load_scenario(IMPROVED / "sine_random_trackable.yaml",
                                 overrides=["noise.F=[0.4,0.3,0.3,0.2,0.4,0.3]"])
    no_zb = rovtrack.load_scenario(IMPROVED / "sine_random_trackable.yaml",
                                   overrides=["plant.restoring=false"])
    out = {}
    for name, s in (("new", new), ("old", old), ("no_zb", no_zb)):
        ms = mode_series(s, vc)
        m = ms.t >= 30.0
        out[name] = (float(np.median(ms.rate_d[m])), float(np.median(np.sqrt(ms.P[m, 4, 4]))),
                     float(ms.rate_d.max()))
    assert out["new"][0] == out["old"][0] > 0.2  # [1/s]: the sensor does not change the plant (0.34)
    assert out["old"][1] > 0.05 and out["new"][1] < out["old"][1] / 4  # [rad] pitch std (0.10, 0.016)
    assert out["no_zb"][2] > 1.5 * out["new"][2]  # the R = 0 mode is faster still
