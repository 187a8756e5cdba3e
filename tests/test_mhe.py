"""estimator.kind: mhe against independent references: on a linear-Gaussian model without
process noise the full window is the batch least-squares solution (numpy lstsq of the stacked
problem) and every window the textbook Kalman filter; the NEES there lies in its chi-square
bounds; window 0 with one iteration is the EKF on the real model; a closed-loop run."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.linalg import expm
from test_ekf import LinearModel, TextbookKF, _setup

import rovtrack
from rovtrack.config import ConfigError, load_scenario
from rovtrack.config.registry import build_estimator
from rovtrack.estimation.ekf import EkfConfig, EkfEstimator
from rovtrack.estimation.mhe import Mhe, MheConfig, MheEstimator
from rovtrack.study.consistency import chi2_bounds, consistency_of

ROOT = Path(__file__).resolve().parents[1]
IMPROVED = ROOT / "configs" / "improved"
F_NOISE = np.array([0.4, 0.3, 0.3, 0.2, 0.4, 0.3])


def _undamped(rng: np.random.Generator) -> LinearModel:
    """A linear model whose A is a rotation (no damping: the information stays bounded without
    process noise, so the comparison is not one of round-off)."""
    lm = LinearModel(rng)
    S = rng.standard_normal((12, 12))
    lm.A = expm(0.2 * (S - S.T))
    return lm


def _data(lm: LinearModel, rng: np.random.Generator, z0: np.ndarray, P0: np.ndarray, n: int
          ) -> tuple[np.ndarray, list[np.ndarray], list[np.ndarray]]:
    """A truth without process noise (current constant) and its measurements and forces."""
    z = z0 + np.sqrt(np.diag(P0)) * rng.standard_normal(15)
    zs, ys, taus = [], [], []
    for _ in range(n):
        zs.append(z)
        ys.append(z[:6] + F_NOISE * rng.standard_normal(6))
        taus.append(100 * rng.standard_normal(6))
        z = np.r_[lm.step(z[:12], taus[-1], z[12:])[0], z[12:]]
    return np.array(zs), ys, taus


def _batch_lstsq(lm: LinearModel, z0: np.ndarray, P0: np.ndarray, ys: list[np.ndarray],
                 taus: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``argmin_s |s - z0|^2_{P0^-1} + sum_j |y_j - H z_j(s)|^2_{R^-1}``, ``z_j = Phi_j s + c_j``,
    as one stacked linear least-squares problem; returns ``(z_n, cov z_n)`` of the last state."""
    Fz = np.block([[lm.A, lm.E], [np.zeros((3, 12)), np.eye(3)]])
    G = np.vstack([lm.B, np.zeros((3, 6))])
    Phi, c = np.eye(15), np.zeros(15)
    Lp = np.diag(1 / np.sqrt(np.diag(P0)))
    rows, rhs = [Lp], [Lp @ z0]
    for j, y in enumerate(ys):
        if j > 0:
            Phi, c = Fz @ Phi, Fz @ c + G @ taus[j - 1]
        Wr = np.diag(1 / F_NOISE)
        rows.append(Wr @ Phi[:6])
        rhs.append(Wr @ (y - c[:6]))
    A, b = np.vstack(rows), np.concatenate(rhs)
    s = np.linalg.lstsq(A, b, rcond=None)[0]
    cov_s = np.linalg.inv(A.T @ A)
    return Phi @ s + c, Phi @ cov_s @ Phi.T


def _linear_case(rng: np.random.Generator, window: int, n: int) -> tuple[Any, ...]:
    """The undamped linear model, ``n`` noisy measurements from a random start, and the MHE
    (``window``, no process noise) and the textbook Kalman filter on the same prior."""
    lm = _undamped(rng)
    z0 = np.r_[0.0, 5.0, 0.0, 0.1, -0.1, 0.2, np.zeros(6), 0.1, -0.2, 0.05]
    P0 = np.diag([0.05] * 6 + [0.02] * 6 + [0.09] * 3)
    _, ys, taus = _data(lm, rng, z0, P0, n)
    Q = np.zeros(15)
    mhe = Mhe(lm, F_NOISE**2, Q, np.ones(3), np.zeros(3), z0, P0, window, 1)
    kf = TextbookKF(lm, F_NOISE**2, Q, np.ones(3), np.zeros(3), z0, P0)
    return lm, z0, P0, ys, taus, mhe, kf


@pytest.mark.parametrize("window", [0, 3, 60])
def test_equals_the_kalman_filter_and_the_batch_solution_on_a_linear_model(
    rng: np.random.Generator, window: int
) -> None:
    lm, z0, P0, ys, taus, mhe, kf = _linear_case(rng, window, 40)
    for k, y in enumerate(ys):
        if k == 0:
            mhe.push(y, None)
        else:
            mhe.push(y, taus[k - 1])
            kf.predict(taus[k - 1])
        kf.update(y)
        np.testing.assert_allclose(mhe.z, kf.z, rtol=0, atol=1e-9)
        np.testing.assert_allclose(mhe.P, kf.P, rtol=0, atol=1e-10)
    zb, Pb = _batch_lstsq(lm, z0, P0, ys, taus)
    np.testing.assert_allclose(mhe.z, zb, rtol=0, atol=1e-9)
    np.testing.assert_allclose(mhe.P, Pb, rtol=0, atol=1e-10)


@pytest.mark.parametrize("window", [0, 3, 60])
def test_a_dropout_equals_the_kalman_filter_without_those_updates(
    rng: np.random.Generator, window: int
) -> None:
    """Steps without a measurement (``y = None``, a sensor dropout) carry only the model: the
    MHE equals the textbook Kalman filter that skips those updates, also once they have left
    the window (its arrival cost)."""
    lm, z0, P0, ys, taus, mhe, kf = _linear_case(rng, window, 30)
    gone = set(range(5, 11)) | {17}
    for k, y in enumerate(ys):
        obs = None if k in gone else y
        if k == 0:
            mhe.push(obs, None)
        else:
            mhe.push(obs, taus[k - 1])
            kf.predict(taus[k - 1])
        if obs is not None:
            kf.update(obs)
        np.testing.assert_allclose(mhe.z, kf.z, rtol=0, atol=1e-9)
        np.testing.assert_allclose(mhe.P, kf.P, rtol=0, atol=1e-10)


def test_a_dropout_in_the_closed_loop_predicts() -> None:
    s = load_scenario(IMPROVED / "spiral_none.yaml",
                      ["sim.duration=20", "faults=[{kind: sensor_dropout, t0: 5.0, t1: 8.0}]"])
    assert s.estimator.kind == "mhe"
    log = rovtrack.simulate(s)
    assert not log.diverged and np.isfinite(log.x_hat).all()
    assert log.measured[10:16].sum() == 0 and log.measured.sum() == log.n - 6


def test_more_iterations_change_nothing_on_a_linear_model(rng: np.random.Generator) -> None:
    """Gauss-Newton converges in one iteration on a linear problem: a second one adds 0."""
    lm = _undamped(rng)
    z0, P0 = np.zeros(15), np.diag([0.05] * 12 + [0.09] * 3)
    _, ys, taus = _data(lm, rng, z0, P0, 25)
    one = Mhe(lm, F_NOISE**2, np.full(15, 1e-4), np.ones(3), np.zeros(3), z0, P0, 5, 1)
    three = Mhe(lm, F_NOISE**2, np.full(15, 1e-4), np.ones(3), np.zeros(3), z0, P0, 5, 3)
    for k, y in enumerate(ys):
        tau = None if k == 0 else taus[k - 1]
        one.push(y, tau)
        three.push(y, tau)
    np.testing.assert_allclose(three.z, one.z, rtol=0, atol=1e-10)
    assert three.gn_step < 1e-10


def test_nees_on_a_linear_gaussian_model_lies_in_its_chi_square_bounds(rng: np.random.Generator) -> None:
    """M runs with the estimator's own model and noise (no process noise, as the truth): the
    NEES of the 12 states averaged over the runs lies in its 95 % interval at about 95 % of
    the steps, and its time average in the M-run interval."""
    lm = LinearModel(rng)  # damped: the window's own conditioning is exercised
    P0 = np.diag([0.05] * 12 + [0.09] * 3)
    M, n = 60, 40
    nees = np.zeros((M, n))
    for r in range(M):
        zs, ys, taus = _data(lm, rng, np.zeros(15), P0, n)
        mhe = Mhe(lm, F_NOISE**2, np.zeros(15), np.ones(3), np.zeros(3), np.zeros(15), P0, 5, 1)
        for k, y in enumerate(ys):
            mhe.push(y, None if k == 0 else taus[k - 1])
            e = zs[k, :12] - mhe.z[:12]
            nees[r, k] = e @ np.linalg.solve(mhe.P[:12, :12], e)
    c = consistency_of(list(nees), 12)
    assert c["in_bounds"] >= 0.85
    lo, hi = chi2_bounds(12, M)
    assert lo <= c["mean"] <= hi


def test_window_zero_is_the_ekf_on_the_real_model(rng: np.random.Generator) -> None:
    """W = 0, one iteration: the arrival cost is the EKF's prediction and the update is linear
    in the measurement, so the estimate and P are the EKF's (information form vs Joseph form),
    on the plant's exact step with the random current."""
    setup = _setup(np.r_[0.0, 5.0, 0.0, np.zeros(9)])
    fields = dict(q_nu=1e-6, current_q=1e-7)
    ekf = EkfEstimator(EkfConfig(**fields), F_NOISE)
    mhe = MheEstimator(MheConfig(window=0, iterations=1, P0=EkfConfig().P0, **fields), F_NOISE)
    y = np.r_[0.0, 5.0, 0.0, np.zeros(3)]
    a, b = ekf.reset(setup, y), mhe.reset(setup, y)
    for k in range(1, 30):
        tau = 300 * rng.standard_normal(6)
        y = a.x[:6] + 0.05 * k + F_NOISE * rng.standard_normal(6)
        a, b = ekf.make_step(0.5 * k, y, tau), mhe.make_step(0.5 * k, y, tau)
        np.testing.assert_allclose(b.x, a.x, rtol=0, atol=1e-8 * (1 + np.abs(a.x).max()))
        np.testing.assert_allclose(b.P, a.P, rtol=0, atol=1e-8 * np.abs(a.P).max())
        np.testing.assert_allclose(b.current, a.current, rtol=0, atol=1e-8)


def test_closed_loop_noisy_spiral_reaches_the_known_start_bound_region() -> None:
    """Through the registry and the loop: the improved noisy spiral with the constant current,
    100 s: from 50 s (once the current is learnt) the estimate's mean error is below the EKF's
    (0.10-0.14 m on these scenarios, docs/ekf.md), the NEES is logged, the window's cost per
    measurement is near 6."""
    s = load_scenario(IMPROVED / "spiral_constant.yaml", ["estimator.kind=mhe", "sim.duration=100",
                                                          "seed=3"])
    assert isinstance(build_estimator(s), MheEstimator)
    log = rovtrack.simulate(s)
    assert not log.diverged
    err = np.linalg.norm(log.x_hat[:, :3] - log.x[: log.n, :3], axis=1)
    assert err[100:].mean() < 0.08
    assert err[100:].max() < 0.2
    assert np.isfinite(log.estimator_info["nees"]).all()
    assert 3 < np.median(log.estimator_info["cost"][100:]) < 9


def test_bad_window_is_a_config_error_naming_the_field() -> None:
    with pytest.raises(ConfigError) as exc:
        load_scenario(IMPROVED / "spiral_constant.yaml", ["estimator.kind=mhe", "estimator.window=-1"])
    assert "estimator.window" in str(exc.value)
