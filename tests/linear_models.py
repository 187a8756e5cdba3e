"""Linear prediction models shared by the MPC tests: arbitrary ``A, B, E, e0`` with the
interface of :class:`rovtrack.model.discrete.DiscreteModel`, and the vehicle's own model at a
random operating point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rovtrack.model.discrete import DiscreteModel
from rovtrack.model.vehicle import RovModel, RovParams


@dataclass
class LinModel:
    """A stand-in for DiscreteModel with arbitrary (unstructured) matrices."""

    A: np.ndarray
    B: np.ndarray
    E: np.ndarray
    e0: np.ndarray

    def affine(self, d: np.ndarray) -> np.ndarray:
        return self.E @ d + self.e0


def random_model(rng: np.random.Generator, affine: bool = True) -> LinModel:
    """A random stable-ish 12-state model; ``affine=False`` zeroes E and e0."""
    A = np.eye(12) + 0.1 * rng.normal(size=(12, 12))
    A *= 1.0 / max(1.0, np.max(np.abs(np.linalg.eigvals(A))))
    B = rng.normal(size=(12, 6))
    E = rng.normal(size=(12, 6)) if affine else np.zeros((12, 6))
    e0 = rng.normal(size=12) if affine else np.zeros(12)
    return LinModel(A, B, E, e0)


def real_model(
    rng: np.random.Generator, restoring: bool = True
) -> tuple[DiscreteModel, np.ndarray, np.ndarray]:
    """Eqs 24-26 of the Table 1 vehicle at a random state and current."""
    dm = DiscreteModel(RovModel(RovParams(), restoring=restoring), 0.5)
    x = np.r_[rng.normal(size=3), 0.1, -0.2, 0.4, rng.normal(scale=0.3, size=6)]
    d = np.r_[rng.normal(scale=0.3, size=3), 0, 0, 0]
    dm.update(x, d)
    return dm, x, d
