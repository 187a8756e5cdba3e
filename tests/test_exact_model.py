"""The plant's own discretisation for controllers and estimators (rovtrack.model.exact):
its step equals the truth plant's to round-off, its Jacobians equal central differences of
the plant's step, and a rollout equals repeated steps."""

from __future__ import annotations

import numpy as np
import pytest

from rovtrack.model.exact import ExactModel
from rovtrack.model.plant import Integrator, Plant
from rovtrack.model.vehicle import DynamicsForm, RovModel, RovParams

CASES = [
    (Integrator.rk4, 2, DynamicsForm.paper, False),
    (Integrator.rk4, 2, DynamicsForm.fossen, True),
    (Integrator.euler, 3, DynamicsForm.paper, True),
]


def _states(rng: np.random.Generator, n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    out = []
    for _ in range(n):
        x = np.r_[rng.normal(scale=5, size=3), rng.normal(scale=0.3, size=3),
                  rng.normal(scale=0.8, size=3), rng.normal(scale=0.1, size=3)]
        out.append((x, rng.normal(scale=400, size=6), rng.normal(scale=0.3, size=3)))
    return out


@pytest.mark.parametrize(("integrator", "substeps", "form", "restoring"), CASES)
def test_step_equals_the_plant_and_jacobians_equal_central_differences(
    rng: np.random.Generator, integrator: Integrator, substeps: int, form: DynamicsForm, restoring: bool
) -> None:
    model = RovModel(RovParams(), restoring=restoring)
    plant = Plant(model, 0.5, integrator, substeps, form)
    em = ExactModel(model, 0.5, integrator, substeps, form)
    for x, tau, vc in _states(rng, 5):
        xn, A, B, E = (np.array(v) for v in em.step(x, tau, vc))
        np.testing.assert_allclose(xn, plant.step(x, tau, vc), rtol=0, atol=1e-12 * (1 + np.abs(xn).max()))
        for J, arg, n in ((A, 0, 12), (B, 1, 6), (E, 2, 3)):
            fd = np.zeros((12, n))
            for i in range(n):
                h = 1e-6 * max(1.0, abs([x, tau, vc][arg][i]))
                args_p = [x.copy(), tau.copy(), vc.copy()]
                args_m = [x.copy(), tau.copy(), vc.copy()]
                args_p[arg][i] += h
                args_m[arg][i] -= h
                fd[:, i] = (plant.step(*args_p) - plant.step(*args_m)) / (2 * h)
            np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-6 * np.abs(J).max())


def test_prediction_along_a_closed_loop_trajectory_equals_the_plant(rng: np.random.Generator) -> None:
    """Chained over 200 steps (the errors would grow if the model differed)."""
    model = RovModel(RovParams())
    plant = Plant(model, 0.5, Integrator.rk4, 2)
    em = ExactModel(model, 0.5, Integrator.rk4, 2)
    x_p = x_e = np.r_[0, 5, 0, 0, 0, 0, 0.5, 0, 0, 0, 0, 0.02]
    vc = np.array([-0.3, 0.3, 0.3])
    for k in range(200):
        tau = 800 * np.sin(0.05 * k + np.arange(6))
        x_p = plant.step(x_p, tau, vc)
        x_e = np.array(em.step(x_e, tau, vc)[0])
    np.testing.assert_allclose(x_e, x_p, rtol=0, atol=1e-9 * np.abs(x_p).max())


def test_rollout_equals_repeated_steps(rng: np.random.Generator) -> None:
    model = RovModel(RovParams(), restoring=True)
    em = ExactModel(model, 0.5, Integrator.rk4, 2, DynamicsForm.fossen)
    x0, _, vc = _states(rng, 1)[0]
    for N in (1, 10, 7):
        taus = rng.normal(scale=300, size=(N, 6))
        X, A, B = (np.array(v) for v in em.rollout(x0, taus, vc))
        assert X.shape == (N, 12) and A.shape == (N, 12, 12) and B.shape == (N, 12, 6)
        x = x0
        for j in range(N):
            xn, Aj, Bj, _ = (np.array(v) for v in em.step(x, taus[j], vc))
            np.testing.assert_array_equal(A[j], Aj)
            np.testing.assert_array_equal(B[j], Bj)
            np.testing.assert_array_equal(X[j], xn)
            x = xn


def test_trajectory_with_a_current_per_step_equals_repeated_steps(rng: np.random.Generator) -> None:
    """The moving-horizon estimator's window: a current of its own at every step, and ``E``."""
    model = RovModel(RovParams(), restoring=True)
    em = ExactModel(model, 0.5, Integrator.rk4, 2, DynamicsForm.fossen)
    x0 = _states(rng, 1)[0][0]
    for N in (1, 19, 4):
        taus = rng.normal(scale=300, size=(N, 6))
        vcs = rng.normal(scale=0.3, size=(N, 3))
        X, A, E = (np.array(v) for v in em.trajectory(x0, taus, vcs))
        assert X.shape == (N, 12) and A.shape == (N, 12, 12) and E.shape == (N, 12, 3)
        x = x0
        for j in range(N):
            xn, Aj, _, Ej = (np.array(v) for v in em.step(x, taus[j], vcs[j]))
            np.testing.assert_array_equal(A[j], Aj)
            np.testing.assert_array_equal(E[j], Ej)
            np.testing.assert_array_equal(X[j], xn)
            x = xn
