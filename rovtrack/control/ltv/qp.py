"""The condensed QP of the LTV MPC (:mod:`rovtrack.control.ltv.controller`), on piqp's dense
solver, set up once and updated.

Decision variable ``H = [h_0; ...; h_{N-1}]`` (6N), ``tau_i = tau(k-1) + sum_{j<=i} h_j``.
Along the nominal ``(xbar_1..xbar_N, taubar_0..taubar_{N-1})`` rolled out from the estimate
``x_0`` with the stage Jacobians ``A_i = dx_{i+1}/dx_i``, ``B_i = dx_{i+1}/dtau_i``::

    dx_{i+1} = A_i dx_i + B_i dtau_i,   dx_0 = 0,   dtau_i = c_i + sum_{j<=i} h_j,
    c_i = tau(k-1) - taubar_i

so the predicted errors are ``e = e_free + Theta H`` with ``Theta = G L`` (12N x 6N),
``G_{i,l} = dx_{i+1}/dtau_l = A_i G_{i-1,l}`` (l < i), ``G_{i,i} = B_i``, block lower
triangular, ``L`` the block cumulative sum (``dtau = c + L H``), and
``e_free = wrap(xbar - x_ref) + G c``. The cost, halved (``1/2 H^T P H
+ q^T H``)::

    sum_{i=1}^{N-1} |e_i|^2_Qx + |z_N|^2_Pa                   (terminal riccati)
    sum_{i=1}^{N}   |e_i|^2_Qx + R_tau on tau_{N-1}          (terminal stage)
    + sum_{i=0}^{N-1} |h_i - (ff_i - ff_{i-1})|^2_R_h + sum_{i=0}^{N-2} |tau_i - ff_i|^2_R_tau

with ``Qx = diag(Q_pose, Q_vel)``, ``z_N = [e_N; tau_{N-1} - ff_{N-1}]`` (the augmented
state of the DARE) and box bounds ``h_min <= h_i <= h_max``. Optional inequality rows:
``|phi|, |theta| <= attitude_limit`` on the linearised predictions of ``x_1..x_N``, and
``|T_r^+ tau_i| <= thrust_max`` (``kron(L, T_r^+)``, constant) for ``i = 0..N-1``.

Solve: the unconstrained minimiser by Cholesky (``dposv``) first; if it satisfies every
bound and row it is the QP's optimum (KKT with zero multipliers) and piqp is not called;
otherwise piqp's dense interior-point solver (one instance, set up on the first call, then
``update``); if the rows make it infeasible (a transient whose linearised prediction cannot
meet an attitude or thrust bound), piqp on the box alone (``rows_dropped``); else the
nominal's own increments clipped to the box (``qp_status`` 2). Soft rows (a slack per row
with a quadratic penalty) were tried instead of dropping: on the sine's start they act on
linearised predictions of a tumbling vehicle and make it tumble (docs/improved.md).
"""

from __future__ import annotations

import time

import numpy as np
import piqp
from scipy.linalg.lapack import dposv

from rovtrack._types import Array, arr
from rovtrack.control.ltv.condense import attitude_rows, free_response, sensitivities, within
from rovtrack.control.ltv.config import LtvMpcConfig, Terminal
from rovtrack.control.mpc.common import QP_FAILED, QP_MAX_ITER, QP_SOLVED


class LtvQp:
    """Condensing and solving, on preallocated buffers (see the module docstring)."""

    def __init__(self, cfg: LtvMpcConfig, T_pinv: Array) -> None:
        N = cfg.horizon
        self.N, self.cfg = N, cfg
        n6, n12 = 6 * N, 12 * N
        self.riccati = cfg.terminal is Terminal.riccati
        wx = np.concatenate([arr(cfg.Q_pose), arr(cfg.Q_vel)])
        # weighted rows: sqrt(Qx) e_i of the stages e_1..e_N (riccati: e_1..e_{N-1}, then
        # the 18 rows Lc^T z_N of the terminal cost, P_a = Lc Lc^T)
        self._ns = 12 * (N - 1) if self.riccati else 12 * N
        self._sw = np.sqrt(np.tile(wx, N)[: self._ns])
        n_rows = self._ns + (18 if self.riccati else 0)
        self._Tw = np.zeros((n_rows, n6))
        self._ew = np.zeros(n_rows)
        self._LcT: Array | None = None
        self.lo, self.hi = cfg.bounds()
        self._H_lo, self._H_hi = np.tile(self.lo, N), np.tile(self.hi, N)
        self._rh = np.tile(arr(cfg.R_h), N)
        rt = arr(cfg.R_tau)
        # R_tau on tau_0..tau_{N-2} (riccati: tau_{N-1} is in z_N) or tau_0..tau_{N-1}
        self._rt = np.tile(rt, N)
        if self.riccati:
            self._rt[-6:] = 0.0
        self._use_rt = bool(np.any(rt > 0))
        L = np.kron(np.tril(np.ones((N, N))), np.eye(6))  # tau_i - tau(k-1) = (L H)_i
        self._Pconst = np.diag(self._rh) + L.T @ (self._rt[:, None] * L)
        # buffers (the blocks above the diagonal of G stay zero)
        self._G = np.zeros((n12, n6))
        self.Theta = np.zeros((n12, n6))
        self._Pc = np.zeros((n6, n6))  # C-ordered and symmetric: its transpose is piqp's F-order P
        self._P = self._Pc.T
        self._q = np.zeros(n6)
        self.e_free = np.zeros((N, 12))
        self.w = np.zeros(n12)  # G c: the response to the offset c of tau(k-1) from the nominal
        self._dc = np.zeros((N, 6))
        self._Mz = np.zeros((18, n6))
        self._Mz[12:] = np.tile(np.eye(6), N)  # tau_{N-1} - tau(k-1) = [I .. I] H
        self._az = np.zeros(18)
        self._tdev = np.zeros((N, 6))
        # inequality rows: attitude (2 per predicted state), thrusters (7 per force)
        self._att = cfg.attitude_limit
        self._fmax = cfg.thrust_max
        n_att = 2 * N if self._att is not None else 0
        n_thr = T_pinv.shape[0] * N if self._fmax is not None else 0
        self._n_att, self._n_thr = n_att, n_thr
        self.n_ineq = n_att + n_thr
        self._Gin = np.zeros((self.n_ineq, n6), order="F")
        self._gl, self._gu = np.zeros(self.n_ineq), np.zeros(self.n_ineq)
        self._T_pinv = T_pinv
        if n_thr:
            self._Gin[n_att:] = np.kron(np.tril(np.ones((N, N))), T_pinv)
        self._T_att = self.Theta.reshape(N, 12, n6)[:, 3:5, :]  # roll and pitch rows (a view)
        self._solvers: dict[bool, piqp.DenseSolver] = {}  # with the rows (True) or the box alone
        self.H = np.zeros((N, 6))
        self.rows_dropped = False  # the last solve dropped the inequality rows (infeasible)

    # --- condensing -------------------------------------------------------------------
    def build(
        self, X: Array, A: Array, B: Array, x_ref: Array, tau_prev: Array, taubar: Array,
        ff: Array,
    ) -> None:
        """QP data along the nominal: ``X (N, 12)`` the rolled-out states ``x_1..x_N``,
        ``A (N, 12, 12)``, ``B (N, 12, 6)`` the stage Jacobians at ``x_0..x_{N-1}``, ``x_ref
        (N, 12)``, ``taubar (N, 6)`` the nominal forces, ``ff (N + 1, 6)`` the feed-forward
        ``ff_{-1} .. ff_{N-1}``; the terminal weight is :meth:`set_terminal`'s."""
        N = self.N
        # G_{i,l} = dx_{i+1}/dtau_l = A_i G_{i-1,l} (l < i), G_{i,i} = B_i; Theta = G L;
        # free response e = wrap(xbar - x_ref) + G c, c_i = tau_prev - taubar_i; the weighted
        # stage rows Tw, ew (compiled: condense.py)
        G, T, e, ns, Tw, ew = self._G, self.Theta, self.e_free, self._ns, self._Tw, self._ew
        sensitivities(A, B, G, T)
        c = np.subtract(tau_prev, taubar, out=self._dc)
        free_response(G, T, c, X, x_ref, self._sw, ns, self.w, e, Tw, ew)
        # P = Tw^T Tw + R_h + L^T R_tau L, q = Tw^T ew - R_h dff + L^T R_tau (tau_prev - ff)
        if self.riccati:
            LcT = self._LcT
            if LcT is None:
                raise ValueError("terminal riccati: set_terminal(P_a) first")
            Mz, az = self._Mz, self._az
            Mz[:12] = T[-12:]
            az[:12] = e[-1]
            np.subtract(tau_prev, ff[-1], out=az[12:])
            np.matmul(LcT, Mz, out=Tw[ns:])
            np.matmul(LcT, az, out=ew[ns:])
        Pc, q = self._Pc, self._q
        np.matmul(Tw.T, Tw, out=Pc)
        Pc += self._Pconst
        np.matmul(ew, Tw, out=q)
        dff = ff[1:] - ff[:-1]
        q -= self._rh * dff.reshape(-1)
        if self._use_rt:  # q += L^T (R_tau (tau_prev - ff_i)): a reverse cumulative sum
            td = np.subtract(tau_prev, ff[1:], out=self._tdev)
            td *= self._rt.reshape(N, 6)
            q += np.cumsum(td[::-1], axis=0)[::-1].reshape(-1)
        if self.n_ineq:
            self._rows(X, tau_prev)

    def set_terminal(self, Pa: Array) -> None:
        """The terminal weight ``P_a`` (18x18, riccati): stored as ``Lc^T`` with
        ``P_a = Lc Lc^T`` (Cholesky; a symmetric square root by ``eigh`` if ``P_a`` is only
        semi-definite)."""
        try:
            self._LcT = np.ascontiguousarray(np.linalg.cholesky(Pa).T, dtype=np.float64)
        except np.linalg.LinAlgError:
            lam, V = np.linalg.eigh(Pa)
            self._LcT = (V * np.sqrt(np.maximum(lam, 0.0))).T.copy()

    def _rows(self, X: Array, tau_prev: Array) -> None:
        na = self._n_att
        if na:  # the bound is on the wrapped roll and pitch
            lim = self._att
            assert lim is not None
            attitude_rows(X, self.w, lim, self._gl, self._gu)
        if self._n_thr:
            fmax = self._fmax
            assert fmax is not None
            f0 = np.tile(self._T_pinv @ tau_prev, self.N)
            np.subtract(-fmax, f0, out=self._gl[na:])
            np.subtract(fmax, f0, out=self._gu[na:])

    # --- solving ----------------------------------------------------------------------
    def _feasible(self, H: Array) -> bool:
        na = self._n_att  # the box and the attitude rows of Theta (compiled: condense.py)
        if not within(H, self._H_lo, self._H_hi, self.Theta, self._gl, self._gu, na):
            return False
        if self._n_thr:
            g = self._Gin[na:] @ H
            return bool((g >= self._gl[na:]).all() and (g <= self._gu[na:]).all())
        return True

    def _piqp(self, rows: bool) -> tuple[int | None, int]:
        """piqp on the current data, with the inequality rows or the box alone: ``(status,
        iterations)``, ``status None`` if piqp raised. One instance per form, set up on its
        first use and updated afterwards; a solution is left in ``self.H``."""
        P, q, G, gl, gu = self._P, self._q, self._Gin, self._gl, self._gu
        lo, hi = self._H_lo, self._H_hi
        if rows and self._n_att:
            G[: self._n_att] = self._T_att.reshape(self._n_att, -1)
        try:
            s = self._solvers.get(rows)
            if s is None:
                s = piqp.DenseSolver()
                st = s.settings
                st.max_iter, st.eps_abs, st.eps_rel = self.cfg.max_iter, self.cfg.eps_abs, self.cfg.eps_rel
                st.compute_timings = False
                if rows:
                    s.setup(P, q, None, None, G, gl, gu, lo, hi)
                else:
                    s.setup(P, q, None, None, None, None, None, lo, hi)
                self._solvers[rows] = s
            elif rows:
                s.update(P=P, c=q, G=G, h_l=gl, h_u=gu)
            else:
                s.update(P=P, c=q)
            status = s.solve()
        except (RuntimeError, ValueError):
            self._solvers.pop(rows, None)
            return None, 0
        res = s.result
        x = np.asarray(res.x)
        if status == piqp.PIQP_SOLVED and not np.isfinite(x).all():
            return None, int(res.info.iter)
        if status == piqp.PIQP_SOLVED:
            np.clip(x, self._H_lo, self._H_hi, out=self.H.reshape(-1))
        return int(status), int(res.info.iter)

    def solve(self, tau_prev: Array, taubar: Array) -> tuple[Array, int, int, float]:
        """``(H (N, 6), status, iterations, time [s])``; ``H`` is an internal buffer.

        Order: the unconstrained minimiser (Cholesky) if it satisfies every bound and row;
        else piqp with the rows; if that fails and there are rows (an attitude or thrust
        bound the linearised prediction cannot meet), piqp on the box alone: solved, with
        ``rows_dropped`` set; else the nominal's own increments, clipped (failed)."""
        t0 = time.perf_counter()
        self.rows_dropped = False
        P, q, H = self._P, self._q, self.H.reshape(-1)
        if self.cfg.unconstrained_first:
            _, x, info = dposv(P, q, overwrite_a=False, overwrite_b=False)
            if info == 0:
                np.negative(x, out=H)
                if self._feasible(H):
                    return self.H, QP_SOLVED, 0, time.perf_counter() - t0
        status, it = self._piqp(self.n_ineq > 0)
        if status == piqp.PIQP_SOLVED:
            return self.H, QP_SOLVED, it, time.perf_counter() - t0
        code = QP_MAX_ITER if status == piqp.PIQP_MAX_ITER_REACHED else QP_FAILED
        if self.n_ineq:
            status2, it2 = self._piqp(False)
            it += it2
            if status2 == piqp.PIQP_SOLVED:
                self.rows_dropped = True
                return self.H, QP_SOLVED, it, time.perf_counter() - t0
        # fallback: the nominal's own increments, clipped to the box
        Hn = self.H
        Hn[0] = taubar[0] - tau_prev
        Hn[1:] = taubar[1:] - taubar[:-1]
        np.clip(H, self._H_lo, self._H_hi, out=H)
        return self.H, code, it, time.perf_counter() - t0
