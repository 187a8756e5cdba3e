"""estimator.kind: ekf against independent references: a textbook linear Kalman filter on a
linear-Gaussian model (the EKF's model injected), chi-square bounds of its NEES and NIS there,
the plant's step for its prediction, convergence on the real model with clean measurements;
the consistency report on synthetic samples."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from scipy.linalg import expm
from scipy.stats import chi2

import rovtrack
from rovtrack.config import ConfigError, load_scenario
from rovtrack.config.registry import build_estimator
from rovtrack.estimation.ekf import Ekf, EkfConfig, EkfEstimator
from rovtrack.model.exact import ExactModel
from rovtrack.model.kinematics import Rzyx
from rovtrack.model.plant import Integrator, Plant
from rovtrack.model.vehicle import DynamicsForm, RovModel, RovParams
from rovtrack.sim.log import SimLog
from rovtrack.sim.loop import build
from rovtrack.study.consistency import chi2_bounds, consistency, consistency_of

ROOT = Path(__file__).resolve().parents[1]
TUNED = ROOT / "configs" / "tuned"


class LinearModel:
    """``x+ = A x + B tau + E v_c``: the EKF's model injected (its Jacobians are constant)."""

    def __init__(self, rng: np.random.Generator, dt: float = 0.5) -> None:
        Ac = 0.3 * rng.standard_normal((12, 12)) - 0.8 * np.eye(12)
        self.A = expm(dt * Ac)
        self.B = 0.01 * rng.standard_normal((12, 6))
        self.E = 0.3 * rng.standard_normal((12, 3))

    def step(self, x: np.ndarray, tau: np.ndarray, v_c: np.ndarray) -> tuple[np.ndarray, ...]:
        return self.A @ x + self.B @ tau + self.E @ v_c[:3], self.A, self.B, self.E

    def trajectory(self, x0: np.ndarray, taus: np.ndarray, v_cs: np.ndarray) -> tuple[np.ndarray, ...]:
        X, x = np.zeros((len(taus), 12)), x0
        for j in range(len(taus)):
            X[j] = x = self.step(x, taus[j], v_cs[j])[0]
        n = len(taus)
        return X, np.broadcast_to(self.A, (n, 12, 12)), np.broadcast_to(self.E, (n, 12, 3))


class TextbookKF:
    """The linear Kalman filter (predict, then ``K = P H^T (H P H^T + R)^-1``, ``P = (I - K H)
    P``) on ``z = [x; v_c]``, ``v_c+ = m + a (v_c - m)``: written out independently."""

    def __init__(self, lm: LinearModel, R: np.ndarray, Q: np.ndarray, a: np.ndarray, m: np.ndarray,
                 z0: np.ndarray, P0: np.ndarray) -> None:
        self.F = np.block([[lm.A, lm.E], [np.zeros((3, 12)), np.diag(a)]])
        self.G = np.vstack([lm.B, np.zeros((3, 6))])
        self.c = np.r_[np.zeros(12), (1 - a) * m]
        self.H = np.hstack([np.eye(6), np.zeros((6, 9))])
        self.R, self.Q, self.z, self.P = np.diag(R), np.diag(Q), z0.copy(), P0.copy()

    def predict(self, tau: np.ndarray) -> None:
        self.z = self.F @ self.z + self.G @ tau + self.c
        self.P = self.F @ self.P @ self.F.T + self.Q

    def update(self, y: np.ndarray) -> float:
        S = self.H @ self.P @ self.H.T + self.R
        K = self.P @ self.H.T @ np.linalg.inv(S)
        innov = y - self.H @ self.z
        self.z = self.z + K @ innov
        self.P = (np.eye(15) - K @ self.H) @ self.P
        return float(innov @ np.linalg.inv(S) @ innov)


def _setup(x0: np.ndarray) -> rovtrack.Setup:
    s = load_scenario(TUNED / "spiral_random.yaml", ["estimator.kind=ekf"])
    return dataclasses.replace(build(s).setup, x0=x0)


@pytest.mark.parametrize("current_model", ["random_walk", "gauss_markov"])
@pytest.mark.parametrize("initial", ["initial", "measurement"])
def test_equals_a_textbook_kalman_filter_on_a_linear_model(
    rng: np.random.Generator, current_model: str, initial: str
) -> None:
    lm = LinearModel(rng)
    F = np.array([0.4, 0.3, 0.3, 0.2, 0.4, 0.3])
    cfg = EkfConfig(q_pose=1e-4, q_nu=[1e-3, 2e-3, 1e-3, 1e-4, 1e-4, 1e-4], current_model=current_model,
                    current_q=1e-3, current_sigma=[0.2, 0.3, 0.1], current_time_constant=10.0,
                    current_mean=[0.1, -0.2, 0.05], P0=[0.05] * 6 + [0.02] * 6 + [0.09] * 3,
                    initial=initial)
    dt = 0.5
    x0 = np.r_[0.0, 5.0, 0.0, 0.1, -0.1, 0.2, np.zeros(6)]
    est = EkfEstimator(cfg, F, model=lm)
    setup = _setup(x0)
    Q = cfg.process_covariance(dt)
    a, m, _ = cfg.current_transition(dt)
    R = F**2
    np.testing.assert_allclose(R, cfg.measurement_covariance(F))
    # the truth: the same linear model with the filter's noise
    z = np.r_[x0, m] + np.sqrt(np.array(cfg.P0)) * rng.standard_normal(15)
    ys, taus = [], []
    for _ in range(80):
        ys.append(z[:6] + F * rng.standard_normal(6))
        taus.append(300 * rng.standard_normal(6))
        z = np.r_[lm.step(z[:12], taus[-1], z[12:])[0], m + a * (z[12:] - m)]
        z += np.sqrt(Q) * rng.standard_normal(15)
    P0 = np.diag(np.array(cfg.P0))
    z0 = np.r_[x0[:6], np.zeros(9)]
    if initial == "measurement":  # the pose y(0) with covariance R: y(0) used once
        z0[:6], P0[:6, :6] = ys[0], np.diag(R)
    kf = TextbookKF(lm, R, Q, a, m, z0, P0)
    e = est.reset(setup, ys[0])
    if initial == "initial":
        assert e.info["nis"] == pytest.approx(kf.update(ys[0]), rel=1e-9)
    else:
        assert "nis" not in e.info
    for k in range(1, len(ys)):
        np.testing.assert_allclose(e.x, kf.z[:12], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(e.P, kf.P, rtol=1e-7, atol=1e-10)
        e = est.make_step(k * dt, ys[k], taus[k - 1])
        kf.predict(taus[k - 1])
        assert e.info["nis"] == pytest.approx(kf.update(ys[k]), rel=1e-7)
    # the body-frame current is R(eta)^T v_c with the angular part 0
    eta = e.x[:6]
    np.testing.assert_allclose(e.current[:3], Rzyx(*eta[3:]).T @ kf.z[12:], rtol=1e-8, atol=1e-10)
    assert np.all(e.current[3:] == 0)
    assert e.P.shape == (15, 15)


def test_nees_and_nis_on_a_linear_gaussian_model_lie_in_their_chi_square_bounds(
    rng: np.random.Generator,
) -> None:
    """M runs of the filter with its own model and noise: the average NEES (12 dof) over the
    runs lies in its 95 % interval at about 95 % of the steps; the NIS averaged over every
    step and run (white innovations: independent samples) lies in its interval."""
    lm = LinearModel(rng)
    F = np.array([0.4, 0.3, 0.3, 0.2, 0.4, 0.3])
    cfg = EkfConfig(q_pose=1e-4, q_nu=1e-3, current_q=1e-4, P0=[0.05] * 12 + [0.09] * 3)
    dt, M, n = 0.5, 100, 60
    Q = cfg.process_covariance(dt)
    P0 = np.array(cfg.P0)
    nees = np.zeros((M, n))
    nis = np.zeros((M, n))
    for r in range(M):
        z0 = np.zeros(15)
        z = z0 + np.sqrt(P0) * rng.standard_normal(15)
        f = Ekf(lm, F**2, Q, np.ones(3), np.zeros(3), z0, np.diag(P0))
        tau = np.zeros(6)
        for k in range(n):
            y = z[:6] + F * rng.standard_normal(6)
            nis[r, k] = f.update(y) if k == 0 else f.step(y, tau)
            e = z[:12] - f.z[:12]
            nees[r, k] = e @ np.linalg.solve(f.P[:12, :12], e)
            tau = 100 * rng.standard_normal(6)
            z = np.r_[lm.step(z[:12], tau, z[12:])[0], z[12:]] + np.sqrt(Q) * rng.standard_normal(15)
    c_nis = consistency_of(list(nis), 6)
    assert c_nis["lo"] <= c_nis["mean"] <= c_nis["hi"]
    c_nees = consistency_of(list(nees), 12)
    assert c_nees["in_bounds"] >= 0.88
    lo, hi = chi2_bounds(12, M)  # the time average of M-run averages: inside the M-run interval
    assert lo <= c_nees["mean"] <= hi
    assert c_nis["in_bounds"] >= 0.88


def test_prediction_is_the_plant_step_and_its_jacobians(rng: np.random.Generator) -> None:
    model = RovModel(RovParams(), restoring=True)
    dt = 0.5
    em = ExactModel(model, dt, Integrator.rk4, 2, DynamicsForm.fossen)
    plant = Plant(model, dt, Integrator.rk4, 2, DynamicsForm.fossen)
    Q = np.r_[np.zeros(6), np.full(6, 1e-6), np.full(3, 1e-7)]
    for _ in range(5):
        x = np.r_[rng.normal(scale=5, size=3), rng.normal(scale=0.3, size=3),
                  rng.normal(scale=0.8, size=3), rng.normal(scale=0.1, size=3)]
        vc, tau = rng.normal(scale=0.3, size=3), rng.normal(scale=400, size=6)
        L = rng.standard_normal((15, 15))
        P = L @ L.T / 15
        f = Ekf(em, np.ones(6), Q, np.ones(3), np.zeros(3), np.r_[x, vc], P)
        f.predict(tau)
        x_plant = plant.step(x, tau, vc)
        np.testing.assert_allclose(f.z[:12], x_plant, rtol=0, atol=1e-12 * (1 + np.abs(x_plant).max()))
        np.testing.assert_array_equal(f.z[12:], vc)  # random walk: the current held
        # P propagated with central differences of the plant's step, [[A, E], [0, I]]
        Fd = np.eye(15)
        for i in range(15):
            h = 1e-6 * max(1.0, abs(np.r_[x, vc][i]))
            zp, zm = np.r_[x, vc], np.r_[x, vc]
            zp[i] += h
            zm[i] -= h
            Fd[:12, i] = (plant.step(zp[:12], tau, zp[12:]) - plant.step(zm[:12], tau, zm[12:])) / (2 * h)
        ref = Fd @ P @ Fd.T + np.diag(Q)
        np.testing.assert_allclose(f.P, ref, rtol=1e-5, atol=1e-6 * np.abs(ref).max())


def test_converges_to_the_truth_on_the_real_model_with_clean_measurements() -> None:
    """No current, F = 0 (R at its floor), the filter's velocity starts at 0 (variance 0.25)
    while the vehicle starts moving: the estimate converges to the true state, through the loop."""
    s = load_scenario(TUNED / "spiral_none_clean.yaml", [
        "estimator.kind=ekf", "estimator.initial=measurement", "sim.duration=40",
        "initial.nu=[0.4, -0.2, 0.1, 0.0, 0.0, 0.02]",
        f"estimator.P0={[1e-4] * 6 + [0.25] * 6 + [0.09] * 3}",
    ])
    log = rovtrack.simulate(s)
    assert not log.diverged
    err = np.abs(log.x_hat - log.x[: log.n])
    assert err[0, 6:].max() > 0.3  # the velocity starts wrong
    assert err[-20:, :6].max() < 1e-3
    assert err[-20:, 6:].max() < 1e-3
    assert np.abs(log.d_hat[-20:]).max() < 1e-2
    assert np.isfinite(log.estimator_info["nees"]).all() and np.isfinite(log.estimator_info["nis"][1:]).all()


def test_registry_passes_the_scenario_noise_into_R() -> None:
    noisy = load_scenario(TUNED / "spiral_random.yaml", ["estimator.kind=ekf"])
    est = build_estimator(noisy)
    assert isinstance(est, EkfEstimator)
    np.testing.assert_allclose(noisy.estimator.measurement_covariance(est.F),  # type: ignore[union-attr]
                               [0.16, 0.09, 0.09, 0.04, 0.16, 0.09])
    clean = load_scenario(TUNED / "spiral_random_clean.yaml",
                          ["estimator.kind=ekf", "estimator.R_floor=1e-5"])
    est = build_estimator(clean)
    assert isinstance(est, EkfEstimator)
    np.testing.assert_allclose(clean.estimator.measurement_covariance(est.F), 1e-5)  # type: ignore[union-attr]
    over = load_scenario(TUNED / "spiral_random.yaml", ["estimator.kind=ekf", "estimator.R=0.5"])
    assert over.estimator.R == [0.5] * 6  # type: ignore[union-attr]
    for bad in ("estimator.R=0", "estimator.P0=0", "estimator.R_floor=0", "estimator.current_model=gm"):
        with pytest.raises(ConfigError):
            load_scenario(TUNED / "spiral_random.yaml", ["estimator.kind=ekf", bad])
    with pytest.raises(ValidationError):
        EkfConfig(current_time_constant=0)


def test_gauss_markov_process_noise_is_the_exact_discretisation() -> None:
    cfg = EkfConfig(current_model="gauss_markov", current_sigma=[0.3, 0.2, 0.1], current_time_constant=20,
                    q_pose=[1, 2, 3, 4, 5, 6], q_nu=0.5)
    a, m, q = cfg.current_transition(0.5)
    np.testing.assert_allclose(a, math.exp(-0.5 / 20))
    np.testing.assert_allclose(q, np.array([0.09, 0.04, 0.01]) * (1 - math.exp(-1 / 20)))
    np.testing.assert_allclose(cfg.process_covariance(0.5)[:12],
                               np.r_[np.arange(1, 7) * 0.5, np.full(6, 0.25)])


# --- the consistency report ---------------------------------------------------------------


def test_chi2_bounds_are_the_quantiles_of_the_average() -> None:
    lo, hi = chi2_bounds(12, 50)
    assert lo == pytest.approx(chi2.ppf(0.025, 600) / 50)
    assert hi == pytest.approx(chi2.ppf(0.975, 600) / 50)
    assert lo < 12 < hi
    assert all(math.isnan(v) for v in chi2_bounds(6, 0))


def test_consistency_of_synthetic_logs(rng: np.random.Generator) -> None:
    """Consistent samples (chi-square draws) lie in the bounds, 5x too large ones do not; the
    window and NaN steps are respected."""
    logs = []
    for _ in range(30):
        log = SimLog.allocate(200)
        log.t = 0.5 * np.arange(200)
        nees = rng.chisquare(12, 200)
        nees[:60] = 1e6  # t < 30 s: outside the window
        nis = 5 * rng.chisquare(6, 200)
        nis[100] = np.nan
        log.estimator_info = {"nees": nees, "nis": nis}
        logs.append(log)
    c = consistency(logs, t_start=30.0)
    assert c["nees_n"] == 30 * 140 and c["nis_n"] == 30 * 140 - 30
    assert c["nees_lo"] <= c["nees_mean"] <= c["nees_hi"]
    assert 0.85 <= c["nees_in_bounds"] <= 1.0
    assert c["nis_mean"] > c["nis_hi"] and c["nis_in_bounds"] < 0.05
    assert c["nees_dof"] == 12 and c["nis_dof"] == 6
    assert c["nees_median_chi2"] == pytest.approx(chi2.ppf(0.5, 12))
    assert c["nees_median"] == pytest.approx(c["nees_median_chi2"], rel=0.05)
    logs[0].truncate(120)  # a diverged run: shorter, the steps after its end use the others
    c = consistency(logs, t_start=30.0)
    assert c["nees_n"] == 29 * 140 + 60
    assert 0.85 <= c["nees_in_bounds"] <= 1.0
    one = consistency(logs[1], 30.0)
    assert math.isnan(one["nees_in_bounds"])
    assert one["nees_mean"] == pytest.approx(logs[1].estimator_info["nees"][60:].mean())
    none = consistency([SimLog.allocate(3)])
    assert math.isnan(none["nees_mean"]) and none["nees_n"] == 0


@pytest.mark.parametrize("kind", ["ekf", "mhe"])
def test_known_start_includes_the_initial_velocity(kind: str) -> None:
    """``initial: initial`` starts from the whole known state (pose and ``initial.nu``): a vehicle
    started on a 0.5 m/s line at 0.5 m/s, tracked by ltv_mpc from clean measurements, tracks as
    with the true state (before the fix the prior velocity was 0, the controller braked the
    vehicle to 0.07 m/s and err_max was 2.1 m)."""
    sets = ["trajectory={kind: line, start: [0, 0, 2], direction: [1, 0, 0], speed: 0.5}",
            "initial.eta=[0, 0, 2, 0, 0, 0]", "initial.nu=[0.5, 0, 0, 0, 0, 0]", "sim.duration=20"]
    root = ROOT / "configs" / "improved"
    s = load_scenario(root / "spiral_none_clean.yaml", [*sets, f"estimator.kind={kind}"])
    est = build_estimator(s)
    first = est.reset(build(s).setup, np.array([0, 0, 2, 0, 0, 0], dtype=float))
    assert first.x[6] == pytest.approx(0.5, abs=1e-6)
    ideal = rovtrack.simulate(load_scenario(root / "spiral_none_clean.yaml", [*sets, "estimator.kind=ideal"]))
    log = rovtrack.simulate(s)
    e = rovtrack.metrics.compute(log, 0.0)["err_max"]
    e_ideal = rovtrack.metrics.compute(ideal, 0.0)["err_max"]
    assert e_ideal < 0.05
    assert e < 2.0 * e_ideal
