"""``estimator.kind: ekf``: an extended Kalman filter on the plant's own discretisation.

Not the paper's filter (that is :mod:`rovtrack.estimation.eskf`): a textbook EKF in *filter*
form (``y(k)`` enters the estimate returned at step k), on the truth plant's exact step
(:class:`~rovtrack.model.exact.ExactModel`: RK4 or Euler with the plant's sub-steps and form,
CasADi-AD Jacobians), with the current as three inertial-frame states.

State ``z = [x (12); v_c (3)]``: ``x = [eta; nu]``, ``v_c`` the inertial current over the step
(the plant holds it constant over ``[t_k, t_{k+1})``). Step k (``make_step(t_k, y_k,
tau_{k-1})``)::

    predict   x(k|k-1)  = f(x(k-1|k-1), tau_{k-1}, v_c(k-1|k-1))        the exact step
              v_c(k|k-1) = m + a (v_c(k-1|k-1) - m)       (a = 1, m = 0: random walk)
              P(k|k-1)  = F P F^T + Q,   F = [[A, E], [0, a I_3]]     A = df/dx, E = df/dv_c
    update    nu = y_k - H z(k|k-1)      (H = [I_6, 0]; angle components wrapped to [-pi, pi))
              S  = H P H^T + R,  K = P H^T S^-1   (one 6x6 Cholesky solve)
              z(k|k) = z(k|k-1) + K nu
              P(k|k) = (I - K H) P (I - K H)^T + K R K^T                 (Joseph form)

and it returns ``x(k|k)``, the body-frame current ``R(eta)^T v_c`` (eq 16, angular part 0),
the full 15x15 ``P(k|k)`` (its leading 12x12 block is the covariance of ``x``: the loop logs
the NEES against the truth from it, an offline diagnostic never fed back) and
``info = {"nis": nu^T S^-1 nu}`` (6 degrees of freedom when the filter is consistent).

``Q = blkdiag(q_pose, q_nu, q_c) dt``: the pose and velocity entries are variance *rates*
(per second); the current's is ``current_q dt`` (random walk) or ``sigma^2 (1 - a^2)`` with
``a = exp(-dt / time_constant)`` (Gauss-Markov, the exact discretisation of the truth's
``current.kind: gauss_markov``).

The model is injectable: :class:`Ekf` takes any object with ``step(x, tau, v_c) -> (x+, A,
B, E)`` (12, 12x12, 12x6, 12x3; the tests pass a linear model).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Literal, Protocol

import numpy as np
from pydantic import BaseModel, Field

from rovtrack._types import STRICT, Array, NonNegVec3, NonNegVec6, PosVec6, Vec3, _broadcast, arr
from rovtrack.estimation import kernels
from rovtrack.estimation.base import Estimate
from rovtrack.model.exact import ExactModel
from rovtrack.model.setup import Setup

_Pos = Annotated[float, Field(gt=0)]
PosVec15 = Annotated[list[_Pos], _broadcast(15), Field(min_length=15, max_length=15)]

#: pose (0.01 m, 0.01 rad), velocity (0.01 m/s, 0.01 rad/s), current (0.3 m/s) standard deviations
_P0_DEFAULT = [1e-4] * 6 + [1e-4] * 6 + [0.09] * 3


class EkfConfig(BaseModel):
    """EKF on the plant's exact step, inertial current states, Joseph update (docs/ekf.md).

    Not in the paper: filter form (``y(k)`` enters the estimate at k), the plant's own
    integrator, sub-steps and form, ``R`` from the scenario's ``noise.F``."""

    model_config = STRICT
    kind: Literal["ekf"] = "ekf"
    q_pose: NonNegVec6 = Field(
        default=[0.0] * 6,
        description="process noise on the pose, variance rate per second (Q = q dt per step) "
        "[m^2/s, rad^2/s]",
    )
    q_nu: NonNegVec6 = Field(
        default=[1e-6] * 6,
        description="process noise on the body velocity, variance rate per second (Q = q dt per "
        "step) [(m/s)^2/s, (rad/s)^2/s]",
    )
    current_model: Literal["random_walk", "gauss_markov"] = Field(
        default="random_walk",
        description="the filter's model of the inertial current: random_walk (v+ = v + w) or "
        "gauss_markov (v+ = m + a (v - m) + w, a = exp(-dt / current_time_constant))",
    )
    current_q: NonNegVec3 = Field(
        default=[1e-7] * 3,
        description="random_walk: variance rate of the current per second (Q = q dt per step) "
        "[(m/s)^2/s]",
    )
    current_sigma: NonNegVec3 = Field(
        default=[0.3] * 3, description="gauss_markov: stationary standard deviation of the current [m/s]"
    )
    current_time_constant: float = Field(
        default=60.0, gt=0, description="gauss_markov: correlation time of the current [s]"
    )
    current_mean: Vec3 = Field(
        default=[0.0] * 3, description="gauss_markov: mean current the model reverts to [m/s]"
    )
    R: PosVec6 | None = Field(
        default=None,
        description="measurement covariance diagonal [m^2, rad^2]; default (null): the "
        "scenario's noise.F squared, diag(F^2), floored at R_floor",
    )
    R_floor: float = Field(
        default=1e-6, gt=0,
        description="lower bound of the default R's entries (R must be > 0: clean scenarios "
        "have F = 0) [m^2, rad^2]",
    )
    P0: PosVec15 = Field(
        default=_P0_DEFAULT,
        description="diagonal of the prior covariance before y(0): [pose (m^2, rad^2), "
        "velocity ((m/s)^2, (rad/s)^2), inertial current ((m/s)^2)]; with initial: "
        "measurement the pose entries are not used",
    )
    initial: Literal["initial", "measurement"] = Field(
        default="initial",
        description="prior of the first estimate: 'initial' the scenario's known start, pose "
        "and velocity (initial.eta, initial.nu), updated with y(0); 'measurement' the pose "
        "y(0) with covariance R (y(0) used once) and zero velocity; the current starts at 0 "
        "either way",
    )

    def measurement_covariance(self, F: Array) -> Array:
        """The diagonal of ``R`` (6): the override, else ``max(F^2, R_floor)``."""
        if self.R is not None:
            return arr(self.R)
        return np.maximum(np.square(np.asarray(F, dtype=np.float64)), self.R_floor)

    def current_transition(self, dt: float) -> tuple[Array, Array, Array]:
        """``(a (3), m (3), q (3))``: ``v+ = m + a (v - m) + w``, ``w ~ N(0, diag(q))`` per step."""
        if self.current_model == "random_walk":
            return np.ones(3), np.zeros(3), arr(self.current_q) * dt
        a = math.exp(-dt / self.current_time_constant)
        sigma = arr(self.current_sigma)
        return np.full(3, a), arr(self.current_mean), sigma**2 * (1.0 - a * a)

    def process_covariance(self, dt: float) -> Array:
        """Diagonal of ``Q`` per step (15)."""
        return np.concatenate([arr(self.q_pose) * dt, arr(self.q_nu) * dt, self.current_transition(dt)[2]])


class StepModel(Protocol):
    """What the filters need of a model: one control period and its Jacobians (the EKF), and
    ``N`` of them in one call (the moving-horizon estimator's window)."""

    def step(self, x: Array, tau: Array, v_c: Array) -> tuple[Array, Array, Array, Array]: ...

    def trajectory(self, x0: Array, taus: Array, v_cs: Array) -> tuple[Array, Array, Array]:
        """``(X (N, 12), A (N, 12, 12), E (N, 12, 3))``: :meth:`step` ``N`` times from ``x0``
        under ``taus (N, 6)`` and ``v_cs (N, 3)``, its states ``x_1..x_N`` and Jacobians."""
        ...


class Ekf:
    """The filter on ``z = [x (12); v_c (3)]`` with an injectable ``model``.

    Parameters
    ----------
    model
        ``step(x, tau, v_c) -> (x+, A, B, E)``; results may be buffers (read before the next call).
    R
        Measurement covariance diagonal (6), > 0.
    Q
        Process covariance per step (15, diagonal).
    a_c, m_c
        Current transition ``v+ = m_c + a_c (v - m_c)`` (3 each).
    z0, P0
        Initial state (15) and covariance (15x15).

    ``z`` and ``P`` are the filter's buffers, updated in place; every other array is scratch
    allocated once (no allocation per step besides what numpy's and LAPACK's wrappers make).
    """

    def __init__(
        self, model: StepModel, R: Array, Q: Array, a_c: Array, m_c: Array, z0: Array, P0: Array
    ) -> None:
        self.model = model
        self.R = np.array(R, dtype=np.float64)
        self.q = np.array(Q, dtype=np.float64)  # the diagonal of Q
        self.a_c = np.array(a_c, dtype=np.float64)
        self.m_c = np.array(m_c, dtype=np.float64)
        self.z = np.array(z0, dtype=np.float64)
        self.P = np.array(P0, dtype=np.float64)
        n = 15
        self._T = np.zeros((n, n))  # scratch n x n
        self._IKH = np.zeros((n, n))
        self._Kt = np.zeros((6, n))
        self._Lc = np.zeros((6, 6))
        self._innov = np.zeros(6)
        self._sn = np.zeros(6)
        self.nis = math.nan

    @property
    def Q(self) -> Array:
        """The process covariance per step (15x15, diagonal)."""
        return np.diag(self.q)

    def predict(self, tau: Array) -> None:
        """``z(k|k-1)``, ``P(k|k-1)`` from ``z(k-1|k-1)``, ``P(k-1|k-1)`` and ``tau_{k-1}``."""
        z = self.z
        xn, A, _, E = self.model.step(z[:12], tau, z[12:])
        kernels.predict(z, xn, self.P, A, E, self.a_c, self.m_c, self.q, self._T)  # F P F^T + Q

    def update(self, y: Array) -> float:
        """``z(k|k)``, ``P(k|k)`` (Joseph form) from the prediction and ``y(k)``; returns the NIS."""
        self.nis = kernels.joseph_update(self.z, self.P, np.asarray(y, dtype=np.float64), self.R,
                                        self._innov, self._Kt, self._Lc, self._sn, self._T, self._IKH)
        return self.nis

    def step(self, y: Array, tau: Array) -> float:
        """Predict with ``tau_{k-1}``, update with ``y(k)``; returns the NIS."""
        self.predict(tau)
        return self.update(y)


@dataclass(frozen=True)
class Prior:
    """What a filter on ``z = [x; v_c]`` starts from (:class:`EkfEstimator`, and the
    moving-horizon estimator's arrival cost): its step model, ``R``, the current transition
    ``v+ = m_c + a_c (v - m_c)``, and the prior ``z0, P0`` of ``z(t_0)`` before ``y(0)``."""

    model: StepModel
    R: Array
    a_c: Array
    m_c: Array
    z0: Array
    P0: Array

    @classmethod
    def of(cls, cfg: EkfConfig, F: Array, setup: Setup, y0: Array, model: StepModel | None,
           pose_var_scale: float) -> Prior:
        """``model``: the plant's exact step unless injected; ``R`` from ``cfg`` and ``F``;
        ``z0[:12]`` the known start ``setup.x0`` (pose and velocity), or with ``cfg.initial ==
        "measurement"`` the pose ``y0`` with variances ``pose_var_scale * R`` and zero velocity."""
        if model is None:
            model = ExactModel(setup.vehicle, setup.dt, setup.integrator, setup.substeps, setup.dynamics)
        R = cfg.measurement_covariance(F)
        a_c, m_c, _ = cfg.current_transition(setup.dt)
        z0 = np.zeros(15)
        P0 = np.diag(arr(cfg.P0))
        if cfg.initial == "measurement":
            z0[:6] = np.asarray(y0, dtype=np.float64)
            P0[:6, :6] = np.diag(R) * pose_var_scale
        else:  # the known start: a vehicle that starts moving is known to (initial.nu)
            z0[:12] = setup.x0[:12]
        return cls(model, R, a_c, m_c, z0, P0)


class EkfEstimator:
    """``estimator.kind: ekf``: :class:`Ekf` behind the estimator interface.

    ``F`` is the scenario's ``noise.F`` (the registry passes it: a config section cannot see
    the scenario), used for the default ``R = diag(F^2)``. ``model`` optionally replaces the
    plant's exact step (any :class:`StepModel`; the tests inject a linear one).
    """

    def __init__(self, cfg: EkfConfig, F: Array, model: StepModel | None = None) -> None:
        self.cfg = cfg
        self.F = np.array(F, dtype=np.float64)
        self._model = model

    def reset(self, setup: Setup, y0: Array) -> Estimate:
        cfg = self.cfg
        self._vehicle = setup.vehicle
        # initial: measurement: an uninformative pose prior (R) updated with y(0)
        y0 = np.asarray(y0, dtype=np.float64)
        p = Prior.of(cfg, self.F, setup, y0, self._model, pose_var_scale=1.0)
        self.filter = Ekf(p.model, p.R, cfg.process_covariance(setup.dt), p.a_c, p.m_c, p.z0, p.P0)
        if cfg.initial == "measurement":
            return self._estimate({})
        return self._estimate({"nis": self.filter.update(y0)})

    def make_step(self, t: float, y: Array | None, tau_prev: Array) -> Estimate:
        """``y = None`` (a sensor dropout): the prediction ``z(k|k-1)``, ``P(k|k-1)`` alone
        (NIS NaN)."""
        if y is None:
            self.filter.predict(tau_prev)
            return self._estimate({"nis": math.nan})
        return self._estimate({"nis": self.filter.step(y, tau_prev)})

    def _estimate(self, info: dict[str, float]) -> Estimate:
        z = self.filter.z
        return Estimate(z[:12].copy(), self._vehicle.nu_c_body(z[:6], z[12:]), self.filter.P.copy(), info)
