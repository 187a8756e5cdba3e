"""Measurement model, eq 22: ``y = K x + F n`` with ``K = [I_6, 0_6]`` (eq 28).

``F`` is diagonal. The paper prints seven entries for six outputs (PAPER_NOTES 15); the
default is the nearest reading ``diag(0.4, 0.3, 0.3, 0.2, 0.4, 0.3)`` (m, rad).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, Field

from rovtrack._types import STRICT, Array, NonNegVec6


class NoiseConfig(BaseModel):
    model_config = STRICT
    F: NonNegVec6 = Field(
        default=[0.4, 0.3, 0.3, 0.2, 0.4, 0.3],
        description="diagonal of F: noise std of [x, y, z] [m] and [phi, theta, psi] [rad]",
    )


class Sensor:
    """Pose sensor with additive Gaussian noise; the noise series is drawn up front."""

    def __init__(self, F: Array) -> None:
        self.F = np.asarray(F, dtype=np.float64)

    def noise_series(self, n_steps: int, rng: np.random.Generator) -> Array:
        """Standard-normal ``n(k)``, time-major ``(n_steps, 6)``."""
        return rng.standard_normal((n_steps, 6))

    def measure(self, x: Array, n: Array) -> Array:
        """``y = K x + F n`` (eq 22)."""
        return x[:6] + self.F * n

