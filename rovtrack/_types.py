"""Shared typing helpers for the configuration models (fixed-length float vectors)."""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from numpy.typing import NDArray
from pydantic import AfterValidator, BeforeValidator, ConfigDict, Field

Array = NDArray[np.float64]

#: Every config model: unknown keys are errors, numbers are finite (no NaN, no inf; the
#: bound vectors ``BoundVec6`` alone admit inf), values are immutable once validated.
STRICT = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

#: integers that must be given as integers (``true`` or ``"3"`` is an error, not 1 or 3)
StrictInt = Annotated[int, Field(strict=True)]


def _not_nan(v: float) -> float:
    if v != v:
        raise ValueError("must be a number or +-inf, not NaN")
    return v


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
_NonNeg = Annotated[float, Field(ge=0)]
_Pos = Annotated[float, Field(gt=0)]
NonNegVec3 = Annotated[list[_NonNeg], _broadcast(3), Field(min_length=3, max_length=3)]
NonNegVec6 = Annotated[list[_NonNeg], _broadcast(6), Field(min_length=6, max_length=6)]
NonNegVec18 = Annotated[list[_NonNeg], _broadcast(18), Field(min_length=18, max_length=18)]
PosVec6 = Annotated[list[_Pos], _broadcast(6), Field(min_length=6, max_length=6)]
#: increment bounds: finite or +-inf (no bound), never NaN
_Bound = Annotated[float, Field(allow_inf_nan=True), AfterValidator(_not_nan)]
BoundVec6 = Annotated[list[_Bound], _broadcast(6), Field(min_length=6, max_length=6)]


def arr(v: list[float]) -> Array:
    """A validated config vector as a float64 array."""
    return np.asarray(v, dtype=np.float64)
