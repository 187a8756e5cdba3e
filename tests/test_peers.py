"""The baseline peers ``pid`` and ``dompc`` (docs/peers.md) against independent references:
the closed-loop eigenvalues of the discretised double integrator (PID gains), an independent
discrete PID on a unit-mass double integrator, central differences (``J_dot nu``), the
paper's MPC on its own linear QP and the LTV MPC iterated to convergence (do-mpc), and
closed loops through the registry and the CLI."""

from __future__ import annotations

import dataclasses
import importlib.util
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

import rovtrack
from rovtrack.cli import app
from rovtrack.config import ConfigError, load_scenario
from rovtrack.control.ltv.reference import ReferenceTable
from rovtrack.control.pid import Pid, PidConfig, jdot_nu, pid_gains
from rovtrack.estimation.base import Estimate
from rovtrack.model.kinematics import J
from rovtrack.model.vehicle import RovModel, RovParams
from rovtrack.sim.log import read_h5
from rovtrack.sim.loop import build

ROOT = Path(__file__).resolve().parents[1]
PEERS = ROOT / "configs" / "peers"
IMPROVED = ROOT / "configs" / "improved"
# the twelve paper scenarios (the `_trackable` sine files change the plant: not a peer comparison)
STEMS = sorted(p.stem for p in IMPROVED.glob("*.yaml") if not p.stem.endswith("_trackable"))


# --- pid: gains ---------------------------------------------------------------------------
def _closed_loop(Kp: float, Kd: float, Ki: float, T: float) -> np.ndarray:
    """The ZOH double integrator e_ddot = -v, v = Kp e + Kd e_dot + Ki s, s+ = s + T e."""
    A0 = np.array([[1.0, T, 0.0], [0.0, 1.0, 0.0], [T, 0.0, 1.0]])
    b = np.array([[T * T / 2], [T], [0.0]])
    return A0 - b @ np.array([[Kp, Kd, Ki]])


@pytest.mark.parametrize(("omega", "zeta", "ratio", "T"), [
    (0.5, 1.0, 0.25, 0.5), (1.0, 0.7, 0.5, 0.5), (2.0, 1.3, 0.2, 0.1), (0.3, 1.0, 0.0, 0.5),
])
def test_pid_gains_place_the_discrete_poles(omega: float, zeta: float, ratio: float, T: float) -> None:
    Kp, Kd, Ki = (float(g[0]) for g in pid_gains(np.array([omega]), zeta, ratio, T))
    root = np.sqrt(complex(zeta**2 - 1))
    s = [omega * (-zeta + root), omega * (-zeta - root)] + ([-ratio * omega] if ratio > 0 else [])
    want = np.sort_complex(np.exp(np.array(s) * T))
    A = _closed_loop(Kp, Kd, Ki, T)
    if ratio == 0:
        assert Ki == 0.0
        A = A[:2, :2]
    got = np.sort_complex(np.linalg.eigvals(A).astype(complex))
    # a double pole (zeta = 1) is sensitive: eigvals of a defective matrix err by sqrt(eps)
    np.testing.assert_allclose(got, want, atol=1e-7 if zeta == 1.0 else 1e-12)


def test_pid_gains_for_the_files_equal_the_documented_numbers() -> None:
    # docs/peers.md: omega_n 0.5 rad/s, zeta 1, integral_ratio 0.25, T = 0.5 s (Table 1's
    # vehicle at the paper's period; the gains are per unit of eta_ddot, M multiplies them)
    s = load_scenario(PEERS / "pid_spiral_random.yaml")
    ctrl = Pid(s.controller)  # type: ignore[arg-type]
    ctrl.reset(build(s).setup)
    np.testing.assert_allclose(ctrl.Kp, 0.29700171, rtol=1e-7)
    np.testing.assert_allclose(ctrl.Kd, 0.93172031, rtol=1e-7)
    np.testing.assert_allclose(ctrl.Ki, 0.02371571, rtol=1e-6)
    # and they are below the continuous-time pole placement's (s^2 + 2 w s + w^2)(s + w/4)
    w = 0.5
    assert np.all(ctrl.Kp < w * w + 2 * w * w / 4) and np.all(ctrl.Kd < 2 * w + w / 4)


def test_jdot_nu_equals_central_differences(rng: np.random.Generator) -> None:
    for _ in range(5):
        eta = rng.uniform(-1, 1, 6)
        nu = rng.uniform(-1, 1, 6)
        ed = J(eta) @ nu
        h = 1e-6
        fd = (J(eta + h * ed) - J(eta - h * ed)) @ nu / (2 * h)
        np.testing.assert_allclose(jdot_nu(eta, nu), fd, rtol=0, atol=1e-8)


# --- pid: the law on a unit-mass double integrator ----------------------------------------
class _Poly:
    """Translation x = a t^2 + b t, y = c sin(w t), z = d t; attitude 0."""

    a, b, c, w, d = 0.05, 0.3, 2.0, 0.4, -0.1

    def pose(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((len(t), 6))
        out[:, 0] = self.a * t**2 + self.b * t
        out[:, 1] = self.c * np.sin(self.w * t)
        out[:, 2] = self.d * t
        return out

    def velocity(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((len(t), 6))
        out[:, 0] = 2 * self.a * t + self.b
        out[:, 1] = self.c * self.w * np.cos(self.w * t)
        out[:, 2] = self.d
        return out

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((len(t), 6))
        out[:, 0] = 2 * self.a
        out[:, 1] = -self.c * self.w**2 * np.sin(self.w * t)
        return out


def _unit_setup(**bounds: Any) -> tuple[Pid, Any]:
    zero = {k: 0.0 for k in RovParams.model_fields if k[0] in "XYZKMN"}
    vehicle = RovModel(RovParams(m=1.0, Ix=1.0, Iy=1.0, Iz=1.0, **zero))  # M = I, D = 0
    s = load_scenario(PEERS / "pid_spiral_none_clean.yaml")
    setup = dataclasses.replace(build(s).setup, vehicle=vehicle, trajectory=_Poly(), dt=0.5)
    cfg = PidConfig(omega_n=[0.5, 0.8, 1.1, 0.5, 0.5, 0.5], h_max=bounds.get("h_max", float("inf")))
    ctrl = Pid(cfg)
    ctrl.reset(setup)
    return ctrl, setup


def test_pid_equals_an_independent_discrete_pid_on_a_double_integrator() -> None:
    ctrl, setup = _unit_setup()
    T, traj = setup.dt, _Poly()
    Kp, Kd, Ki = pid_gains(np.array([0.5, 0.8, 1.1]), 1.0, 0.25, T)
    p, v, integ = np.array([1.0, -0.5, 0.3]), np.zeros(3), np.zeros(3)  # the test's own PID
    tau_prev = np.zeros(6)
    for k in range(60):
        t = k * T
        r, rd = traj.pose(np.array([t]))[0, :3], traj.velocity(np.array([t]))[0, :3]
        rdd = traj.acceleration(np.array([t + T / 2]))[0, :3]
        e = r - p
        u = rdd + Kp * e + Kd * (rd - v) + Ki * integ
        integ = integ + T * e
        est = Estimate(np.r_[p, 0, 0, 0, v, 0, 0, 0], np.zeros(6))
        cmd = ctrl.make_step(t, est, np.zeros((1, 6)), tau_prev)
        np.testing.assert_allclose(cmd.tau[:3], u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(cmd.tau[3:], 0.0, atol=1e-12)
        p, v = p + T * v + T * T / 2 * u, v + T * u  # exact ZOH step of p_ddot = u
        tau_prev = cmd.tau
    # the error decays as the placed poles say (slowest exp(-0.125 T) per step, 60 steps)
    assert np.abs(traj.pose(np.array([60 * T]))[0, :3] - p).max() < 0.05


def test_pid_anti_windup_and_increment_bounds() -> None:
    ctrl, setup = _unit_setup(h_max=0.01)
    est = Estimate(np.r_[5.0, 0, 0, 0, 0, 0, np.zeros(6)], np.zeros(6))  # 5 m off: saturates
    tau_prev = np.zeros(6)
    for k in range(5):
        cmd = ctrl.make_step(k * setup.dt, est, np.zeros((1, 6)), tau_prev)
        assert np.all(np.abs(cmd.tau - tau_prev) <= 0.01 + 1e-15)
        assert cmd.info["saturated"] == 1.0
        tau_prev = cmd.tau
    np.testing.assert_array_equal(ctrl.law.s, 0.0)  # frozen while clipped (clamping)
    ctrl2, _ = _unit_setup()
    ctrl2.make_step(0.0, est, np.zeros((1, 6)), np.zeros(6))
    assert ctrl2.law.s[0] != 0.0  # and integrating when not


def test_pid_closed_loop_through_the_cli(tmp_path: Path) -> None:
    out = tmp_path / "pid"
    res = CliRunner().invoke(app, ["run", str(PEERS / "pid_spiral_random.yaml"), "--out", str(out),
                                   "--set", "sim.duration=40", "--set", "metrics.t_start=30", "--quiet"])
    assert res.exit_code == 0, res.output
    log = read_h5(out / "log.h5")
    assert not log.diverged
    assert "saturated" in log.controller_info
    assert "kind: pid" in log.config  # the resolved config (YAML)


# --- the scenario files -------------------------------------------------------------------
@pytest.mark.parametrize("peer", ["pid", "dompc"])
def test_peer_files_extend_the_improved_ones(peer: str) -> None:
    if peer == "dompc" and importlib.util.find_spec("do_mpc") is None:  # no import: slow
        pytest.skip("do-mpc is not installed")
    assert sorted(p.stem for p in PEERS.glob(f"{peer}_*.yaml")) == [f"{peer}_{s}" for s in STEMS]
    for stem in STEMS:
        s, base = load_scenario(PEERS / f"{peer}_{stem}.yaml"), load_scenario(IMPROVED / f"{stem}.yaml")
        assert s.provenance.label == "peer" and s.controller.kind == peer
        assert s.controller.h_max == base.controller.h_max  # type: ignore[union-attr]
        same = ("sim", "plant", "vehicle", "initial", "trajectory", "current", "noise", "estimator", "seed")
        for f in same:
            assert getattr(s, f) == getattr(base, f), (stem, f)


def test_dompc_without_do_mpc_is_a_config_error(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "do_mpc" else real(name, *a))
    with pytest.raises(ConfigError, match=r"controller.*pip install -e '\.\[dompc\]'"):
        load_scenario(PEERS / "dompc_spiral_none_clean.yaml")
    out = tmp_path / "o"
    res = CliRunner().invoke(app, ["run", str(PEERS / "dompc_spiral_none_clean.yaml"), "--out", str(out)])
    assert res.exit_code == 2
    assert "pip install -e '.[dompc]'" in res.output
    assert not out.exists()


# --- dompc ----------------------------------------------------------------------------------
def test_dompc_first_increment_equals_the_paper_mpc_on_its_linear_qp() -> None:
    """do-mpc on the paper's QP (eqs 41-74 on a frozen linear model: benchmarks/bench.py
    section 4) gives the increments of rovtrack's CondensedMpc (piqp)."""
    pytest.importorskip("do_mpc")
    import casadi as ca
    import do_mpc

    from rovtrack.control.dompc import quiet
    from rovtrack.control.mpc.condensed import CondensedMpc
    from rovtrack.model.discrete import DiscreteModel

    s = load_scenario(ROOT / "configs" / "spiral_none_clean.yaml",
                      overrides=["mpc.horizon=10", "mpc.formulation=condensed", "mpc.Q_u=1e-6"])
    N, loop = s.mpc.horizon, build(s)
    dm = DiscreteModel(loop.setup.vehicle, s.sim.dt)
    x0 = np.concatenate([np.asarray(s.initial.eta), np.asarray(s.initial.nu)])
    d0 = np.array([0.1, -0.1, 0.05, 0, 0, 0])
    dm.update(x0 + np.r_[np.zeros(6), 0.2, 0.1, 0.0, 0, 0, 0.01], d0)
    A, B, c = dm.A.copy(), dm.B.copy(), dm.affine(d0)
    qy, qu = np.asarray(s.mpc.Q_y), np.asarray(s.mpc.Q_u)
    lo, hi = s.mpc.bounds()
    with quiet():
        model = do_mpc.model.Model("discrete")
        xs = model.set_variable("_x", "x", (12, 1))
        tp = model.set_variable("_x", "tau_prev", (6, 1))
        h = model.set_variable("_u", "h", (6, 1))
        r = model.set_variable("_tvp", "r", (6, 1))
        Ad, Bd, cd = ca.DM(A), ca.DM(B), ca.DM(c)
        model.set_rhs("x", Ad @ xs + Bd @ (tp + h) + cd)
        model.set_rhs("tau_prev", tp + h)
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon, mpc.settings.t_step = N, s.sim.dt
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                                    "ipopt.tol": 1e-12}
        e = (Ad @ xs + Bd @ (tp + h) + cd)[:6] - r  # eq 69's K x(k+i+1) against the reference
        mpc.set_objective(mterm=ca.DM(0.0), lterm=ca.sum1(ca.DM(qy) * e**2) + ca.sum1(ca.DM(qu) * h**2))
        mpc.bounds["lower", "_u", "h"] = lo
        mpc.bounds["upper", "_u", "h"] = hi
        tvp = mpc.get_tvp_template()
        for i in range(N + 1):
            tvp["_tvp", i, "r"] = loop.ref[1 + i]
        mpc.set_tvp_fun(lambda t: tvp)
        mpc.setup()
        z = np.r_[x0, np.zeros(6)][:, None]
        mpc.x0 = z
        mpc.set_initial_guess()
        h_do = np.asarray(mpc.make_step(z)).ravel()
    res = CondensedMpc(s.mpc).solve(dm, x0, d0, np.zeros(6), loop.ref[1 : 1 + N])
    assert np.sum(np.isclose(np.abs(res.h), hi)) >= 1  # a bound is active
    np.testing.assert_allclose(h_do, res.h, rtol=0, atol=1e-6 * np.abs(res.h).max())


def test_dompc_equals_the_ltv_mpc_iterated_to_convergence(rng: np.random.Generator) -> None:
    """One step from an offset state: the NLP's optimum (IPOPT) is the fixed point of the LTV
    MPC's SQP passes (same model, cost, terminal cost and bounds; bounds inactive here)."""
    pytest.importorskip("do_mpc")
    from rovtrack.control.dompc import DompcConfig, DompcMpc
    from rovtrack.control.ltv import LtvMpc, LtvMpcConfig

    s = load_scenario(IMPROVED / "spiral_none_clean.yaml", overrides=["controller.attitude_limit=null"])
    loop = build(s)
    base = s.controller.model_dump(include={"Q_pose", "Q_vel", "R_h", "terminal_R_scale"})
    base["horizon"] = 6
    ltv = LtvMpc(LtvMpcConfig(**base, h_max=1e5, sqp_iterations=20, sqp_tol=1e-9))
    dmc = DompcMpc(DompcConfig(**base, h_max=1e5, tol=1e-12))
    k = 40
    t, N = k * s.sim.dt, base["horizon"]
    ref = loop.ref[k + 1 : k + 1 + N]
    table = ReferenceTable(loop.setup.trajectory, loop.setup.vehicle, s.sim.dt, loop.setup.dynamics,
                           k + N + 3, N + 2)
    x_ref = loop.setup.trajectory.pose(np.array([t]))[0]
    nu_ref = table.pose_velocity(t)[6:]
    x = np.r_[x_ref + np.r_[0.2, -0.1, 0.1, 0.02, -0.02, 0.03], nu_ref + rng.uniform(-0.05, 0.05, 6)]
    est = Estimate(x, np.r_[0.1, -0.05, 0.0, 0, 0, 0])
    tau_prev = table.feedforward(k, np.zeros(3))[0].copy()
    hs = []
    for c in (ltv, dmc):
        c.reset(loop.setup)
        hs.append(c.make_step(t, est, ref, tau_prev).h)
    assert hs[0] is not None and hs[1] is not None
    np.testing.assert_allclose(hs[1], hs[0], rtol=0, atol=1e-4 * np.abs(hs[0]).max())


@pytest.mark.parametrize("model", ["discrete", "collocation"])
def test_dompc_closed_loop_runs_logs_and_is_quiet(model: str, capfd: pytest.CaptureFixture[str]) -> None:
    pytest.importorskip("do_mpc")
    s = load_scenario(PEERS / "dompc_spiral_random_clean.yaml",
                      overrides=["sim.duration=5", "metrics.t_start=0", "controller.horizon=4",  # 10 steps
                                 f"controller.model={model}"])
    log = rovtrack.simulate(s)
    out = capfd.readouterr()
    assert "Ipopt" not in out.out + out.err and "EXIT" not in out.out
    assert len(log.t) == 10 and not log.diverged
    np.testing.assert_array_equal(log.qp_status, 0)
    assert np.all(log.qp_iterations > 0) and np.all(np.isfinite(log.qp_time))
    np.testing.assert_array_equal(log.controller_info["ipopt_return"] > 0, True)
    lo, hi = s.controller.bounds()  # type: ignore[union-attr]
    assert np.all(log.h <= hi + 1e-9) and np.all(log.h >= lo - 1e-9)


def test_dompc_collocation_first_move_equals_the_rk4_model() -> None:
    """do-mpc's orthogonal collocation on the continuous right-hand side and the plant's RK4
    step (two discretisations of eqs 1-5) give the same first increment, X, Y and N at their
    bounds, to the order of their discretisation errors: closer with the higher degree
    (deg 3 with 2 finite elements: 2.3e-5 of the move, the RK4 step's own error)."""
    pytest.importorskip("do_mpc")
    from rovtrack.control.dompc import DompcConfig, DompcModel, DompcMpc

    s = load_scenario(IMPROVED / "spiral_none_clean.yaml", overrides=["controller.attitude_limit=null"])
    loop = build(s)
    k, N, h_max = 40, 6, 300.0
    base = s.controller.model_dump(include={"Q_pose", "Q_vel", "R_h", "terminal_R_scale"})
    base |= {"horizon": N, "h_max": [h_max] * 6, "tol": 1e-12}
    t = k * s.sim.dt
    table = ReferenceTable(loop.setup.trajectory, loop.setup.vehicle, s.sim.dt, loop.setup.dynamics,
                           k + N + 3, N + 2)
    x_ref = loop.setup.trajectory.pose(np.array([t]))[0]
    nu_ref = table.pose_velocity(t)[6:]
    x = np.r_[x_ref + np.r_[0.2, -0.1, 0.1, 0.02, -0.02, 0.03], nu_ref + np.r_[0.03, -0.02, 0.01, 0, 0.01, 0]]
    est = Estimate(x, np.r_[0.1, -0.05, 0.0, 0, 0, 0])
    tau_prev = table.feedforward(k, np.zeros(3))[0].copy()
    hs = {}
    for name, kw in (("rk4", {}), ("deg2", {"model": DompcModel.collocation, "collocation_deg": 2}),
                     ("deg3", {"model": DompcModel.collocation, "collocation_deg": 3})):
        c = DompcMpc(DompcConfig(**base, **kw))
        c.reset(loop.setup)
        cmd = c.make_step(t, est, loop.ref[k + 1 : k + 1 + N], tau_prev)
        assert cmd.info["qp_status"] == 0 and cmd.h is not None
        assert np.all(np.abs(cmd.h) <= h_max + 1e-6)
        hs[name] = cmd.h
    assert np.sum(np.isclose(np.abs(hs["rk4"]), h_max)) >= 3  # the bounds are active
    scale = np.abs(hs["rk4"]).max()
    err = {n: np.abs(hs[n] - hs["rk4"]).max() / scale for n in ("deg2", "deg3")}
    assert err["deg3"] < 1e-4 < err["deg2"] < 5e-3  # converging in the degree
