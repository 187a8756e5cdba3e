"""``estimator.kind: mhe``: moving-horizon estimation on the plant's exact step (docs/mhe.md).

Not in the paper. The state ``z = [x (12); v_c (3)]`` is :mod:`~rovtrack.estimation.ekf`'s
(inertial current, ``v_c+ = m + a (v_c - m)``). At step k the window holds ``y_{i..k}``,
``i = max(0, k - W)``, and ``tau_{i..k-1}``; the decision variable is ``s = z(t_i)``, and the
states of the window are the deterministic rollout ``z_{j+1} = f(z_j, tau_j)`` from it (the
truth has no process noise: the model is the plant and ``tau`` is known)::

    min_s  |s - s_bar|^2_{P_bar^-1} + sum_{j=i..k} |y_j - H z_j(s)|^2_{R^-1}

``(s_bar, P_bar)`` is the arrival cost, the prior of ``z(t_i)`` before ``y_i``. Gauss-Newton
with the exact model's Jacobians: the sensitivities ``S_j = dz_j/ds`` (``S_i = I``,
``S_{j+1} = F_j S_j``, ``F_j = [[A_j, E_j], [0, a I]]``) give the normal equations
``(P_bar^-1 + sum S_j^T H^T R^-1 H S_j) ds = -grad``; ``iterations`` of them per step (a fixed
number: real time), each one rollout of the window. When the window is full and moves on by
one step, the arrival cost moves with it as an EKF step *linearised at the smoothed* ``s =
z(i|k-1)`` (that is what the window buys over the EKF, whose linearisation point is the
filtered estimate), its mean the filtered one (the smoothed ``s`` would count ``y_{i+1..k}``
twice)::

    P(i|i) = (P_bar^-1 + H^T R^-1 H)^-1,   z(i|i) = s_bar + P(i|i) H^T R^-1 (y_i - H s_bar)
    s_bar <- f(s) + F_i (z(i|i) - s),       P_bar <- F_i P(i|i) F_i^T + Q

and the next step starts from ``f(s)`` (the shifted solution: warm start). With a linear
model this is the Kalman filter exactly, for every ``W`` when ``Q = 0`` (the test checks it,
and the full window against a batch least-squares); ``W = 0`` is the EKF in information form.

The estimate of ``x(t_k)`` is the window's last state, ``z_k + S_k ds`` after the last
Gauss-Newton step (its linear prediction), its covariance ``S_k H_gn^-1 S_k^T`` (15x15; the
loop logs the NEES from its 12x12 block). ``info``: ``gn_step`` the norm of the last increment
``|ds|`` (mixed units: a convergence indicator), ``cost`` the window cost at the start of the
last iteration divided by the number of measurements in the window (about 6 when consistent).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field
from scipy.linalg.lapack import dposv

from rovtrack._types import Array, NonNegVec3, NonNegVec6
from rovtrack.estimation import kernels
from rovtrack.estimation.base import Estimate
from rovtrack.estimation.ekf import EkfConfig, PosVec15, Prior, StepModel
from rovtrack.model.setup import Setup

_TWO_PI = 2.0 * math.pi
_N = 15
_EYE = np.eye(_N)


class MheConfig(EkfConfig):
    """Moving-horizon estimation on the plant's exact step (docs/mhe.md); the filter fields
    (noise, current model, prior, ``R``) are :class:`EkfConfig`'s, with the same meaning."""

    kind: Literal["mhe"] = "mhe"  # type: ignore[assignment]
    q_nu: NonNegVec6 = Field(
        default=[1e-9] * 6,
        description="process noise on the body velocity in the arrival cost, variance rate per "
        "second (Q = q dt per step) [(m/s)^2/s, (rad/s)^2/s]; the truth has none, > 0 keeps the "
        "arrival information bounded (damped velocities)",
    )
    current_q: NonNegVec3 = Field(
        default=[1e-10] * 3,
        description="random_walk: variance rate of the current per second in the arrival cost "
        "(Q = q dt per step) [(m/s)^2/s]",
    )
    P0: PosVec15 = Field(
        default=[1e-6] * 12 + [0.09] * 3,
        description="diagonal of the prior covariance before y(0): [pose (m^2, rad^2), "
        "velocity ((m/s)^2, (rad/s)^2), inertial current ((m/s)^2)]; the default: a start "
        "known to 1 mm, 1 mrad, 1 mm/s; with initial: measurement the pose entries are not used",
    )
    window: int = Field(
        default=10, ge=0, le=400,
        description="window length W [control steps]: the last W + 1 measurements are refitted "
        "at every step (0: the EKF in information form)",
    )
    iterations: int = Field(
        default=1, ge=1, le=20,
        description="Gauss-Newton iterations per control step [-] (each one rollout of the window)",
    )


def _spd_inverse(M: Array, out: Array) -> bool:
    """``out <- M^-1`` for a symmetric positive definite ``M`` (Cholesky, LAPACK dposv on the
    identity), symmetrised; False if ``M`` is not positive definite."""
    _, inv, info = dposv(M, _EYE, overwrite_a=False, overwrite_b=False)
    if info != 0:
        return False
    np.add(inv, inv.T, out=out)
    out *= 0.5
    return True


class Mhe:
    """The estimator on ``z = [x (12); v_c (3)]`` with an injectable ``model``.

    Parameters
    ----------
    model
        ``step(x, tau, v_c) -> (x+, A, B, E)``; results may be buffers (read before the next call).
    R, Q
        Measurement (6) and process (15) covariance diagonals per step; ``R > 0``.
    a_c, m_c
        Current transition ``v+ = m_c + a_c (v - m_c)`` (3 each).
    z0, P0
        Prior of ``z(t_0)`` before ``y(0)`` (15, 15x15; ``P0`` positive definite).
    window, iterations
        ``W`` [steps] and the Gauss-Newton iterations per step.
    """

    def __init__(
        self, model: StepModel, R: Array, Q: Array, a_c: Array, m_c: Array, z0: Array,
        P0: Array, window: int, iterations: int,
    ) -> None:
        W = int(window)
        self.model, self.W, self.iterations = model, W, int(iterations)
        self.Rinv = 1.0 / np.asarray(R, dtype=np.float64)
        self.Q = np.asarray(Q, dtype=np.float64).copy()
        self.a_c = np.array(a_c, dtype=np.float64)
        self.m_c = np.array(m_c, dtype=np.float64)
        # arrival cost (prior of the window start before its measurement) and the solution
        self.s_bar = np.array(z0, dtype=np.float64)
        self.P_bar_inv = np.zeros((_N, _N))
        if not _spd_inverse(np.asarray(P0, dtype=np.float64), self.P_bar_inv):
            raise ValueError("P0 must be symmetric positive definite")
        self.s = self.s_bar.copy()
        # the window: y_i..y_k (n of them) and tau_i..tau_{k-1}
        self._y = np.zeros((W + 1, 6))
        self._tau = np.zeros((W + 1, 6))  # one spare row: tau_{k-1} arrives before the shift
        self._measured = np.ones(W + 1, dtype=bool)  # False: no y at that step (a dropout)
        self.n = 0
        # outputs
        self.z = self.s.copy()  # estimate of z(t_k)
        self.P = np.zeros((_N, _N))  # its covariance
        self.gn_step = math.nan
        self.cost = math.nan
        # scratch, allocated once
        self._F = np.zeros((_N, _N))
        self._F[12:, 12:] = np.diag(self.a_c)
        self._zj = np.zeros(_N)
        self._zp = np.zeros(_N)
        self._zf = np.zeros(_N)
        self._Sens = np.zeros((_N, _N))
        self._Sn = np.zeros((_N, _N))
        self._Hgn = np.zeros((_N, _N), order="F")
        self._g = np.zeros((_N, 1), order="F")
        self._M = np.zeros((_N, _N))
        self._T = np.zeros((_N, _N))
        self._Rsqrt = np.sqrt(self.Rinv)
        self._J = np.zeros((6 * (W + 1), _N))
        self._e = np.zeros(6 * (W + 1))
        self._r = np.zeros(6)
        self._ds = np.zeros(_N)
        self._vcs = np.zeros((W + 1, 3))  # the current of each window step
        self._X0, self._A0, self._E0 = np.zeros((0, 12)), np.zeros((0, 12, 12)), np.zeros((0, 12, 3))

    # -- the model -------------------------------------------------------------------------
    def _propagate(self, z: Array, tau: Array, out: Array) -> Array:
        """``out <- [f(x, tau, v_c); m + a (v_c - m)]``; returns ``F`` (a buffer)."""
        xn, A, _, E = self.model.step(z[:12], tau, z[12:])
        F = self._F
        F[:12, :12] = A
        F[:12, 12:] = E
        out[:12] = xn
        np.subtract(z[12:], self.m_c, out=out[12:])
        out[12:] *= self.a_c
        out[12:] += self.m_c
        return F

    # -- one step --------------------------------------------------------------------------
    def _shift(self) -> bool:
        """Move the window start on by one step: the arrival cost as an EKF step linearised at
        the smoothed ``s``, the first measurement and force dropped. False if it broke down."""
        M, T, zf, r = self._M, self._T, self._zf, self._r
        measured = bool(self._measured[0])
        M[...] = self.P_bar_inv
        if measured:
            M.flat[: 6 * _N : _N + 1] += self.Rinv  # + H^T R^-1 H
        if not _spd_inverse(M, T):  # T = P(i|i) of the arrival cost's own filter
            return False
        if measured:  # its filtered mean z(i|i) = s_bar + T H^T R^-1 (y_i - H s_bar)
            self._residual(self._y[0], self.s_bar, r)
            r *= self.Rinv
            np.matmul(T[:, :6], r, out=zf)
            zf += self.s_bar
        else:  # no y_i: the prior itself
            zf[:] = self.s_bar
        # propagated through f linearised at the smoothed s: f(s) + F (z(i|i) - s)
        zf -= self.s
        F = self._propagate(self.s, self._tau[0], self.s_bar)
        self.s[:] = self.s_bar  # warm start: the shifted solution f(s)
        self.s_bar += F @ zf
        np.matmul(F, T, out=M)
        np.matmul(M, F.T, out=T)
        T.flat[:: _N + 1] += self.Q
        np.add(T, T.T, out=M)
        M *= 0.5
        if not _spd_inverse(M, self.P_bar_inv):
            return False
        self._y[:-1] = self._y[1:]
        self._tau[:-1] = self._tau[1:]
        self._measured[:-1] = self._measured[1:]
        self.n -= 1
        return True

    @staticmethod
    def _residual(y: Array, z: Array, out: Array) -> None:
        """``out <- y - H z``, the angle components wrapped to [-pi, pi)."""
        np.subtract(y, z[:6], out=out)
        for a in (3, 4, 5):
            out[a] = (out[a] + math.pi) % _TWO_PI - math.pi

    def push(self, y: Array | None, tau: Array | None) -> None:
        """Add ``y(k)`` (None: no measurement at k, a sensor dropout; the step then only
        carries the model) and ``tau_{k-1}`` (None at k = 0) to the window and solve."""
        if tau is not None:
            self._tau[self.n - 1] = tau
        if self.n == self.W + 1 and not self._shift():
            self._fail()
            return
        self._measured[self.n] = y is not None
        if y is not None:
            self._y[self.n] = y
        self.n += 1
        self._solve()

    def _fail(self) -> None:
        self.z[:] = math.nan
        self.P[...] = math.nan
        self.gn_step = self.cost = math.nan

    def _solve(self) -> None:
        n, s = self.n, self.s
        Sens, H, g, zj, zp, ds = self._Sens, self._Hgn, self._g, self._zj, self._zp, self._ds
        Jn, en = self._J[: 6 * n], self._e[: 6 * n]  # stacked R^-1/2 H S_j and R^-1/2 (y_j - H z_j)
        vcs = self._vcs[:n]
        for _ in range(self.iterations):
            # the window's rollout from s (compiled, one call) and its residuals (kernels.py)
            kernels.current_sequence(s[12:], self.a_c, self.m_c, vcs)
            X, A, E = (self.model.trajectory(s[:12], self._tau[: n - 1], vcs[: n - 1]) if n > 1
                       else (self._X0, self._A0, self._E0))
            kernels.window_residuals(s, X, vcs, A, E, self.a_c, self._y[:n], self._measured[:n],
                                     self._Rsqrt, Jn, en, zj, Sens, self._Sn)
            # normal equations: H = P_bar^-1 + J^T J, g = P_bar^-1 (s - s_bar) - J^T e
            np.subtract(s, self.s_bar, out=zp)
            np.matmul(Jn.T, Jn, out=H)
            H += self.P_bar_inv
            gv = g[:, 0]
            np.matmul(self.P_bar_inv, zp, out=gv)
            cost = float(zp @ gv) + float(en @ en)
            gv -= Jn.T @ en
            _, sol, info = dposv(H, g, overwrite_a=False, overwrite_b=False)
            if info != 0 or not np.all(np.isfinite(sol)):
                self._fail()
                return
            np.negative(sol[:, 0], out=ds)
            s += ds
        # the window's last state after the last step (linear prediction) and its covariance
        self.z[:] = zj
        self.z += Sens @ ds
        T = self._T
        if not _spd_inverse(H, T):
            self._fail()
            return
        self.P[...] = Sens @ T @ Sens.T
        self.gn_step = float(np.linalg.norm(ds))
        self.cost = cost / n


class MheEstimator:
    """``estimator.kind: mhe``: :class:`Mhe` behind the estimator interface (the prior, ``R``
    and ``Q`` exactly as :class:`~rovtrack.estimation.ekf.EkfEstimator`'s)."""

    def __init__(self, cfg: MheConfig, F: Array, model: StepModel | None = None) -> None:
        self.cfg = cfg
        self.F = np.array(F, dtype=np.float64)
        self._model = model

    def reset(self, setup: Setup, y0: Array) -> Estimate:
        cfg = self.cfg
        self._vehicle = setup.vehicle
        # initial: measurement: an uninformative pose prior (1e6 R) updated with y(0)
        p = Prior.of(cfg, self.F, setup, y0, self._model, pose_var_scale=1e6)
        self.mhe = Mhe(p.model, p.R, cfg.process_covariance(setup.dt), p.a_c, p.m_c, p.z0, p.P0,
                       cfg.window, cfg.iterations)
        self.mhe.push(np.asarray(y0, dtype=np.float64), None)
        return self._estimate()

    def make_step(self, t: float, y: Array | None, tau_prev: Array) -> Estimate:
        """``y = None`` (a sensor dropout): that step enters the window without a residual."""
        self.mhe.push(None if y is None else np.asarray(y, dtype=np.float64),
                      np.asarray(tau_prev, dtype=np.float64))
        return self._estimate()

    def _estimate(self) -> Estimate:
        m = self.mhe
        return Estimate(m.z[:12].copy(), self._vehicle.nu_c_body(m.z[:6], m.z[12:]), m.P.copy(),
                        {"gn_step": m.gn_step, "cost": m.cost})
