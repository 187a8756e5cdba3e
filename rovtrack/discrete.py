"""The frozen linear prediction model of eqs 19-28, shared by the ESKF and the MPC.

Eq 19 factorises the dynamics as ``x_dot = A_c(x) x + B_c tau + E_c d_c`` and eq 21
discretises it with Euler; ``A(k)`` is that coefficient matrix evaluated at the current
estimate, *not* a Jacobian, and it is held constant over the horizon (PAPER_NOTES 4)::

    A = [[I, J(eta) T], [0, I - M^-1 (C + D)(nu_r) T]]      (eq 24)
    B = [[0], [M^-1 T]]                                     (eq 25)
    E = [[0], [M^-1 (C + D)(nu_r) T]]                       (eq 26)

with ``nu_r = nu - d`` and ``d`` the body-frame current (eq 27). When the restoring vector
is enabled it enters as the known affine term ``e0 = [0; -M^-1 g(eta) T]``.
"""

from __future__ import annotations

import numpy as np

from rovtrack._types import Array
from rovtrack.kinematics import J
from rovtrack.vehicle import RovModel


class DiscreteModel:
    """Preallocated ``A (12x12)``, ``B (12x6)``, ``E (12x6)``, ``e0 (12)``, rebuilt in place."""

    def __init__(self, model: RovModel, dt: float) -> None:
        self.model = model
        self.dt = dt
        self.A = np.eye(12)
        self.B = np.zeros((12, 6))
        self.B[6:, :] = model.Minv * dt  # eq 25: constant
        self.E = np.zeros((12, 6))
        self.e0 = np.zeros(12)
        self._MinvT = np.diag(model.Minv).copy()[:, None] * dt

    def update(self, x: Array, d: Array) -> DiscreteModel:
        """Evaluate eqs 24-26 at the state ``x`` (12) and body-frame current ``d`` (6)."""
        eta, nu = x[:6], x[6:]
        nu_r = nu - d
        CD = self.model.coriolis(nu_r) + self.model.damping(nu_r)
        MCD = self._MinvT * CD  # M^-1 (C + D) T, M diagonal
        self.A[:6, 6:] = J(eta) * self.dt
        self.A[6:, 6:] = np.eye(6) - MCD
        self.E[6:, :] = MCD
        if self.model.restoring_on:
            self.e0[6:] = -self._MinvT[:, 0] * self.model.restoring(eta)
        return self

    def affine(self, d: Array) -> Array:
        """The constant part of the prediction: ``E d + e0`` (12)."""
        return self.E @ d + self.e0
