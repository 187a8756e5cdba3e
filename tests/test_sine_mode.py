"""rovtrack.study.sine_mode (the unstable mode along the sine and the best filter's roll std),
rovtrack.estimation.perturbed, and the restoring flag reaching every component's model."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import rovtrack
from rovtrack.control.ltv.controller import LtvMpc
from rovtrack.estimation.ekf import EkfEstimator
from rovtrack.estimation.perturbed import PerturbedTruth
from rovtrack.model.exact import ExactModel
from rovtrack.model.plant import Plant
from rovtrack.model.vehicle import RovModel
from rovtrack.sim.loop import build
from rovtrack.study import sine_mode as sm

ROOT = Path(__file__).resolve().parents[1]
SINE = ROOT / "configs" / "improved" / "sine_none.yaml"


@pytest.fixture(scope="module")
def ms() -> sm.ModeSeries:
    return sm.mode_series(rovtrack.load_scenario(SINE, overrides=["sim.duration=70"]))


def test_feedforward_holds_the_reference(ms: sm.ModeSeries) -> None:
    """The plant's own step from x_ref(t_k) under tau_ff (eq 5 inverted at the midpoint) lands
    on x_ref(t_k+1) to the midpoint rule's error (O(dt^3) jerk terms, ~2e-3 on the sine)."""
    s = rovtrack.load_scenario(SINE)
    em = ExactModel(RovModel(s.vehicle), s.sim.dt, s.plant.integrator, s.plant.substeps, s.plant.dynamics)
    err = [np.abs(em.step(ms.x_ref[k], ms.tau_ff[k], np.zeros(3))[0] - ms.x_ref[k + 1]).max()
           for k in range(len(ms.t) - 1)]
    assert max(err) < 5e-3
    # and a wrong force does not: the sway force off by 10 % misses by far more
    bad = ms.tau_ff[62] * np.r_[1, 1.1, 1, 1, 1, 1]
    assert np.abs(em.step(ms.x_ref[62], bad, np.zeros(3))[0] - ms.x_ref[63]).max() > 20 * max(err)


def test_discrete_and_continuous_growth_agree(ms: sm.ModeSeries) -> None:
    """ln|lambda(A_k)|/dt (CasADi AD of the RK4 step) equals max Re eig(df/dx) (central
    differences of the numpy right-hand side) to 1 %: two formulations of one mode."""
    np.testing.assert_allclose(ms.rate_d, ms.rate_c, rtol=0.01, atol=2e-3)
    # R = 0: the Munk roll-heave mode grows ~0.93 1/s at the sway-speed peaks (|v| = 2.5 m/s)
    peak = np.argmax(np.abs(ms.x_ref[:, 7]))
    assert 0.8 < ms.rate_d[peak] < 1.1 and ms.roll_share[peak] > 0.6


def test_symmetry_of_the_peaks(ms: sm.ModeSeries) -> None:
    """v -> -v (t = 0 and t = 10 pi) flips the sign of the Munk moment's product v w, not the
    mode's growth."""
    k0, k1 = 0, int(round(10 * np.pi / 0.5))
    assert ms.x_ref[k0, 7] * ms.x_ref[k1, 7] < 0
    assert abs(ms.lam_d[k0] - ms.lam_d[k1]) < 0.02 * ms.lam_d[k0]


def test_filter_roll_std(ms: sm.ModeSeries) -> None:
    """The posterior roll std: below the measurement's (0.2 rad) everywhere, ~0.1 rad at the
    second peak (t = 31 s), and scaling F and P0 by c scales it by c exactly (linear Riccati)."""
    assert np.all(ms.roll_std <= 0.2 + 1e-12)
    k = int(round(31.0 / 0.5))
    assert 0.08 < ms.roll_std[k] < 0.13
    s = rovtrack.load_scenario(SINE, overrides=["sim.duration=40", "noise.F=[0.2,0.15,0.15,0.1,0.2,0.15]"])
    half = sm.mode_series(s, P0=np.full(12, 0.25e-8))
    np.testing.assert_allclose(half.roll_std, 0.5 * ms.roll_std[: len(half.t)], rtol=1e-6)


def test_restoring_slows_the_mode() -> None:
    """Table 1's z_b = -0.39 m (plant.restoring) turns the 0.93 1/s mode into a slow one."""
    s = rovtrack.load_scenario(SINE, overrides=["sim.duration=40", "plant.restoring=true"])
    rows = sm.table(s)
    assert len(rows) == 2 and all(r["rate_d"] < 0.2 for r in rows)
    with pytest.raises(ValueError, match="sine"):
        sm.sway_peaks(rovtrack.load_scenario(ROOT / "configs" / "improved" / "spiral_none.yaml"))


def test_restoring_reaches_the_components_models() -> None:
    """plant.restoring: the Setup's vehicle, the ekf's and the ltv_mpc's ExactModel step what
    the truth plant steps (restoring on), and differ from a model without it (the noisy sine's
    mhe holds its model the same way: ``estimator.mhe.model``)."""
    s = rovtrack.load_scenario(SINE, overrides=["plant.restoring=true", "sim.duration=2",
                                                "estimator.kind=ekf"])
    loop = build(s)
    assert loop.setup.vehicle.restoring_on and loop.model.restoring_on
    loop.controller.reset(loop.setup)
    loop.estimator.reset(loop.setup, loop.setup.x0[:6])
    plant = Plant(loop.model, s.sim.dt, s.plant.integrator, s.plant.substeps, s.plant.dynamics)
    x = loop.setup.x0.copy()
    x[3] = 0.3  # a roll angle: the restoring moment -z_b B cos(theta) sin(phi) acts
    tau, vc = np.zeros(6), np.zeros(3)
    truth = plant.step(x, tau, vc)
    assert isinstance(loop.controller, LtvMpc) and isinstance(loop.estimator, EkfEstimator)
    for em in (loop.controller.model, loop.estimator.filter.model):
        np.testing.assert_allclose(em.step(x, tau, vc)[0], truth, atol=1e-12)
    off = ExactModel(RovModel(s.vehicle), s.sim.dt, s.plant.integrator, s.plant.substeps, s.plant.dynamics)
    assert abs(off.step(x, tau, vc)[0][9] - truth[9]) > 1e-3


def test_perturbed_truth_noise_and_oracle() -> None:
    """PerturbedTruth: exactly the truth off the angles; angle noise of std sigma, seeded."""
    s = rovtrack.load_scenario(SINE, overrides=["sim.duration=5"])
    loop = build(s)
    assert PerturbedTruth.oracle
    e = PerturbedTruth(0.05, seed=3)
    with pytest.raises(ValueError, match="oracle"):
        e.reset(loop.setup, np.zeros(6))
    with pytest.raises(ValueError, match="sigma"):
        PerturbedTruth(-1.0)

    class Truth:
        x = np.arange(12.0)
        current_body = np.ones(6)

    from dataclasses import replace

    setup = replace(loop.setup, oracle=Truth())  # type: ignore[arg-type]
    e.reset(setup, np.zeros(6))
    d = np.array([e.make_step(0.0, np.zeros(6), np.zeros(6)).x - Truth.x for _ in range(4000)])
    np.testing.assert_array_equal(d[:, [0, 1, 2, 6, 7, 8, 9, 10, 11]], 0.0)
    np.testing.assert_allclose(d[:, 3:6].std(axis=0), 0.05, rtol=0.05)
    assert abs(d[:, 3:6].mean()) < 0.005
    e2 = PerturbedTruth(0.05, seed=3)
    e2.reset(setup, np.zeros(6))
    np.testing.assert_array_equal(e2.make_step(0.0, np.zeros(6), np.zeros(6)).x - Truth.x, d[0])
    # correlated: stationary std sigma, lag-1 autocorrelation exp(-dt / tau_c)
    g = PerturbedTruth(0.05, seed=4, tau_c=2.0)
    g.reset(setup, np.zeros(6))
    n = np.array([g.make_step(0.0, np.zeros(6), np.zeros(6)).x[3] - Truth.x[3] for _ in range(20000)])
    np.testing.assert_allclose(n.std(), 0.05, rtol=0.1)
    np.testing.assert_allclose(np.corrcoef(n[:-1], n[1:])[0, 1], np.exp(-s.sim.dt / 2.0), atol=0.02)
    with pytest.raises(ValueError, match="tau_c"):
        PerturbedTruth(0.1, tau_c=-1.0)
    # through the loop: sigma 0 is the ideal estimator's run
    log0 = rovtrack.simulate(s, estimator=PerturbedTruth(0.0))
    ideal = rovtrack.load_scenario(SINE, overrides=["sim.duration=5", "estimator.kind=ideal"])
    logi = rovtrack.simulate(ideal)
    np.testing.assert_array_equal(log0.x, logi.x)


@pytest.mark.parametrize("current", ["none", "constant", "random"])
def test_trackable_files(current: str) -> None:
    """configs/improved/sine_<current>_trackable.yaml: valid (the CLI), labelled improved, and
    the matching noisy file with plant.restoring on and nothing else changed; the random-current
    file also with roll and pitch noise / 10 (its second labelled change, docs/improved.md)."""
    from typer.testing import CliRunner

    from rovtrack.cli import app

    path = ROOT / "configs" / "improved" / f"sine_{current}_trackable.yaml"
    res = CliRunner().invoke(app, ["validate", str(path)])
    assert res.exit_code == 0, res.output
    s = rovtrack.load_scenario(path)
    base = rovtrack.load_scenario(path.with_name(f"sine_{current}.yaml"))
    assert s.provenance.label == "improved" and "restoring" in s.provenance.changes
    assert s.plant.restoring and not base.plant.restoring
    assert s.plant.model_copy(update={"restoring": False}) == base.plant
    for sec in ("vehicle", "current", "trajectory", "initial", "sim", "allocation",
                "controller", "estimator", "seed"):
        assert getattr(s, sec) == getattr(base, sec), sec
    F, F_base = np.asarray(s.noise.F), np.asarray(base.noise.F)
    scale = np.array([1, 1, 1, 0.1, 0.1, 1]) if current == "random" else np.ones(6)
    np.testing.assert_allclose(F, scale * F_base, rtol=1e-12)
    assert s.noise.model_copy(update={"F": base.noise.F}) == base.noise
    assert ("noise.F" in s.provenance.changes) == (current == "random")
    assert s.vehicle.z_b == -0.39  # Table 1's centre of buoyancy
    assert s.estimator.kind == "mhe"  # honest: no oracle (the noisy files' estimator)


def test_restoring_onset_near_the_static_closed_form() -> None:
    """With z_b the mode is a static divergence: the Munk roll stiffness (M_33 - M_22) v^2
    against the restoring stiffness |z_b| m g, onset at v* = sqrt(|z_b| m g / (M_33 - M_22))
    (2.42 m/s; the surge and heave of the sine move it lower, measured 2.15 m/s): stable at
    0.8 v*, unstable at v*."""
    s0 = rovtrack.load_scenario(SINE, overrides=["plant.restoring=true"])
    p, M = s0.vehicle, RovModel(s0.vehicle).Mdiag
    v_star = np.sqrt(abs(p.z_b) * p.m * p.g / (M[2] - M[1]))

    def rate(v: float) -> float:  # the sine's start, sway speed amplitude * omega
        s = rovtrack.load_scenario(SINE, overrides=["plant.restoring=true", "sim.duration=1",
                                                    f"trajectory.amplitude={v / 0.1}"])
        return float(sm.mode_series(s).rate_c[0])

    assert rate(0.8 * v_star) < 1e-6 < 0.02 < rate(v_star)
