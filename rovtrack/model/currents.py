"""Ocean-current models (section 4), chosen by the config field ``current.kind``.

Each model produces the whole time-major series ``(n_steps, 6)`` of the inertial-frame
current ``d_cg`` (eq 16; the angular part is zero) before the run, from its own random
stream, so the current never depends on what the controller does.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, Field, field_validator

from rovtrack._types import STRICT, Array, NonNegVec3, Vec3, arr


def _pad6(v: Array) -> Array:
    out = np.zeros(6)
    out[:3] = v
    return out


class NoCurrent(BaseModel):
    """Still water."""

    model_config = STRICT
    kind: Literal["none"] = "none"

    def series(self, n_steps: int, dt: float, rng: np.random.Generator) -> Array:
        return np.zeros((n_steps, 6))


class ConstantCurrent(BaseModel):
    """A constant current, section 4: ``d_cg = [-0.3, 0.3, 0.3, 0, 0, 0]`` m/s."""

    model_config = STRICT
    kind: Literal["constant"] = "constant"
    velocity: list[float] = Field(
        default=[-0.3, 0.3, 0.3],
        description="current velocity in the inertial frame [m/s]; 3 entries, or 6 with "
        "the angular part zero as the paper prints it",
    )

    @field_validator("velocity")
    @classmethod
    def _check(cls, v: list[float]) -> list[float]:
        if len(v) not in (3, 6) or (len(v) == 6 and any(x != 0 for x in v[3:])):
            raise ValueError("must have 3 entries [m/s], or 6 with the last three 0")
        return v

    def series(self, n_steps: int, dt: float, rng: np.random.Generator) -> Array:
        return np.tile(_pad6(arr(self.velocity[:3])), (n_steps, 1))


class RandomCurrent(BaseModel):
    """Gaussian current ``mean + sigma * randn`` per axis (section 4: ``0.3 randn(1)``).

    The paper does not say whether the draw is made once per run or at every step
    (PAPER_NOTES 16): ``resample`` chooses.
    """

    model_config = STRICT
    kind: Literal["random"] = "random"
    sigma: NonNegVec3 = Field(default=[0.3, 0.3, 0.3], description="standard deviation per axis [m/s]")
    mean: Vec3 = Field(default=[0.0, 0.0, 0.0], description="mean per axis [m/s]")
    resample: Literal["run", "step"] = Field(
        default="run", description="draw once per run ('run') or at every control step ('step')"
    )

    def series(self, n_steps: int, dt: float, rng: np.random.Generator) -> Array:
        mean, sigma = arr(self.mean), arr(self.sigma)
        if self.resample == "run":
            return np.tile(_pad6(mean + sigma * rng.standard_normal(3)), (n_steps, 1))
        out = np.zeros((n_steps, 6))
        out[:, :3] = mean + sigma * rng.standard_normal((n_steps, 3))
        return out


class GaussMarkovCurrent(BaseModel):
    """First-order Gauss-Markov current, exact discretisation per axis.

    ::

        v(k+1) = mean + a (v(k) - mean) + sigma sqrt(1 - a^2) w(k),  a = exp(-dt / time_constant)

    ``sigma`` is the stationary standard deviation; the first value is drawn from the
    stationary distribution.
    """

    model_config = STRICT
    kind: Literal["gauss_markov"] = "gauss_markov"
    mean: Vec3 = Field(default=[0.0, 0.0, 0.0], description="mean current per axis [m/s]")
    sigma: NonNegVec3 = Field(default=[0.3, 0.3, 0.3], description="stationary std per axis [m/s]")
    time_constant: float = Field(default=60.0, gt=0, description="correlation time [s]")

    def series(self, n_steps: int, dt: float, rng: np.random.Generator) -> Array:
        mean, sigma = arr(self.mean), arr(self.sigma)
        a = np.exp(-dt / self.time_constant)
        w = rng.standard_normal((n_steps, 3))
        out = np.zeros((n_steps, 6))
        v = mean + sigma * w[0]
        out[0, :3] = v
        gain = sigma * np.sqrt(1.0 - a * a)
        for k in range(1, n_steps):
            v = mean + a * (v - mean) + gain * w[k]
            out[k, :3] = v
        return out


CurrentConfig = Annotated[
    NoCurrent | ConstantCurrent | RandomCurrent | GaussMarkovCurrent, Field(discriminator="kind")
]
