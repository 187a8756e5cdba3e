"""The estimation floor (rovtrack.study.crb): on a linear model the recursion is the
Kalman filter's covariance and the information filter's inverse; the Gaussian mean-norm is
its closed forms and a Monte Carlo draw; on the real model the bound lies below the EKF's
actual error over a Monte Carlo of a short run. The tracking floor: on a linear model the
certainty-equivalent deadbeat controller attains it over a Monte Carlo, a slower causal
controller stays above it, and a controller fed the true state (not causal in the data) beats
it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

import rovtrack
from rovtrack._types import arr
from rovtrack.config import load_scenario
from rovtrack.estimation.ekf import Ekf, EkfConfig
from rovtrack.model.exact import ExactModel
from rovtrack.model.vehicle import RovModel
from rovtrack.study.crb import (
    crb_covariances,
    crb_for_run,
    crb_series,
    gaussian_norm_mean,
    predicted_covariances,
)

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "tuned"


def _kalman_covariances(F: np.ndarray, Q: np.ndarray, H: np.ndarray, R: np.ndarray, P0: np.ndarray,
                        n: int) -> list[np.ndarray]:
    """Textbook: update the prior with y_0, then predict/update; ``P = (I - K H) P``."""
    out, P = [], P0
    for k in range(n):
        if k:
            P = F[k - 1] @ P @ F[k - 1].T + Q[k - 1]
        K = P @ H.T @ np.linalg.inv(H @ P @ H.T + R)
        P = (np.eye(len(P)) - K @ H) @ P
        out.append(P)
    return out


@pytest.mark.parametrize("singular_q", [False, True])
def test_recursion_is_the_kalman_covariance_and_the_information_filter(
    rng: np.random.Generator, singular_q: bool
) -> None:
    nz, n = 9, 50
    F = np.array([expm(0.5 * (0.4 * rng.standard_normal((nz, nz)) - 0.2 * np.eye(nz))) for _ in range(n - 1)])
    G = rng.standard_normal((nz, 3 if singular_q else nz))
    Q = np.array([0.01 * G @ G.T] * (n - 1))
    H = np.hstack([np.eye(4), np.zeros((4, nz - 4))])
    R = np.diag([0.16, 0.09, 0.04, 0.1])
    L = rng.standard_normal((nz, nz))
    P0 = L @ L.T / nz + 0.1 * np.eye(nz)
    got = crb_covariances(F, Q, H, R, np.linalg.inv(P0))
    ref = _kalman_covariances(F, Q, H, R, P0, n)
    for k in range(n):
        np.testing.assert_allclose(got[k], ref[k], rtol=1e-8, atol=1e-11)
    if not singular_q:  # J_{k+1} = (Q + F J^-1 F^T)^-1 + H^T R^-1 H (Tichavsky et al. 1998)
        HRH = H.T @ np.linalg.inv(R) @ H
        J = np.linalg.inv(P0) + HRH
        for k in range(n):
            np.testing.assert_allclose(np.linalg.inv(J), got[k], rtol=1e-7, atol=1e-10)
            if k < n - 1:
                J = np.linalg.inv(Q[k] + F[k] @ np.linalg.inv(J) @ F[k].T) + HRH


def _tracking_monte_carlo(gain: str, M: int = 4000, n: int = 40) -> tuple[np.ndarray, np.ndarray]:
    """A damped double integrator (position, velocity; dt 0.5 s) driven by white acceleration
    noise, its position measured with std 0.3 m, tracking ``r(t) = sin(0.3 t)``; M runs at
    once. ``gain``: ``deadbeat`` puts the predicted position ``E[p_{k+1} | y_0..y_k]`` (a
    Kalman filter) on ``r_{k+1}``; ``pd`` a PD law on the same estimate; ``truth`` the deadbeat
    law on the true state. Returns the per-step tracking MSE (n) and the floor (n)."""
    dt, tau_d = 0.5, 5.0
    F = np.array([[1.0, dt], [0.0, 1.0 - dt / tau_d]])
    B = np.array([0.5 * dt * dt, dt])
    Q = np.diag([0.0, 0.05**2])  # singular: noise on the velocity only
    H = np.array([[1.0, 0.0]])
    R = np.array([[0.09]])
    P0 = np.diag([0.04, 0.01])
    Fs = np.array([F] * (n - 1))
    floor = predicted_covariances(Fs, Q, crb_covariances(Fs, Q, H, R, np.linalg.inv(P0)))[:, 0, 0]
    rng = np.random.default_rng(11)
    x = rng.multivariate_normal(np.zeros(2), P0, M)
    xh, P = np.zeros((M, 2)), P0.copy()
    r = np.sin(0.3 * dt * np.arange(n))
    mse = np.full(n, np.nan)
    for k in range(n):
        if k:
            mse[k] = np.mean((x[:, 0] - r[k]) ** 2)
        y = x[:, 0] + 0.3 * rng.standard_normal(M)
        K = P @ H.T / (H @ P @ H.T + R)  # update with y_k (filter form)
        xh = xh + (y - xh[:, 0])[:, None] * K.T
        P = (np.eye(2) - K @ H) @ P
        src = x if gain == "truth" else xh
        if gain == "pd":
            u = 0.4 * (r[min(k + 1, n - 1)] - src[:, 0]) - 0.8 * src[:, 1]
        else:  # deadbeat: (F src + B u)_p = r_{k+1}
            u = (r[min(k + 1, n - 1)] - (src @ F.T)[:, 0]) / B[0]
        x = x @ F.T + np.outer(u, B) + np.outer(rng.standard_normal(M), [0.0, 0.05])
        xh = xh @ F.T + np.outer(u, B)
        P = F @ P @ F.T + Q
    return mse, floor


def test_tracking_floor_is_attained_by_deadbeat_and_bounds_causal_controllers() -> None:
    mse, floor = _tracking_monte_carlo("deadbeat")
    assert math.isnan(floor[0]) and np.all(floor[1:] > 0)
    # 4000 runs: a variance within about +-2.2 % (1 sigma) per step
    np.testing.assert_allclose(mse[1:], floor[1:], rtol=0.1)
    assert mse[1:].mean() / floor[1:].mean() == pytest.approx(1.0, abs=0.03)
    slow, _ = _tracking_monte_carlo("pd")
    assert np.all(slow[5:] >= 0.9 * floor[5:]) and slow[5:].mean() > 1.5 * floor[5:].mean()
    # fed the true state the same law puts p_{k+1} on r_{k+1} exactly (the noise enters the
    # velocity): the floor is what the data leave unknown, not what the force can do
    cheat, _ = _tracking_monte_carlo("truth")
    assert np.max(cheat[1:]) < 1e-20 < floor[1:].min()


def test_predicted_covariances_is_one_kalman_prediction(rng: np.random.Generator) -> None:
    nz, n = 5, 12
    F = np.array([expm(0.3 * rng.standard_normal((nz, nz))) for _ in range(n - 1)])
    G = rng.standard_normal((nz, 2))
    Q = 0.02 * G @ G.T
    H = np.eye(nz)[:2]
    P = crb_covariances(F, Q, H, 0.1 * np.eye(2), np.eye(nz))
    pred = predicted_covariances(F, Q, P)
    assert np.all(np.isnan(pred[0]))
    for k in range(1, n):
        np.testing.assert_allclose(pred[k], F[k - 1] @ P[k - 1] @ F[k - 1].T + Q, rtol=1e-12, atol=1e-14)
        # the prediction is never better than the filtered bound after the update at k
        assert np.linalg.eigvalsh(pred[k] - P[k]).min() >= -1e-12


def test_gaussian_norm_mean_closed_forms_and_monte_carlo() -> None:
    s = 0.7
    assert gaussian_norm_mean(np.array([[s * s]])) == pytest.approx(s * math.sqrt(2 / math.pi), rel=1e-8)
    assert gaussian_norm_mean(s * s * np.eye(3)) == pytest.approx(2 * s * math.sqrt(2 / math.pi), rel=1e-8)
    assert gaussian_norm_mean(np.zeros((3, 3))) == 0.0
    C = np.array([[0.16, 0.03, 0.0], [0.03, 0.09, -0.01], [0.0, -0.01, 0.004]])
    e = np.random.default_rng(7).multivariate_normal(np.zeros(3), C, 400_000)
    assert gaussian_norm_mean(C) == pytest.approx(np.linalg.norm(e, axis=1).mean(), rel=3e-3)


def test_bound_is_below_the_ekf_error_over_a_monte_carlo_of_a_short_run() -> None:
    """The closed loop of the tuned spiral with the constant current (the truth: x, tau,
    current) for 25 s; M noise draws of y; the EKF (pose from y(0), velocity and current with
    variance 4, nearly uninformative for a vehicle below 1 m/s; the truth's zero process
    noise) on each. Its mean squared position error over the runs lies above the
    unknown-start bound at every step from 5 s on (within the Monte Carlo's spread), and its
    mean error above the bound's mean-norm proxy. (An EKF with more prior information than
    the bound's, started at the truth, can dip below a bound with an uninformative prior.)"""
    s = load_scenario(TUNED / "spiral_constant.yaml", ["estimator.kind=ideal", "sim.duration=25"])
    log = rovtrack.simulate(s)
    n, F = log.n, arr(s.noise.F)
    bound = crb_series(log, s, prior="unknown")
    model = ExactModel(RovModel(s.vehicle), s.sim.dt, s.plant.integrator, s.plant.substeps, s.plant.dynamics)
    cfg = EkfConfig(q_nu=0.0, current_q=0.0, P0=[1.0] * 6 + [4.0] * 9, initial="measurement")
    rng = np.random.default_rng(3)
    M = 150
    sq = np.zeros((M, n))
    norm = np.zeros((M, n))
    for r in range(M):
        y = log.x[:n, :6] + F * rng.standard_normal((n, 6))
        P0 = np.diag(np.array(cfg.P0))
        P0[:6, :6] = np.diag(F**2)  # initial: measurement, y(0) used once
        z0 = np.r_[y[0], np.zeros(9)]
        f = Ekf(model, F**2, cfg.process_covariance(s.sim.dt), np.ones(3), np.zeros(3), z0, P0)
        for k in range(n):
            if k:
                f.step(y[k], log.tau[k - 1])
            d = f.z[:3] - log.x[k, :3]
            sq[r, k], norm[r, k] = d @ d, math.sqrt(d @ d)
    w = slice(10, n)
    mse, crb_mse = sq.mean(axis=0)[w], bound["rms"][w] ** 2
    assert np.all(mse >= 0.9 * crb_mse)  # per step (150 runs: the MSE within about +-10 %)
    assert 1.0 <= mse.mean() / crb_mse.mean() <= 5.0
    assert 1.0 <= norm.mean(axis=0)[w].mean() / bound["mean"][w].mean() <= 2.5
    # crb_for_run: the same bound averaged over the window, beside the log's own estimate error
    out = crb_for_run(log, s, t_start=10.0)
    ww = log.t >= 10.0
    assert out["crb_mean_unknown"] == pytest.approx(bound["mean"][ww].mean())
    assert out["crb_rms_unknown"] == pytest.approx(math.sqrt(np.mean(bound["rms"][ww] ** 2)))
    assert out["crb_mean_known"] < out["crb_mean_unknown"]
    assert out["est_err_mean"] == pytest.approx(0.0, abs=1e-12)  # the ideal estimator


def test_current_models_shape_the_bound() -> None:
    """A known current tightens the bound; a current drawn per step (white) loosens it."""
    s = load_scenario(TUNED / "spiral_random.yaml", ["estimator.kind=ideal", "sim.duration=40"])
    log = rovtrack.simulate(s)
    unknown = crb_for_run(log, s, t_start=20.0)
    known = crb_for_run(log, s, t_start=20.0, current="known")
    assert known["crb_mean_unknown"] < unknown["crb_mean_unknown"]
    step = load_scenario(TUNED / "spiral_random.yaml", ["estimator.kind=ideal", "sim.duration=40",
                                                        "current.resample=step", "current.sigma=0.05"])
    white = crb_for_run(log, step, t_start=20.0)
    assert white["crb_mean_known"] > known["crb_mean_known"]
    gm = load_scenario(TUNED / "spiral_random.yaml", ["estimator.kind=ideal", "sim.duration=40",
                                                      "current={kind: gauss_markov, time_constant: 30}"])
    assert math.isfinite(crb_for_run(log, gm, t_start=20.0)["crb_mean_unknown"])
