"""``LtvMpcConfig``: the ``controller: {kind: ltv_mpc, ...}`` section (every field with its
unit; the decisions behind them are in :mod:`rovtrack.control.ltv.controller`)."""

from __future__ import annotations

from enum import StrEnum
from typing import Literal

from pydantic import BaseModel, Field, ValidationInfo, field_validator

from rovtrack._types import STRICT, Array, BoundVec6, NonNegVec6, PosVec6, StrictInt
from rovtrack.control.mpc.common import check_increment_bounds, increment_bounds


class Terminal(StrEnum):
    """The cost of the last predicted stage (``controller.terminal``)."""

    #: the DARE solution of the augmented model ``[x; tau]`` with input ``h``, linearised at
    #: the reference at the end of the horizon (the infinite-horizon cost-to-go)
    riccati = "riccati"
    #: the stage weights Q_pose, Q_vel (and R_tau) again
    stage = "stage"


class NominalTail(StrEnum):
    """The last force of the shifted nominal (``controller.nominal_tail``)."""

    #: the previous plan's last force plus the feed-forward's change over that step
    extrapolate = "extrapolate"
    #: the previous plan's last force repeated
    repeat = "repeat"
    #: the feed-forward force of that step
    feedforward = "feedforward"


class LtvMpcConfig(BaseModel):
    """LTV increment MPC on the plant's exact discretisation (not in the paper; docs/improved.md).

    Linearised along a rolled-out nominal (real-time iteration), a Riccati terminal cost and
    inverse-dynamics feed-forward; :mod:`rovtrack.control.ltv.controller` says why."""

    model_config = STRICT
    kind: Literal["ltv_mpc"] = "ltv_mpc"
    horizon: StrictInt = Field(default=10, ge=1, le=200, description="prediction horizon N [steps]")
    Q_pose: NonNegVec6 = Field(
        default=[1.0e6, 1.0e6, 1.0e6, 1.0e7, 1.0e7, 1.0e7],
        description="weight on the pose error [x, y, z, phi, theta, psi] at t_k+1..t_k+N "
        "(angles wrapped) [1/m^2, 1/rad^2]",
    )
    Q_vel: NonNegVec6 = Field(
        default=[1.0e4, 1.0e4, 1.0e4, 1.0e5, 1.0e5, 1.0e5],
        description="weight on the body-velocity error nu - nu_ref, nu_ref = J(eta_ref)^-1 "
        "d eta_ref/dt [1/(m/s)^2, 1/(rad/s)^2]",
    )
    R_h: PosVec6 = Field(
        default=[1.0e-2] * 6,
        description="weight on h_i - (tau_ff,i - tau_ff,i-1), the increment relative to the "
        "feed-forward's own increment (h_i itself without feed-forward) [1/N^2, 1/(N m)^2]",
    )
    R_tau: NonNegVec6 = Field(
        default=[0.0] * 6,
        description="weight on tau_i - tau_ff,i, the force's deviation from the feed-forward "
        "(0: none; > 0 biases the loop towards the model's force) [1/N^2, 1/(N m)^2]",
    )
    h_min: BoundVec6 | None = Field(default=None, description="lower bound on h [N, N m]; -h_max if absent")
    h_max: BoundVec6 = Field(
        default=[300.0, 300.0, 300.0, 150.0, 150.0, 150.0],
        description="upper bound on every increment h_i [N, N m] (the paper's eq 51 by "
        "default); .inf for none",
    )
    terminal: Terminal = Field(
        default=Terminal.riccati,
        description="cost of the last stage: riccati (DARE of the augmented [x; tau] model with "
        "input h, at the reference at t_k+N) | stage (Q_pose, Q_vel, R_tau again)",
    )
    terminal_R_scale: float = Field(
        default=100.0, gt=0,
        description="the DARE's input weight is this times R_h: a terminal controller slower "
        "than the stage cost's, whose cost-to-go suits a loop that meets the h bounds [-]",
    )
    terminal_refresh: StrictInt = Field(
        default=20, ge=0,
        description="re-solve the terminal DARE every this many steps (0: once, at step 0) [steps]",
    )
    terminal_tol: float | None = Field(
        default=None, gt=0,
        description="also re-solve when the reference linearisation [A, B] at t_k+N moved by "
        "more than this relative Frobenius norm since the last solve (checked every step, one "
        "extra model step) [-]; null: never",
    )
    feedforward: bool = Field(
        default=True,
        description="tau_ff by inverse dynamics along the reference with the estimated "
        "current (M nu_ref_dot + C(nu_r) nu_r + D(nu_r) nu_r + g): the first nominal, the "
        "reference of R_h and R_tau and the DARE's linearisation point; off: tau_ff = tau(k-1)",
    )
    feedforward_at: float = Field(
        default=0.5, ge=0, le=1,
        description="where in [t_i, t_i+1] the inverse dynamics of the force held over that "
        "interval are evaluated, as a fraction of dt (0.5: the midpoint) [-]",
    )
    nominal_tail: NominalTail = Field(
        default=NominalTail.extrapolate,
        description="last force of the shifted nominal: extrapolate (previous last + "
        "tau_ff change) | repeat | feedforward",
    )
    sqp_iterations: StrictInt = Field(
        default=3, ge=1, le=20,
        description="at most this many linearise-and-solve passes per step: after a pass "
        "whose plan moved by more than sqp_tol from its nominal, roll out and linearise again "
        "along the new plan (1: plain real-time iteration) [-]",
    )
    sqp_tol: float = Field(
        default=100.0, ge=0,
        description="a pass whose plan differs from its nominal by at most this (max over "
        "the planned forces) is the last of the step [N, N m]",
    )
    attitude_limit: float | None = Field(
        default=None, gt=0,
        description="hard bound |phi|, |theta| <= limit on the predicted states t_k+1..t_k+N "
        "(linear rows on the linearised prediction; dropped at a pass where they make the QP "
        "infeasible, controller_info/rows_dropped) [rad]; null: none",
    )
    thrust_max: float | None = Field(
        default=None, gt=0,
        description="hard bound |T_r^+ tau_i| <= thrust_max per thruster on every planned force "
        "[N]; null: none",
    )
    unconstrained_first: bool = Field(
        default=True,
        description="solve the unconstrained QP by Cholesky first; if it satisfies every bound it "
        "is the optimum and piqp is not called (qp_iterations 0)",
    )
    max_iter: StrictInt = Field(default=100, ge=1, description="piqp iteration limit per solve")
    eps_abs: float = Field(default=1e-8, gt=0, description="piqp absolute tolerance")
    eps_rel: float = Field(default=1e-9, gt=0, description="piqp relative tolerance")

    @field_validator("h_max")
    @classmethod
    def _check_bounds(cls, h_max: list[float], info: ValidationInfo) -> list[float]:
        return check_increment_bounds(h_max, info.data.get("h_min"))

    def bounds(self) -> tuple[Array, Array]:
        """``(h_min, h_max)`` (6 each) [N, N m]."""
        return increment_bounds(self.h_min, self.h_max)
