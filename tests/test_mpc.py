"""Condensed MPC (eqs 41-74) and the discrete model (eqs 21-28) against independent solves.

References: a direct simulation of x(k+1) = A x + B tau + E d + e0 with
tau(k+i) = tau(k-1) + sum_{j<=i} h_j; the finite-horizon LQR of a backward Riccati recursion
on the augmented state [x; tau_prev; 1]; a sparse QP with the states as variables solved by
piqp.SparseSolver; KKT conditions from finite differences of the simulated cost.
"""

from __future__ import annotations

import numpy as np
import piqp
import pytest
import scipy.sparse as sp

from rovtrack.control.mpc.common import QP_MAX_ITER, QP_SOLVED, MpcConfig
from rovtrack.control.mpc.condensed import CondensedMpc
from rovtrack.model.discrete import DiscreteModel
from rovtrack.model.kinematics import J, Rzyx
from rovtrack.model.plant import Integrator, Plant
from rovtrack.model.vehicle import DynamicsForm, RovModel, RovParams
from tests.linear_models import random_model, real_model

K = np.hstack([np.eye(6), np.zeros((6, 6))])
BIG = [1e5] * 6  # "no bound" for O(1) problems (piqp stalls with bounds at 1e9)


def _simulate(model, x0, d, tau_prev, H):
    """Outputs K x(k+1..k+N) of the frozen linear model for the increments H (N, 6)."""
    x, tau, out = x0.copy(), tau_prev.copy(), []
    c = model.E @ d + model.e0
    for h in H:
        tau = tau + h
        x = model.A @ x + model.B @ tau + c
        out.append(K @ x)
    return np.array(out)


def _cost(model, x0, d, tau_prev, H, y_ref, qy, qu):
    Y = _simulate(model, x0, d, tau_prev, H)
    return float(np.sum(qy * (Y - y_ref) ** 2) + np.sum(qu * H**2))


def _lqr_sequence(model, x0, d, tau_prev, y_ref, qy, qu):
    """Finite-horizon LQR on s = [x; tau_prev; 1], input h, stage cost |K x_{i} - yd_i|^2_Qy
    (i = 1..N) + |h_{i-1}|^2_Qu: backward Riccati, then the closed-loop forward pass."""
    N = len(y_ref)
    c = model.E @ d + model.e0
    n = 19
    Aa = np.zeros((n, n))
    Aa[:12, :12], Aa[:12, 12:18], Aa[:12, 18] = model.A, model.B, c
    Aa[12:18, 12:18] = np.eye(6)
    Aa[18, 18] = 1.0
    Ba = np.zeros((n, 6))
    Ba[:12], Ba[12:18] = model.B, np.eye(6)
    Qy, Qu = np.diag(qy), np.diag(qu)

    def stage(i: int) -> np.ndarray:  # cost on s_i, i = 1..N
        G = np.zeros((6, n))
        G[:, :6] = np.eye(6)
        G[:, 18] = -y_ref[i - 1]
        return G.T @ Qy @ G

    P = stage(N)
    gains = [None] * N
    for i in range(N - 1, -1, -1):
        S = Qu + Ba.T @ P @ Ba
        Kg = np.linalg.solve(S, Ba.T @ P @ Aa)
        gains[i] = Kg
        P = (stage(i) if i > 0 else 0.0) + Aa.T @ P @ (Aa - Ba @ Kg)
        P = 0.5 * (P + P.T)
    s = np.r_[x0, tau_prev, 1.0]
    H = []
    for i in range(N):
        h = -gains[i] @ s
        H.append(h)
        s = Aa @ s + Ba @ h
    return np.array(H)


def _sparse_qp(model, x0, d, tau_prev, y_ref, qy, qu, lo, hi):
    """States as variables: z = [x_1..x_N, tau_0..tau_{N-1}, h_0..h_{N-1}], solved by piqp's
    sparse solver with dynamics as equality constraints."""
    N = len(y_ref)
    nx, nt, nh = 12 * N, 6 * N, 6 * N
    c = model.E @ d + model.e0
    Pq = sp.block_diag(
        [sp.kron(sp.eye(N), sp.csc_matrix(2 * K.T @ np.diag(qy) @ K)),
         sp.csc_matrix((nt, nt)), sp.diags(np.tile(2 * qu, N))],
        format="csc",
    )
    g = np.zeros(nx + nt + nh)
    for i in range(N):
        g[12 * i : 12 * i + 12] = -2 * K.T @ (qy * y_ref[i])
    # x_{i+1} - A x_i - B tau_i = c (x_0 known), tau_i - tau_{i-1} - h_i = 0 (tau_{-1} known)
    Ax = sp.kron(sp.eye(N), sp.eye(12)) - sp.kron(sp.eye(N, k=-1), sp.csc_matrix(model.A))
    Ax_t = -sp.kron(sp.eye(N), sp.csc_matrix(model.B))
    At_t = sp.kron(sp.eye(N) - sp.eye(N, k=-1), sp.eye(6))
    At_h = -sp.eye(nh)
    Aeq = sp.bmat([[Ax, Ax_t, None], [None, At_t, At_h]], format="csc")
    b = np.zeros(nx + nt)
    b[: 12 * N] = np.tile(c, N)
    b[:12] += model.A @ x0
    b[nx : nx + 6] = tau_prev
    x_l = np.r_[np.full(nx + nt, -np.inf), np.tile(lo, N)]
    x_u = np.r_[np.full(nx + nt, np.inf), np.tile(hi, N)]
    s = piqp.SparseSolver()
    s.settings.eps_abs, s.settings.eps_rel = 1e-10, 1e-11
    s.setup(Pq, g, Aeq, b, None, None, None, x_l, x_u)
    assert s.solve() == piqp.PIQP_SOLVED
    z = np.asarray(s.result.x)
    return z[nx + nt :].reshape(N, 6)


def _case(rng: np.random.Generator, kind: str):
    if kind == "real":
        model, x0, d = real_model(rng)
        qy = np.array([1e4, 1e4, 1e4, 1e3, 1e3, 1e3])
        qu = np.array([1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3])
        tau_prev = rng.normal(scale=200, size=6)
        y_ref = x0[:6] + rng.normal(scale=0.5, size=(10, 6))
    else:
        model = random_model(rng, affine=kind == "affine")
        x0 = rng.normal(size=12)
        d = rng.normal(size=6) if kind == "affine" else np.zeros(6)
        qy = rng.uniform(0.5, 2.0, 6)
        qu = rng.uniform(0.1, 1.0, 6)
        tau_prev = rng.normal(size=6) if kind == "affine" else np.zeros(6)
        y_ref = rng.normal(size=(8, 6)) if kind == "affine" else np.zeros((8, 6))
    return model, x0, d, tau_prev, y_ref, qy, qu


def _mpc(N: int, qy, qu, h_max=BIG, h_min=None) -> CondensedMpc:
    return CondensedMpc(
        MpcConfig(horizon=N, Q_y=list(qy), Q_u=list(qu), h_max=list(h_max),
                  h_min=None if h_min is None else list(h_min))
    )


# --- prediction ------------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["linear", "affine", "real"])
def test_prediction_matches_direct_simulation(kind: str, rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, kind)
    N = len(y_ref)
    mpc = _mpc(N, qy, qu)
    P, q = mpc.build(model, x0, d, tau_prev, y_ref)
    Y0 = _simulate(model, x0, d, tau_prev, np.zeros((N, 6)))
    for _ in range(5):
        H = rng.normal(scale=100 if kind == "real" else 1, size=(N, 6))
        Y = _simulate(model, x0, d, tau_prev, H)
        np.testing.assert_allclose(mpc.Theta @ H.ravel(), (Y - Y0).ravel(), rtol=1e-9,
                                   atol=1e-12 * np.abs(Y).max())
    Th = mpc.Theta
    QY = np.tile(qy, N)
    np.testing.assert_allclose(P, 2 * (Th.T @ (QY[:, None] * Th) + np.diag(np.tile(qu, N))),
                               rtol=1e-10, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(q, 2 * Th.T @ (QY * (Y0 - y_ref).ravel()), rtol=1e-9,
                               atol=1e-10 * np.abs(q).max())


@pytest.mark.parametrize("kind", ["linear", "affine", "real"])
def test_qp_objective_equals_simulated_cost(kind: str, rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, kind)
    N = len(y_ref)
    P, q = _mpc(N, qy, qu).build(model, x0, d, tau_prev, y_ref)
    s = 100 if kind == "real" else 1

    def f(H):
        return 0.5 * H.ravel() @ P @ H.ravel() + q @ H.ravel()

    H0 = rng.normal(scale=s, size=(N, 6))
    J0 = _cost(model, x0, d, tau_prev, H0, y_ref, qy, qu)
    for _ in range(5):
        H = rng.normal(scale=s, size=(N, 6))
        J1 = _cost(model, x0, d, tau_prev, H, y_ref, qy, qu)
        assert f(H) - f(H0) == pytest.approx(J1 - J0, rel=1e-8, abs=1e-9 * abs(J0))


def test_structure_of_theta(rng: np.random.Generator) -> None:
    model = random_model(rng, affine=False)
    N = 5
    mpc = _mpc(N, np.ones(6), np.ones(6))
    mpc.build(model, np.zeros(12), np.zeros(6), np.zeros(6), np.zeros((N, 6)))
    T4 = mpc.Theta.reshape(N, 6, N, 6)
    for i in range(N):
        for j in range(N):
            blk = T4[i, :, j, :]
            if j > i:
                assert np.all(blk == 0)
            else:  # K sum_{l=0}^{i-j} A^l B (eq 46, PAPER_NOTES 9)
                ref = sum(np.linalg.matrix_power(model.A, l) @ model.B for l in range(i - j + 1))
                np.testing.assert_allclose(blk, K @ ref, rtol=1e-10, atol=1e-12)


# --- unconstrained: finite-horizon LQR ---------------------------------------------------------
@pytest.mark.parametrize("kind", ["linear", "affine", "real"])
def test_unconstrained_equals_finite_horizon_lqr(kind: str, rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, kind)
    N = len(y_ref)
    H_lqr = _lqr_sequence(model, x0, d, tau_prev, y_ref, qy, qu)
    assert np.abs(H_lqr).max() > 1e-3  # a non-trivial problem
    scale = np.abs(H_lqr).max()
    # bounds far from the solution, not astronomically so (piqp stalls at +-1e9)
    mpc = _mpc(N, qy, qu, h_max=[1e3 * scale] * 6)
    P, q = mpc.build(model, x0, d, tau_prev, y_ref)
    H_cf = -np.linalg.solve(P, q).reshape(N, 6)
    np.testing.assert_allclose(H_cf, H_lqr, rtol=1e-7, atol=1e-8 * scale)
    res = mpc.solve(model, x0, d, tau_prev, y_ref)
    assert res.status == QP_SOLVED
    np.testing.assert_allclose(res.h, H_lqr[0], rtol=1e-5, atol=1e-6 * scale)
    np.testing.assert_allclose(res.H, H_lqr, rtol=1e-5, atol=1e-6 * scale)


def test_affine_free_lqr_without_constant_state(rng: np.random.Generator) -> None:
    """d = 0, e0 = 0, y_ref = 0, tau_prev = 0: plain LQR on [x; tau] without the constant."""
    model = random_model(rng, affine=False)
    N, qy, qu = 6, np.ones(6), np.full(6, 0.5)
    x0 = rng.normal(size=12)
    Aa = np.block([[model.A, model.B], [np.zeros((6, 12)), np.eye(6)]])
    Ba = np.vstack([model.B, np.eye(6)])
    Qs = np.zeros((18, 18))
    Qs[:6, :6] = np.diag(qy)
    P = Qs.copy()
    Kg = None
    for i in range(N - 1, -1, -1):
        Kg = np.linalg.solve(np.diag(qu) + Ba.T @ P @ Ba, Ba.T @ P @ Aa)
        P = (Qs if i > 0 else 0.0) + Aa.T @ P @ (Aa - Ba @ Kg)
    h0 = -Kg @ np.r_[x0, np.zeros(6)]
    res = _mpc(N, qy, qu, h_max=[1e4] * 6).solve(model, x0, np.zeros(6), np.zeros(6), np.zeros((N, 6)))
    np.testing.assert_allclose(res.h, h0, rtol=1e-5, atol=1e-7 * np.abs(h0).max())


# --- constrained: independent sparse QP, bounds, KKT ---------------------------------------
@pytest.mark.parametrize("kind", ["affine", "real"])
def test_constrained_equals_sparse_formulation(kind: str, rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, kind)
    N = len(y_ref)
    H_free = _lqr_sequence(model, x0, d, tau_prev, y_ref, qy, qu)
    hi = 0.3 * np.abs(H_free).max(axis=0)
    lo = -0.5 * hi
    mpc = _mpc(N, qy, qu, h_max=hi, h_min=lo)
    res = mpc.solve(model, x0, d, tau_prev, y_ref)
    assert res.status == QP_SOLVED
    H = res.H
    # bounds hold
    assert np.all(H >= lo - 1e-12) and np.all(H <= hi + 1e-12)
    scale = hi.max()
    at_lo = np.isclose(H, lo, atol=1e-6 * scale)
    at_hi = np.isclose(H, hi, atol=1e-6 * scale)
    free = ~(at_lo | at_hi)
    assert (at_lo | at_hi).sum() >= 3 and free.sum() >= 3
    # an independent solve
    H_sp = _sparse_qp(model, x0, d, tau_prev, y_ref, qy, qu, lo, hi)
    np.testing.assert_allclose(H, H_sp, rtol=1e-5, atol=1e-5 * scale)
    # KKT on the simulated cost (quadratic: central differences are exact up to round-off)
    eps = 1e-3 * scale
    grad = np.zeros_like(H)
    for idx in np.ndindex(*H.shape):
        Hp, Hm = H.copy(), H.copy()
        Hp[idx] += eps
        Hm[idx] -= eps
        grad[idx] = (
            _cost(model, x0, d, tau_prev, Hp, y_ref, qy, qu)
            - _cost(model, x0, d, tau_prev, Hm, y_ref, qy, qu)
        ) / (2 * eps)
    gtol = 1e-4 * np.abs(grad).max()
    assert np.all(np.abs(grad[free]) < gtol)
    assert np.all(grad[at_lo] > -gtol)  # pushing further down would not help
    assert np.all(grad[at_hi] < gtol)


def test_default_bounds_are_section4() -> None:
    lo, hi = MpcConfig().bounds()
    np.testing.assert_array_equal(hi, [300, 300, 300, 150, 150, 150])
    np.testing.assert_array_equal(lo, -hi)
    mpc = CondensedMpc(MpcConfig())
    np.testing.assert_array_equal(mpc.H_max, np.tile(hi, 10))
    np.testing.assert_array_equal(mpc.H_min, np.tile(lo, 10))


def test_literal_settings_hit_the_bounds(rng: np.random.Generator) -> None:
    # with the paper's weights and a 5 m offset every bound must still hold
    dm = DiscreteModel(RovModel(RovParams()), 0.5)
    x0 = np.zeros(12)
    dm.update(x0, np.zeros(6))
    mpc = CondensedMpc(MpcConfig(Q_u=[1e-6] * 6))
    y_ref = np.tile([5.0, -5, 5, 0, 0, 0], (10, 1))
    res = mpc.solve(dm, x0, np.zeros(6), np.zeros(6), y_ref)
    assert res.status == QP_SOLVED
    assert np.all(np.abs(res.H) <= np.tile([300, 300, 300, 150, 150, 150], (10, 1)) + 1e-9)
    assert res.h[0] == pytest.approx(300, rel=1e-6)


# --- noise in the cost (eqs 60-72) -------------------------------------------------------
def test_noise_in_cost_equals_shifted_reference(rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, "affine")
    N = len(y_ref)
    F = np.array([0.4, 0.3, 0.3, 0.2, 0.4, 0.3])
    offset = F * rng.normal(size=6)
    mpc = _mpc(N, qy, qu)
    P1, q1 = mpc.build(model, x0, d, tau_prev, y_ref, offset)
    P1, q1 = P1.copy(), q1.copy()
    P2, q2 = mpc.build(model, x0, d, tau_prev, y_ref - offset)
    np.testing.assert_allclose(P1, P2, rtol=1e-14)
    np.testing.assert_allclose(q1, q2, rtol=1e-10, atol=1e-12)
    # literal eq 71: the extra linear term is 2 [sum_i Theta_i1, ..., sum_i Theta_iN]^T Q_y F n
    P0, q0 = mpc.build(model, x0, d, tau_prev, y_ref)
    colsum = mpc.Theta.reshape(N, 6, N * 6).sum(axis=0)  # (6, 6N)
    np.testing.assert_allclose(q1 - q0, 2 * colsum.T @ (qy * offset), rtol=1e-9, atol=1e-12)
    r1 = mpc.solve(model, x0, d, tau_prev, y_ref, offset)
    r2 = mpc.solve(model, x0, d, tau_prev, y_ref - offset)
    np.testing.assert_allclose(r1.H, r2.H, rtol=1e-8, atol=1e-10)


# --- failure fallback ------------------------------------------------------------------------
def test_iteration_limit_falls_back_to_zero(rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, "affine")
    cfg = MpcConfig(horizon=len(y_ref), Q_y=list(qy), Q_u=list(qu), max_iter=1,
                    unconstrained_first=False)
    res = CondensedMpc(cfg).solve(model, x0, d, tau_prev, y_ref)
    assert res.status == QP_MAX_ITER
    np.testing.assert_array_equal(res.h, 0)
    np.testing.assert_array_equal(res.H, 0)


def test_solver_reuse_across_steps(rng: np.random.Generator) -> None:
    """The solver set up once and updated gives what a fresh solver gives."""
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, "real")
    hi = np.array([300.0, 300, 300, 150, 150, 150])
    warm = _mpc(len(y_ref), qy, qu, h_max=hi)
    warm.solve(model, x0, d, tau_prev, y_ref)
    y2 = y_ref + 1.0
    r_warm = warm.solve(model, x0, d, tau_prev, y2)
    r_cold = _mpc(len(y_ref), qy, qu, h_max=hi).solve(model, x0, d, tau_prev, y2)
    np.testing.assert_allclose(r_warm.H, r_cold.H, rtol=1e-6, atol=1e-6)


# --- the discrete model (eqs 24-26) -----------------------------------------------------------
def test_discrete_model_matrices(rng: np.random.Generator) -> None:
    rm = RovModel(RovParams())
    T = 0.5
    dm = DiscreteModel(rm, T)
    x = np.r_[rng.normal(size=3), 0.1, 0.3, -0.7, rng.normal(scale=0.5, size=6)]
    d = np.r_[rng.normal(scale=0.3, size=3), 0, 0, 0]
    dm.update(x, d)
    Minv = np.linalg.inv(rm.M)
    CD = rm.coriolis(x[6:] - d) + rm.damping(x[6:] - d)
    A = np.block([[np.eye(6), J(x[:6]) * T], [np.zeros((6, 6)), np.eye(6) - Minv @ CD * T]])
    np.testing.assert_allclose(dm.A, A, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(dm.B, np.vstack([np.zeros((6, 6)), Minv * T]), atol=1e-18)
    np.testing.assert_allclose(dm.E, np.vstack([np.zeros((6, 6)), Minv @ CD * T]), atol=1e-15)
    np.testing.assert_array_equal(dm.e0, 0)


@pytest.mark.parametrize("restoring", [False, True])
def test_discrete_model_is_one_euler_step_of_the_plant(
    restoring: bool, rng: np.random.Generator
) -> None:
    """A x + B tau + E d + e0 at the true state and body current = the paper's Euler step."""
    rm = RovModel(RovParams(), restoring=restoring)
    dm = DiscreteModel(rm, 0.5)
    plant = Plant(rm, 0.5, Integrator.euler, 1, DynamicsForm.paper)
    for _ in range(10):
        x = np.r_[rng.normal(size=3), rng.uniform(-0.5, 0.5, 3), rng.normal(scale=0.5, size=6)]
        v_c = np.r_[rng.normal(scale=0.3, size=3), 0, 0, 0]
        d = np.r_[Rzyx(*x[3:6]).T @ v_c[:3], 0, 0, 0]
        tau = rng.normal(scale=500, size=6)
        dm.update(x, d)
        lin = dm.A @ x + dm.B @ tau + dm.affine(d)
        np.testing.assert_allclose(lin, plant.step(x, tau, v_c), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kind", ["linear", "affine", "real"])
def test_infinite_bounds_equal_lqr(kind: str, rng: np.random.Generator) -> None:
    """h_max = inf (YAML .inf) is a truly unconstrained QP for piqp."""
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, kind)
    H_lqr = _lqr_sequence(model, x0, d, tau_prev, y_ref, qy, qu)
    res = _mpc(len(y_ref), qy, qu, h_max=[np.inf] * 6).solve(model, x0, d, tau_prev, y_ref)
    assert res.status == QP_SOLVED
    np.testing.assert_allclose(res.H, H_lqr, rtol=1e-6, atol=1e-7 * np.abs(H_lqr).max())


# --- the unconstrained-first shortcut --------------------------------------------------------
@pytest.mark.parametrize("h_max", [1e5, 1e-3])
def test_unconstrained_first_equals_piqp(rng: np.random.Generator, h_max: float) -> None:
    """Inactive bounds: the Cholesky minimiser is returned without piqp (0 iterations) and
    equals piqp's solution; active bounds: piqp solves it, as without the shortcut."""
    model, x0, d, tau_prev, y_ref, qy, qu = _case(rng, "affine")
    kw = dict(horizon=len(y_ref), Q_y=list(qy), Q_u=list(qu), h_max=[h_max] * 6)
    fast = CondensedMpc(MpcConfig(**kw)).solve(model, x0, d, tau_prev, y_ref)
    ref = CondensedMpc(MpcConfig(**kw, unconstrained_first=False)).solve(
        model, x0, d, tau_prev, y_ref)
    assert fast.status == ref.status == QP_SOLVED
    assert ref.iterations > 0
    if h_max > 1:
        assert fast.iterations == 0 and np.abs(fast.H).max() < h_max
    else:
        assert fast.iterations > 0 and np.isclose(np.abs(fast.H).max(), h_max)
    scale = max(np.abs(ref.H).max(), 1e-12)
    np.testing.assert_allclose(fast.H, ref.H, rtol=0, atol=1e-7 * scale)
