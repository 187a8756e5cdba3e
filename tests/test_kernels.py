"""The compiled (numba) kernels against the numpy expressions of the same formulas, written
out here independently: the condensing of the LTV MPC (``G``, ``Theta = G L``, the free
response, the weighted rows) and the EKF's predict and Joseph update."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rovtrack.control.ltv import condense
from rovtrack.estimation import kernels


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261222)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.parametrize("N", [1, 3, 10])
def test_sensitivities_are_the_products_of_the_stage_jacobians(rng: np.random.Generator, N: int) -> None:
    A = 0.4 * rng.standard_normal((N, 12, 12))
    B = rng.standard_normal((N, 12, 6))
    G, T = np.zeros((12 * N, 6 * N)), np.zeros((12 * N, 6 * N))
    condense.sensitivities(A, B, G, T)
    # G_{i,l} = A_i ... A_{l+1} B_l, written as products of the stage matrices
    ref = np.zeros((12 * N, 6 * N))
    for i in range(N):
        for l in range(i + 1):
            M = B[l]
            for j in range(l + 1, i + 1):
                M = A[j] @ M
            ref[12 * i : 12 * i + 12, 6 * l : 6 * l + 6] = M
    L = np.kron(np.tril(np.ones((N, N))), np.eye(6))
    np.testing.assert_allclose(G, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    np.testing.assert_allclose(T, ref @ L, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_sensitivities_accept_the_rollouts_strided_views(rng: np.random.Generator) -> None:
    """``ExactModel.rollout`` returns transposed views of column-major buffers."""
    N = 4
    Ab = np.asfortranarray(rng.standard_normal((12, 12 * N)))
    Bb = np.asfortranarray(rng.standard_normal((12, 6 * N)))
    Av, Bv = Ab.T.reshape(N, 12, 12).transpose(0, 2, 1), Bb.T.reshape(N, 6, 12).transpose(0, 2, 1)
    assert not Av.flags.c_contiguous
    out = [np.zeros((12 * N, 6 * N)) for _ in range(4)]
    condense.sensitivities(Av, Bv, out[0], out[1])
    condense.sensitivities(np.ascontiguousarray(Av), np.ascontiguousarray(Bv), out[2], out[3])
    assert np.array_equal(out[0], out[2]) and np.array_equal(out[1], out[3])


def test_free_response_and_weighted_rows(rng: np.random.Generator) -> None:
    N, ns = 5, 48  # 4 weighted stages (the terminal stage's rows left to the caller)
    A, B = 0.4 * rng.standard_normal((N, 12, 12)), rng.standard_normal((N, 12, 6))
    G, T = np.zeros((12 * N, 6 * N)), np.zeros((12 * N, 6 * N))
    condense.sensitivities(A, B, G, T)
    c = rng.standard_normal((N, 6))
    X, x_ref = rng.standard_normal((N, 12)), rng.standard_normal((N, 12))
    X[:, 3:6] += 7.0  # angle differences beyond pi: wrapped
    sw = rng.uniform(0.5, 2.0, 12 * N)
    w, e = np.zeros(12 * N), np.zeros((N, 12))
    Tw, ew = np.full((ns + 18, 6 * N), -1.0), np.full(ns + 18, -1.0)
    condense.free_response(G, T, c, X, x_ref, sw, ns, w, e, Tw, ew)
    w_ref = G @ c.reshape(-1)
    d = X - x_ref
    d[:, 3:6] = _wrap(d[:, 3:6])
    e_ref = d + w_ref.reshape(N, 12)
    np.testing.assert_allclose(w, w_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(e, e_ref, rtol=1e-13, atol=1e-13)
    assert np.all(np.abs(e[:, 3:6] - w_ref.reshape(N, 12)[:, 3:6]) <= np.pi)
    np.testing.assert_allclose(Tw[:ns], sw[:ns, None] * T[:ns], rtol=1e-15, atol=0)
    np.testing.assert_allclose(ew[:ns], sw[:ns] * e.reshape(-1)[:ns], rtol=1e-15, atol=0)
    assert (Tw[ns:] == -1.0).all() and (ew[ns:] == -1.0).all()  # the terminal rows untouched


def _spd(rng: np.random.Generator, n: int) -> np.ndarray:
    M = rng.standard_normal((n, n))
    return M @ M.T / n + 0.1 * np.eye(n)


def _scratch() -> tuple[np.ndarray, ...]:
    """nu, Kt, Lc, sn, T, IKH"""
    return (np.zeros(6), np.zeros((6, 15)), np.zeros((6, 6)), np.zeros(6), np.zeros((15, 15)),
            np.zeros((15, 15)))


def test_predict_is_f_p_ft_plus_q(rng: np.random.Generator) -> None:
    P = _spd(rng, 15)
    A, E = rng.standard_normal((12, 12)), rng.standard_normal((12, 3))
    a, m, q = rng.uniform(0.5, 1, 3), rng.standard_normal(3), rng.uniform(0, 1, 15)
    z, xn = rng.standard_normal(15), rng.standard_normal(12)
    F = np.block([[A, E], [np.zeros((3, 12)), np.diag(a)]])
    P_ref = F @ P @ F.T + np.diag(q)
    z_ref = np.r_[xn, m + a * (z[12:] - m)]
    kernels.predict(z, xn, P, np.asfortranarray(A), np.asfortranarray(E), a, m, q, np.zeros((15, 15)))
    np.testing.assert_allclose(P, P_ref, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(z, z_ref, rtol=1e-15, atol=0)


def test_joseph_update_is_the_textbook_update(rng: np.random.Generator) -> None:
    P, R = _spd(rng, 15), rng.uniform(0.01, 0.2, 6)
    z, y = rng.standard_normal(15), rng.standard_normal(6)
    y[3:] += 2 * np.pi  # the angle innovations are wrapped
    H = np.hstack([np.eye(6), np.zeros((6, 9))])
    nu = y - z[:6]
    nu[3:] = _wrap(nu[3:])
    S = H @ P @ H.T + np.diag(R)
    K = P @ H.T @ np.linalg.inv(S)
    IKH = np.eye(15) - K @ H
    P_ref = IKH @ P @ IKH.T + K @ np.diag(R) @ K.T
    z_ref, nis_ref = z + K @ nu, float(nu @ np.linalg.solve(S, nu))
    sc = _scratch()
    nis = kernels.joseph_update(z, P, y, R, *sc)
    assert math.isclose(nis, nis_ref, rel_tol=1e-12)
    np.testing.assert_allclose(z, z_ref, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(P, P_ref, rtol=1e-12, atol=1e-13)
    assert np.array_equal(P, P.T)
    np.testing.assert_allclose(sc[1], K.T, rtol=1e-12, atol=1e-13)  # K^T left in Kt


@pytest.mark.parametrize("bad", [-1.0, math.nan])
def test_joseph_update_fails_on_an_indefinite_innovation_covariance(
    rng: np.random.Generator, bad: float
) -> None:
    P = _spd(rng, 15)
    P[2, 2] = bad
    P0, z = P.copy(), rng.standard_normal(15)
    nis = kernels.joseph_update(z, P, np.zeros(6), np.full(6, 1e-3), *_scratch())
    assert math.isnan(nis) and np.isnan(z).all()
    assert np.array_equal(P, P0, equal_nan=True)


def test_current_sequence_is_the_transition_applied_step_by_step(rng: np.random.Generator) -> None:
    v0, a, m = rng.standard_normal(3), rng.uniform(0.5, 1, 3), rng.standard_normal(3)
    out = np.zeros((7, 3))
    kernels.current_sequence(v0, a, m, out)
    v = v0.copy()
    for j in range(7):
        np.testing.assert_array_equal(out[j], v)
        v = m + a * (v - m)


@pytest.mark.parametrize("n", [1, 2, 9])
def test_window_residuals_are_the_stacked_whitened_residuals_and_sensitivities(
    rng: np.random.Generator, n: int
) -> None:
    """Against the window written out: ``z_{j+1} = [X_j; v_{j+1}]``, ``S_{j+1} = F_j S_j``,
    residual rows ``Rs (y_j - H z_j)`` (angles wrapped), zero where there is no measurement."""
    s = rng.standard_normal(15)
    X, vcs = rng.standard_normal((max(n - 1, 0), 12)), rng.standard_normal((n, 3))
    vcs[0] = s[12:]
    A, E = 0.4 * rng.standard_normal((max(n - 1, 0), 12, 12)), rng.standard_normal((max(n - 1, 0), 12, 3))
    a = rng.uniform(0.5, 1, 3)
    y = rng.standard_normal((n, 6)) + np.r_[0, 0, 0, 7, -7, 7]
    measured = np.ones(n, dtype=bool)
    measured[n // 2] = n == 1  # one dropout when there is room for it
    Rs = rng.uniform(1, 5, 6)
    J, e = np.full((6 * n, 15), np.nan), np.full(6 * n, np.nan)
    z, S = np.zeros(15), np.zeros((15, 15))
    kernels.window_residuals(s, X, vcs, A, E, a, y, measured, Rs, J, e, z, S, np.zeros((15, 15)))
    zr, Sr = s.copy(), np.eye(15)
    for j in range(n):
        rows = slice(6 * j, 6 * j + 6)
        if measured[j]:
            d = y[j] - zr[:6]
            d[3:] = _wrap(d[3:])
            np.testing.assert_allclose(e[rows], Rs * d, rtol=1e-14, atol=1e-14)
            np.testing.assert_allclose(J[rows], Rs[:, None] * Sr[:6], rtol=1e-12, atol=1e-12)
        else:
            assert (e[rows] == 0).all() and (J[rows] == 0).all()
        if j < n - 1:
            F = np.block([[A[j], E[j]], [np.zeros((3, 12)), np.diag(a)]])
            zr, Sr = np.r_[X[j], vcs[j + 1]], F @ Sr
    np.testing.assert_array_equal(z, zr)
    np.testing.assert_allclose(S, Sr, rtol=1e-12, atol=1e-12 * np.abs(Sr).max())


def test_attitude_rows_and_the_feasibility_check(rng: np.random.Generator) -> None:
    N, lim = 4, 0.3
    A, B = 0.4 * rng.standard_normal((N, 12, 12)), rng.standard_normal((N, 12, 6))
    G, T = np.zeros((12 * N, 6 * N)), np.zeros((12 * N, 6 * N))
    condense.sensitivities(A, B, G, T)
    X, w = 0.2 * rng.standard_normal((N, 12)), 0.05 * rng.standard_normal(12 * N)
    X[1, 3] += 2 * np.pi  # wrapped
    gl, gu = np.zeros(2 * N), np.zeros(2 * N)
    condense.attitude_rows(X, w, lim, gl, gu)
    xa = _wrap(X[:, 3:5] + w.reshape(N, 12)[:, 3:5]).reshape(-1)
    np.testing.assert_allclose(gl, -lim - xa, rtol=0, atol=1e-15)
    np.testing.assert_allclose(gu, lim - xa, rtol=0, atol=1e-15)
    T_att = T.reshape(N, 12, 6 * N)[:, 3:5, :].reshape(2 * N, -1)
    lo, hi = np.full(6 * N, -1.0), np.full(6 * N, 1.0)
    seen = set()
    for _ in range(200):
        H = rng.uniform(-1.2, 1.2, 6 * N) * rng.choice([0.02, 0.2, 1.0])
        ga = T_att @ H
        expect_box = bool((H >= lo).all() and (H <= hi).all())
        expect = expect_box and bool((ga >= gl).all() and (ga <= gu).all())
        assert condense.within(H, lo, hi, T, gl, gu, 2 * N) == expect
        assert condense.within(H, lo, hi, T, gl, gu, 0) == expect_box
        seen.add((expect_box, expect))
    assert seen == {(True, True), (True, False), (False, False)}  # every case met
    H = np.zeros(6 * N)
    H[3] = np.nan
    assert not condense.within(H, lo, hi, T, gl, gu, 0)
