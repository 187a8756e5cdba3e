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
  the current (``M nu_ref_dot + g``, ``R``) are tabulated; the current-dependent ones are
  evaluated per step on ``N + 2`` rows by one CasADi function (virtual machine).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from rovtrack._types import Array
from rovtrack.model.setup import Setup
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


def pose_derivatives(trajectory: Any, t: Array) -> tuple[Array, Array, Array]:
    """``(eta, d eta/dt, d^2 eta/dt^2)`` at the times ``t``, each ``(len(t), 6)``: the
    trajectory's analytic ``velocity``/``acceleration``, else central differences of ``pose``."""
    eta = trajectory.pose(t)
    if hasattr(trajectory, "velocity") and hasattr(trajectory, "acceleration"):
        return eta, trajectory.velocity(t), trajectory.acceleration(t)
    h = FD_STEP
    ep, em = trajectory.pose(t + h), trajectory.pose(t - h)
    return eta, (ep - em) / (2 * h), (ep - 2 * eta + em) / (h * h)


def reference_kinematics(trajectory: Any, t: Array) -> tuple[Array, Array, Array]:
    """``(eta_ref, nu_ref, nu_ref_dot)`` at the times ``t``, each ``(len(t), 6)``."""
    eta, ed, edd = pose_derivatives(trajectory, np.asarray(t, dtype=np.float64))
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
        wb = model._wb
        out[:, 0] = wb * sth
        out[:, 1] = -wb * cth * sphi
        out[:, 2] = -wb * cth * cphi
        out[:, 3] = yb * cth * cphi - zb * cth * sphi
        out[:, 4] = -zb * sth - xb * cth * cphi
        out[:, 5] = xb * cth * sphi + yb * sth
    return out


def _feedforward_function(model: RovModel, fossen: bool, n: int) -> ca.Function:
    """CasADi function ``(nu (6, n), R (9, n), base (6, n), v_c (3)) -> tau_ff (6, n)``:
    ``base + C(nu_r) nu_r + D(nu_r) nu_r (+ M omega x nu_c)`` row by row, ``nu_c = R^T v_c``
    (each column of ``R`` is a row-major ``R``, read column-major: ``R^T``). Evaluated in
    CasADi's virtual machine (no compiler needed): ~5 us for 12 rows, 8x numpy's."""
    nu, Rm, base, v = ca.SX.sym("nu", 6, n), ca.SX.sym("R", 9, n), ca.SX.sym("b", 6, n), ca.SX.sym("v", 3)
    md, dl, dq = model.Mdiag, model.D_lin, model.D_quad
    cols = []
    for j in range(n):
        nc = ca.mtimes(ca.reshape(Rm[:, j], 3, 3), v)  # nu_c = R^T v_c (eq 16)
        vr, w = nu[0:3, j] - nc, nu[3:6, j]
        a, b = md[:3] * vr, md[3:] * w
        # C(nu_r) nu_r = [-(a x w); -(a x v_r) - (b x w)] (m2c), D(nu_r) nu_r
        nr = ca.vertcat(vr, w)
        f = base[:, j] + ca.vertcat(ca.cross(w, a), ca.cross(vr, a) + ca.cross(w, b))
        f += (dl + dq * ca.fabs(nr)) * nr
        if fossen:  # the plant adds M nu_c_dot = -M (w x nu_c): tau carries +M (w x nu_c)
            f[0:3] += md[:3] * ca.cross(w, nc)
        cols.append(f)
    return ca.Function("tau_ff", [nu, Rm, base, v], [ca.horzcat(*cols)], {"cse": True})


class ReferenceTable:
    """The reference over a run, on the control grid ``t_k = k dt``.

    ``nu_ref(k, n)``: ``(n, 6)`` body reference velocities at ``t_{k+1} .. t_{k+n}``;
    ``feedforward(k, v_c)``: ``(n_ff, 6)`` forces of the intervals ``k-1 .. k+n_ff-2``, each
    evaluated at ``t_i + at dt``. The table grows when a step reads past its end.
    """

    def __init__(
        self, trajectory: Any, model: RovModel, dt: float, form: DynamicsForm, n_rows: int,
        n_ff: int, at: float = 0.5,
    ) -> None:
        self.trajectory, self.model, self.dt, self.at = trajectory, model, dt, at
        self.n_ff = n_ff
        self._fn = _feedforward_function(model, form is DynamicsForm.fossen, n_ff)
        self._buf, self._eval = self._fn.buffer()
        self._vc = np.zeros(3)
        self.ff = np.zeros((n_ff, 6))  # the result (CasADi's (6, n) column-major)
        self._buf.set_arg(3, memoryview(self._vc))  # type: ignore[arg-type, call-arg]
        self._buf.set_res(0, memoryview(self.ff))  # type: ignore[arg-type, call-arg]
        self._n = 0
        self._grow(n_rows)

    @classmethod
    def for_run(cls, setup: Setup, horizon: int, at: float) -> ReferenceTable:
        """The table of a controller with a ``horizon``-step preview over ``setup``'s run:
        every step's rows and the ``horizon + 2`` feed-forward intervals ``k-1 .. k+N``."""
        n_rows = int(round(setup.duration / setup.dt)) + horizon + 3
        return cls(setup.trajectory, setup.vehicle, setup.dt, setup.dynamics, n_rows, horizon + 2, at)

    def _grow(self, n_rows: int) -> None:
        dt, model = self.dt, self.model
        k = np.arange(n_rows, dtype=np.float64)
        _, self._nu, _ = reference_kinematics(self.trajectory, k * dt)
        # feed-forward row m: the interval m - 1, at t = (m - 1 + at) dt
        eta, nu, nud = reference_kinematics(self.trajectory, (k - 1.0 + self.at) * dt)
        self._ff_nu = nu
        self._ff_R = np.ascontiguousarray(rotations(eta).reshape(n_rows, 9))
        self._ff_base = np.ascontiguousarray(model.Mdiag * nud + restoring_rows(model, eta))
        self._n = n_rows

    def _ensure(self, last: int) -> None:
        if last >= self._n:
            self._grow(max(2 * self._n, last + 1))

    def nu_ref(self, k: int, n: int) -> Array:
        self._ensure(k + n)
        return self._nu[k + 1 : k + 1 + n]

    def feedforward(self, k: int, v_c: Array) -> Array:
        """``tau_ff (n_ff, 6)`` of the intervals ``k-1 .. k+n_ff-2`` with the inertial
        current ``v_c`` (3) held; an internal buffer, overwritten by the next call."""
        n = self.n_ff
        self._ensure(k + n)
        sl = slice(k, k + n)
        buf = self._buf
        buf.set_arg(0, memoryview(self._ff_nu[sl]))  # type: ignore[arg-type, call-arg]
        buf.set_arg(1, memoryview(self._ff_R[sl]))  # type: ignore[arg-type, call-arg]
        buf.set_arg(2, memoryview(self._ff_base[sl]))  # type: ignore[arg-type, call-arg]
        self._vc[:] = v_c[:3]
        self._eval()
        return self.ff

    def pose_velocity(self, t: float) -> Array:
        """``[eta_ref; nu_ref]`` (12) at ``t`` (any time)."""
        eta, nu, _ = reference_kinematics(self.trajectory, np.array([t]))
        return np.concatenate([eta[0], nu[0]])


def inverse_dynamics(model: RovModel, form: DynamicsForm, eta: Array, nu: Array, nu_dot: Array,
                     v_c: Array) -> Array:
    """Eq 5 solved for ``tau`` at one point, with :meth:`RovModel.coriolis` and
    :meth:`RovModel.damping` (the matrix forms; a reference for the tests)."""
    nu_c = model.nu_c_body(eta, v_c)
    nu_r = nu - nu_c
    tau = model.M @ nu_dot + (model.coriolis(nu_r) + model.damping(nu_r)) @ nu_r + model.restoring(eta)
    if form is DynamicsForm.fossen:
        nu_c_dot = np.zeros(6)
        nu_c_dot[:3] = -np.cross(nu[3:], nu_c[:3])
        tau -= model.M @ nu_c_dot
    return tau
