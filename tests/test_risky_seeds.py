"""tools/risky_seeds.py: the seeds whose drawn current is horizontally large, the same selection
as loading each seed's scenario and drawing its current (the loop's own stream)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

import rovtrack
from rovtrack.sim.loop import build

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "improved" / "spiral_random.yaml"


def test_selection_equals_the_loops_currents(load_tool: Callable[[str], ModuleType]) -> None:
    risky = load_tool("risky_seeds").risky
    seeds = list(range(500, 560))
    h = {}
    for seed in seeds:
        v = build(rovtrack.load_scenario(CONFIG, overrides=[f"seed={seed}"])).current[0, :3]
        h[seed] = float(np.hypot(v[0], v[1]))
    for thr in (0.3, 0.5, 0.7):
        assert risky(str(CONFIG), seeds, thr, []) == [s for s in seeds if h[s] >= thr]
    assert 519 in risky(str(CONFIG), seeds, 0.9, [])  # docs/improved.md: 0.98 m/s horizontal
    assert risky(str(CONFIG), seeds, 0.0, []) == seeds
