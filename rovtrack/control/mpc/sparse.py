"""The increment MPC of eqs 41-74 in its non-condensed form: the states are variables.

The same QP as :class:`rovtrack.control.mpc.condensed.CondensedMpc` (same cost, bounds and frozen model), but
instead of eliminating the states the dynamics are equality constraints. The variables are
ordered stage by stage, ``w_i = [h_i (6), tau_i (6), x_{i+1} (12)]`` for ``i = 0..N-1``::

    minimise   sum_i |K x_{i+1} - y_d,i + y_off|^2_{Q_y} + |h_i|^2_{Q_u}
    subject to tau_i - tau_{i-1} - h_i = 0           (tau_{-1} = tau(k-1))
               x_{i+1} - A x_i - B tau_i = E d + e0  (x_0 = x_hat(k))
               h_min <= h_i <= h_max

so the KKT matrix is block-tridiagonal and piqp's ``sparse_multistage`` KKT solver (BLASFEO
Riccati-like block factorisation) solves it in O(N) instead of the O(N^3) of the dense
condensed QP. The solver is set up once; every step only the values of ``A``, ``B`` in the
equality matrix (same sparsity pattern every step: the blocks ``I, G, A_v`` and ``B_v`` of the
vehicle's model, or full 12x12 and 12x6 blocks for any other model), the right-hand side
``b`` and the linear cost change. The applied input is ``tau(k) = tau(k-1) + h_0`` (eq 74).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np
import piqp
import scipy.sparse as sp
from numpy.typing import NDArray

from rovtrack._types import Array, arr
from rovtrack.control.mpc.common import QP_FAILED, MpcConfig, MpcResult, finish, piqp_settings
from rovtrack.model.discrete import DiscreteModel
from rovtrack.model.setup import Dims

_DIMS = Dims()
NX, NU = _DIMS.n_x, _DIMS.n_tau  # state [eta; nu], force tau
STAGE = NU + NU + NX  # [h, tau, x] per stage
ROWS = NU + NX  # [tau-row, x-row] per stage
Index = NDArray[np.intp]


class SparseMpc:
    """States-as-variables QP on ``piqp.SparseSolver`` with the multistage KKT solver."""

    def __init__(self, cfg: MpcConfig) -> None:
        N = cfg.horizon
        self.N = N
        self.cfg = cfg
        self.noise_in_cost = cfg.noise_in_cost
        lo, hi = cfg.bounds()
        self.lo, self.hi = lo, hi
        n, m = STAGE * N, ROWS * N
        qy, qu = arr(cfg.Q_y), arr(cfg.Q_u)
        self._qy2 = 2.0 * qy
        # cost: 2 Q_u on h_i, 2 Q_y on the pose of x_{i+1}
        pdiag = np.zeros((N, STAGE))
        pdiag[:, :NU] = 2.0 * qu
        pdiag[:, 2 * NU : 2 * NU + 6] = 2.0 * qy
        self.P = sp.diags(pdiag.ravel(), format="csc")
        # bounds: only h is bounded
        xl = np.full((N, STAGE), -np.inf)
        xu = np.full((N, STAGE), np.inf)
        xl[:, :NU], xu[:, :NU] = lo, hi
        self.x_l, self.x_u = xl.ravel(), xu.ravel()
        self._structured: bool | None = None  # the pattern in use (set by the first build)
        self._vals = np.zeros(NX * NX + NX * NU)
        self._b = np.zeros(m)
        self._b2 = self._b.reshape(N, ROWS)
        self._c = np.zeros(n)
        self._c2 = self._c.reshape(N, STAGE)
        self._solver: piqp.SparseSolver | None = None
        self._scaled_solver: piqp.SparseSolver | None = None  # the fallback, see solve_qp

    @staticmethod
    def _pattern(N: int, structured: bool) -> tuple[sp.csc_matrix, Index, Index]:
        """The equality matrix with placeholder values, and the map from the values of
        ``v = [-A.ravel(), -B.ravel()]`` to its CSC data: ``data[pos] = v[src]``.

        ``structured`` (a :class:`DiscreteModel`): only the entries that can be non-zero,
        ``A = [[I, G], [0, A_v]]`` and ``B = [0; B_v]`` (eqs 24-25); else the full blocks.
        """
        rows: list[Index] = []
        cols: list[Index] = []
        vals: list[Array] = []
        src: list[Index] = []  # -1: constant entry (value in vals), else index into v
        eye6, eye12 = np.arange(NU), np.arange(NX)
        ai, aj = np.divmod(np.arange(NX * NX), NX)
        bi, bj = np.divmod(np.arange(NX * NU), NU)
        a_on = np.ones(NX * NX, dtype=bool)
        b_on = np.ones(NX * NU, dtype=bool)
        if structured:
            a_on = ((ai < 6) & (aj == ai)) | (aj >= 6)
            b_on = bi >= 6
        a_idx, b_idx = np.flatnonzero(a_on), np.flatnonzero(b_on)

        def add(r: Index, c: Index, v: float, s: Index | None = None) -> None:
            rows.append(np.asarray(r))
            cols.append(np.asarray(c))
            vals.append(np.broadcast_to(np.asarray(v, dtype=float), np.shape(r)).copy())
            src.append(np.full(np.shape(r), -1) if s is None else np.asarray(s))

        for i in range(N):
            r0, c0 = ROWS * i, STAGE * i
            h, tau, x = c0, c0 + NU, c0 + 2 * NU
            # tau_i - h_i - tau_{i-1} = 0
            add(r0 + eye6, tau + eye6, 1.0)
            add(r0 + eye6, h + eye6, -1.0)
            if i > 0:
                add(r0 + eye6, c0 - STAGE + NU + eye6, -1.0)
            # x_{i+1} - B tau_i - A x_i = c
            rx = r0 + NU
            add(rx + eye12, x + eye12, 1.0)
            add(rx + bi[b_idx], tau + bj[b_idx], 0.0, NX * NX + b_idx)
            if i > 0:
                add(rx + ai[a_idx], c0 - STAGE + 2 * NU + aj[a_idx], 0.0, a_idx)
        r, c = np.concatenate(rows), np.concatenate(cols)
        v, s = np.concatenate(vals), np.concatenate(src)
        order = np.arange(len(r), dtype=float)
        # CSC from COO keeps explicit entries; recover which COO entry each CSC slot holds
        probe = sp.csc_matrix((order + 1.0, (r, c)), shape=(ROWS * N, STAGE * N))
        probe.sort_indices()
        which = probe.data.astype(np.int64) - 1
        A_eq = sp.csc_matrix((v[which], probe.indices.copy(), probe.indptr.copy()),
                             shape=probe.shape)
        s_csc = s[which]
        pos = np.flatnonzero(s_csc >= 0)
        return A_eq, pos, s_csc[pos]

    def build(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> tuple[sp.csc_matrix, Array, Array]:
        """Equality matrix, its right-hand side and the linear cost of this step."""
        structured = bool(getattr(model, "structured", False))
        if structured is not self._structured:  # first call, or another kind of model
            self._A_eq, self._pos, self._src = self._pattern(self.N, structured)
            self._structured = structured
            self._solver = self._scaled_solver = None
        A, B = model.A, model.B
        v = self._vals
        np.negative(A.ravel(), out=v[: NX * NX])
        np.negative(B.ravel(), out=v[NX * NX :])
        self._A_eq.data[self._pos] = v[self._src]
        b2 = self._b2
        b2[:, NU:] = model.affine(d)
        b2[0, NU:] += A @ x0
        b2[0, :NU] = tau_prev
        c2 = self._c2
        pose = c2[:, 2 * NU : 2 * NU + 6]
        np.subtract(0.0 if y_offset is None else y_offset, y_ref, out=pose)
        pose *= self._qy2
        return self._A_eq, self._b, self._c

    def solve(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> MpcResult:
        """Optimal increment sequence for the current estimate (eq 73)."""
        return self.solve_qp(*self.build(model, x0, d, tau_prev, y_ref, y_offset))

    def _solve_with(self, scaled: bool, A_eq: sp.csc_matrix, b: Array, c: Array) -> tuple[Any, Any]:
        """Update (or set up, the first time) the unscaled or the cost-scaled solver; solve."""
        solver = self._scaled_solver if scaled else self._solver
        if solver is None:
            solver = piqp.SparseSolver()
            piqp_settings(solver.settings, self.cfg)
            solver.settings.kkt_solver = piqp.KKTSolver.sparse_multistage
            solver.settings.preconditioner_scale_cost = scaled
            solver.setup(self.P, c, A_eq, b, None, None, None, self.x_l, self.x_u)
            if scaled:
                self._scaled_solver = solver
            else:
                self._solver = solver
        else:
            solver.update(A=A_eq, b=b, c=c)
        return solver, solver.solve()

    def solve_qp(self, A_eq: sp.csc_matrix, b: Array, c: Array) -> MpcResult:
        """Solve the QP of :meth:`build` (piqp set up on the first call, then updated).

        If the solve does not converge, the same QP is solved again with piqp's cost scaling
        on (``preconditioner_scale_cost``): with large pose weights (the tuned ``Q_y = 1e8``)
        the unscaled multistage QP runs into the iteration limit on most steps, while with
        small increment weights (``Q_u = 1e-4``) the scaled one does; each is right for one
        regime, so the scaled solver is only the fallback. ``iterations`` counts both.
        """
        t0 = time.perf_counter()
        first = 0
        try:
            solver, status = self._solve_with(False, A_eq, b, c)
            if status != piqp.PIQP_SOLVED:
                first = int(solver.result.info.iter)
                solver, status = self._solve_with(True, A_eq, b, c)
        except (RuntimeError, ValueError):
            self._solver = self._scaled_solver = None
            return MpcResult(np.zeros(6), np.zeros((self.N, 6)), QP_FAILED, first,
                             time.perf_counter() - t0)
        res = finish(solver, status, t0, STAGE, self.lo, self.hi, self.N)
        return dataclasses.replace(res, iterations=res.iterations + first) if first else res
