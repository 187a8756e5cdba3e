"""Compiled (numba) kernels of the LTV MPC's condensing (:class:`~rovtrack.control.ltv.qp.LtvQp`).

The block recursions of the condensed QP are a few thousand multiply-adds on 12x12 and 12x6
blocks: as numpy calls they cost ~4 us each in call overhead (~10 calls for ``G``, one dense
``G L`` product over a block-triangular matrix), compiled loops a fraction of that. What stays
in numpy is one large product, the Hessian ``Tw^T Tw`` (BLAS).

Notation (:mod:`rovtrack.control.ltv.qp`): ``G_{i,l} = dx_{i+1}/dtau_l = A_i G_{i-1,l}`` for
``l < i``, ``G_{i,i} = B_i``; ``Theta = G L`` with ``L`` the block cumulative sum, i.e.
``Theta_{i,l} = sum_{j=l}^{i} G_{i,j}`` (block lower triangular); the free response
``e = wrap(xbar - x_ref) + G c``; the weighted rows ``Tw = diag(sw) Theta``, ``ew = sw * e`` of
the first ``ns`` rows; the attitude rows (roll and pitch of each predicted stage) and the check
of a candidate ``H`` against the box and those rows. Tested against the numpy expressions of the
same formulas (tests/test_kernels.py); numba caches the compiled code beside this file.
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
def sensitivities(A: Array, B: Array, G: Array, Theta: Array) -> None:
    """``G`` and ``Theta`` (12N x 6N, written; the blocks above the diagonal stay as they are:
    zero) from the stage Jacobians ``A (N, 12, 12)``, ``B (N, 12, 6)``."""
    N = A.shape[0]
    for i in range(N):
        r1 = 12 * i
        for r in range(12):
            for c in range(6):
                G[r1 + r, 6 * i + c] = B[i, r, c]
        if i > 0:
            r0, nl = 12 * (i - 1), 6 * i
            for r in range(12):
                row = r1 + r
                for l in range(nl):
                    G[row, l] = 0.0
                for k in range(12):
                    a = A[i, r, k]
                    for l in range(nl):
                        G[row, l] += a * G[r0 + k, l]
    for row in range(12 * N):
        i = row // 12
        for c in range(6):
            s = 0.0
            for l in range(i, -1, -1):
                s += G[row, 6 * l + c]
                Theta[row, 6 * l + c] = s


@numba.njit(cache=True, nogil=True)
def free_response(
    G: Array, Theta: Array, c: Array, X: Array, x_ref: Array, sw: Array, ns: int,
    w: Array, e: Array, Tw: Array, ew: Array,
) -> None:
    """``w = G c`` (12N), ``e = wrap(X - x_ref) + w`` (N, 12; angles 3:6 wrapped to [-pi,
    pi)), and the weighted rows ``Tw[:ns] = sw[:, None] * Theta[:ns]``, ``ew[:ns] = sw *
    e[:ns]`` (``c (N, 6)`` the offsets ``tau(k-1) - taubar_i``)."""
    N = X.shape[0]
    n6 = 6 * N
    for row in range(12 * N):
        i, j = row // 12, row % 12
        s = 0.0
        for l in range(6 * (i + 1)):
            s += G[row, l] * c[l // 6, l % 6]
        w[row] = s
        d = X[i, j] - x_ref[i, j]
        if 3 <= j < 6:
            d = _wrap(d)
        e[i, j] = d + s
        if row < ns:
            sr = sw[row]
            ew[row] = sr * e[i, j]
            for l in range(n6):
                Tw[row, l] = sr * Theta[row, l]


@numba.njit(cache=True, nogil=True)
def attitude_rows(X: Array, w: Array, lim: float, gl: Array, gu: Array) -> None:
    """The bounds of the attitude rows ``|phi|, |theta| <= lim`` on the linearised predictions
    ``Theta[3:5 of each stage] H``: ``gl = -lim - xa``, ``gu = lim - xa`` (2N each, stage by
    stage) with ``xa = wrap(X[:, 3:5] + w[3:5 of each stage])`` the free response's angles."""
    for i in range(X.shape[0]):
        for a in range(2):
            xa = _wrap(X[i, 3 + a] + w[12 * i + 3 + a])
            gl[2 * i + a] = -lim - xa
            gu[2 * i + a] = lim - xa


@numba.njit(cache=True, nogil=True)
def within(H: Array, lo: Array, hi: Array, Theta: Array, gl: Array, gu: Array, n_att: int) -> bool:
    """``lo <= H <= hi`` and, when ``n_att`` (2N) rows are set, ``gl <= Theta[3:5 of each
    stage] H <= gu``: the box and the attitude rows of :func:`attitude_rows`."""
    n = H.shape[0]
    for l in range(n):
        if not (lo[l] <= H[l] <= hi[l]):
            return False
    for r in range(n_att):
        row = 12 * (r // 2) + 3 + r % 2
        g = 0.0
        for l in range(n):
            g += Theta[row, l] * H[l]
        if not (gl[r] <= g <= gu[r]):
            return False
    return True
