"""Condensed increment MPC of eqs 41-74, solved with piqp's dense interior-point solver.

The QP (decision variable ``H = [h_0; ...; h_{N-1}]``, 6N)::

    minimise   1/2 H^T P H + q^T H
    subject to H_min <= H <= H_max                                   (eqs 51-58)

    P = 2 (Theta^T Qbar_y Theta + Qbar_u)                            (eq 70)
    q = 2 Theta^T Qbar_y (Y_free - Y_d)                              (eqs 71-72, 1/2 scaled)

from the prediction ``Y = K Xbar = Y_free + Theta H`` (eqs 43-50) with the model frozen
over the horizon and ``tau(k+i) = tau(k-1) + sum_{j<=i} h_j``. Eq 46 (``U(k)``) is missing
from the paper: its block (i, j) is ``sum_{l=0}^{i-j} A^l B`` for ``i >= j``, so
``Theta = Kbar U`` is block-Toeplitz lower triangular with blocks
``S_m = K sum_{l=0}^{m} A^l B`` (PAPER_NOTES 9). ``Qbar_x`` and ``Qbar_u`` have N blocks
each (eqs 61-62 print 3 and 10). Only poses are weighted (eq 63, ``Q_x = K^T Q_y K``).

The noise terms of eqs 60, 65-67 and 71-72 add ``2 sum_i Theta_i^T Q_y F n(k)`` to ``q``:
exactly a prediction ``Y + F n(k)`` with the *realised* noise held over the horizon, which
no real controller knows (PAPER_NOTES 11). It is the option ``mpc.noise_in_cost``.
The applied input is ``tau(k) = tau(k-1) + h_0`` (eq 74).

Speed (benchmarks/README.md): for the vehicle's own model (``DiscreteModel``, ``K B = 0``) the
QP data are built from 6x6 blocks and piqp solves over ``h_0..h_{N-2}`` only (``h_{N-1}``
never reaches a predicted pose); the buffers grow like N^2 blocks, so this dense form is for
short horizons: ``mpc.formulation: auto`` hands N >= ``AUTO_SPARSE_HORIZON`` to the sparse
multistage QP of :mod:`rovtrack.control.mpc.sparse`.
"""

from __future__ import annotations

import time

import numpy as np
import piqp
from numpy.lib.stride_tricks import as_strided
from numpy.typing import NDArray
from scipy.linalg.lapack import dposv

from rovtrack._types import Array, arr
from rovtrack.control.mpc.common import QP_FAILED, QP_SOLVED, MpcConfig, MpcResult, finish, piqp_settings
from rovtrack.model.discrete import DiscreteModel


class CondensedMpc:
    """Dense condensed QP; the piqp solver is set up once and updated every step.

    Solve failure (status other than solved) falls back to ``h = 0``: the previous thrust
    is held. The failure is counted in the log, never raised.

    Two builds give the same ``(P, q)`` up to round-off: a generic one for any ``A, B``
    (``model.A``, ``model.B``, ``model.affine``), and, for a model with ``structured = True``
    (:class:`~rovtrack.model.discrete.DiscreteModel`: ``A = [[I, G], [0, A_v]]``, ``B = [0; B_v]``),
    one on the 6x6 blocks. There ``K A^l B = G sum_{j<l} A_v^j B_v``, so ``S_0 = K B = 0`` and
    ``S_m = G sum_{l=1}^{m} sum_{j<l} A_v^j B_v`` (two cumulative sums of the powers of
    ``A_v``); the free response is ``p_{i+1} = p_0 + G sum_{l<=i} v_l`` with
    ``v_l = A_v^l v_0 + sum_{j<l} A_v^j c_v``; and the Hessian is assembled from the
    block-Toeplitz structure of ``Theta``: block ``(a, b)``, ``a <= b``, of ``Theta^T Q Theta``
    is ``sum_{k=0}^{N-1-b} S_{k+b-a}^T Q_y S_k``, a cumulative sum along each block diagonal
    (N^2 products of 6x6 blocks instead of a (6N)^3 product).
    """

    def __init__(self, cfg: MpcConfig) -> None:
        N = cfg.horizon
        self.N = N
        self.cfg = cfg
        self.noise_in_cost = cfg.noise_in_cost
        self.qy = np.tile(arr(cfg.Q_y), N)  # diag of Qbar_y (eq 61, N blocks)
        self.qu = np.tile(arr(cfg.Q_u), N)  # diag of Qbar_u (eq 62, N blocks)
        lo, hi = cfg.bounds()
        self.lo, self.hi = lo, hi
        self.H_min = np.tile(lo, N)  # eq 58
        self.H_max = np.tile(hi, N)  # eq 57
        self._Theta = np.zeros((6 * N, 6 * N))
        self._T4 = self._Theta.reshape(N, 6, N, 6)
        ii, jj = np.tril_indices(N)
        self._ii, self._jj, self._dd = ii, jj, ii - jj
        self._diag = np.diag_indices(6 * N)
        self._solvers: dict[int, piqp.DenseSolver] = {}  # by QP size (see solve_qp)
        # argmin |h|^2_Qu over the box: the last increment of a structured model
        self._h_tail = np.minimum(np.maximum(0.0, lo), hi)
        # the QP over h_0..h_{N-2} (structured models): its Hessian, Fortran-ordered
        self._Pr = np.zeros((6 * N - 6, 6 * N - 6), order="F")
        # --- buffers of the structured build (allocated once) ---
        n6 = 6 * N
        # Zf = [0 (N-1 blocks); S_0..S_{N-1}; 0 (N blocks)]: S and its zero-padded
        # continuation are views, and Theta4[i, :, j, :] = S_{i-j} is a strided view
        self._Zf = np.zeros((3 * N - 1, 6, 6))
        self._S = self._Zf[N - 1 : 2 * N - 1]
        self._Spad = self._Zf[N - 1 :]
        s0, s1, s2 = self._Zf.strides
        toeplitz = as_strided(self._S, shape=(N, N, 6, 6), strides=(s0, -s0, s1, s2))
        self._toeplitz = toeplitz.transpose(0, 2, 1, 3)  # (N, 6, N, 6) like Theta
        self._theta_from_S = False
        self._Yfree = np.zeros((N, 6))
        # Krylov blocks X[j] = A_v^j [B_v | v_0 | c_v] and the weights of their sums:
        # W1[i, j] = 1 (j <= i), W2[i, j] = max(i - j, 0)
        self._X = np.zeros((N, 6, 8))
        self._X48 = self._X.reshape(N, 48)
        ij = np.arange(N)[:, None] - np.arange(N)[None, :]
        self._W12 = np.vstack([(ij >= 0).astype(float), np.maximum(ij, 0).astype(float)])
        self._Y = np.zeros((2 * N, 48))
        self._cvec = np.zeros((N, 6))
        self._cv = np.zeros(6)
        # Hessian: T[d, k] = S_{k+d}^T (2 Q_y) S_k (S_m = 0 for m >= N); block (a, b = a + d)
        # of 2 Theta^T Qbar_y Theta is CT[d, N-1-b] = sum_{k <= N-1-b} T[d, k]
        self._kd = np.arange(N)[:, None] + np.arange(N)[None, :]
        self._SL = np.zeros((N, N, 6, 6))
        self._QS = np.zeros((N, 6, 6))
        self._T = np.zeros((N, N, 6, 6))
        self._CT = np.zeros((N, N, 6, 6))
        self._Ltri = np.tril(np.ones((N, N)))
        self._Pmap = self._hessian_map(N)
        # the leading 6(N-1) block of P, read in Fortran order (exactly symmetric anyway)
        self._Prmap = np.asfortranarray(self._Pmap[: 6 * N - 6, : 6 * N - 6])
        self._Avc = np.zeros((6, 6))
        self._Pc = np.zeros((n6, n6))  # C-ordered, exactly symmetric
        self._P = self._Pc.T  # the same matrix, Fortran-ordered for piqp (no copy)
        self._qy2 = 2.0 * arr(cfg.Q_y)
        self._Qu2 = np.diag(2.0 * arr(cfg.Q_u))
        self._err = np.zeros((N, 6))
        self._epad = np.zeros((2 * N, 6))
        self._Eg = np.zeros((N, N, 6))
        self._q = np.zeros((N, 6))

    @staticmethod
    def _hessian_map(N: int) -> NDArray[np.intp]:
        """Flat index into ``CT (N, N, 6, 6)`` of every entry of ``P (6N, 6N)``.

        Entry ``(6a + r, 6b + c)`` with ``(a, r) <= (b, c)`` is ``CT[b-a, N-1-b, r, c]``; the
        others are read transposed, so ``P`` is exactly symmetric by construction.
        """
        a, r, b, c = np.meshgrid(*(np.arange(n) for n in (N, 6, N, 6)), indexing="ij")
        upper = (a < b) | ((a == b) & (r <= c))
        A_, R_ = np.where(upper, a, b), np.where(upper, r, c)
        B_, C_ = np.where(upper, b, a), np.where(upper, c, r)
        flat = (((B_ - A_) * N + (N - 1 - B_)) * 6 + R_) * 6 + C_
        return flat.reshape(6 * N, 6 * N)

    @property
    def Theta(self) -> Array:
        """``Theta = Kbar U`` (6N x 6N) of the last build (eq 46)."""
        if self._theta_from_S:
            np.copyto(self._T4, self._toeplitz)
            self._theta_from_S = False
        return self._Theta

    def _new_solver(self, P: Array, q: Array) -> piqp.DenseSolver:
        n = len(q)
        s = piqp.DenseSolver()
        piqp_settings(s.settings, self.cfg)
        s.setup(P, q, None, None, None, None, None, self.H_min[:n], self.H_max[:n])
        return s

    def build(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> tuple[Array, Array]:
        """The QP data ``(P, q)`` of eqs 69-72 (P Fortran-ordered for piqp).

        For a structured model ``P`` and ``q`` are internal buffers, overwritten by the
        next call: copy them to keep them.
        """
        if getattr(model, "structured", False):
            return self._build_structured(model, x0, d, tau_prev, y_ref, y_offset, True)
        return self._build_generic(model, x0, d, tau_prev, y_ref, y_offset)

    def _build_generic(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None,
    ) -> tuple[Array, Array]:
        A, B = model.A, model.B
        N, S = self.N, self._S
        # S_m = K sum_{l<=m} A^l B  (blocks of Theta = Kbar U, eq 46)
        W = B.copy()
        cum = B.copy()
        S[0] = cum[:6]
        for m in range(1, N):
            W = A @ W
            cum += W
            S[m] = cum[:6]
        self._T4[self._ii, :, self._jj, :] = S[self._dd]
        self._theta_from_S = False
        # free response Y_free = Kbar (Abar x0 + Bbar tau_prev + Ebar d_bar)  (eqs 43-45, 49-50)
        drift = B @ tau_prev + model.affine(d)
        x = x0
        Yf = self._Yfree
        for i in range(N):
            x = A @ x + drift
            Yf[i] = x[:6]
        err = (Yf - y_ref).ravel()
        if y_offset is not None:  # eqs 65-67: realised noise F n(k) in the predicted output
            err += np.tile(y_offset, N)
        QT = self.qy[:, None] * self._Theta
        P = self._Theta.T @ QT
        P[self._diag] += self.qu
        P *= 2.0
        q = 2.0 * (QT.T @ err)
        return np.asfortranarray(P), q

    def _build_structured(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None, full: bool,
    ) -> tuple[Array, Array]:
        """``full``: P (6N x 6N); else only its leading 6(N-1) block (:meth:`solve_qp`)."""
        N = self.N
        G, Av, Bv = model.G, model.Av, model.Bv
        # Krylov blocks X[j] = A_v^j [B_v | v_0 | c_v], c_v = B_v tau_prev + E_v d + e0_v
        X, cv = self._X, self._cv
        np.dot(Bv, tau_prev, out=cv)
        cv += model.Ev @ d
        cv += model.e0[6:]
        X0 = X[0]
        X0[:, :6] = Bv
        X0[:, 6] = x0[6:]
        X0[:, 7] = cv
        Avc = self._Avc
        Avc[...] = Av
        for j in range(1, N):
            np.dot(Avc, X[j - 1], out=X[j])
        # Y[:N] = sum_{j<=i} X[j], Y[N:] = sum_{j<i} (i - j) X[j]
        Y = np.matmul(self._W12, self._X48, out=self._Y)
        Y2 = Y[N:].reshape(N, 6, 8)
        S = self._S
        np.matmul(G, Y2[:, :, :6], out=S)  # S_m = G sum_{j<m} (m - j) A_v^j B_v, S_0 = 0
        self._theta_from_S = True
        # free response p_{i+1} = p_0 + G (sum_{j<=i} A_v^j v_0 + sum_{j<i} (i - j) A_v^j c_v)
        cvec = np.add(Y[:N, 6::8], Y[N:, 7::8], out=self._cvec)
        Yf = np.matmul(cvec, G.T, out=self._Yfree)
        Yf += x0[:6]
        err = np.subtract(Yf, y_ref, out=self._err)
        if y_offset is not None:  # eqs 65-67: realised noise F n(k) in the predicted output
            err += y_offset
        # Hessian P = 2 (Theta^T Qbar_y Theta + Qbar_u) from the block-Toeplitz structure
        QS = np.multiply(self._qy2[:, None], S, out=self._QS)
        SL = np.take(self._Spad, self._kd, axis=0, out=self._SL)
        T = np.matmul(SL.transpose(0, 1, 3, 2), QS, out=self._T)
        T[0, 0] = self._Qu2  # T[0, 0] = S_0^T Q S_0 = 0: carries 2 Q_u into every diagonal block
        CT = np.matmul(self._Ltri, T.reshape(N, N, 36), out=self._CT.reshape(N, N, 36))
        if full:
            np.take(CT.reshape(-1), self._Pmap, out=self._Pc)
        else:
            np.take(CT.reshape(-1), self._Prmap, out=self._Pr)
        # q = 2 Theta^T Qbar_y (Y_free - Y_d) (eqs 71-72): q_j = sum_m S_m^T e_{j+m}
        ep = self._epad
        np.multiply(err, self._qy2, out=ep[:N])
        Eg = np.take(ep, self._kd, axis=0, out=self._Eg)
        q = np.matmul(Eg.reshape(N, 6 * N), S.reshape(6 * N, 6), out=self._q)
        return (self._P if full else self._Pr), q.reshape(6 * N)

    def solve(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> MpcResult:
        """Optimal increment sequence for the current estimate (eq 73)."""
        return self.solve_qp(*self.build_qp(model, x0, d, tau_prev, y_ref, y_offset))

    def build_qp(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> tuple[Array, Array, bool]:
        """The QP :meth:`solve` hands to :meth:`solve_qp`: ``(P, q, last_decoupled)``; for a
        structured model ``P`` is only the leading 6(N-1) block (see :meth:`solve_qp`)."""
        if getattr(model, "structured", False):
            P, q = self._build_structured(model, x0, d, tau_prev, y_ref, y_offset, False)
            return P, q, True
        P, q = self._build_generic(model, x0, d, tau_prev, y_ref, y_offset)
        return P, q, False

    def solve_qp(self, P: Array, q: Array, last_decoupled: bool = False) -> MpcResult:
        """Solve the QP ``(P, q)`` of :meth:`build` (piqp set up on the first call).

        ``last_decoupled``: the last increment does not reach the predicted outputs (the
        structured model: ``S_0 = K B = 0``, so the last block column of ``Theta`` is zero
        and ``h_{N-1}`` only carries its own ``|h|^2_Qu`` cost). It is then fixed at that
        cost's minimiser over the box (0) and the QP is solved over the first ``N - 1``
        increments: the same optimum, a smaller dense factorisation per iteration.
        """
        tail = None
        if last_decoupled:
            tail = self._h_tail
            m = 6 * self.N - 6
            if m == 0:  # N = 1: no increment reaches the outputs
                return MpcResult(tail.copy(), tail[None, :].copy(), QP_SOLVED, 0, 0.0)
            if P.shape[0] != m:  # the full P of build(): its leading block
                self._Pr[...] = P[:m, :m]
                P = self._Pr
            q = q[:m]
        n = len(q)
        t0 = time.perf_counter()
        if self.cfg.unconstrained_first:
            # strictly convex QP: a feasible unconstrained minimiser satisfies the KKT
            # conditions with zero multipliers, so it is the bounded QP's unique optimum
            _, x, info = dposv(P, q, overwrite_a=False, overwrite_b=False)
            lo, hi = self.H_min[:n], self.H_max[:n]
            x = np.negative(x, out=x)
            if info == 0 and (x >= lo).all() and (x <= hi).all():
                H = np.empty((self.N, 6))
                H[: n // 6] = x.reshape(-1, 6)
                if tail is not None:
                    H[n // 6] = tail
                return MpcResult(H[0].copy(), H, QP_SOLVED, 0, time.perf_counter() - t0)
        try:
            solver = self._solvers.get(n)
            if solver is None:
                solver = self._solvers[n] = self._new_solver(P, q)
            else:
                solver.update(P=P, c=q)
            status = solver.solve()
        except (RuntimeError, ValueError):
            self._solvers.pop(n, None)
            return MpcResult(np.zeros(6), np.zeros((self.N, 6)), QP_FAILED, 0,
                             time.perf_counter() - t0)
        return finish(solver, status, t0, 6, self.lo, self.hi, self.N, tail)
