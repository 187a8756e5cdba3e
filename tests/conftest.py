"""Shared fixtures: a seeded generator and the path of a small valid scenario."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def spiral_clean() -> Path:
    """The shipped noise-free spiral scenario (run with a short --set sim.duration)."""
    return CONFIGS / "spiral_random_clean.yaml"


@pytest.fixture
def spiral_noisy() -> Path:
    return CONFIGS / "spiral_random.yaml"
