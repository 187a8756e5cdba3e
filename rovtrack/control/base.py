"""The controller interface: what the loop asks of any tracking controller.

At step k the loop hands the controller the estimate of ``x(t_k)``
(:class:`~rovtrack.estimation.base.Estimate`), the desired pose at ``t_{k+1} .. t_{k+preview}``
(``preview`` rows of 6; the paper's MPC: its horizon N) and the force ``tau(k-1)`` applied
over the previous step, and applies the force it returns over ``[t_k, t_{k+1})``.

A plug-in controller is one class with ``preview``, :meth:`Controller.reset` and
:meth:`Controller.make_step` (``oracle = True``, optional, asks for the truth through
:attr:`Setup.oracle <rovtrack.model.setup.Setup.oracle>`); see docs/DEVELOPING.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

from rovtrack._types import Array
from rovtrack.estimation.base import Estimate
from rovtrack.model.setup import Setup


@dataclass(frozen=True, slots=True)
class Command:
    """A controller's output at one step: ``tau`` (6) [N, N m] and ``info``, floats logged per
    step. The keys ``qp_status``, ``qp_iterations`` and ``qp_time`` fill the log's datasets of
    those names; any other key goes to ``controller_info/<name>``. ``h`` (optional): an
    increment controller's own ``tau(k) - tau(k-1)`` (the paper's ``h*_1``, eq 74), logged
    exactly as ``h``; without it the log's ``h`` is the difference of the two forces."""

    tau: Array
    info: Mapping[str, float] = field(default_factory=dict)
    h: Array | None = None


@runtime_checkable
class Controller(Protocol):
    """A tracking controller. ``preview``: how many future reference poses it reads."""

    preview: int

    def reset(self, setup: Setup) -> None:
        """Start a run (build models, solvers, buffers)."""
        ...

    def make_step(self, t: float, estimate: Estimate, ref: Array, tau_prev: Array) -> Array | Command:
        """The generalised force ``tau(k)`` (6) for ``[t, t + dt)``, or a :class:`Command`."""
        ...
