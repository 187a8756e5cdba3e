"""Compiled (numba) kernels of the estimators' algebra: the EKF's predict and Joseph update
(:class:`~rovtrack.estimation.ekf.Ekf`) and the moving-horizon estimator's window
(:class:`~rovtrack.estimation.mhe.Mhe`).

On 15 states each is a few thousand multiply-adds per step (the window's: per window step); as
numpy calls (~20 per step, ~10 per window step) it was mostly call overhead. The algebra is
the textbook one (docs/ekf.md, docs/mhe.md), written out:

* :func:`predict`: the state from the model's step and the current's transition,
  ``P <- F P F^T + Q`` with ``F = [[A, E], [0, diag(a_c)]]`` (``A = dx+/dx`` 12x12,
  ``E = dx+/dv_c`` 12x3) and ``Q`` diagonal;
* :func:`joseph_update`: with ``H = [I_6, 0]``, ``nu = y - z[:6]`` (angles wrapped to [-pi,
  pi)), ``S = P[:6, :6] + diag(R)`` by its Cholesky factor, ``K^T = S^-1 H P``, ``z <- z + K
  nu``, ``P <- (I - K H) P (I - K H)^T + K R K^T`` (Joseph form), then symmetrised;
* :func:`current_sequence`: the current of each window step, ``v_{j+1} = m + a (v_j - m)``;
* :func:`window_residuals`: along the window's rollout from ``s``, the whitened residuals
  ``R^-1/2 (y_j - H z_j)`` and their Jacobians ``R^-1/2 H S_j``, ``S_{j+1} = F_j S_j``.

The tests hold them against the numpy expressions of the same formulas and against a
textbook linear Kalman filter (tests/test_ekf.py, tests/test_mhe.py).
"""

from __future__ import annotations

import math

import numba

from rovtrack._types import Array

_PI, _2PI = math.pi, 2.0 * math.pi


@numba.njit(cache=True, inline="always")
def _wrap(a: float) -> float:
    """An angle to [-pi, pi): the scalar, compiled form of
    :func:`rovtrack.model.kinematics.wrap_angle` (one per kernel module: numba's cache of a
    kernel does not see a change to a helper in another file)."""
    return (a + _PI) % _2PI - _PI


@numba.njit(cache=True, nogil=True)
def predict(
    z: Array, xn: Array, P: Array, A: Array, E: Array, a_c: Array, m_c: Array, Q: Array, T: Array,
) -> None:
    """The prediction in place: ``z[:12] <- xn`` (the model's step), ``z[12:] <- m_c + a_c
    (z[12:] - m_c)``, ``P <- F P F^T + diag(Q)`` (15x15; ``T`` 15x15 scratch)."""
    n = 15
    for i in range(12):
        z[i] = xn[i]
    for m in range(3):
        z[12 + m] = m_c[m] + a_c[m] * (z[12 + m] - m_c[m])
    for r in range(12):  # T = F P
        for c in range(n):
            s = 0.0
            for k in range(12):
                s += A[r, k] * P[k, c]
            for m in range(3):
                s += E[r, m] * P[12 + m, c]
            T[r, c] = s
    for m in range(3):
        for c in range(n):
            T[12 + m, c] = a_c[m] * P[12 + m, c]
    for r in range(n):  # P = T F^T + Q
        for c in range(12):
            s = 0.0
            for k in range(12):
                s += T[r, k] * A[c, k]
            for m in range(3):
                s += T[r, 12 + m] * E[c, m]
            P[r, c] = s
        for m in range(3):
            P[r, 12 + m] = T[r, 12 + m] * a_c[m]
        P[r, r] += Q[r]


@numba.njit(cache=True, nogil=True)
def joseph_update(
    z: Array, P: Array, y: Array, R: Array, nu: Array, Kt: Array, Lc: Array, sn: Array, T: Array,
    IKH: Array,
) -> float:
    """The measurement update of ``z`` (15) and ``P`` (15x15) in place from ``y`` (6); returns
    the NIS ``nu^T S^-1 nu``, or NaN (``z`` set to NaN, ``P`` untouched) if ``S`` is not
    positive definite (``P`` is no longer a covariance). Scratch, written: ``nu`` (6, the
    innovation), ``Kt`` (6x15, ``K^T``), ``Lc`` (6x6, the Cholesky factor of ``S``), ``sn``
    (6, ``S^-1 nu``), ``T``, ``IKH`` (15x15)."""
    n = 15
    for i in range(6):
        d = y[i] - z[i]
        if i >= 3:
            d = _wrap(d)
        nu[i] = d
    # Cholesky S = L L^T (lower, in Lc)
    for j in range(6):
        s = P[j, j] + R[j]
        for k in range(j):
            s -= Lc[j, k] * Lc[j, k]
        if not s > 0.0:
            z[:] = math.nan
            return math.nan
        d = math.sqrt(s)
        Lc[j, j] = d
        for i in range(j):
            Lc[i, j] = 0.0
        for i in range(j + 1, 6):
            s = P[i, j]
            for k in range(j):
                s -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = s / d
    # K^T = S^-1 P[:6, :] and S^-1 nu: forward then backward substitution, column by column
    for c in range(n + 1):
        for i in range(6):
            s = P[i, c] if c < n else nu[i]
            for k in range(i):
                s -= Lc[i, k] * sn[k]
            sn[i] = s / Lc[i, i]
        for i in range(5, -1, -1):
            s = sn[i]
            for k in range(i + 1, 6):
                s -= Lc[k, i] * sn[k]
            sn[i] = s / Lc[i, i]
        if c < n:
            for i in range(6):
                Kt[i, c] = sn[i]
    nis = 0.0
    for i in range(6):
        nis += nu[i] * sn[i]
    for r in range(n):
        s = 0.0
        for i in range(6):
            s += Kt[i, r] * nu[i]
        z[r] += s
    for r in range(n):  # IKH = I - K H
        for c in range(n):
            IKH[r, c] = 0.0
        IKH[r, r] = 1.0
        for c in range(6):
            IKH[r, c] -= Kt[c, r]
    for r in range(n):  # T = IKH P
        for c in range(n):
            s = 0.0
            for k in range(n):
                s += IKH[r, k] * P[k, c]
            T[r, c] = s
    for r in range(n):  # P = T IKH^T + K R K^T
        for c in range(n):
            s = 0.0
            for k in range(n):
                s += T[r, k] * IKH[c, k]
            for i in range(6):
                s += Kt[i, r] * R[i] * Kt[i, c]
            P[r, c] = s
    for r in range(n):  # symmetric to round-off, kept exactly symmetric
        for c in range(r + 1, n):
            m = 0.5 * (P[r, c] + P[c, r])
            P[r, c] = m
            P[c, r] = m
    return nis


@numba.njit(cache=True, nogil=True)
def current_sequence(v0: Array, a_c: Array, m_c: Array, out: Array) -> None:
    """``out[0] = v0``, ``out[j+1] = m_c + a_c (out[j] - m_c)`` (``out (n, 3)``)."""
    for m in range(3):
        v = v0[m]
        for j in range(out.shape[0]):
            out[j, m] = v
            v = m_c[m] + a_c[m] * (v - m_c[m])


@numba.njit(cache=True, nogil=True)
def window_residuals(
    s: Array, X: Array, vcs: Array, A: Array, E: Array, a_c: Array, y: Array, measured: Array,
    Rs: Array, J: Array, e: Array, z: Array, S: Array, Sn: Array,
) -> None:
    """The window of ``n = len(y)`` steps from ``z_0 = s``: ``z_{j+1} = [X[j]; vcs[j+1]]``
    (the rollout's states and currents), ``S_0 = I``, ``S_{j+1} = F_j S_j`` with ``F_j =
    [[A_j, E_j], [0, diag(a_c)]]``; rows ``6j..6j+5`` of ``e`` (6n) and ``J`` (6n x 15) are
    ``Rs * wrap(y_j - z_j[:6])`` and ``Rs[:, None] * S_j[:6]`` (zero where ``measured[j]`` is
    False). Leaves ``z = z_{n-1}`` (15) and ``S = S_{n-1}`` (15x15); ``Sn`` is scratch."""
    n = y.shape[0]
    for r in range(15):
        z[r] = s[r]
        for c in range(15):
            S[r, c] = 1.0 if r == c else 0.0
    for j in range(n):
        if measured[j]:
            for i in range(6):
                d = y[j, i] - z[i]
                if i >= 3:
                    d = _wrap(d)
                e[6 * j + i] = Rs[i] * d
                for c in range(15):
                    J[6 * j + i, c] = Rs[i] * S[i, c]
        else:
            for i in range(6):
                e[6 * j + i] = 0.0
                for c in range(15):
                    J[6 * j + i, c] = 0.0
        if j < n - 1:
            for r in range(12):
                z[r] = X[j, r]
            for m in range(3):
                z[12 + m] = vcs[j + 1, m]
            for r in range(12):  # Sn = F_j S
                for c in range(15):
                    acc = 0.0
                    for k in range(12):
                        acc += A[j, r, k] * S[k, c]
                    for m in range(3):
                        acc += E[j, r, m] * S[12 + m, c]
                    Sn[r, c] = acc
            for m in range(3):
                for c in range(15):
                    Sn[12 + m, c] = a_c[m] * S[12 + m, c]
            for r in range(15):
                for c in range(15):
                    S[r, c] = Sn[r, c]
