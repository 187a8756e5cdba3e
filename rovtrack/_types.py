"""Shared typing helpers for the configuration models (fixed-length float vectors)."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BeforeValidator, ConfigDict, Field

Array = NDArray[np.float64]

#: Every config model: unknown keys are errors, values are immutable once validated.
STRICT = ConfigDict(extra="forbid", frozen=True)


def _broadcast(n: int) -> Any:
    def f(v: Any) -> Any:
        if isinstance(v, str):  # YAML 1.1 reads '1e-4' as a string; a number was meant
            try:
                v = float(v)
            except ValueError:
                return v
        if isinstance(v, int | float) and not isinstance(v, bool):
            return [float(v)] * n
        return v

    return BeforeValidator(f)


Vec3 = Annotated[list[float], _broadcast(3), Field(min_length=3, max_length=3)]
Vec6 = Annotated[list[float], _broadcast(6), Field(min_length=6, max_length=6)]
Vec18 = Annotated[list[float], _broadcast(18), Field(min_length=18, max_length=18)]


def arr(v: list[float]) -> Array:
    """A validated config vector as a float64 array."""
    return np.asarray(v, dtype=np.float64)
