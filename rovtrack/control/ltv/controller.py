"""``controller.kind: ltv_mpc``: the paper's increment MPC done right (not in the paper).

The paper's structure (eqs 41-74: increments ``h`` on ``tau(k-1)``, box bounds on ``h``, a
QP solved every step) with every modelling shortcut replaced:

* **Prediction = the plant's own discretisation.** :class:`~rovtrack.model.exact.ExactModel`
  built in :meth:`LtvMpc.reset` from ``setup.vehicle``, ``setup.dt`` and the plant's
  ``integrator``, ``substeps`` and ``dynamics`` form (RK4 with its sub-steps by default),
  with CasADi-AD Jacobians: a prediction is the truth's step to round-off. The paper's
  Euler step of a coefficient matrix frozen over the horizon (PAPER_NOTES 4) is gone.
* **Linearised along a rolled-out nominal (real-time iteration).** The nominal forces are
  the previous plan shifted by one step (its last force by ``nominal_tail``; at step 0 the
  feed-forward); one :meth:`ExactModel.rollout` from the estimate gives ``xbar_1..xbar_N``
  and every ``A_i, B_i``; the QP (:mod:`.qp`) is condensed on those and solved. If the new
  plan moved by more than ``sqp_tol`` from its nominal (a transient: the 5-9 m starts under
  saturated bounds), the step rolls out and linearises again along the new plan, up to
  ``sqp_iterations`` passes (SQP); in steady state one pass (RTI). A single pass lets the
  sine's start tumble the vehicle on some seeds (the Munk moments of a 2.5 m/s sway).
* **Cost on pose and velocity** against the reference and its derivatives: ``Q_pose`` on
  ``eta - eta_ref`` (angles wrapped), ``Q_vel`` on ``nu - nu_ref``,
  ``nu_ref = J(eta_ref)^-1 d eta_ref/dt`` from the trajectory's analytic derivatives
  (:mod:`.reference`). The paper weights poses only (eq 63), which leaves the loop lightly
  damped (docs/tuned.md).
* **Feed-forward** ``tau_ff`` from inverse dynamics along the reference with the estimated
  current, evaluated at ``feedforward_at`` of each interval (the midpoint: second-order
  accurate for a force held over the interval). It is the first nominal and the reference
  of the input cost: ``R_h`` weighs ``h_i - (tau_ff,i - tau_ff,i-1)``, the increment
  relative to the feed-forward's own increment (``tau_ff,-1``: the previous interval's
  feed-forward, so the first increment is treated like every other), which costs nothing
  along a feasible reference and leaves ``tau`` free to deviate from ``tau_ff`` (a wrong
  current estimate then biases nothing); ``R_tau`` (0 by default) also weighs
  ``tau_i - tau_ff,i``.
* **Terminal cost** ``terminal: riccati``: ``P_a`` (18x18) of the discrete algebraic Riccati
  equation (``scipy.linalg.solve_discrete_are``) of the augmented model
  ``z = [x - x_ref; tau - tau_ff]`` with input ``u = h - (tau_ff increment)``,
  ``z+ = [[A, B], [0, I]] z + [B; I] u``, stage weights ``blkdiag(Q_pose, Q_vel, R_tau)``
  and ``R_h``: the infinite-horizon cost-to-go of this very cost, linearised at the
  reference at ``t_k+N`` (state ``[eta_ref; nu_ref]``, force ``tau_ff`` of the interval
  after), with the input weight ``terminal_R_scale * R_h``: a terminal controller slower than
  the stage cost's, whose cost-to-go suits a loop that meets the h bounds (with the stage
  ``R_h`` the 5 m start of the spiral overshoots under the paper's bounds and rings for 30 s;
  docs/improved.md). Solved by structure-preserving doubling (:func:`sda_dare`, ~0.3 ms;
  ``scipy.linalg.solve_discrete_are`` as the fallback, ~2 ms). Re-solved every
  ``terminal_refresh`` steps (0: once) or when that linearisation moved by more than
  ``terminal_tol``; a failed DARE keeps the previous ``P_a`` (at step 0: the stage weights).
* **Current.** ``Estimate.current`` is the body-frame ``nu_c``; the model takes the
  inertial ``v_c = R(eta_hat) nu_c[:3]``, held over the horizon (as the plant holds it).
* **Bounds and optional constraints**: box ``h_min <= h_i <= h_max`` on every increment;
  ``attitude_limit`` (|phi|, |theta| on the predicted states) and ``thrust_max``
  (``|T_r^+ tau_i|`` per thruster) as linear rows, off by default.
* **Solver**: :class:`.qp.LtvQp`: Cholesky of the unconstrained QP first, piqp's dense
  solver (set up once, updated) only when a bound or row is active; when the rows make the
  QP infeasible, the box-only QP (``rows_dropped``: at the sine's start the linearised
  prediction of the first pass can show the vehicle tumbling, which no increment within the
  box corrects); on a failed solve the nominal's own increments, clipped (``qp_status`` 2).

``Command.info``: ``qp_status``, ``qp_iterations``, ``qp_time`` [s] (the log's ``qp_*``
datasets: the status of the applied (last) pass, the summed iterations and solve time of
the step's passes; ``failed_passes`` counts the passes whose QP was not solved,
``rows_dropped`` those solved without their attitude/thrust rows because the rows made the
QP infeasible),
``pred_err_N`` (predicted position error at ``t_k+N`` [m]), ``terminal_solved`` (1 at a
step that re-solved the DARE), ``sqp_passes``, ``plan_change`` (the last pass's move of the
plan [N, N m]). ``Command.h`` is the applied increment.

The reference index is ``k = round(t / dt)``: the loop calls at ``t_k = k dt``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from scipy.linalg import solve_discrete_are

from rovtrack._types import Array, arr
from rovtrack.control.base import Command
from rovtrack.control.ltv.config import LtvMpcConfig, NominalTail, Terminal
from rovtrack.control.ltv.qp import LtvQp
from rovtrack.control.ltv.reference import ReferenceTable
from rovtrack.estimation.base import Estimate
from rovtrack.model.exact import ExactModel
from rovtrack.model.setup import Setup


def sda_dare(A: Array, B: Array, Q: Array, R: Array, tol: float = 1e-12, max_iter: int = 50) -> Array | None:
    """The stabilising solution of ``P = A^T P A - A^T P B (R + B^T P B)^-1 B^T P A + Q`` by
    the structure-preserving doubling algorithm (Chu, Fan, Lin 2005): with ``G = B R^-1 B^T``,
    ``W = I + G_k H_k``, ``A+ = A_k W^-1 A_k``, ``G+ = G_k + A_k W^-1 G_k A_k^T``,
    ``H+ = H_k + A_k^T H_k W^-1 A_k``, ``H_k -> P`` quadratically (7 iterations here, ~0.3 ms
    for 18 states against ~1.5-3 ms for scipy's QZ method). ``None`` if not converged."""
    n = len(A)
    Ak, Gk, Hk = A.copy(), B @ np.linalg.solve(R, B.T), Q.copy()
    eye = np.eye(n)
    for _ in range(max_iter):
        W = eye + Gk @ Hk
        WiA = np.linalg.solve(W, Ak)
        WiG = np.linalg.solve(W, Gk)
        Hn = Hk + Ak.T @ Hk @ WiA
        Gk = Gk + Ak @ WiG @ Ak.T
        Ak = Ak @ WiA
        if not np.isfinite(Hn).all():
            return None
        if np.linalg.norm(Hn - Hk) <= tol * np.linalg.norm(Hn):
            return 0.5 * (Hn + Hn.T)
        Hk = Hn
    return None


def augmented_dare(A: Array, B: Array, qx: Array, r_tau: Array, r_h: Array) -> Array:
    """``P_a`` (18x18) of the DARE of ``z+ = [[A, B], [0, I]] z + [B; I] u`` with stage
    cost ``z^T blkdiag(qx, r_tau) z + u^T diag(r_h) u`` (diagonal weights as vectors):
    :func:`sda_dare`, or ``scipy.linalg.solve_discrete_are`` if doubling does not converge."""
    Aa = np.zeros((18, 18))
    Aa[:12, :12], Aa[:12, 12:], Aa[12:, 12:] = A, B, np.eye(6)
    Ba = np.vstack([B, np.eye(6)])
    Qa, R = np.diag(np.concatenate([qx, r_tau])), np.diag(r_h)
    P = sda_dare(Aa, Ba, Qa, R)
    if P is None:
        P = solve_discrete_are(Aa, Ba, Qa, R)
    return 0.5 * (P + P.T)


class LtvMpc:
    """The LTV MPC as a :class:`~rovtrack.control.base.Controller` (module docstring)."""

    def __init__(self, cfg: LtvMpcConfig) -> None:
        self.cfg = cfg
        self.preview = cfg.horizon

    def reset(self, setup: Setup) -> None:
        cfg, N = self.cfg, self.cfg.horizon
        self.dt = setup.dt
        self.model = ExactModel(setup.vehicle, setup.dt, setup.integrator, setup.substeps, setup.dynamics)
        self.table = ReferenceTable.for_run(setup, N, cfg.feedforward_at)
        self.qp = LtvQp(cfg, np.asarray(setup.allocation.T_pinv, dtype=np.float64))
        self._qx = np.concatenate([arr(cfg.Q_pose), arr(cfg.Q_vel)])
        self._rt, self._rh = arr(cfg.R_tau), arr(cfg.R_h)
        self._ff = self.table.ff if cfg.feedforward else np.zeros((N + 2, 6))  # intervals k-1 .. k+N
        self._xref = np.zeros((N, 12))
        self._taubar = np.zeros((N, 6))
        self._plan_buf = np.zeros((N, 6))  # the last plan tau_0..tau_{N-1}
        self._dev = np.zeros((N, 6))  # its move from the nominal
        self._has_plan = False
        self.Pa: Array | None = None
        self._P_lin: tuple[Array, Array] | None = None  # (A, B) of the last DARE
        self._since = 0
        self._vc = np.zeros(3)

    # --- pieces of a step (public for the tests) ----------------------------------------
    def inertial_current(self, estimate: Estimate) -> Array:
        """``v_c = R(eta_hat) nu_c[:3]`` (3) [m/s]."""
        phi, th, psi = estimate.x[3:6].tolist()
        cphi, sphi, cth, sth = math.cos(phi), math.sin(phi), math.cos(th), math.sin(th)
        cpsi, spsi = math.cos(psi), math.sin(psi)
        u, v, w = np.asarray(estimate.current)[:3].tolist()
        vc = self._vc
        vc[0] = cpsi * cth * u + (cpsi * sth * sphi - spsi * cphi) * v + (spsi * sphi + cpsi * cphi * sth) * w
        vc[1] = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (sth * spsi * cphi - cpsi * sphi) * w
        vc[2] = -sth * u + cth * sphi * v + cth * cphi * w
        return vc

    def _terminal(self, k: int, vc: Array) -> bool:
        """Refresh ``P_a`` if due; True when the DARE was solved at this step."""
        cfg = self.cfg
        due = self.Pa is None or (cfg.terminal_refresh > 0 and self._since >= cfg.terminal_refresh)
        if not due and cfg.terminal_tol is None:
            return False
        x_end = self._xref[-1].copy()  # [eta_ref; nu_ref] at t_k+N
        _, A, B, _ = self.model.step(x_end, self._ff[-1], vc)
        if not due and self._P_lin is not None:
            A0, B0 = self._P_lin
            moved = (np.linalg.norm(A - A0) / np.linalg.norm(A0)
                     + np.linalg.norm(B - B0) / np.linalg.norm(B0))
            if moved <= (cfg.terminal_tol or math.inf):
                return False
        self._since = 0
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                Pa = augmented_dare(np.array(A), np.array(B), self._qx, self._rt,
                                    self._rh * cfg.terminal_R_scale)
            if not np.isfinite(Pa).all():
                raise np.linalg.LinAlgError("non-finite DARE solution")
        except (np.linalg.LinAlgError, ValueError):
            if self.Pa is None:  # the stage weights, until a DARE succeeds
                self.Pa = np.diag(np.concatenate([self._qx, self._rt]))
                self.qp.set_terminal(self.Pa)
            return False
        self.Pa = Pa
        self.qp.set_terminal(Pa)
        self._P_lin = (np.array(A), np.array(B))
        return True

    def _nominal(self, tau_prev: Array) -> Array:
        tb, ff, plan = self._taubar, self._ff, self._plan_buf
        if not self._has_plan:
            tb[...] = ff[1:-1] if self.cfg.feedforward else tau_prev
            return tb
        tb[:-1] = plan[1:]
        tail = self.cfg.nominal_tail
        if tail is NominalTail.repeat:
            tb[-1] = plan[-1]
        elif tail is NominalTail.feedforward:
            tb[-1] = ff[-2]
        else:  # extrapolate with the feed-forward's change over that step
            tb[-1] = plan[-1] + (ff[-2] - ff[-3])
        return tb

    # --- the step -----------------------------------------------------------------------
    def make_step(self, t: float, estimate: Estimate, ref: Array, tau_prev: Array) -> Command:
        cfg, N = self.cfg, self.cfg.horizon
        k = int(round(t / self.dt))
        x0 = estimate.x
        vc = self.inertial_current(estimate)
        if cfg.feedforward:
            self.table.feedforward(k, vc)  # into self._ff
        else:
            self._ff[...] = tau_prev
        xr = self._xref
        xr[:, :6] = ref[:N]
        xr[:, 6:] = self.table.nu_ref(k, N)
        solved = False
        if cfg.terminal is Terminal.riccati:
            solved = self._terminal(k, vc)
            self._since += 1
        taubar = self._nominal(tau_prev)
        ff = self._ff[: N + 1]
        status, iters, qp_time, passes, moved, failed, dropped = 0, 0, 0.0, 0, 0.0, 0, 0
        H, plan = self.qp.H, self._plan_buf
        for _ in range(cfg.sqp_iterations):
            X, A, B = self.model.rollout(x0, taubar, vc)
            self.qp.build(X, A, B, xr, tau_prev, taubar, ff)
            H, status, it, tq = self.qp.solve(tau_prev, taubar)
            iters, qp_time, passes, failed = iters + it, qp_time + tq, passes + 1, failed + (status != 0)
            dropped += self.qp.rows_dropped
            np.add.accumulate(H, axis=0, out=plan)  # tau_i = tau(k-1) + sum_{j<=i} h_j
            np.add(plan, tau_prev, out=plan)
            dev = np.subtract(plan, taubar, out=self._dev)
            moved = float(np.maximum.reduce(np.abs(dev, out=dev), axis=None))
            taubar[...] = plan
            if moved <= cfg.sqp_tol:
                break
        self._has_plan = True
        h = H[0].copy()
        p_N = self.qp.e_free[-1, :3] + self.qp.Theta[-12:-9] @ H.reshape(-1)  # position rows of e_N
        return Command(
            tau_prev + h,
            {"qp_status": status, "qp_iterations": iters, "qp_time": qp_time,
             "pred_err_N": math.hypot(*p_N.tolist()), "terminal_solved": float(solved),
             "sqp_passes": float(passes), "plan_change": moved, "failed_passes": float(failed),
             "rows_dropped": float(dropped)},
            h,
        )
