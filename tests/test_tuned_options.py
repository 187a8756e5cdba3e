"""Options added for the tuned scenarios (docs/tuned.md): the literal behaviour is the default.

``estimator.linearisation: jacobian`` (EKF form of the ESKF) is checked against independent
references: the Euler step of the vehicle model written out from ``kinematics.J`` and
``RovModel``; at rest it must coincide with the literal coefficient-matrix filter.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rovtrack.config import load_scenario
from rovtrack.estimation.eskf import Eskf, EskfConfig
from rovtrack.model.discrete import DiscreteModel
from rovtrack.model.kinematics import J
from rovtrack.model.vehicle import RovModel, RovParams

ROOT = Path(__file__).resolve().parents[1]


def _pair(cfg: EskfConfig, x0: np.ndarray) -> tuple[Eskf, Eskf]:
    lit = Eskf.from_config(cfg, x0)
    jac = Eskf.from_config(cfg.model_copy(update={"linearisation": "jacobian"}), x0)
    return lit, jac


def test_default_is_the_literal_coefficient_filter() -> None:
    assert EskfConfig().linearisation == "coefficient"
    assert Eskf.from_config(EskfConfig(), np.zeros(12)).linearisation == "coefficient"


def test_jacobian_equals_coefficient_at_rest(rng: np.random.Generator) -> None:
    """At nu = 0, d = 0 the Jacobian of eq 21 is eq 33's A_d (C(0) = 0, D(0) = D_lin, and
    d(J(eta) nu)/d eta = 0): one step of both forms must agree."""
    model = RovModel(RovParams())
    dm = DiscreteModel(model, 0.5)
    x0 = np.zeros(12)
    x0[:6] = [1.0, -2.0, 3.0, 0.1, -0.05, 0.3]
    cfg = EskfConfig(theta0=0.5, q_k=[1e-4] * 6, Q2=1e-4)
    lit, jac = _pair(cfg, x0)
    y = x0[:6] + 1e-9 * rng.standard_normal(6)  # innovation ~0: the corrected state stays at rest
    tau = np.zeros(6)
    dm.update(lit.x_hat, lit.d_hat)
    lit.update(y, tau, dm)
    jac.update(y, tau, dm)
    np.testing.assert_allclose(jac.z, lit.z, atol=1e-9)
    # central differences of the |nu| nu damping at 0 differ from D_lin by O(D_quad h)
    np.testing.assert_allclose(jac.P, lit.P, rtol=1e-5, atol=1e-8)


def test_jacobian_state_is_the_euler_step_at_the_corrected_estimate() -> None:
    """With a vanishing gain (P = 0) the estimate moves by the Euler step of eqs 1 and 5 at
    itself: eta + T J(eta) nu, nu + T M^-1 (tau - (C + D)(nu_r) nu_r)."""
    model = RovModel(RovParams())
    dm = DiscreteModel(model, 0.5)
    x = np.array([1.0, 2.0, -3.0, 0.05, -0.1, 0.7, 1.0, 2.5, 0.3, 0.02, -0.03, 0.1])
    d = np.array([0.2, -0.1, 0.3, 0.0, 0.0, 0.0])
    z0 = np.concatenate([x, d])
    est = Eskf(np.eye(6) * 1e-3, 1.0, np.zeros((18, 18)), z0, np.zeros((18, 18)), "jacobian")
    tau = np.array([100.0, -2000.0, 50.0, 10.0, -20.0, 300.0])
    dm.update(x, d)
    est.update(x[:6], tau, dm)
    T = 0.5
    nu_r = x[6:] - d
    CD = model.coriolis(nu_r) + model.damping(nu_r)
    nu_next = x[6:] + T * np.linalg.solve(model.M, tau - CD @ nu_r)
    eta_next = x[:6] + T * J(x[:6]) @ x[6:]
    np.testing.assert_allclose(est.x_hat, np.concatenate([eta_next, nu_next]), rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(est.d_hat, d, atol=0)


def test_jacobian_matches_finite_differences_of_the_step() -> None:
    """The covariance is propagated with df/dz: check one column against a wide-step
    difference of an independent Euler step."""
    model = RovModel(RovParams())
    T = 0.5

    def f(z: np.ndarray) -> np.ndarray:
        x, d = z[:12], z[12:]
        nu_r = x[6:] - d
        CD = model.coriolis(nu_r) + model.damping(nu_r)
        out = z.copy()
        out[:6] = x[:6] + T * J(x[:6]) @ x[6:]
        out[6:12] = x[6:] - T * np.linalg.solve(model.M, CD @ nu_r)
        return out

    z = np.array([0, 0, 0, 0.1, 0.2, -0.3, 0.8, -1.2, 0.4, 0.05, 0.1, -0.2, 0.1, 0.2, -0.1, 0, 0, 0])
    P0 = np.diag(np.full(18, 1e-2))
    est = Eskf(np.eye(6) * 1e12, 1e-9, np.zeros((18, 18)), z, P0, "jacobian")  # gain ~ 0
    dm = DiscreteModel(model, T)
    dm.update(z[:12], z[12:])
    est.update(z[:6], np.zeros(6), dm)
    F_ref = np.empty((18, 18))
    for i in range(18):
        e = np.zeros(18)
        e[i] = 1e-5
        F_ref[:, i] = (f(z + e) - f(z - e)) / 2e-5
    np.testing.assert_allclose(est.P, F_ref @ P0 @ F_ref.T, rtol=1e-5, atol=1e-9)


def test_tuned_scenarios_load_and_say_what_changed() -> None:
    files = sorted((ROOT / "configs" / "tuned").glob("*.yaml"))
    if not files:
        pytest.skip("no tuned scenarios")
    for f in files:
        s = load_scenario(f)
        assert s.provenance.label == "tuned", f
        assert s.provenance.changes.strip(), f
        assert s.mpc.noise_in_cost is False, f


@pytest.mark.parametrize("restoring", [False, True])
def test_euler_jacobian_equals_central_differences(restoring: bool) -> None:
    """The analytic Jacobian of eq 21's Euler step (EKF form) against central differences of
    the step itself, built from DiscreteModel (A x + E d + e0), on random states."""
    from rovtrack.model.discrete import DiscreteModel, euler_jacobian
    from rovtrack.model.vehicle import RovModel, RovParams

    rng = np.random.default_rng(7)
    model = RovModel(RovParams(), restoring=restoring)
    dm = DiscreteModel(model, 0.5)

    def step(z: np.ndarray) -> np.ndarray:
        dm.update(z[:12], z[12:])
        return dm.A @ z[:12] + dm.E @ z[12:] + dm.e0

    for _ in range(10):
        z = np.r_[rng.normal(size=3), rng.normal(scale=0.5, size=3), rng.normal(size=6),
                  rng.normal(scale=0.3, size=3), rng.normal(scale=0.1, size=3)]
        num = np.zeros((12, 18))
        for i in range(18):
            zp, zm = z.copy(), z.copy()
            zp[i] += 1e-6
            zm[i] -= 1e-6
            num[:, i] = (step(zp) - step(zm)) / 2e-6
        np.testing.assert_allclose(euler_jacobian(model, z[:12], z[12:], 0.5), num,
                                   rtol=1e-7, atol=1e-8)
