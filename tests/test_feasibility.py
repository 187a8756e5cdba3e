"""rovtrack.study.feasibility against closed forms of the inverse dynamics (eq 5, zero attitude)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rovtrack.config import load_scenario
from rovtrack.model.vehicle import RovModel, RovParams
from rovtrack.study import feasibility

ROOT = Path(__file__).resolve().parents[1]
P = RovParams()
MODEL = RovModel(P)


class Line:
    """Straight line ``p0 + v t`` at zero attitude."""

    def __init__(self, v: list[float], a: list[float] | None = None) -> None:
        self.v = np.asarray(v, dtype=float)
        self.a = np.zeros(3) if a is None else np.asarray(a, dtype=float)

    def pose(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((len(t), 6))
        out[:, :3] = np.array([1.0, -2.0, 3.0]) + np.outer(t, self.v) + 0.5 * np.outer(t**2, self.a)
        return out


T = np.linspace(0.0, 10.0, 21)
#: central differences of the pose (step 1e-3 s) leave round-off of a few micro-newtons
ATOL = 1e-4  # N, N m


def test_surge_line_needs_the_damping_force_only() -> None:
    u = 0.7
    tau = feasibility.required_tau(MODEL, Line([u, 0, 0]), T)
    expected = np.zeros(6)
    expected[0] = (P.X_u + P.X_uu * abs(u)) * u  # D(v) v, C(v) v = 0 for pure surge
    np.testing.assert_allclose(tau, np.tile(expected, (len(T), 1)), atol=ATOL)


def test_oblique_line_adds_the_munk_moment() -> None:
    u, v, w = 0.6, -0.4, 0.2
    tau = feasibility.required_tau(MODEL, Line([u, v, w]), T)
    m11 = P.m - P.X_udot
    m22 = P.m - P.Y_vdot
    m33 = P.m - P.Z_wdot
    expected = np.array([
        (P.X_u + P.X_uu * abs(u)) * u,
        (P.Y_v + P.Y_vv * abs(v)) * v,
        (P.Z_w + P.Z_ww * abs(w)) * w,
        (m33 - m22) * v * w,  # -(M v) x v, roll
        (m11 - m33) * w * u,  # pitch
        (m22 - m11) * u * v,  # yaw
    ])
    np.testing.assert_allclose(tau[5], expected, rtol=1e-9, atol=ATOL)


def test_riding_the_current_needs_no_force() -> None:
    v = [-0.3, 0.3, 0.3]
    tau = feasibility.required_tau(MODEL, Line(v), T, current=np.array(v))
    np.testing.assert_allclose(tau, 0.0, atol=ATOL)


def test_constant_acceleration_adds_inertia_and_its_step_change() -> None:
    a = 0.02
    res = feasibility.check(MODEL, Line([0, 0, 0], [a, 0, 0]), 0.5, 20, -np.full(6, 300.0),
                            np.full(6, 300.0))
    u = a * res.t
    np.testing.assert_allclose(res.tau[:, 0], (P.m - P.X_udot) * a + (P.X_u + P.X_uu * u) * u,
                               rtol=1e-8, atol=ATOL)
    np.testing.assert_array_equal(res.dtau, np.diff(res.tau, axis=0))
    assert res.feasible
    assert res.ramp_steps[0] == int(np.ceil((P.m - P.X_udot) * a / 300.0))


def test_bounds_ratio_steps_over_and_ramp() -> None:
    tau = np.zeros((5, 6))
    tau[:, 1] = [0.0, 400.0, 500.0, 200.0, 200.0]  # steps +400, +100, -300, 0
    tau[:, 5] = -350.0  # needs 3 steps of 150 N m from rest
    res = feasibility.Feasibility(t=np.arange(5) * 0.5, tau=tau, dtau=np.diff(tau, axis=0),
                                  h_min=-np.array([300.0, 300, 300, 150, 150, 150]),
                                  h_max=np.array([300.0, 300, 300, 150, 150, 150]))
    assert res.ratio[1] == pytest.approx(400 / 300)
    assert res.steps_over[1] == 1  # -300 is on the bound, not over it
    assert not res.feasible
    assert list(res.ramp_steps) == [0, 0, 0, 0, 0, 3]
    df = res.frame()
    assert list(df.axis) == list(feasibility.AXES) and df.loc[1, "steps_over"] == 1


def test_paper_sine_is_infeasible_and_spiral_feasible() -> None:
    """PAPER_NOTES 20: about 21 kN and 1,040 N per step of sway force for the sine."""
    sine = load_scenario(ROOT / "configs/sine_none_clean.yaml")
    spiral = load_scenario(ROOT / "configs/spiral_none_clean.yaml")
    r = feasibility.check_scenario(sine)
    assert 20_000 < r.frame().tau_max_abs[1] < 22_000
    assert 1_000 < np.max(np.abs(r.dtau[:, 1])) < 1_080
    assert not r.feasible and r.ratio[1] > 3
    rc = feasibility.check_scenario(sine, np.array([-0.3, 0.3, 0.3]))
    assert 1_100 < np.max(np.abs(rc.dtau[:, 1])) < 1_250
    s = feasibility.check_scenario(spiral)
    assert s.feasible and np.max(np.abs(s.dtau)) < 20
