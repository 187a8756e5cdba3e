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
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Literal

import numpy as np
import piqp
from pydantic import BaseModel, Field, model_validator

from rovtrack._types import STRICT, Array, Vec6, arr
from rovtrack.discrete import DiscreteModel


class MpcConfig(BaseModel):
    """Section 4's settings are the defaults (N = 10, Q_y = Q_u = I, the h bounds)."""

    model_config = STRICT
    horizon: int = Field(default=10, ge=1, le=1000, description="prediction horizon N [steps]")
    Q_y: Vec6 = Field(default=[1.0] * 6, description="diagonal of Q_y [1/m^2, 1/rad^2]")
    Q_u: Vec6 = Field(default=[1.0] * 6, description="diagonal of Q_u on increments [1/N^2, 1/(N m)^2]")
    h_max: Vec6 = Field(
        default=[300.0, 300.0, 300.0, 150.0, 150.0, 150.0],
        description="upper bound on the increment h per step [N, N m] (eq 51)",
    )
    h_min: Vec6 | None = Field(default=None, description="lower bound on h [N, N m]; -h_max if absent")
    noise_in_cost: bool = Field(
        default=False,
        description="use the realised measurement noise n(k) in the cost (eqs 60-72); "
        "an oracle no real controller has",
    )
    max_iter: int = Field(default=100, ge=1, description="piqp iteration limit per solve")
    eps_abs: float = Field(default=1e-8, gt=0, description="piqp absolute tolerance")
    eps_rel: float = Field(default=1e-9, gt=0, description="piqp relative tolerance")

    @model_validator(mode="after")
    def _check(self) -> MpcConfig:
        if any(q < 0 for q in self.Q_y):
            raise ValueError("Q_y entries must be >= 0")
        if any(q <= 0 for q in self.Q_u):
            raise ValueError("Q_u entries must be > 0 (the QP must be strictly convex)")
        lo = [-v for v in self.h_max] if self.h_min is None else self.h_min
        if any(a >= b for a, b in zip(lo, self.h_max, strict=True)):
            raise ValueError("h_min must be < h_max element-wise (h_max > 0 when h_min is absent)")
        return self

    def bounds(self) -> tuple[Array, Array]:
        hi = arr(self.h_max)
        lo = -hi if self.h_min is None else arr(self.h_min)
        return lo, hi


QP_SOLVED = 0
QP_MAX_ITER = 1
QP_FAILED = 2


@dataclass(frozen=True, slots=True)
class MpcResult:
    """One solve: the increment applied, the whole plan, and solver statistics."""

    h: Array  # (6,) first increment h*_1 (eq 74)
    H: Array  # (N, 6) the optimal increment sequence, zeros on fallback
    status: int  # QP_SOLVED, QP_MAX_ITER or QP_FAILED
    iterations: int
    solve_time: float  # piqp's own run time [s]


class CondensedMpc:
    """Dense condensed QP; the piqp solver is set up once and updated every step.

    Solve failure (status other than solved) falls back to ``h = 0``: the previous thrust
    is held. The failure is counted in the log, never raised.
    """

    def __init__(self, cfg: MpcConfig) -> None:
        N = cfg.horizon
        self.N = N
        self.noise_in_cost = cfg.noise_in_cost
        self.qy = np.tile(arr(cfg.Q_y), N)  # diag of Qbar_y (eq 61, N blocks)
        self.qu = np.tile(arr(cfg.Q_u), N)  # diag of Qbar_u (eq 62, N blocks)
        lo, hi = cfg.bounds()
        self.H_min = np.tile(lo, N)  # eq 58
        self.H_max = np.tile(hi, N)  # eq 57
        self.Theta = np.zeros((6 * N, 6 * N))
        self._T4 = self.Theta.reshape(N, 6, N, 6)
        ii, jj = np.tril_indices(N)
        self._ii, self._jj, self._dd = ii, jj, ii - jj
        self._S = np.zeros((N, 6, 6))
        self._Yfree = np.zeros((N, 6))
        self._diag = np.diag_indices(6 * N)
        self.settings = (cfg.max_iter, cfg.eps_abs, cfg.eps_rel)
        self._solver: piqp.DenseSolver | None = None

    def _new_solver(self, P: Array, q: Array) -> piqp.DenseSolver:
        s = piqp.DenseSolver()
        s.settings.max_iter, s.settings.eps_abs, s.settings.eps_rel = self.settings
        s.setup(P, q, None, None, None, None, None, self.H_min, self.H_max)
        return s

    def build(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> tuple[Array, Array]:
        """The QP data ``(P, q)`` of eqs 69-72 (P returned Fortran-ordered for piqp)."""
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
        QT = self.qy[:, None] * self.Theta
        P = self.Theta.T @ QT
        P[self._diag] += self.qu
        P *= 2.0
        q = 2.0 * (QT.T @ err)
        return np.asfortranarray(P), q

    def solve(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> MpcResult:
        """Optimal increment sequence for the current estimate (eq 73)."""
        P, q = self.build(model, x0, d, tau_prev, y_ref, y_offset)
        return self._solve_qp(P, q)

    def _solve_qp(self, P: Array, q: Array) -> MpcResult:
        t0 = time.perf_counter()
        try:
            if self._solver is None:
                self._solver = self._new_solver(P, q)
            else:
                self._solver.update(P=P, c=q)
            status = self._solver.solve()
        except (RuntimeError, ValueError):
            self._solver = None
            return MpcResult(np.zeros(6), np.zeros((self.N, 6)), QP_FAILED, 0,
                             time.perf_counter() - t0)
        res = self._solver.result
        it = int(res.info.iter)
        x = np.asarray(res.x)
        if status == piqp.PIQP_SOLVED and np.all(np.isfinite(x)):
            H = np.clip(x, self.H_min, self.H_max).reshape(self.N, 6)
            return MpcResult(H[0].copy(), H, QP_SOLVED, it, float(res.info.run_time))
        code = QP_MAX_ITER if status == piqp.PIQP_MAX_ITER_REACHED else QP_FAILED
        return MpcResult(np.zeros(6), np.zeros((self.N, 6)), code, it, float(res.info.run_time))


Formulation = Literal["condensed"]
