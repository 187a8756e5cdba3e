"""Thrust allocation, eqs 75-78: ``F_p = T_r^+ tau`` with ``T_r`` built from geometry.

``T_r`` is 6x7, so its "inverse" is the Moore-Penrose pseudo-inverse (the minimum-norm
allocation). The printed matrix is garbled (the yaw row of the horizontal thrusters,
``delta`` printed where ``sigma`` belongs; PAPER_NOTES 14), so each column is built as
``[f_i; r_i x f_i]`` from a unit direction ``f_i`` at position ``r_i``. The positions are
read off the consistent entries of eqs 77-78 (z positive down):

* horizontal thrusters 1-4 at ``(-x_h, +y_h), (-x_h, -y_h), (+x_h, +y_h), (+x_h, -y_h)``,
  height ``-z_h``, directions ``(c_d, s_d, 0), (c_d, -s_d, 0), (-c_d, s_d, 0), (-c_d, -s_d, 0)``
  (``delta`` from the body x axis): this reproduces the Fx, Fy, roll and pitch rows of eq 77;
* vertical thrusters 5-7 at ``(-x_v, +y_v, z_v), (-x_v, -y_v, z_v), (+x_v, 0, z_v)``,
  directions ``(s_s, 0, c_s), (s_s, 0, c_s), (-s_s, 0, c_s)`` (``sigma`` from the body z
  axis): this reproduces every entry of eq 78's third column and the first column.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, Field, model_validator

from rovtrack._types import STRICT, Array


class AllocationConfig(BaseModel):
    """Thruster geometry, Table 1."""

    model_config = STRICT
    delta: float = Field(default=np.pi / 4, description="horizontal thruster angle to body x [rad]")
    sigma: float = Field(default=np.pi / 12, description="vertical thruster angle to body z [rad]")
    x_h: float = Field(default=1.155, gt=0, description="horizontal thruster x offset [m]")
    y_h: float = Field(default=0.555, gt=0, description="horizontal thruster y offset [m]")
    z_h: float = Field(default=0.6, description="horizontal thruster z offset (above CG) [m]")
    x_v: float = Field(default=1.0, gt=0, description="vertical thruster x offset [m]")
    y_v: float = Field(default=0.555, gt=0, description="vertical thruster y offset [m]")
    z_v: float = Field(default=0.6, description="vertical thruster z offset [m]")

    @model_validator(mode="after")
    def _full_rank(self) -> AllocationConfig:
        rank = int(np.linalg.matrix_rank(thrust_matrix(*thruster_geometry(self))))
        if rank != 6:
            raise ValueError(
                f"this geometry gives a thruster matrix T_r of rank {rank}; a fully actuated "
                "ROV needs rank 6 (change delta, sigma or the offsets)"
            )
        return self


def thruster_geometry(cfg: AllocationConfig) -> tuple[Array, Array]:
    """Positions ``r (7, 3)`` [m] and unit directions ``f (7, 3)`` in the body frame."""
    cd, sd = np.cos(cfg.delta), np.sin(cfg.delta)
    cs, ss = np.cos(cfg.sigma), np.sin(cfg.sigma)
    xh, yh, zh, xv, yv, zv = cfg.x_h, cfg.y_h, cfg.z_h, cfg.x_v, cfg.y_v, cfg.z_v
    r = np.array(
        [
            [-xh, yh, -zh], [-xh, -yh, -zh], [xh, yh, -zh], [xh, -yh, -zh],
            [-xv, yv, zv], [-xv, -yv, zv], [xv, 0.0, zv],
        ]
    )
    f = np.array(
        [
            [cd, sd, 0.0], [cd, -sd, 0.0], [-cd, sd, 0.0], [-cd, -sd, 0.0],
            [ss, 0.0, cs], [ss, 0.0, cs], [-ss, 0.0, cs],
        ]
    )
    return r, f


def thrust_matrix(r: Array, f: Array) -> Array:
    """``T_r (6, n)``: column i is ``[f_i; r_i x f_i]`` (eq 76)."""
    return np.vstack([f.T, np.cross(r, f).T])


class PseudoInverseAllocator:
    """Minimum-norm allocation ``F_p = T_r^+ tau`` (eq 75); ``T_r^+`` computed once."""

    def __init__(self, T_r: Array) -> None:
        rank = int(np.linalg.matrix_rank(T_r))
        if rank != 6:
            raise ValueError(f"thruster matrix T_r has rank {rank}, needs 6 for a fully actuated ROV")
        self.T_r = T_r
        self.T_pinv = np.linalg.pinv(T_r)

    @classmethod
    def from_config(cls, cfg: AllocationConfig) -> PseudoInverseAllocator:
        return cls(thrust_matrix(*thruster_geometry(cfg)))

    def allocate(self, tau: Array) -> Array:
        """Per-thruster forces ``F_p`` [N] (7)."""
        return self.T_pinv @ tau

    def generalised_force(self, F_p: Array) -> Array:
        """``tau = T_r F_p`` actually produced by the thrusters."""
        return self.T_r @ F_p
