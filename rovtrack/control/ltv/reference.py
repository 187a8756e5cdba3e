"""The reference of the LTV MPC: body-frame reference velocities and the inverse-dynamics
feed-forward along the reference, tabulated once per run.

* ``nu_ref = J(eta_ref)^-1 d eta_ref/dt`` and its time derivative
  ``d nu_ref/dt``: linear part ``R^T p_ddot - omega x (R^T p_dot)`` (``dR/dt = R S(omega)``),
  angular part ``T^-1 e2_ddot + (d T^-1/dt) e2_dot`` (:func:`reference_kinematics`), from
  the trajectory's analytic ``velocity(t)`` and ``acceleration(t)``; a trajectory without
  them (a plug-in object with ``pose`` only) is differentiated by central differences of
  ``pose`` (step 1e-3 s), once, at reset.
* ``tau_ff = M nu_ref_dot + C(nu_r) nu_r + D(nu_r) nu_r + g(eta_ref)`` with
  ``nu_r = nu_ref - [R(eta_ref)^T v_c; 0]`` (eq 5 solved for tau, the paper's form; the
  Fossen form adds ``M omega x nu_c``), ``v_c`` the estimated inertial current: the same
  terms as :meth:`rovtrack.model.vehicle.RovModel.nu_dot`. The parts that do not depend on
  the current (``M nu_ref_dot + g``, ``R^T``) are tabulated; the current-dependent ones are
  evaluated per step on ``N + 2`` rows.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from rovtrack._types import Array
from rovtrack.model.vehicle import DynamicsForm, RovModel

#: central-difference step for trajectories without analytic derivatives [s]
FD_STEP = 1e-3


def rotations(eta: Array) -> Array:
    """``R_zyx(phi, theta, psi)`` of every row of ``eta (n, 6)``: ``(n, 3, 3)``."""
    cphi, sphi = np.cos(eta[:, 3]), np.sin(eta[:, 3])
    cth, sth = np.cos(eta[:, 4]), np.sin(eta[:, 4])
    cpsi, spsi = np.cos(eta[:, 5]), np.sin(eta[:, 5])
    R = np.empty((len(eta), 3, 3))
    R[:, 0, 0] = cpsi * cth
    R[:, 0, 1] = -spsi * cphi + cpsi * sth * sphi
    R[:, 0, 2] = spsi * sphi + cpsi * cphi * sth
    R[:, 1, 0] = spsi * cth
    R[:, 1, 1] = cpsi * cphi + sphi * sth * spsi
    R[:, 1, 2] = -cpsi * sphi + sth * spsi * cphi
    R[:, 2, 0] = -sth
    R[:, 2, 1] = cth * sphi
    R[:, 2, 2] = cth * cphi
    return R


def _derivatives(trajectory: Any, t: Array) -> tuple[Array, Array, Array]:
    eta = trajectory.pose(t)
    if hasattr(trajectory, "velocity") and hasattr(trajectory, "acceleration"):
        return eta, trajectory.velocity(t), trajectory.acceleration(t)
    h = FD_STEP
    ep, em = trajectory.pose(t + h), trajectory.pose(t - h)
    return eta, (ep - em) / (2 * h), (ep - 2 * eta + em) / (h * h)


def reference_kinematics(trajectory: Any, t: Array) -> tuple[Array, Array, Array]:
    """``(eta_ref, nu_ref, nu_ref_dot)`` at the times ``t``, each ``(len(t), 6)``."""
    eta, ed, edd = _derivatives(trajectory, np.asarray(t, dtype=np.float64))
    R = rotations(eta)
    nu = np.empty_like(eta)
    nud = np.empty_like(eta)
    # linear: nu1 = R^T p_dot, nu1_dot = R^T p_ddot - omega x nu1
    nu[:, :3] = np.einsum("nji,nj->ni", R, ed[:, :3])
    phi, th = eta[:, 3], eta[:, 4]
    cphi, sphi, cth, sth = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th)
    phid, thd, psid = ed[:, 3], ed[:, 4], ed[:, 5]
    # angular: nu2 = T^-1 e2_dot, T^-1 = [[1, 0, -sth], [0, cphi, cth sphi], [0, -sphi, cth cphi]]
    nu[:, 3] = phid - sth * psid
    nu[:, 4] = cphi * thd + cth * sphi * psid
    nu[:, 5] = -sphi * thd + cth * cphi * psid
    w = nu[:, 3:]
    nud[:, :3] = np.einsum("nji,nj->ni", R, edd[:, :3]) - np.cross(w, nu[:, :3])
    phidd, thdd, psidd = edd[:, 3], edd[:, 4], edd[:, 5]
    nud[:, 3] = phidd - sth * psidd - cth * thd * psid
    nud[:, 4] = (cphi * thdd + cth * sphi * psidd - sphi * phid * thd
                 + (-sth * thd * sphi + cth * cphi * phid) * psid)
    nud[:, 5] = (-sphi * thdd + cth * cphi * psidd - cphi * phid * thd
                 + (-sth * thd * cphi - cth * sphi * phid) * psid)
    return eta, nu, nud


def restoring_rows(model: RovModel, eta: Array) -> Array:
    """:meth:`RovModel.restoring` of every row of ``eta (n, 6)``."""
    out = np.zeros((len(eta), 6))
    if model.restoring_on:
        cth, sth = np.cos(eta[:, 4]), np.sin(eta[:, 4])
        cphi, sphi = np.cos(eta[:, 3]), np.sin(eta[:, 3])
        xb, yb, zb = model._rb
        out[:, 3] = yb * cth * cphi - zb * cth * sphi
        out[:, 4] = -zb * sth - xb * cth * cphi
        out[:, 5] = xb * cth * sphi + yb * sth
    return out


class ReferenceTable:
    """The reference over a run, on the control grid ``t_k = k dt``.

    ``nu_ref(k, n)``: ``(n, 6)`` body reference velocities at ``t_{k+1} .. t_{k+n}``;
    ``feedforward(k, n, v_c)``: ``(n, 6)`` forces of the intervals ``k-1 .. k+n-2``, each
    evaluated at ``t_i + at dt``. The table grows when a step reads past its end.
    """

    def __init__(
        self, trajectory: Any, model: RovModel, dt: float, form: DynamicsForm, n_rows: int,
        at: float = 0.5,
    ) -> None:
        self.trajectory, self.model, self.dt, self.at = trajectory, model, dt, at
        self.fossen = form is DynamicsForm.fossen
        self.md = model.Mdiag.copy()
        self.dl, self.dq = model.D_lin.copy(), model.D_quad.copy()
        self._n = 0
        self._grow(n_rows)

    def _grow(self, n_rows: int) -> None:
        dt = self.dt
        k = np.arange(n_rows, dtype=np.float64)
        _, self._nu, _ = reference_kinematics(self.trajectory, k * dt)
        # feed-forward row m: the interval m - 1, at t = (m - 1 + at) dt
        eta, nu, nud = reference_kinematics(self.trajectory, (k - 1.0 + self.at) * dt)
        self._ff_eta = eta
        self._ff_nu_T = np.ascontiguousarray(nu.T)  # (6, n): rows are components
        self._ff_Rt = np.ascontiguousarray(rotations(eta).transpose(0, 2, 1))  # R^T
        self._ff_base_T = np.ascontiguousarray((self.md * nud + restoring_rows(self.model, eta)).T)
        self._n = n_rows

    def _ensure(self, last: int) -> None:
        if last >= self._n:
            self._grow(max(2 * self._n, last + 1))

    def nu_ref(self, k: int, n: int) -> Array:
        self._ensure(k + n)
        return self._nu[k + 1 : k + 1 + n]

    def feedforward(self, k: int, n: int, v_c: Array, out: Array) -> Array:
        """``out (n, 6)`` = tau_ff of the intervals ``k-1 .. k+n-2`` with the inertial current
        ``v_c`` (3) held."""
        self._ensure(k + n)
        sl = slice(k, k + n)
        nc = self._ff_Rt[sl] @ v_c[:3]  # (n, 3): nu_c = R^T v_c (eq 16)
        nu = self._ff_nu_T[:, sl]
        ur, vr, wr = nu[0] - nc[:, 0], nu[1] - nc[:, 1], nu[2] - nc[:, 2]
        p, q, r = nu[3], nu[4], nu[5]
        md, dl, dq = self.md, self.dl, self.dq
        a1, a2, a3 = md[0] * ur, md[1] * vr, md[2] * wr
        b1, b2, b3 = md[3] * p, md[4] * q, md[5] * r
        base = self._ff_base_T[:, sl]
        o = out.T  # (6, n) view
        # tau = M nu_dot + C(nu_r) nu_r + D(nu_r) nu_r + g (the terms of RovModel.nu_dot)
        o[0] = base[0] - (a2 * r - a3 * q) + (dl[0] + dq[0] * np.abs(ur)) * ur
        o[1] = base[1] - (a3 * p - a1 * r) + (dl[1] + dq[1] * np.abs(vr)) * vr
        o[2] = base[2] - (a1 * q - a2 * p) + (dl[2] + dq[2] * np.abs(wr)) * wr
        o[3] = base[3] - (a2 * wr - a3 * vr) - (b2 * r - b3 * q) + (dl[3] + dq[3] * np.abs(p)) * p
        o[4] = base[4] - (a3 * ur - a1 * wr) - (b3 * p - b1 * r) + (dl[4] + dq[4] * np.abs(q)) * q
        o[5] = base[5] - (a1 * vr - a2 * ur) - (b1 * q - b2 * p) + (dl[5] + dq[5] * np.abs(r)) * r
        if self.fossen:  # the plant adds M nu_c_dot = -M omega x nu_c: tau carries +M omega x nu_c
            o[0] += md[0] * (q * nc[:, 2] - r * nc[:, 1])
            o[1] += md[1] * (r * nc[:, 0] - p * nc[:, 2])
            o[2] += md[2] * (p * nc[:, 1] - q * nc[:, 0])
        return out

    def pose_velocity(self, t: float) -> Array:
        """``[eta_ref; nu_ref]`` (12) at ``t`` (any time; the DARE's linearisation point)."""
        eta, nu, _ = reference_kinematics(self.trajectory, np.array([t]))
        return np.concatenate([eta[0], nu[0]])
