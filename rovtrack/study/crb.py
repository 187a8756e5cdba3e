"""The estimation and tracking floors of a run: the causal (filtering) Cramer-Rao bound on the
position estimation error, and its one-step-ahead form, a bound on the tracking error of any
causal controller; both from the run's own true trajectory (docs/ekf.md).

The world of a run is ``z_{k+1} = f(z_k, tau_k) + w_k``, ``y_k = H z_k + v_k`` with the exact
model ``f`` (:class:`~rovtrack.model.exact.ExactModel`: the plant's own step), the applied
``tau`` known, ``v_k ~ N(0, R)``, ``R = diag(F^2)`` (the scenario's ``noise.F``) and ``w_k``
what the current model leaves random. For additive Gaussian noise the posterior CRB
recursion of Tichavsky, Muravchik and Nehorai (IEEE TSP 46(5), 1998, eqs 21-22 with
``D11 = F^T Q^-1 F``, ``D12 = -F^T Q^-1``, ``D22 = Q^-1 + H^T R^-1 H``) is, by the matrix
inversion lemma, the information filter::

    J_0     = J_prior + H^T R^-1 H
    J_{k+1} = (Q_k + F_k J_k^-1 F_k^T)^-1 + H^T R^-1 H

with ``F_k = dz_{k+1}/dz_k`` evaluated along the TRUE trajectory (the expectations of the
PCRB replaced by their value on the run: the usual approximation for a single trajectory).
``J_k^-1`` bounds the covariance of any estimate of ``z_k`` from ``y_0..y_k`` (the filter form
of ``estimator.kind: ekf``). ``Q`` may be singular (zero process noise on ``x``: the model is
exact and ``tau`` known); :func:`crb_covariances` computes ``J_k^-1`` as the equal Kalman
covariance recursion (numerically safe where ``J`` grows without bound).

State and process noise from the scenario's ``current:`` (``current="unknown"``, the default:
an estimator that does not know the current):

* ``none``, ``constant``: the current is an unknown constant: three states, no process noise,
  an uninformative prior (``eps``);
* ``random``, ``resample: run``: a constant drawn from ``N(mean, sigma^2)``: three states, no
  process noise, prior information ``1/sigma^2`` (the truth's distribution);
* ``random``, ``resample: step``: white: no current state; ``Q_k = E_k diag(sigma^2) E_k^T``
  on ``x`` (``E_k = dx_{k+1}/dv_c``);
* ``gauss_markov``: three states, ``v+ = m + a (v - m) + w``, ``a = exp(-dt/T)``, ``Q = sigma^2
  (1 - a^2)``, stationary prior ``1/sigma^2``.

``current="known"``: the current is known exactly (no current state, no process noise).

Two priors on ``x(t_0)``: ``unknown`` (``J_prior = 0`` on the pose, ``eps`` on the velocity and
any uninformative current: the first measurement alone fixes the pose) and ``known``: the
scenario's start ``setup.x0`` with a small covariance ``P0`` (default :data:`P0_KNOWN`:
1e-4 m, rad, m/s, rad/s standard deviations, the limit of an exactly known start). The
``known`` bound is a Bayesian one: it holds on average over ``x(t_0) ~ N(x0, P0)``; a filter
started exactly at the true ``x0`` (as every rovtrack run starts) with a larger ``P0`` than
the bound's is not bound by it while its prior dominates.

What is reported of the 3x3 position block ``P_p`` of ``J_k^-1``:

* ``rms``: ``sqrt(trace P_p)``: a strict lower bound on the RMS position error
  ``sqrt(E |e_p|^2)``;
* ``mean``: ``E |e|`` for ``e ~ N(0, P_p)`` (closed form, :func:`gaussian_norm_mean`): the mean
  error norm an efficient estimator with Gaussian errors attains, the proxy set beside a
  measured mean error (``err`` of ``|x_hat - x|``). Not a strict bound on ``E |e_p|`` for every
  error distribution (the CRB bounds second moments); it is for a Gaussian error, the
  efficient estimator's.

**The tracking floor** (``track_*``). In the filter form the force ``tau_k`` is chosen from
``y_0..y_k`` and held over ``[t_k, t_{k+1})``, so the next position ``p_{k+1} = f_p(x_k, tau_k)``
is decided by data up to ``k``; the reference ``p_ref`` is known in advance. For any causal
controller ``c_k = p_ref(k+1) - E[p_{k+1} | y_0..y_k]`` is a function of those data, the cross
term of ``p_{k+1} - p_ref(k+1) = (p_{k+1} - E[p_{k+1} | y_0..y_k]) - c_k`` has zero mean, and::

    E |p_{k+1} - p_ref(k+1)|^2 >= E |p_{k+1} - E[p_{k+1} | y_0..y_k]|^2 >= trace P_p(k+1|k)

with ``P(k+1|k) = F_k J_k^-1 F_k^T + Q_k`` the bound on predicting ``z_{k+1}`` from ``y_0..y_k``
(the first term of the recursion above, :func:`predicted_covariances`). It is the estimation
floor plus what the state moves, unseen, in one control step: no controller acting at the
control rate tracks better, whatever its gains or bounds (bounds on ``tau`` or its increments
only raise the floor). On a linear model with unbounded ``tau`` acting on the position the
certainty-equivalent deadbeat controller attains it (tests/test_crb.py). Reported like the
estimation floor: ``track_rms`` a lower bound on the RMS tracking error, ``track_mean`` the
Gaussian mean-norm proxy set beside ``err_mean``; at ``k = 0`` (nothing decided the start) NaN.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

import numpy as np
from scipy.integrate import quad

from rovtrack._types import Array, arr
from rovtrack.config.scenario import Scenario
from rovtrack.experiment import resume
from rovtrack.model.currents import GaussMarkovCurrent, RandomCurrent
from rovtrack.model.exact import ExactModel
from rovtrack.model.vehicle import RovModel
from rovtrack.sim.log import SimLog, atomic_write

#: prior information on the directions nothing is known about before the data (velocity, an
#: unknown current) [1/(m/s)^2, 1/(rad/s)^2]: a regulariser, std 1000 m/s
EPS = 1e-6
#: the known start's prior variances (pose, velocity): 1e-4 m, rad, m/s, rad/s standard
#: deviations, the limit of a start known exactly (every run starts exactly at x0); the ekf's
#: default P0 (1e-4, i.e. 0.01 standard deviations) is the ``P0=`` argument to match its prior
P0_KNOWN = np.full(12, 1e-8)
#: variance floor of R where F = 0 (a clean scenario's bound is ~0) [m^2, rad^2]
R_FLOOR = 1e-12


def crb_covariances(
    F: Array | Sequence[Array], Q: Array | Sequence[Array], H: Array, R: Array, J_prior: Array
) -> Array:
    """The bounds ``J_k^-1`` (``n``, nz, nz), ``k = 0..n-1``, of the recursion above: ``F``
    and ``Q`` the ``n - 1`` transitions (arrays ``(n-1, nz, nz)``, or one ``Q`` for all), ``R``
    the measurement covariance (ny x ny), ``J_prior`` the prior information (may be singular
    where the first measurement fixes the state).

    Computed as its equal, the Kalman filter's covariance recursion (Joseph form) started at
    ``P_0 = (J_prior + H^T R^-1 H)^-1``: in information form ``J`` grows without bound in
    the directions the exact, noise-free dynamics contract (a damped velocity is known ever
    better from a known past), ``exp(2 t / T)`` for a damping time ``T``, and inverting it
    fails after a few hundred steps; the covariance there simply decays."""
    F = np.asarray(F, dtype=np.float64)
    n = len(F) + 1
    Q = np.asarray(Q, dtype=np.float64)
    Qs = np.broadcast_to(Q, F.shape) if Q.ndim == 2 else Q
    P = np.linalg.inv(J_prior + H.T @ np.linalg.solve(R, H))
    P = 0.5 * (P + P.T)
    out = np.empty((n, *P.shape))
    out[0] = P
    eye = np.eye(len(P))
    for k in range(n - 1):
        P = F[k] @ P @ F[k].T + Qs[k]
        S = H @ P @ H.T + R
        K = np.linalg.solve(S, H @ P).T  # P H^T S^-1 (P, S symmetric)
        IKH = eye - K @ H
        P = IKH @ P @ IKH.T + K @ R @ K.T
        P = 0.5 * (P + P.T)
        out[k + 1] = P
    return out


def predicted_covariances(F: Array | Sequence[Array], Q: Array | Sequence[Array], P: Array) -> Array:
    """The one-step-ahead bounds ``P(k|k-1) = F_{k-1} P_{k-1} F_{k-1}^T + Q_{k-1}`` (``n``, nz,
    nz) from the filtered bounds ``P`` (``n``, nz, nz) of :func:`crb_covariances` and its
    ``n - 1`` transitions ``F``, ``Q``; row 0 (no data before the start) is NaN."""
    F = np.asarray(F, dtype=np.float64)
    Q = np.asarray(Q, dtype=np.float64)
    Qs = np.broadcast_to(Q, F.shape) if Q.ndim == 2 else Q
    out = np.full(P.shape, np.nan)
    if len(F):
        pred = F @ P[:-1] @ F.transpose(0, 2, 1) + Qs
        out[1:] = 0.5 * (pred + pred.transpose(0, 2, 1))
    return out


def gaussian_norm_mean(cov: Array) -> float:
    """``E |e|`` for ``e ~ N(0, cov)``, by the one-dimensional integral (for eigenvalues
    ``l_i`` of ``cov``, from ``|e| = (4 pi)^-1/2 int_0^inf (1 - exp(-s |e|^2)) s^-3/2 ds``)::

        E |e| = (4 pi)^-1/2 int_0^inf (1 - prod_i (1 + 2 l_i s)^-1/2) s^-3/2 ds

    (``sigma sqrt(2/pi)`` in one dimension, ``2 sigma sqrt(2/pi)`` for an isotropic 3-D
    Gaussian)."""
    lam = np.clip(np.linalg.eigvalsh(0.5 * (cov + cov.T)), 0.0, None)
    top = float(lam.max()) if lam.size else 0.0
    if top <= 0.0:
        return 0.0
    lam = lam / top

    def f(t: float) -> float:  # s = t^2: the integrand 2 (1 - prod) / t^2, finite at 0
        if t < 1e-4:
            return 2.0 * float(lam.sum())
        return 2.0 * (1.0 - float(np.prod(1.0 + 2.0 * lam * t * t)) ** -0.5) / (t * t)

    val = quad(f, 0.0, 1.0, limit=200)[0] + quad(f, 1.0, math.inf, limit=200)[0]
    return math.sqrt(top) * val / math.sqrt(4.0 * math.pi)


def current_model(scenario: Scenario, current: Literal["unknown", "known"], dt: float) -> dict[str, Any]:
    """How the current enters the bound: ``state`` (3 states or none), their transition
    ``a``, process variance ``q`` per step, prior information ``J``, or white ``sigma2`` on x."""
    c = scenario.current
    none = {"state": False, "a": None, "q": None, "J": None, "sigma2": None}
    if current == "known":
        return none
    if isinstance(c, RandomCurrent):
        sigma2 = arr(c.sigma) ** 2
        if c.resample == "step":
            return {**none, "sigma2": sigma2}
        J = np.where(sigma2 > 0, 1.0 / np.where(sigma2 > 0, sigma2, 1.0), 1.0 / R_FLOOR)
        return {"state": True, "a": np.ones(3), "q": np.zeros(3), "J": J, "sigma2": None}
    if isinstance(c, GaussMarkovCurrent):
        a = math.exp(-dt / c.time_constant)
        sigma2 = arr(c.sigma) ** 2
        J = np.where(sigma2 > 0, 1.0 / np.where(sigma2 > 0, sigma2, 1.0), 1.0 / R_FLOOR)
        return {"state": True, "a": np.full(3, a), "q": sigma2 * (1.0 - a * a), "J": J, "sigma2": None}
    # none, constant: an unknown constant
    return {"state": True, "a": np.ones(3), "q": np.zeros(3), "J": np.full(3, EPS), "sigma2": None}


def crb_series(
    log: SimLog, scenario: Scenario, *, prior: Literal["unknown", "known"] = "unknown",
    current: Literal["unknown", "known"] = "unknown", P0: Array | None = None,
    J_prior: Array | None = None,
) -> dict[str, Array]:
    """The bound at every logged step of ``log``: ``t`` (n), ``P_pos`` (n, 3, 3) the position
    block of ``J_k^-1``, ``rms`` (n) ``sqrt(trace P_pos)``, ``mean`` (n) ``E|N(0, P_pos)|``;
    the tracking floor ``track_P_pos``, ``track_rms``, ``track_mean`` (n), the same of the
    one-step-ahead ``P(k|k-1)`` (NaN at ``k = 0``).

    The trajectory is the log's true states ``x[0..n-1]``, forces ``tau`` and inertial
    current (the Jacobians of the exact model there); ``P0`` (12) the known-start variances
    (default :data:`P0_KNOWN`); ``J_prior`` (nz x nz, nz = 15 with current states, else 12)
    replaces the prior information of ``prior`` altogether (e.g. an estimator's own prior)."""
    n, dt = log.n, scenario.sim.dt
    em = ExactModel(RovModel(scenario.truth_vehicle, restoring=scenario.restoring_on), dt,
                    scenario.plant.integrator, scenario.plant.substeps, scenario.plant.dynamics)
    cm = current_model(scenario, current, dt)
    nz = 15 if cm["state"] else 12
    F = np.zeros((max(n - 1, 0), nz, nz))
    Q = np.zeros((max(n - 1, 0), nz, nz))
    for k in range(n - 1):
        _, A, _, E = em.step(log.x[k], log.tau[k], log.current[k, :3])
        F[k, :12, :12] = A
        if cm["state"]:
            F[k, :12, 12:] = E
            F[k, 12:, 12:] = np.diag(cm["a"])
            Q[k, 12:, 12:] = np.diag(cm["q"])
        elif cm["sigma2"] is not None:
            Q[k, :12, :12] = (E * cm["sigma2"]) @ E.T
    H = np.zeros((6, nz))
    H[:, :6] = np.eye(6)
    R = np.diag(np.maximum(arr(scenario.noise.F) ** 2, R_FLOOR))
    J0 = np.zeros((nz, nz))
    if prior == "known":
        J0[:12, :12] = np.diag(1.0 / np.asarray(P0_KNOWN if P0 is None else P0, dtype=np.float64))
    else:
        J0[6:12, 6:12] = EPS * np.eye(6)
    if cm["state"]:
        J0[12:, 12:] = np.diag(cm["J"])
    if J_prior is not None:
        J0 = np.array(J_prior, dtype=np.float64)
    P = crb_covariances(F, Q, H, R, J0) if n else np.zeros((0, nz, nz))
    P_pos = P[:, :3, :3]
    T_pos = predicted_covariances(F, Q, P)[:, :3, :3]
    return {
        "t": log.t[:n].copy(),
        "P_pos": P_pos,
        "rms": np.sqrt(np.trace(P_pos, axis1=1, axis2=2)),
        "mean": np.array([gaussian_norm_mean(p) for p in P_pos]),
        "track_P_pos": T_pos,
        "track_rms": np.sqrt(np.trace(T_pos, axis1=1, axis2=2)),
        "track_mean": np.array([math.nan] * min(n, 1) + [gaussian_norm_mean(p) for p in T_pos[1:]]),
    }


def window_means(series: dict[str, Array], t_start: float) -> dict[str, float]:
    """A :func:`crb_series` averaged over ``t >= t_start``: ``mean`` and ``track_mean`` the mean
    of the mean-norm proxies, ``rms`` and ``track_rms`` the root of the mean trace (NaN where the
    window is empty); the tracking floor from ``k = 1`` (nothing decided the start)."""
    w = series["t"] >= t_start - 1e-9
    wt = w & (np.arange(len(w)) > 0)
    out: dict[str, float] = {}
    for key, sel in (("", w), ("track_", wt)):
        any_ = bool(sel.any())
        out[f"{key}mean"] = float(np.mean(series[f"{key}mean"][sel])) if any_ else math.nan
        out[f"{key}rms"] = float(np.sqrt(np.mean(series[f"{key}rms"][sel] ** 2))) if any_ else math.nan
    return out


def crb_for_run(
    log: SimLog, scenario: Scenario, t_start: float = 30.0,
    current: Literal["unknown", "known"] = "unknown", P0: Array | None = None,
) -> dict[str, float]:
    """The run's bound beside its estimator's error, averaged over ``t >= t_start``.

    Keys: ``crb_mean_unknown`` / ``crb_rms_unknown`` (the initial state unknown),
    ``crb_mean_known`` / ``crb_rms_known`` (the known start, ``P0``), the tracking floor
    ``track_floor_mean_*`` / ``track_floor_rms_*`` (the module's docstring) with the same two
    priors, the log's own position estimation error ``|p_hat - p|``: ``est_err_mean``,
    ``est_err_rms``, and its tracking error ``|p_ref - p|`` at the same steps (``err_mean`` of
    the metrics but without the final state): ``track_err_mean``, ``track_err_rms``; ``t_start``.
    """
    out: dict[str, float] = {"t_start": t_start}
    n = log.n
    w = log.t[:n] >= t_start - 1e-9
    for prior in ("unknown", "known"):
        s = crb_series(log, scenario, prior=prior, current=current, P0=P0)
        m = window_means(s, t_start)
        out[f"crb_mean_{prior}"], out[f"crb_rms_{prior}"] = m["mean"], m["rms"]
        out[f"track_floor_mean_{prior}"], out[f"track_floor_rms_{prior}"] = m["track_mean"], m["track_rms"]
    for key, other in (("est_err", log.x_hat[:n, :3]), ("track_err", log.ref[:n, :3])):
        e = np.linalg.norm(other - log.x[:n, :3], axis=1)[w]
        out[f"{key}_mean"] = float(np.mean(e)) if e.size else math.nan
        out[f"{key}_rms"] = float(np.sqrt(np.mean(e**2))) if e.size else math.nan
    return out


#: the cache of :func:`cached_crb`, beside the run's ``log.h5``
CACHE_FILE = "crb.json"
#: part of the cache key: a cache written before the tracking floor is computed again
CACHE_VERSION = "track-floor"


def cached_crb(folder: Path, log: SimLog, scenario: Scenario, t_start: float = 30.0) -> dict[str, float]:
    """:func:`crb_for_run` of the run in ``folder``, cached in ``folder/crb.json`` under the
    run's key (its ``run.json`` record's, else the size and time of its ``log.h5``) and
    ``t_start``: computed again only when the run or the window changed."""
    rec = resume.read(folder / "run.json")
    stat = (folder / "log.h5").stat()
    key = rec.key if rec is not None else f"{stat.st_size}:{stat.st_mtime_ns}"
    key = f"{key}|t_start={t_start:g}|{CACHE_VERSION}"
    cache = folder / CACHE_FILE
    try:
        obj = json.loads(cache.read_text())
        if obj.get("key") == key:
            return {str(k): float(v) for k, v in obj["values"].items()}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        pass
    values = crb_for_run(log, scenario, t_start)
    with atomic_write(cache) as tmp:
        tmp.write_text(json.dumps({"key": key, "values": values}, indent=1))
    return values
