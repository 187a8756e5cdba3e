"""The truth simulation: integrates eqs 1 and 5 over one sample time.

The plant owns the true state and shares nothing with the estimator. ``tau`` and the
inertial current are held constant over the step (zero-order hold). ``Integrator.euler``
is the paper's scheme (eq 21 applied to the nonlinear model); ``Integrator.rk4`` uses
classical Runge-Kutta with ``substeps`` sub-intervals.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np
from numpy.typing import NDArray

from rovtrack.model.kinematics import eta_dot
from rovtrack.model.vehicle import DynamicsForm, RovModel

Array = NDArray[np.float64]


class Integrator(StrEnum):
    euler = "euler"
    rk4 = "rk4"


class Plant:
    """Integrates ``x = [eta; nu]`` (12) of the vehicle over one control period.

    Parameters
    ----------
    model
        Vehicle dynamics.
    dt
        Control period T [s].
    integrator, substeps
        Scheme and number of equal sub-intervals per period.
    form
        Paper (``M nu_dot``) or Fossen-exact (``M nu_r_dot``) dynamics, see vehicle.py.
    """

    def __init__(
        self,
        model: RovModel,
        dt: float,
        integrator: Integrator = Integrator.rk4,
        substeps: int = 1,
        form: DynamicsForm = DynamicsForm.paper,
    ) -> None:
        if dt <= 0 or substeps < 1:
            raise ValueError("dt must be > 0 and substeps >= 1")
        self.model = model
        self.dt = dt
        self.integrator = integrator
        self.substeps = substeps
        self.form = form

    def f(self, x: Array, tau: Array, v_c: Array, out: Array) -> Array:
        """State derivative ``[J(eta) nu; nu_dot]`` written into ``out``."""
        out[:6] = eta_dot(x[:6], x[6:])
        out[6:] = self.model.nu_dot(x[:6], x[6:], tau, v_c, self.form)
        return out

    def _rhs(self, x: list[float], tau: list[float], v_c: list[float]) -> list[float]:
        """:meth:`f` on Python floats (the same scalar expressions, no arrays)."""
        eta, nu = x[:6], x[6:]
        return [*eta_dot(eta, nu), *self.model.nu_dot(eta, nu, tau, v_c, self.form)]  # type: ignore[arg-type]

    def step(self, x: Array, tau: Array, v_c: Array) -> Array:
        """Return the state one control period later (a new array).

        Evaluated on Python floats: for a 12-state the per-call overhead of numpy dominates.
        Every operation is the one of the array form (``x + h k``, ``x + h/6 (k1 + 2 k2 +
        2 k3 + k4)``, left to right), so the result is bitwise the same.
        """
        h = self.dt / self.substeps
        xs: list[float] = np.asarray(x, dtype=np.float64).tolist()
        ts: list[float] = np.asarray(tau, dtype=np.float64).tolist()
        vs: list[float] = np.asarray(v_c, dtype=np.float64).tolist()
        f = self._rhs
        if self.integrator is Integrator.euler:
            for _ in range(self.substeps):
                k = f(xs, ts, vs)
                xs = [a + h * b for a, b in zip(xs, k, strict=True)]
            return np.array(xs)
        h2, h6 = 0.5 * h, h / 6.0
        for _ in range(self.substeps):
            k1 = f(xs, ts, vs)
            k2 = f([a + b * h2 for a, b in zip(xs, k1, strict=True)], ts, vs)
            k3 = f([a + b * h2 for a, b in zip(xs, k2, strict=True)], ts, vs)
            k4 = f([a + b * h for a, b in zip(xs, k3, strict=True)], ts, vs)
            xs = [
                a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4)
                for a, b1, b2, b3, b4 in zip(xs, k1, k2, k3, k4, strict=True)
            ]
        return np.array(xs)
