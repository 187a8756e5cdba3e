"""What both QP forms of the paper's increment MPC share (eqs 41-74): the ``mpc:`` config
section, the result of one solve, and piqp's settings.

The condensed QP (:mod:`.condensed`) and the states-as-variables QP (:mod:`.sparse`) pose the
same problem; :mod:`.controller` picks one by ``mpc.formulation`` and puts it behind the
:class:`~rovtrack.control.base.Controller` interface.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np
import piqp
from pydantic import BaseModel, Field, ValidationInfo, field_validator

from rovtrack._types import STRICT, Array, BoundVec6, NonNegVec6, PosVec6, StrictInt, arr


class Formulation(StrEnum):
    """How the QP is posed: both give the same increments (tests/test_mpc_sparse.py)."""

    #: dense condensed QP in the 6N increments (this module), piqp.DenseSolver
    condensed = "condensed"
    #: states as variables, piqp.SparseSolver with the multistage KKT solver (mpc_sparse.py)
    sparse = "sparse"
    #: condensed for N < AUTO_SPARSE_HORIZON, sparse from there on
    auto = "auto"


#: ``formulation: auto`` switches to the sparse QP from this horizon on. With the paper's
#: weights and piqp at every step the two cost the same between N = 20 and 30 (``make
#: bench``), but the sparse form is the less robust one: with the tuned weights (Q_y = 1e8
#: on attitudes) it hits piqp's iteration limit on many steps at N = 30-60 even with its
#: cost-scaled fallback, where the condensed form converges in ~12 iterations and, with its
#: unconstrained-first check, is also faster. So the condensed form is kept up to N = 60,
#: and the sparse one serves the long horizons (N = 100: 4 ms instead of ~25 ms).
AUTO_SPARSE_HORIZON = 60


def check_increment_bounds(h_max: list[float], h_min: list[float] | None) -> list[float]:
    """``h_max`` if every lower bound (``h_min``, or ``-h_max`` when absent) is below it."""
    lo = [-v for v in h_max] if h_min is None else h_min
    if any(a >= b for a, b in zip(lo, h_max, strict=True)):
        raise ValueError(
            "must be > h_min element-wise" if h_min is not None
            else "must be > 0 element-wise (h_min = -h_max when h_min is not given)"
        )
    return h_max


def increment_bounds(h_min: list[float] | None, h_max: list[float]) -> tuple[Array, Array]:
    """``(lower, upper)`` increment bounds (6 each) [N, N m]; ``h_min`` defaults to ``-h_max``."""
    hi = arr(h_max)
    return (-hi if h_min is None else arr(h_min)), hi


class MpcConfig(BaseModel):
    """Section 4's settings are the defaults (N = 10, Q_y = Q_u = I, the h bounds)."""

    model_config = STRICT
    horizon: StrictInt = Field(default=10, ge=1, le=1000, description="prediction horizon N [steps]")
    Q_y: NonNegVec6 = Field(default=[1.0] * 6, description="diagonal of Q_y [1/m^2, 1/rad^2]")
    Q_u: PosVec6 = Field(default=[1.0] * 6, description="diagonal of Q_u on increments [1/N^2, 1/(N m)^2]")
    h_min: BoundVec6 | None = Field(default=None, description="lower bound on h [N, N m]; -h_max if absent")
    h_max: BoundVec6 = Field(
        default=[300.0, 300.0, 300.0, 150.0, 150.0, 150.0],
        description="upper bound on the increment h per step [N, N m] (eq 51); .inf for none "
        "(piqp may stall on huge finite bounds such as 1e9)",
    )
    noise_in_cost: bool = Field(
        default=False,
        description="use the realised measurement noise n(k) in the cost (eqs 60-72); "
        "an oracle no real controller has",
    )
    max_iter: StrictInt = Field(default=100, ge=1, description="piqp iteration limit per solve")
    eps_abs: float = Field(default=1e-8, gt=0, description="piqp absolute tolerance")
    eps_rel: float = Field(default=1e-9, gt=0, description="piqp relative tolerance")
    unconstrained_first: bool = Field(
        default=True,
        description="condensed QP: first solve P H = -q by Cholesky; if that minimiser is "
        "inside the bounds it is the QP's optimum (KKT with zero multipliers) and piqp is not "
        "called (qp_iterations 0); otherwise piqp solves the bounded QP",
    )
    check_duality_gap: bool = Field(
        default=True,
        description="piqp also stops on the duality gap (its default); off, it stops on the "
        "primal and dual residuals alone: about half the iterations, but increments only "
        "accurate to ~1e-5 relative (measured against the LQR solution)",
    )
    formulation: Formulation = Field(
        default=Formulation.auto,
        description="QP form: condensed (dense, the increments only) | sparse (states as variables, "
        f"multistage KKT) | auto (condensed below N = {AUTO_SPARSE_HORIZON}, else sparse)",
    )

    @field_validator("h_max")
    @classmethod
    def _check_bounds(cls, h_max: list[float], info: ValidationInfo) -> list[float]:
        return check_increment_bounds(h_max, info.data.get("h_min"))

    def bounds(self) -> tuple[Array, Array]:
        return increment_bounds(self.h_min, self.h_max)

    def resolved_formulation(self) -> Formulation:
        """``condensed`` or ``sparse`` (``auto`` resolved by the horizon)."""
        if self.formulation is Formulation.auto:
            return Formulation.sparse if self.horizon >= AUTO_SPARSE_HORIZON else Formulation.condensed
        return self.formulation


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
    solve_time: float  # wall time of piqp's update + solve calls [s]


def piqp_settings(settings: Any, cfg: MpcConfig) -> None:
    """The solver settings shared by both formulations.

    piqp's defaults otherwise, on purpose: ``preconditioner_reuse_on_update`` (keep the first
    step's Ruiz scaling) saves ~25 us per step at N = 10 but changes the iterates, so the
    results differ at the solver tolerance, not at round-off, and a diverging run (the
    literal noisy scenarios) then fails QPs the default settings solve.
    """
    settings.max_iter, settings.eps_abs, settings.eps_rel = cfg.max_iter, cfg.eps_abs, cfg.eps_rel
    settings.check_duality_gap = cfg.check_duality_gap
    settings.compute_timings = False


def finish(
    solver: Any, status: Any, t0: float, stride: int, lo: Array, hi: Array, N: int,
    tail: Array | None = None,
) -> MpcResult:
    """``MpcResult`` from a finished piqp solve: the increments are ``x[::stride][:6]`` per
    stage, clipped to the bounds (an interior-point iterate can overshoot them by ~eps);
    ``tail`` (6,) is appended as the last increment when the QP left it out."""
    t = time.perf_counter() - t0
    res = solver.result
    it = int(res.info.iter)
    x = np.asarray(res.x)
    if status == piqp.PIQP_SOLVED and np.isfinite(x).all():
        n = N if tail is None else N - 1
        H = np.empty((N, 6))
        Hx = x.reshape(n, stride)[:, :6] if stride != 6 else x.reshape(n, 6)
        np.minimum(np.maximum(Hx, lo), hi, out=H[:n])
        if tail is not None:
            H[n] = tail
        return MpcResult(H[0].copy(), H, QP_SOLVED, it, t)
    code = QP_MAX_ITER if status == piqp.PIQP_MAX_ITER_REACHED else QP_FAILED
    return MpcResult(np.zeros(6), np.zeros((N, 6)), code, it, t)
