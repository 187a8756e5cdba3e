"""Innovation-based adaptation of the moving-horizon estimator's arrival cost (docs/mhe.md,
"Adaptation"). Not in the paper.

The test (Mehra's innovation whiteness/size test, Bar-Shalom et al. 2001, section 5.4): the
normalised innovation squared of ``y(k)`` against its one-step prediction,
``nis_k = r^T (H P^- H^T + R)^-1 r`` (``P^- = F P(k-1) F^T + Q``), is chi-square with 6
degrees of freedom when the estimator is consistent; the sum of the last ``steps`` of them with
``6 steps``. When that sum exceeds its ``1 - alpha`` quantile, the estimator is taken to be
overconfident and the arrival covariance ``P_bar`` (the prior of the window start) is widened,
a fading-memory factor per state (``P_bar <- D P_bar D``, ``D = diag(sqrt(inflation))``), and
the window refitted. The sum restarts after a firing (one inflation per piece of evidence).
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.stats import chi2

from rovtrack._types import Array, _broadcast

_AtLeastOne = Annotated[float, Field(ge=1.0)]
InflationVec15 = Annotated[list[_AtLeastOne], _broadcast(15), Field(min_length=15, max_length=15)]


class NisAdaptConfig(BaseModel):
    """``estimator.adapt`` of ``mhe``: the NIS test and the arrival-cost inflation."""

    model_config = ConfigDict(extra="forbid")

    alpha: float = Field(
        default=0.0, ge=0.0, lt=1.0,
        description="false-alarm probability of the chi-square test on the summed NIS per step "
        "[-] (0: off, the unadapted estimator bitwise)",
    )
    steps: int = Field(
        default=1, ge=1, le=100,
        description="number of the latest measured steps whose NIS are summed for the test "
        "[control steps] (chi-square with 6 steps degrees of freedom)",
    )
    inflation: InflationVec15 = Field(
        default=[1.0] * 3 + [10.0] * 3 + [1.0] * 3 + [10.0] * 3 + [10.0] * 3,
        description="factor on the arrival covariance's diagonal per state when the test fires "
        "[-] (>= 1; order: position, attitude, linear and angular velocity, inertial current); "
        "the default widens the attitude, the angular rates and the current 10x",
    )


class NisAdaptation:
    """The test's state (the last ``steps`` NIS values) and the inflation."""

    def __init__(self, cfg: NisAdaptConfig) -> None:
        self.steps = int(cfg.steps)
        self.threshold = float(chi2.ppf(1.0 - cfg.alpha, 6 * self.steps))
        d = 1.0 / np.sqrt(np.asarray(cfg.inflation, dtype=np.float64))
        self._DinvDinv = np.outer(d, d)  # P_bar^-1 <- D^-1 P_bar^-1 D^-1, elementwise
        self._last = np.zeros(self.steps)
        self._count = 0
        self.fired = 0

    def fires(self, nis: float) -> bool:
        """Add one NIS (NaN: no measurement, skipped); True when the sum of the last ``steps``
        exceeds the threshold (the sum then restarts)."""
        if math.isnan(nis):
            return False
        self._last[self._count % self.steps] = nis
        self._count += 1
        if self._count < self.steps or float(self._last.sum()) <= self.threshold:
            return False
        self._last[:] = 0.0
        self._count = 0
        self.fired += 1
        return True

    def inflate(self, P_bar_inv: Array) -> None:
        """``P_bar^-1 <- D^-1 P_bar^-1 D^-1`` in place (``P_bar <- D P_bar D``)."""
        P_bar_inv *= self._DinvDinv
