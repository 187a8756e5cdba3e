"""A controller of your own, in one file: computed-torque PD on the estimate.

Run it on one of the paper's scenarios (``pd_spiral.yaml`` beside this file)::

    rovtrack run examples/pd_spiral.yaml

or from Python (``python examples/run_api.py``). The loop hands ``make_step`` the estimate of
``x(t_k)``, the desired poses at ``t_{k+1} .. t_{k+preview}`` and the force of the previous
step; it returns ``tau(k)`` (or a :class:`rovtrack.Command` with per-step ``info`` to log).

The law (Fossen, *Handbook of Marine Craft Hydrodynamics and Motion Control*, 2nd ed.,
sec. 12.2, computed-torque / feedback linearisation in the body frame)::

    e     = J(eta)^-1 (eta_d - eta)                        pose error in the body frame
    tau   = M (wn^2 e - 2 zeta wn nu) + C(nu_r) nu_r + D(nu_r) nu_r + g(eta)

with ``nu_r = nu - nu_c`` from the estimated current: every DOF then behaves like
``e'' + 2 zeta wn e' + wn^2 e = 0`` around the reference (a regulator to the next desired
pose; no feed-forward of the reference's velocity). ``wn`` [rad/s] and ``zeta`` [-] are the
constructor's options (``controller.options`` in the YAML).
"""

from __future__ import annotations

import numpy as np

from rovtrack import Command, Estimate, Setup
from rovtrack.model.kinematics import J_inv, wrap_angle


class ComputedTorquePD:
    """``controller: {kind: python, target: "pd_controller.py:ComputedTorquePD"}``."""

    preview = 1  # reads the desired pose at t_{k+1} only

    def __init__(self, wn: float = 0.3, zeta: float = 1.0) -> None:
        if wn <= 0 or zeta <= 0:
            raise ValueError("wn and zeta must be > 0")
        self.kp, self.kd = wn * wn, 2.0 * zeta * wn

    def reset(self, setup: Setup) -> None:
        self.model = setup.vehicle  # the controller's own vehicle model (M, C, D, g)

    def make_step(self, t: float, estimate: Estimate, ref: np.ndarray, tau_prev: np.ndarray) -> Command:
        m = self.model
        eta, nu = estimate.x[:6], estimate.x[6:]
        err = ref[0] - eta
        err[3:] = wrap_angle(err[3:])
        e_body = J_inv(eta) @ err
        nu_r = nu - estimate.current
        tau = m.M @ (self.kp * e_body - self.kd * nu)
        tau += (m.coriolis(nu_r) + m.damping(nu_r)) @ nu_r + m.restoring(eta)
        return Command(tau, {"pose_error": float(np.linalg.norm(err[:3]))})
