"""The tracking floor under an increment bound: a lower bound on the mean-square position
tracking error of any causal controller whose force increments obey ``|h_i| <= h_max,i``
(issue 8, docs/improved.md "The tracking floor with the increment bound").

The tracking floor of :mod:`.crb` lets the force be anything; the paper's controller and
``ltv_mpc`` change it by a bounded increment a step (eq 51: ``tau_k = tau_{k-1} + h_k``). Along a
nominal run (the reference perfectly tracked with the seed's current, :func:`nominal`), in
deviations ``xi = [dx (12); dv_c (3); dtau (6)]`` and with the control ``u_k = h_k - (tau_k -
tau_{k-1})`` of the nominal force::

    xi_{k+1} = At_k xi_k + Bt_k u_k,   At = [[A, E, B], [0, I, 0], [0, 0, I]],  Bt = [B; 0; I]
    y_k      = [I_6 0] xi_k + v_k,     v_k ~ N(0, R),  R = diag(F^2)

(``A, B, E`` the exact model's Jacobians, :class:`~rovtrack.model.exact.ExactModel`; the current
as the CRB models it (the random spiral's: an unknown constant with the prior of its
distribution; ``Q`` its process noise where it has some), or known; the start known to
``P0_KNOWN`` as in :mod:`.crb`; ``tau(-1)`` known). A causal policy chooses ``u_k`` from
``y_0..y_k`` (the filter form). ``|h| <= h_max`` gives ``E u_{k,i}^2 <= c_i = (h_max,i +
max_k |tau_k,i - tau_{k-1},i|)^2`` at every step. With the window ``W`` (``t >= t_start``,
``n_W`` of the ``n`` steps) and ``J_e = 1/n_W sum_{k in W} E |dp_k|^2``, for every ``rho >= 0``
and every such policy (weak duality)::

    J_e  >=  J_e + 1/n_W sum_i rho_i (sum_k E u_{k,i}^2 - (n-1) c_i)  >=  G(rho) - (n-1)/n_W rho . c

with ``G(rho)`` the least ``J_e + 1/n_W sum_k E u_k^T diag(rho) u_k`` over causal policies: a
linear-quadratic-Gaussian problem, solved by the Kalman filter (the CRB's own recursion) and
the finite-horizon LQR of ``Q_k = [k in W] / n_W`` on the position and ``R = diag(rho) / n_W``
(certainty equivalence). The dual ``g(rho) = G(rho) - (n-1)/n_W rho . c`` is concave with
gradient ``1/n_W (sum_k E u_k^2 - (n-1) c)`` (the envelope theorem), maximised over ``rho >= 0``
by L-BFGS-B; any ``rho`` gives a valid, if weaker, bound (an unconverged maximisation too).
``sqrt(max g)`` bounds the RMS tracking error over the window on the linearised model, whatever
the controller's structure (the bound is strict there; the linearisation is the approximation,
as for the CRB: it covers controllers that stay near the nominal, attitude included; one that
tilts the vehicle well away from the reference's attitude moves the linearisation). At the
maximiser the LQG policy meets the constraints in mean square and its error is Gaussian:
``mean``, the window mean of ``E |N(0, P_pos)|`` of its position error
(:func:`~rovtrack.study.crb.gaussian_norm_mean`), is the proxy set beside a measured
``err_mean`` (like the CRB's ``mean``: not strict for every error distribution).

Two readings of the current: ``unknown`` (its distribution's prior; a Bayesian bound, which holds
on average over the current's draws and the noise, as the CRB of :mod:`.crb`) and ``known`` (the
estimator told the seed's current: lower, but a bound on the expected error over the noise for
that current itself, since knowing the current can only help). Either is an expectation: one
run's realised error scatters about it (the CRB's per-seed ratios run 0.65-1.4, docs/improved.md).

``E u^2 <= h_max^2`` is all that is used of the hard bound (a policy at the bound on every step
meets it with equality), so the floor is a weak form of the bound's cost: a bound, not an
estimate of what a bounded controller attains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import minimize

from rovtrack._types import Array, arr
from rovtrack.config.scenario import Scenario
from rovtrack.model.exact import ExactModel
from rovtrack.model.vehicle import RovModel
from rovtrack.study.crb import (
    P0_KNOWN,
    R_FLOOR,
    crb_covariances,
    current_model,
    gaussian_norm_mean,
    predicted_covariances,
)
from rovtrack.study.sine_mode import reference_along

#: prior information on the known previous force ``tau(-1)`` [1/N^2, 1/(N m)^2]
TAU_KNOWN = 1.0 / R_FLOOR


@dataclass(frozen=True)
class LinearRun:
    """A linear-Gaussian run in the increment form above: ``At (n-1, nz, nz)``, ``Bt (n-1, nz,
    m)`` the transitions of steps ``0..n-2``, ``H (ny, nz)``, ``R (ny, ny)``, ``J0 (nz, nz)`` the
    prior information (diagonal, may be huge where a state is known), ``pos`` the indices of the
    tracked position in ``xi``, ``window (n)`` the steps whose error counts, ``c (m)`` the bound
    on ``E u_{k,i}^2`` at every step, ``Q (n-1, nz, nz)`` the process noise of each transition
    (None: none)."""

    At: Array
    Bt: Array
    H: Array
    R: Array
    J0: Array
    pos: tuple[int, ...]
    window: NDArray[np.bool_]
    c: Array
    Q: Array | None = None


@dataclass(frozen=True)
class Lqg:
    """The LQG policy of one ``rho`` on a :class:`LinearRun`: ``J_e`` the window's mean-square
    position error [m^2], ``u2 (m)`` the sum over the steps of ``E u_{k,i}^2``, ``P_pos (n, p, p)``
    the covariance of the position error at every step (filter error plus the estimate's
    spread under the policy), ``dual`` ``g(rho)`` and ``grad`` its gradient."""

    J_e: float
    u2: Array
    P_pos: Array
    dual: float
    grad: Array
    L: Array


@dataclass(frozen=True)
class IncrementFloor:
    """The floor of one run: ``rms`` ``sqrt(max g)`` [m], a lower bound on the window's RMS
    position error of any controller within the increment bound; ``mean`` the mean-norm proxy of
    the maximising policy [m]; ``rms_free`` / ``mean_free`` the same with no bound (``rho`` ->
    0: the one-step-ahead floor of :mod:`.crb`); ``rho (m)`` the maximiser; ``u_rms (m)`` the
    maximising policy's RMS increment deviation against ``sqrt(c)``; ``converged``."""

    rms: float
    mean: float
    rms_free: float
    mean_free: float
    rho: Array
    u_rms: Array
    sqrt_c: Array
    converged: bool


class _Filter:
    """The run's filter covariances (independent of the policy): ``P(k|k)`` and
    ``M_k = P(k+1|k) - P(k+1|k+1)``, the spread the estimate gains from ``y(k+1)``, and the
    estimate's spread at the start, ``P_prior - P(0|0)``."""

    def __init__(self, run: LinearRun) -> None:
        Q = np.zeros(run.At.shape[1:]) if run.Q is None else run.Q
        self.P = crb_covariances(run.At, Q, run.H, run.R, run.J0)
        self.M = predicted_covariances(run.At, Q, self.P)[1:] - self.P[1:]
        self.S0 = np.linalg.inv(run.J0) - self.P[0]


def lqg(run: LinearRun, rho: Array, flt: _Filter | None = None) -> Lqg:
    """The LQG policy for ``rho (m) > 0`` (finite-horizon LQR backwards, then the joint
    covariance forwards) and the dual ``g(rho)`` at it."""
    flt = _Filter(run) if flt is None else flt
    At, Bt = run.At, run.Bt
    n, nz = len(At) + 1, At.shape[1]
    nw = max(int(run.window.sum()), 1)
    pos = list(run.pos)
    Q = np.zeros((nz, nz))
    Q[pos, pos] = 1.0 / nw
    R = np.diag(np.asarray(rho, dtype=np.float64) / nw)
    L = np.zeros((n - 1, Bt.shape[2], nz))
    Acl = np.zeros((n - 1, nz, nz))  # the closed loop A - B L of each step
    S = Q * run.window[n - 1]
    for k in range(n - 2, -1, -1):
        SB = S @ Bt[k]
        L[k] = np.linalg.solve(R + Bt[k].T @ SB, SB.T @ At[k])
        Acl[k] = At[k] - Bt[k] @ L[k]
        S = Q * run.window[k] + At[k].T @ S @ Acl[k]
        S = 0.5 * (S + S.T)
    Sig = flt.S0
    P_pos = np.empty((n, len(pos), len(pos)))
    u2 = np.zeros(Bt.shape[2])
    for k in range(n):
        P_pos[k] = (flt.P[k] + Sig)[np.ix_(pos, pos)]
        if k == n - 1:
            break
        LS = L[k] @ Sig
        u2 += np.einsum("ij,ij->i", LS, L[k])
        Sig = Acl[k] @ Sig @ Acl[k].T + flt.M[k]
        Sig = 0.5 * (Sig + Sig.T)
    J_e = float(np.trace(P_pos[run.window], axis1=1, axis2=2).sum() / nw)
    rho = np.asarray(rho, dtype=np.float64)
    slack = u2 - (n - 1) * run.c
    return Lqg(J_e=J_e, u2=u2, P_pos=P_pos, dual=J_e + float(rho @ slack) / nw, grad=slack / nw, L=L)


def _mean_norm(P_pos: Array, window: NDArray[np.bool_]) -> float:
    return float(np.mean([gaussian_norm_mean(p) for p in P_pos[window]]))


def increment_floor(run: LinearRun, rho_free: float = 1e-9, max_iter: int = 200) -> IncrementFloor:
    """Maximise the dual over ``rho >= 0`` (in the scaled variables ``theta_i = rho_i c_i /
    J_free``, ``J_free`` the unbounded floor's mean square, ``theta >= rho_free``), see the module
    docstring. The unbounded floor is the LQG policy of ``rho_i = rho_free |B_pos,i|^2`` (the
    mean one-step effect of increment ``i`` on the position): ``rho -> 0``."""
    if not np.all(np.isfinite(run.c)):
        raise ValueError("increment_floor needs a finite bound on every increment (c)")
    flt = _Filter(run)
    m = run.Bt.shape[2]
    n = len(run.At) + 1
    # rho -> 0: a weight rho_free times what an increment does to the position in one step
    b2 = np.mean(np.sum(run.Bt[:, list(run.pos)] ** 2, axis=1), axis=0)
    free = lqg(run, rho_free * np.maximum(b2, 1e-300), flt)
    J_free = max(free.J_e, 1e-300)
    scale = J_free / np.maximum(run.c, 1e-300)

    def f(theta: Array) -> tuple[float, Array]:
        r = lqg(run, np.maximum(theta, rho_free) * scale, flt)
        return -r.dual / J_free, -r.grad * scale / J_free

    res = minimize(f, np.ones(m), jac=True, method="L-BFGS-B",
                   bounds=[(rho_free, None)] * m, options={"maxiter": max_iter})
    rho = np.maximum(res.x, rho_free) * scale
    best = lqg(run, rho, flt)
    return IncrementFloor(
        rms=math.sqrt(max(best.dual, 0.0)), mean=_mean_norm(best.P_pos, run.window),
        rms_free=math.sqrt(free.J_e), mean_free=_mean_norm(free.P_pos, run.window),
        rho=rho, u_rms=np.sqrt(best.u2 / (n - 1)), sqrt_c=np.sqrt(run.c), converged=bool(res.success),
    )


def nominal(s: Scenario, v_c: Array) -> tuple[Array, Array]:
    """``(x_ref (n, 12), tau_ff (n, 6))``: the reference perfectly tracked with the inertial
    current ``v_c``, ``n = s.sim.n_steps`` (:func:`~rovtrack.study.sine_mode.reference_along`)."""
    t = np.arange(s.sim.n_steps, dtype=np.float64) * s.sim.dt
    return reference_along(s, t, v_c)


def linear_run(
    s: Scenario, v_c: Array, h_max: Array, *, t_start: float = 30.0,
    current: Literal["unknown", "known"] = "unknown", x: Array | None = None, tau: Array | None = None,
) -> LinearRun:
    """The increment-form :class:`LinearRun` of scenario ``s`` along ``x (n, 12)`` with the
    forces ``tau (n, 6)`` (default :func:`nominal`) and the inertial current ``v_c`` (3):
    the plant's own step linearised there, ``R = diag(F^2)``, the known start, the current as
    the scenario models it (``unknown``: its states, transition, process noise and prior from
    :func:`rovtrack.study.crb.current_model`, as the CRB's) or ``known``; ``h_max (6)`` the
    increment bound."""
    vc = np.asarray(v_c, dtype=np.float64)
    if x is None or tau is None:
        x, tau = nominal(s, vc)
    n, dt = len(x), s.sim.dt
    em = ExactModel(RovModel(s.truth_vehicle, restoring=s.restoring_on), dt,
                    s.plant.integrator, s.plant.substeps, s.plant.dynamics)
    cm = current_model(s, current, dt)
    nc = 3 if cm["state"] else 0
    nz = 12 + nc + 6
    it = slice(12 + nc, nz)
    At = np.zeros((n - 1, nz, nz))
    Bt = np.zeros((n - 1, nz, 6))
    Q = np.zeros((n - 1, nz, nz))
    for k in range(n - 1):
        _, A, B, E = em.step(x[k], tau[k], vc)
        At[k, :12, :12] = A
        At[k, :12, it] = B
        if nc:
            At[k, :12, 12:15] = E
            At[k, 12:15, 12:15] = np.diag(cm["a"])
            Q[k, 12:15, 12:15] = np.diag(cm["q"])
        elif cm["sigma2"] is not None:  # a white current: noise on x
            Q[k, :12, :12] = (E * cm["sigma2"]) @ E.T
        At[k, it, it] = np.eye(6)
        Bt[k, :12] = B
        Bt[k, it] = np.eye(6)
    H = np.zeros((6, nz))
    H[:, :6] = np.eye(6)
    R = np.diag(np.maximum(arr(s.noise.F) ** 2, R_FLOOR))
    J0 = np.zeros(nz)
    J0[:12] = 1.0 / P0_KNOWN
    if nc:
        J0[12:15] = cm["J"]
    J0[it] = TAU_KNOWN
    dtau = np.abs(np.diff(tau, axis=0)).max(axis=0) if n > 1 else np.zeros(6)
    c = (np.asarray(h_max, dtype=np.float64) + dtau) ** 2
    window = np.arange(n) * dt >= t_start - 1e-9
    return LinearRun(At=At, Bt=Bt, H=H, R=R, J0=np.diag(J0), pos=(0, 1, 2), window=window, c=c, Q=Q)
