"""The tracking floor under an increment bound (rovtrack.study.increment_floor) against
independent references: the one-step-ahead floor of the CRB (its rho -> 0 limit), a Monte Carlo
of the LQG policy with a textbook Kalman filter, and the duality it rests on (the bound lies
below every LQG policy that meets the constraint, and touches the best of them)."""

from __future__ import annotations

import numpy as np
import pytest

from rovtrack.study.crb import crb_covariances, predicted_covariances
from rovtrack.study.increment_floor import LinearRun, increment_floor, linear_run, lqg

DT, MASS, R_POS, N = 0.5, 1000.0, 0.3**2, 120


def double_integrator(c: float, n: int = N, start: int = 20) -> LinearRun:
    """A 1-D mass driven by a force changed by the increment u: xi = [p, v, tau]."""
    a = DT * DT / (2 * MASS)
    At = np.array([[1.0, DT, a], [0.0, 1.0, DT / MASS], [0.0, 0.0, 1.0]])
    Bt = np.array([[a], [DT / MASS], [1.0]])
    return LinearRun(
        At=np.broadcast_to(At, (n - 1, 3, 3)).copy(), Bt=np.broadcast_to(Bt, (n - 1, 3, 1)).copy(),
        H=np.array([[1.0, 0.0, 0.0]]), R=np.array([[R_POS]]), J0=np.diag([1e4, 1e4, 1e12]),
        pos=(0,), window=np.arange(n) >= start, c=np.array([c]),
    )


def test_free_limit_is_the_one_step_ahead_floor() -> None:
    run = double_integrator(c=1e6)
    P = crb_covariances(run.At, np.zeros((3, 3)), run.H, run.R, run.J0)
    one_step = predicted_covariances(run.At, np.zeros((3, 3)), P)[:, 0, 0]
    cheap = lqg(run, np.array([1e-14]))
    assert cheap.J_e == pytest.approx(one_step[run.window].mean(), rel=1e-5)
    fl = increment_floor(run)
    assert fl.rms_free**2 == pytest.approx(one_step[run.window].mean(), rel=1e-4)


def test_lqg_cost_equals_a_monte_carlo_of_the_policy() -> None:
    """Simulate the linear-Gaussian run with a textbook Kalman filter and u = -L xi_hat."""
    run = double_integrator(c=1e4)
    rho = np.array([1e-7])
    res = lqg(run, rho)
    rng = np.random.default_rng(7)
    m = 20000
    P0 = np.linalg.inv(run.J0)
    x = rng.standard_normal((m, 3)) @ np.linalg.cholesky(P0).T
    xh = np.zeros((m, 3))
    P = P0.copy()
    A, B, H, R = run.At[0], run.Bt[0], run.H, run.R
    e2 = np.zeros(N)
    u2 = 0.0
    for k in range(N):
        y = x[:, :1] + np.sqrt(R_POS) * rng.standard_normal((m, 1))
        K = P @ H.T / (H @ P @ H.T + R)
        xh = xh + (y - xh @ H.T) @ K.T
        P = (np.eye(3) - K @ H) @ P
        e2[k] = np.mean(x[:, 0] ** 2)
        if k == N - 1:
            break
        u = -xh @ res.L[k].T
        u2 += float(np.mean(u[:, 0] ** 2))
        x = x @ A.T + u @ B.T
        xh = xh @ A.T + u @ B.T
        P = A @ P @ A.T
    assert e2[run.window].mean() == pytest.approx(res.J_e, rel=0.03)
    assert u2 == pytest.approx(res.u2[0], rel=0.03)
    assert np.trace(res.P_pos[run.window], axis1=1, axis2=2) == pytest.approx(e2[run.window], rel=0.06)


def test_floor_is_below_every_feasible_policy_and_touches_the_best() -> None:
    run = double_integrator(c=5.0**2)
    fl = increment_floor(run)
    feasible = []
    for rho in np.logspace(-12, -2, 401):
        r = lqg(run, np.array([rho]))
        if r.u2[0] <= (N - 1) * run.c[0]:
            feasible.append(r.J_e)
    assert feasible and fl.converged
    assert fl.rms**2 <= min(feasible) * (1 + 1e-9)
    assert fl.rms**2 == pytest.approx(min(feasible), rel=0.01)
    assert fl.rms > fl.rms_free * 1.05  # the bound binds at 5 N a step
    assert fl.u_rms[0] == pytest.approx(np.sqrt(run.c[0]), rel=1e-3)  # complementary slackness


def test_floor_falls_with_a_larger_bound() -> None:
    floors = [increment_floor(double_integrator(c=h * h)) for h in (2.0, 5.0, 20.0, 1e4)]
    rms = [f.rms for f in floors]
    assert all(a > b for a, b in zip(rms, rms[1:], strict=False))
    assert rms[-1] == pytest.approx(floors[0].rms_free, rel=1e-3)
    assert all(f.rms >= f.rms_free * (1 - 1e-9) for f in floors)


def test_an_infinite_bound_is_refused() -> None:
    with pytest.raises(ValueError, match="finite bound"):
        increment_floor(double_integrator(c=np.inf))


def test_rov_known_current_filter_and_free_floor_against_the_reference_filter() -> None:
    """Along the spiral with a 0.9 m/s current: the augmented filter (tau known) equals the
    12-state filter of rovtrack.study.sine_mode, and the free floor its one-step prediction."""
    import rovtrack
    from rovtrack.model.exact import ExactModel
    from rovtrack.model.vehicle import RovModel
    from rovtrack.study.sine_mode import mode_series

    s = rovtrack.load_scenario("configs/improved/spiral_random.yaml", overrides=["sim.duration=40"])
    v = np.array([0.8, -0.4, 0.1])
    run = linear_run(s, v, np.asarray(s.controller.h_max, dtype=float), t_start=20.0, current="known")
    ms = mode_series(s, v)
    P = crb_covariances(run.At, np.zeros(run.At.shape[1:]), run.H, run.R, run.J0)
    np.testing.assert_allclose(P[:, :12, :12], ms.P, rtol=1e-6, atol=1e-12)
    em = ExactModel(RovModel(s.truth_vehicle, restoring=s.restoring_on), s.sim.dt,
                    s.plant.integrator, s.plant.substeps, s.plant.dynamics)
    A = np.array([em.step(ms.x_ref[k], ms.tau_ff[k], v)[1].copy() for k in range(len(ms.t) - 1)])
    one_step = np.trace((A @ ms.P[:-1] @ A.transpose(0, 2, 1))[:, :3, :3], axis1=1, axis2=2)
    fl = increment_floor(run)
    assert fl.rms_free**2 == pytest.approx(one_step[run.window[1:]].mean(), rel=1e-3)
    assert fl.rms >= fl.rms_free * (1 - 1e-9)
