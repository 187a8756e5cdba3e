"""ESKF (eqs 29-38) against a textbook one-step predictor Kalman filter and the DARE."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from rovtrack.estimation.eskf import Eskf, EskfConfig
from rovtrack.estimation.ideal import IdealEstimator
from rovtrack.model.discrete import DiscreteModel
from rovtrack.model.vehicle import RovModel, RovParams

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def _spd(rng: np.random.Generator, n: int, scale: float, floor: float) -> np.ndarray:
    G = rng.normal(size=(n, n))
    return scale * (G @ G.T) / n + floor * np.eye(n)


def _system(rng: np.random.Generator):
    """A random 12-state model and its 18-state extension [[A, E], [0, I]], [B; 0], C = [I 0]."""
    A = rng.normal(size=(12, 12))
    A *= 0.9 / np.max(np.abs(np.linalg.eigvals(A)))
    B = rng.normal(size=(12, 6))
    E = 0.5 * rng.normal(size=(12, 6))
    Ad = np.block([[A, E], [np.zeros((6, 12)), np.eye(6)]])
    Bd = np.vstack([B, np.zeros((6, 6))])
    C = np.hstack([np.eye(6), np.zeros((6, 12))])
    return A, B, E, Ad, Bd, C


def _textbook_step(Ad, Bd, C, Q, R, x, P, y, u):
    """Predictor KF: x+ = A x + B u + A L (y - C x), L = P C^T (C P C^T + R)^-1,
    P+ = A (P - L C P) A^T + Q."""
    L = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    x_new = Ad @ x + Bd @ u + Ad @ L @ (y - C @ x)
    P_new = Ad @ (P - L @ C @ P) @ Ad.T + Q
    return x_new, P_new


def test_theta0_zero_equals_textbook_kalman_filter(rng: np.random.Generator) -> None:
    A, B, E, Ad, Bd, C = _system(rng)
    Q = _spd(rng, 18, 0.05, 1e-3)
    R = _spd(rng, 6, 0.1, 1e-2)
    P0 = _spd(rng, 18, 1.0, 0.1)
    z0 = rng.normal(size=18)
    f = Eskf(R, 0.0, Q, z0, P0)
    f.set_model(A, B, E)
    np.testing.assert_array_equal(f.Ad, Ad)
    np.testing.assert_array_equal(f.Bd, Bd)
    x, P = z0.copy(), P0.copy()
    x_true = rng.normal(size=18)
    for _ in range(60):
        u = rng.normal(size=6)
        y = C @ x_true + rng.multivariate_normal(np.zeros(6), R)
        x_true = Ad @ x_true + Bd @ u + rng.multivariate_normal(np.zeros(18), Q)
        f.step(y, u)
        x, P = _textbook_step(Ad, Bd, C, Q, R, x, P, y, u)
        np.testing.assert_allclose(f.z, x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(f.P, P, rtol=1e-9, atol=1e-10)
        np.testing.assert_array_equal(f.x_hat, f.z[:12])
        np.testing.assert_array_equal(f.d_hat, f.z[12:])


def test_covariance_converges_to_dare(rng: np.random.Generator) -> None:
    A, B, E, Ad, Bd, C = _system(rng)
    Q = _spd(rng, 18, 0.05, 1e-2)
    R = _spd(rng, 6, 0.1, 1e-2)
    f = Eskf(R, 0.0, Q, np.zeros(18), np.eye(18))
    f.set_model(A, B, E)
    for _ in range(1500):
        f.step(np.zeros(6), np.zeros(6))
    P_inf = scipy.linalg.solve_discrete_are(Ad.T, C.T, Q, R)
    np.testing.assert_allclose(f.P, P_inf, rtol=1e-7, atol=1e-9)
    # and the steady state is a fixed point of the filter's own recursion
    P_before = f.P.copy()
    f.step(np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(f.P, P_before, rtol=1e-10, atol=1e-12)


def test_theta0_positive_equals_textbook_on_inflated_covariance(rng: np.random.Generator) -> None:
    """With P~ = (1 + theta0) P the gain is the textbook one from (P~, R0), and
    P~+ = (1 + theta0) (A (P~ - L C P~) A^T + Q_w)."""
    A, B, E, Ad, Bd, C = _system(rng)
    theta0 = 0.3
    Q = _spd(rng, 18, 0.05, 1e-3)
    R0 = _spd(rng, 6, 0.1, 1e-2)
    P0 = _spd(rng, 18, 1.0, 0.1)
    z0 = rng.normal(size=18)
    f = Eskf(R0, theta0, Q, z0, P0)
    f.set_model(A, B, E)
    x, Pt = z0.copy(), (1 + theta0) * P0
    for _ in range(40):
        u, y = rng.normal(size=6), rng.normal(size=6)
        f.step(y, u)
        x, P_upd = _textbook_step(Ad, Bd, C, Q, R0, x, Pt, y, u)
        Pt = (1 + theta0) * P_upd
        np.testing.assert_allclose(f.z, x, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose((1 + theta0) * f.P, Pt, rtol=1e-9, atol=1e-10)


def test_known_affine_input_is_added(rng: np.random.Generator) -> None:
    A, B, E, Ad, Bd, C = _system(rng)
    Q, R = np.eye(18) * 0.01, np.eye(6) * 0.1
    f1 = Eskf(R, 0.0, Q, np.zeros(18), np.eye(18))
    f2 = Eskf(R, 0.0, Q, np.zeros(18), np.eye(18))
    for f in (f1, f2):
        f.set_model(A, B, E)
    w = rng.normal(size=18)
    y, u = rng.normal(size=6), rng.normal(size=6)
    f1.step(y, u)
    f2.step(y, u, w)
    np.testing.assert_allclose(f2.z - f1.z, w, atol=1e-12)
    np.testing.assert_array_equal(f2.P, f1.P)


def test_process_covariance_literal_eqs_36_38() -> None:
    cfg = EskfConfig()
    theta0 = 1e-6
    q_k = np.full(6, 0.001)
    Q1 = scipy.linalg.block_diag(np.zeros((12, 12)), 4 * (6 * np.diag(q_k)))  # eqs 36-37
    Q2 = scipy.linalg.block_diag(0.0009 * np.eye(12), np.zeros((6, 6)))  # eq 38
    ref = (1 + theta0) / theta0 * Q1 + Q2
    np.testing.assert_allclose(cfg.process_covariance(), ref, rtol=1e-14)
    assert cfg.process_covariance()[12, 12] == pytest.approx(0.024 * (1 + 1e-6) / 1e-6)


def test_config_defaults_are_section4() -> None:
    cfg = EskfConfig()
    assert cfg.R0 == [0.0009] * 6 and cfg.theta0 == 1e-6 and cfg.q_k == [0.001] * 6
    with pytest.raises(ValueError):
        EskfConfig(theta0=0.0)


def test_from_config(rng: np.random.Generator) -> None:
    cfg = EskfConfig(theta0=0.5, R0=[0.01] * 6)
    x0 = rng.normal(size=12)
    f = Eskf.from_config(cfg, x0)
    np.testing.assert_array_equal(f.z[:12], x0)
    np.testing.assert_array_equal(f.z[12:], 0)
    np.testing.assert_array_equal(f.P, np.diag(cfg.P0))
    np.testing.assert_array_equal(f.R0, 0.01 * np.eye(6))
    np.testing.assert_array_equal(f.Qw, cfg.process_covariance())


def test_update_uses_the_discrete_model(rng: np.random.Generator) -> None:
    """update() = set_model(A, B, E) + step, with the restoring term e0 as a known input."""
    model = RovModel(RovParams(), restoring=True)
    dm = DiscreteModel(model, 0.5)
    x = np.r_[rng.normal(size=3), 0.2, -0.1, 0.3, rng.normal(scale=0.2, size=6)]
    d = np.r_[rng.normal(scale=0.2, size=3), 0, 0, 0]
    dm.update(x, d)
    cfg = EskfConfig()
    f1 = Eskf.from_config(cfg, x)
    f2 = Eskf.from_config(cfg, x)
    y, tau = x[:6] + 0.01, rng.normal(scale=100, size=6)
    f1.update(y, tau, dm)
    f2.set_model(dm.A, dm.B, dm.E)
    w = np.zeros(18)
    w[:12] = dm.e0
    assert np.any(w != 0)
    f2.step(y, tau, w)
    np.testing.assert_array_equal(f1.z, f2.z)
    np.testing.assert_array_equal(f1.P, f2.P)


def test_ideal_estimator_passes_truth_through(rng: np.random.Generator) -> None:
    """The oracle estimator returns what the loop wrote into the oracle handle, as copies."""
    import dataclasses

    from rovtrack.config import load_scenario
    from rovtrack.model.setup import Oracle
    from rovtrack.sim.loop import build

    setup = build(load_scenario(CONFIGS / "spiral_random.yaml", ["sim.duration=2"])).setup
    assert setup.oracle is None
    with pytest.raises(ValueError, match="oracle"):
        IdealEstimator().reset(setup, np.zeros(6))
    oracle = Oracle(setup.dims)
    est = IdealEstimator()
    for k in range(3):
        oracle.x[...] = rng.normal(size=12)
        oracle.current_body[...] = rng.normal(size=6)
        e = (est.reset(dataclasses.replace(setup, oracle=oracle), np.zeros(6)) if k == 0
             else est.make_step(0.5 * k, np.zeros(6), np.zeros(6)))
        np.testing.assert_array_equal(e.x, oracle.x)
        np.testing.assert_array_equal(e.current, oracle.current_body)
        assert e.x is not oracle.x  # a copy: the loop overwrites the handle every step
