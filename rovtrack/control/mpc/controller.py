"""The paper's increment MPC (eqs 41-74) as a :class:`~rovtrack.control.base.Controller`
(``controller.kind: mpc``, configured by the ``mpc:`` section).

Each step it evaluates its own frozen linear model (eqs 24-26) at the estimate, solves the
QP of ``mpc.formulation`` for the increments and applies ``tau(k) = tau(k-1) + h*_1`` (eq 74).
With ``mpc.noise_in_cost`` it declares itself an oracle: eqs 60-72 put the *realised*
measurement noise ``F n(k)`` into the cost (PAPER_NOTES 11), which it reads from
:attr:`Setup.oracle <rovtrack.model.setup.Setup.oracle>`.
"""

from __future__ import annotations

from typing import Protocol

from rovtrack._types import Array
from rovtrack.control.base import Command
from rovtrack.control.mpc.common import Formulation, MpcConfig, MpcResult
from rovtrack.control.mpc.condensed import CondensedMpc
from rovtrack.control.mpc.sparse import SparseMpc
from rovtrack.estimation.base import Estimate
from rovtrack.model.discrete import DiscreteModel
from rovtrack.model.setup import Oracle, Setup


class QpMpc(Protocol):
    """One QP form of the increment MPC (:class:`CondensedMpc`, :class:`SparseMpc`)."""

    N: int

    def solve(
        self, model: DiscreteModel, x0: Array, d: Array, tau_prev: Array, y_ref: Array,
        y_offset: Array | None = None,
    ) -> MpcResult: ...


def make_mpc(cfg: MpcConfig) -> QpMpc:
    """The QP form of ``cfg.formulation`` (``auto`` resolved by the horizon)."""
    factories: dict[Formulation, type[CondensedMpc] | type[SparseMpc]] = {
        Formulation.condensed: CondensedMpc,
        Formulation.sparse: SparseMpc,
    }
    return factories[cfg.resolved_formulation()](cfg)


class IncrementMpc:
    """``controller.kind: mpc``: the paper's controller behind the controller interface."""

    def __init__(self, cfg: MpcConfig) -> None:
        self.cfg = cfg
        self.preview = cfg.horizon
        self.oracle = cfg.noise_in_cost  # eqs 60-72 read the realised noise

    def reset(self, setup: Setup) -> None:
        self._model = DiscreteModel(setup.vehicle, setup.dt)
        self._qp = make_mpc(self.cfg)
        self._truth: Oracle | None = setup.oracle if self.oracle else None

    def make_step(self, t: float, estimate: Estimate, ref: Array, tau_prev: Array) -> Command:
        x, d = estimate.x, estimate.current
        self._model.update(x, d)  # eqs 24-26 at the estimate
        offset = None if self._truth is None else self._truth.noise  # eqs 65-67
        res = self._qp.solve(self._model, x, d, tau_prev, ref, offset)
        return Command(
            tau_prev + res.h,  # eq 74
            {"qp_status": res.status, "qp_iterations": res.iterations, "qp_time": res.solve_time},
            res.h,
        )
