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

from rovtrack.kinematics import eta_dot
from rovtrack.vehicle import DynamicsForm, RovModel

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
        self._k = np.empty((4, 12))
        self._tmp = np.empty(12)

    def f(self, x: Array, tau: Array, v_c: Array, out: Array) -> Array:
        """State derivative ``[J(eta) nu; nu_dot]`` written into ``out``."""
        out[:6] = eta_dot(x[:6], x[6:])
        out[6:] = self.model.nu_dot(x[:6], x[6:], tau, v_c, self.form)
        return out

    def step(self, x: Array, tau: Array, v_c: Array) -> Array:
        """Return the state one control period later (a new array)."""
        h = self.dt / self.substeps
        x = np.array(x, dtype=np.float64)
        k, tmp = self._k, self._tmp
        for _ in range(self.substeps):
            if self.integrator is Integrator.euler:
                x += h * self.f(x, tau, v_c, k[0])
                continue
            self.f(x, tau, v_c, k[0])
            np.multiply(k[0], 0.5 * h, out=tmp)
            tmp += x
            self.f(tmp, tau, v_c, k[1])
            np.multiply(k[1], 0.5 * h, out=tmp)
            tmp += x
            self.f(tmp, tau, v_c, k[2])
            np.multiply(k[2], h, out=tmp)
            tmp += x
            self.f(tmp, tau, v_c, k[3])
            x += (h / 6.0) * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
        return x
