"""``controller.kind: dompc``: do-mpc's nonlinear MPC (IPOPT through CasADi) on the model,
cost and bounds of ``ltv_mpc``: the tool a user would pick instead, as a peer (not in the
paper; docs/peers.md). Needs the optional extra: ``pip install -e '.[dompc]'``.

**Model** (do-mpc ``discrete``): states ``[x (12); tau_prev (6)]``, input ``h`` (6),
``x+ = F(x, tau_prev + h, v_c)`` with ``F`` the plant's own step
(:func:`rovtrack.model.exact.next_state_function`: RK4 or Euler with the plant's sub-steps,
paper or Fossen form), ``tau_prev+ = tau_prev + h``; ``v_c`` (the estimated inertial
current, held over the horizon) a time-varying parameter. The nonlinear program is the
exact-model version of ltv_mpc's QP, solved to convergence by IPOPT every step (warm-started
by do-mpc from the previous solution), where ltv_mpc linearises and solves a QP.

``model: collocation`` (do-mpc ``continuous``): states ``x`` (12), input the force ``tau``
held over the interval (the plant's zero-order hold), ``x_dot = f(x, tau, v_c)`` the plant's
right-hand side (:func:`rovtrack.model.exact.rhs_function`, eqs 1-5), discretised by do-mpc's
orthogonal collocation (``collocation_type``, ``collocation_deg``, ``collocation_ni``). The
increments ``h_i = tau_i - tau_i-1`` (``tau_-1`` the applied force, do-mpc's ``u_prev``),
their bounds, their cost and the terminal cost (which holds ``tau_N-1``) span two intervals,
which do-mpc's model terms cannot: they are added to do-mpc's NLP between ``prepare_nlp``
and ``create_nlp`` (:func:`_increments_and_terminal`). The same problem as the discrete
model's up to the discretisation (tests/test_peers.py: the same first move to 1e-4).

**Cost** (ltv_mpc's, :mod:`rovtrack.control.ltv.qp`): ``sum_{i=1}^{N-1} |x_i - x_ref,i|^2_Qx
+ |z_N|^2_Pa + sum_{i=0}^{N-1} |h_i - (ff_i - ff_{i-1})|^2_R_h`` with ``Qx = diag(Q_pose,
Q_vel)``, ``z_N = [x_N - x_ref,N; tau_{N-1} - ff_{N-1}]``, ``Pa`` the DARE of the augmented
model at the reference at ``t_k+N`` (:func:`rovtrack.control.ltv.controller.augmented_dare`,
refreshed every ``terminal_refresh`` steps; ``terminal: stage``: ``blkdiag(Qx, 0)``), the
feed-forward ``ff`` and ``nu_ref`` of :class:`rovtrack.control.ltv.reference.ReferenceTable`.
The reference angles are unwrapped to within pi of the estimate (the cost stays smooth).
(do-mpc's stage term of ``x_0`` is a constant: it does not change the optimum.) ``R_tau``
(0 in every ltv_mpc file) is not offered. **Bounds**: ``h_min <= h_i <= h_max``;
``attitude_limit``: soft ``|phi|, |theta| <= limit`` (do-mpc's slack, penalty
``attitude_penalty``), as do-mpc applies state constraints to the fixed ``x_0`` too.

``Command.info``: ``qp_status`` (0 IPOPT solved, 1 its iteration limit, 2 any other failure,
counted as ``qp_failures``), ``qp_iterations``, ``qp_time`` (IPOPT's wall time [s]),
``ipopt_return`` (1 ``Solve_Succeeded``, 2 ``Solved_To_Acceptable_Level``, 0 other),
``terminal_solved``. On a failure the returned ``h`` is still do-mpc's (its last iterate),
clipped to the bounds.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import sys
import warnings
from collections.abc import Iterator
from enum import StrEnum
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, Field, ValidationInfo, field_validator, model_validator

from rovtrack._types import STRICT, Array, BoundVec6, NonNegVec6, PosVec6, StrictInt, arr
from rovtrack.control.base import Command
from rovtrack.control.ltv.config import Terminal
from rovtrack.control.ltv.controller import augmented_dare
from rovtrack.control.ltv.reference import ReferenceTable
from rovtrack.control.mpc.common import check_increment_bounds, increment_bounds
from rovtrack.estimation.base import Estimate
from rovtrack.model.exact import ExactModel, next_state_function, parameters, rhs_function
from rovtrack.model.kinematics import Rzyx
from rovtrack.model.setup import Setup

INSTALL_HINT = "do-mpc is not installed: pip install -e '.[dompc]'"


class DompcModel(StrEnum):
    """The prediction model handed to do-mpc (``controller.model``)."""

    #: the plant's own step (RK4 / Euler with its sub-steps) as a do-mpc discrete model
    discrete = "discrete"
    #: the plant's continuous right-hand side (:func:`rovtrack.model.exact.rhs`) as a do-mpc
    #: continuous model, discretised by do-mpc's orthogonal collocation (Radau or Legendre
    #: points, ``collocation_deg``, ``collocation_ni`` finite elements per control interval)
    collocation = "collocation"


class CollocationPoints(StrEnum):
    """do-mpc's ``collocation_type`` (``controller.collocation_type``)."""

    radau = "radau"
    legendre = "legendre"


class DompcConfig(BaseModel):
    """do-mpc NMPC with ltv_mpc's model, cost and bounds (docs/peers.md); defaults = ltv_mpc's."""

    model_config = STRICT
    kind: Literal["dompc"] = "dompc"
    model: DompcModel = Field(
        default=DompcModel.discrete,
        description="prediction model: discrete (the plant's own RK4/Euler step, do-mpc "
        "discrete model) | collocation (the plant's continuous right-hand side, do-mpc's "
        "orthogonal collocation on it)",
    )
    collocation_type: CollocationPoints = Field(
        default=CollocationPoints.radau,
        description="model collocation: the collocation points, radau | legendre [-]",
    )
    collocation_deg: StrictInt = Field(
        default=3, ge=1, le=5,
        description="model collocation: degree of the collocation polynomial on each finite element [-]",
    )
    collocation_ni: StrictInt = Field(
        default=1, ge=1, le=10,
        description="model collocation: finite elements per control interval dt [-]",
    )
    horizon: StrictInt = Field(default=10, ge=1, le=200, description="prediction horizon N [steps]")
    Q_pose: NonNegVec6 = Field(
        default=[1.0e6, 1.0e6, 1.0e6, 1.0e7, 1.0e7, 1.0e7],
        description="weight on the pose error [x, y, z, phi, theta, psi] [1/m^2, 1/rad^2] (as ltv_mpc)",
    )
    Q_vel: NonNegVec6 = Field(
        default=[1.0e4, 1.0e4, 1.0e4, 1.0e5, 1.0e5, 1.0e5],
        description="weight on the body-velocity error nu - nu_ref [1/(m/s)^2, 1/(rad/s)^2] (as ltv_mpc)",
    )
    R_h: PosVec6 = Field(
        default=[1.0e-2] * 6,
        description="weight on h_i - (tau_ff,i - tau_ff,i-1) [1/N^2, 1/(N m)^2] (as ltv_mpc)",
    )
    h_min: BoundVec6 | None = Field(default=None, description="lower bound on h [N, N m]; -h_max if absent")
    h_max: BoundVec6 = Field(
        default=[300.0, 300.0, 300.0, 150.0, 150.0, 150.0],
        description="upper bound on every increment h_i [N, N m] (the paper's eq 51 by default)",
    )
    terminal: Terminal = Field(
        default=Terminal.riccati,
        description="cost of the last stage: riccati (ltv_mpc's DARE of the augmented model) | "
        "stage (Q_pose, Q_vel again)",
    )
    terminal_R_scale: float = Field(
        default=100.0, gt=0, description="the DARE's input weight is this times R_h [-] (as ltv_mpc)"
    )
    terminal_refresh: StrictInt = Field(
        default=20, ge=0, description="re-solve the terminal DARE every this many steps (0: once) [steps]"
    )
    feedforward_at: float = Field(
        default=0.5, ge=0, le=1,
        description="where in [t_i, t_i+1] the feed-forward of each interval is evaluated, a "
        "fraction of dt [-] (as ltv_mpc)",
    )
    attitude_limit: float | None = Field(
        default=None, gt=0,
        description="soft bound |phi|, |theta| <= limit on the predicted states [rad]; null: none",
    )
    attitude_penalty: float = Field(
        default=1.0e7, gt=0,
        description="penalty on the slack of the attitude bound (do-mpc soft constraint) [1/rad]",
    )
    max_iter: StrictInt = Field(default=200, ge=1, description="IPOPT iteration limit per step")
    warm_start: bool = Field(
        default=True,
        description="IPOPT warm start from the previous step's solution and multipliers "
        "(warm_start_init_point, mu_init 1e-4); off: IPOPT's cold-start defaults",
    )
    tol: float = Field(default=1e-8, gt=0, description="IPOPT convergence tolerance [-]")

    @field_validator("h_max")
    @classmethod
    def _check_bounds(cls, h_max: list[float], info: ValidationInfo) -> list[float]:
        return check_increment_bounds(h_max, info.data.get("h_min"))

    @model_validator(mode="after")
    def _check_installed(self) -> DompcConfig:
        if importlib.util.find_spec("do_mpc") is None:
            raise ValueError(INSTALL_HINT)
        return self

    def bounds(self) -> tuple[Array, Array]:
        """``(h_min, h_max)`` (6 each) [N, N m]."""
        return increment_bounds(self.h_min, self.h_max)


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Silence do-mpc and IPOPT (Python and C level output, warnings)."""
    sys.stdout.flush()
    fd = os.dup(1)
    with open(os.devnull, "w") as dn, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        os.dup2(dn.fileno(), 1)
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                yield
        finally:
            sys.stdout.flush()
            os.dup2(fd, 1)
            os.close(fd)


#: IPOPT's warm start from the previous solution and multipliers (do-mpc passes both): 4
#: iterations per step in steady state on the clean spiral instead of 7 (the first step
#: takes more: ~80 instead of ~20)
_WARM_START = {"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-4,
               "ipopt.warm_start_bound_push": 1e-8, "ipopt.warm_start_mult_bound_push": 1e-8}

_STATUS = {"Solve_Succeeded": (0, 1.0), "Solved_To_Acceptable_Level": (0, 2.0),
           "Maximum_Iterations_Exceeded": (1, 0.0)}


def _increments_and_terminal(mpc: Any, N: int, r_h: Array, lo: Array, hi: Array) -> None:
    """The terms of the collocation NLP that involve the previous force (do-mpc's model terms
    see one interval): ``h_i = tau_i - tau_i-1`` (``tau_-1`` = do-mpc's ``u_prev``, the
    applied force), ``lo <= h_i <= hi``, ``R_h |h_i - dff_i|^2`` and the terminal cost
    ``|[x_N - x_ref,N; tau_N-1 - ff_N-1]|^2_Pa``: the discrete model's cost term by term."""
    import casadi as ca

    ox, op = mpc.opt_x, mpc.opt_p  # do-mpc's default scaling 1: scaled = unscaled
    obj, cons, tau_prev = mpc.nlp_obj, [], op["_u_prev"]
    for i in range(N):
        tau = ox["_u", i, 0]
        h = tau - tau_prev
        cons.append(h)
        obj += ca.sum1(ca.DM(r_h) * (h - op["_tvp", i, "dff"]) ** 2)
        tau_prev = tau
    z = ca.vertcat(ox["_x", N, 0, -1] - op["_tvp", N, "x_ref"], tau_prev - op["_tvp", N, "ff"])
    mpc.nlp_obj = obj + ca.bilin(op["_tvp", N, "Pa"], z, z)
    mpc.nlp_cons.append(ca.vertcat(*cons))
    mpc.nlp_cons_lb.append(np.tile(lo, N))
    mpc.nlp_cons_ub.append(np.tile(hi, N))


class DompcMpc:
    """do-mpc's MPC as a :class:`~rovtrack.control.base.Controller` (module docstring)."""

    def __init__(self, cfg: DompcConfig) -> None:
        self.cfg = cfg
        self.preview = cfg.horizon

    def reset(self, setup: Setup) -> None:
        import casadi as ca

        with quiet():  # do-mpc warns at import about its optional features
            import do_mpc

        cfg, N = self.cfg, self.cfg.horizon
        self.dt = setup.dt
        self.exact = ExactModel(setup.vehicle, setup.dt, setup.integrator, setup.substeps, setup.dynamics)
        self.table = ReferenceTable.for_run(setup, N, cfg.feedforward_at)
        self._qx = np.concatenate([arr(cfg.Q_pose), arr(cfg.Q_vel)])
        self._rh = arr(cfg.R_h)
        self.Pa: Array = np.diag(np.concatenate([self._qx, np.zeros(6)]))
        self._since = 0
        p = ca.DM(parameters(setup.vehicle, setup.dt, setup.substeps, setup.dynamics))
        collocation = cfg.model is DompcModel.collocation
        with quiet():
            model = do_mpc.model.Model("continuous" if collocation else "discrete")
            x = model.set_variable("_x", "x", (12, 1))
            if collocation:  # input: the force held over the interval (the plant's zero-order hold)
                tau = model.set_variable("_u", "tau", (6, 1))
            else:  # input: the increment h on the state tau_prev (eq 41)
                tp = model.set_variable("_x", "tau_prev", (6, 1))
                h = model.set_variable("_u", "h", (6, 1))
            xr = model.set_variable("_tvp", "x_ref", (12, 1))
            dff = model.set_variable("_tvp", "dff", (6, 1))
            ff = model.set_variable("_tvp", "ff", (6, 1))
            vc = model.set_variable("_tvp", "v_c", (3, 1))
            Pa = model.set_variable("_tvp", "Pa", (18, 18))
            if collocation:
                model.set_rhs("x", rhs_function()(x, tau, vc, p))
            else:
                model.set_rhs("x", next_state_function(setup.integrator, setup.substeps)(x, tp + h, vc, p))
                model.set_rhs("tau_prev", tp + h)
            model.setup()
            mpc = do_mpc.controller.MPC(model)
            mpc.settings.n_horizon = N
            mpc.settings.t_step = setup.dt
            mpc.settings.store_full_solution = False
            if collocation:
                mpc.settings.state_discretization = "collocation"
                mpc.settings.collocation_type = cfg.collocation_type.value
                mpc.settings.collocation_deg = cfg.collocation_deg
                mpc.settings.collocation_ni = cfg.collocation_ni
            mpc.settings.nlpsol_opts = {
                "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                "ipopt.max_iter": cfg.max_iter, "ipopt.tol": cfg.tol, "record_time": True,
                **(_WARM_START if cfg.warm_start else {}),
            }
            mpc.settings.supress_ipopt_output()
            lterm = ca.sum1(ca.DM(self._qx) * (x - xr) ** 2)
            lo, hi = cfg.bounds()
            if collocation:  # the increment terms and the terminal cost: added to the NLP below
                mpc.set_objective(mterm=ca.DM(0.0), lterm=lterm)
            else:
                lterm += ca.sum1(ca.DM(self._rh) * (h - dff) ** 2)
                z = ca.vertcat(x - xr, tp - ff)
                mpc.set_objective(mterm=ca.bilin(Pa, z, z), lterm=lterm)
                mpc.bounds["lower", "_u", "h"] = lo
                mpc.bounds["upper", "_u", "h"] = hi
            if cfg.attitude_limit is not None:
                lim = cfg.attitude_limit
                mpc.set_nl_cons("att_hi", x[3:5], ub=lim, soft_constraint=True,
                                penalty_term_cons=cfg.attitude_penalty)
                mpc.set_nl_cons("att_lo", -x[3:5], ub=lim, soft_constraint=True,
                                penalty_term_cons=cfg.attitude_penalty)
            self._tvp = mpc.get_tvp_template()
            mpc.set_tvp_fun(lambda t_now: self._tvp)
            if collocation:
                mpc.prepare_nlp()
                _increments_and_terminal(mpc, N, self._rh, lo, hi)
                mpc.create_nlp()
            else:
                mpc.setup()
        self._collocation = collocation
        self.mpc = mpc
        self._first = True

    def _terminal(self, x_end: Array, ff_end: Array, vc: Array) -> bool:
        cfg = self.cfg
        if cfg.terminal is not Terminal.riccati:
            return False
        due = self._first or (cfg.terminal_refresh > 0 and self._since >= cfg.terminal_refresh)
        self._since += 1
        if not due:
            return False
        _, A, B, _ = self.exact.step(x_end, ff_end, vc)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                Pa = augmented_dare(np.array(A), np.array(B), self._qx, np.zeros(6),
                                    self._rh * cfg.terminal_R_scale)
        except (np.linalg.LinAlgError, ValueError):
            return False
        if not np.isfinite(Pa).all():
            return False
        self.Pa, self._since = Pa, 1
        return True

    def make_step(self, t: float, estimate: Estimate, ref: Array, tau_prev: Array) -> Command:
        N = self.cfg.horizon
        k = int(round(t / self.dt))
        x0 = estimate.x
        eta = x0[:6]
        vc = Rzyx(float(eta[3]), float(eta[4]), float(eta[5])) @ estimate.current[:3]
        ff = self.table.feedforward(k, vc).copy()  # intervals k-1 .. k+N
        xref = np.empty((N + 1, 12))
        xref[0] = x0
        xref[1:, :6] = ref[:N]
        xref[1:, 6:] = self.table.nu_ref(k, N)
        d = xref[1:, 3:6] - eta[3:6]  # reference angles unwrapped to within pi of the estimate
        xref[1:, 3:6] = eta[3:6] + (d + np.pi) % (2 * np.pi) - np.pi
        solved = self._terminal(xref[N], ff[N + 1], vc)
        tvp = self._tvp
        for i in range(N + 1):
            tvp["_tvp", i, "x_ref"] = xref[i]
            tvp["_tvp", i, "dff"] = ff[min(i, N - 1) + 1] - ff[min(i, N - 1)]
            tvp["_tvp", i, "ff"] = ff[min(i, N)]
            tvp["_tvp", i, "v_c"] = vc
            tvp["_tvp", i, "Pa"] = self.Pa
        mpc = self.mpc
        z0 = x0[:, None] if self._collocation else np.concatenate([x0, tau_prev])[:, None]
        if self._collocation:
            mpc.u0 = tau_prev[:, None]  # u_prev of the first increment
        if self._first:
            mpc.x0 = z0  # the first guess: the state held at the estimate, h = 0
            mpc.set_initial_guess()
            self._first = False
        u = np.asarray(mpc.make_step(z0), dtype=np.float64).ravel()
        h = u - tau_prev if self._collocation else u
        stats: dict[str, Any] = mpc.solver_stats
        status, ret = _STATUS.get(str(stats.get("return_status")), (2, 0.0))
        lo, hi = self.cfg.bounds()
        h = np.clip(h, lo, hi)
        return Command(
            tau_prev + h,
            {"qp_status": float(status), "qp_iterations": float(stats.get("iter_count", 0)),
             "qp_time": float(stats.get("t_wall_total", np.nan)), "ipopt_return": ret,
             "terminal_solved": float(solved)},
            h,
        )
