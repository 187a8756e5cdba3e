"""The component interfaces: plug-in controllers and estimators from files (through the CLI
and the Python API), bad targets, the registry, and who may see the truth."""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

import rovtrack
from rovtrack.cli import app
from rovtrack.config import ConfigError, load_scenario
from rovtrack.config.registry import CONTROLLERS, ESTIMATORS
from rovtrack.control.mpc.controller import IncrementMpc
from rovtrack.model.setup import Setup
from rovtrack.sim.log import read_h5

ROOT = Path(__file__).resolve().parents[1]
NOISY = ROOT / "configs" / "spiral_random.yaml"
runner = CliRunner()

CONTROLLER = '''
import numpy as np
from rovtrack import Command

class RampThrust:
    """tau(k) = scale * (k + 1) on every axis; logs k."""
    preview = 1

    def __init__(self, scale=0.0):
        self.scale = scale

    def reset(self, setup):
        self.k = 0

    def make_step(self, t, estimate, ref, tau_prev):
        self.k += 1
        return Command(np.full(6, self.scale * self.k), {"k": float(self.k), "t": t})

class NoPreview:
    def reset(self, setup): ...
    def make_step(self, t, estimate, ref, tau_prev): ...

class NoMethods:
    preview = 1
'''
ESTIMATOR = '''
import numpy as np
from rovtrack import Estimate

class MeasuredPose:
    """The measured pose, zero velocity and current; logs how many steps it made."""

    def reset(self, setup, y0):
        self.n = 0
        return Estimate(np.r_[y0, np.zeros(6)], np.zeros(6), info={"n": 0.0})

    def make_step(self, t, y, tau_prev):
        self.n += 1
        return Estimate(np.r_[y, np.zeros(6)], np.zeros(6), info={"n": float(self.n)})
'''


@pytest.fixture
def plugin_dir(tmp_path: Path) -> Path:
    (tmp_path / "ramp.py").write_text(textwrap.dedent(CONTROLLER))
    (tmp_path / "pose.py").write_text(textwrap.dedent(ESTIMATOR))
    (tmp_path / "scenario.yaml").write_text(yaml.safe_dump({
        "extends": str(NOISY),
        "sim": {"duration": 5.0},
        "controller": {"kind": "python", "target": "ramp.py:RampThrust", "options": {"scale": 0.5}},
        "estimator": {"kind": "python", "target": "pose.py:MeasuredPose"},
    }))
    return tmp_path


def _check_plugin_log(log: rovtrack.SimLog) -> None:
    n = log.n
    assert n == 10 and not log.diverged
    k = np.arange(1, n + 1, dtype=float)
    np.testing.assert_array_equal(log.tau, 0.5 * k[:, None] * np.ones((n, 6)))  # step k: 0.5 (k + 1)
    np.testing.assert_array_equal(log.h[0], log.tau[0])
    np.testing.assert_allclose(log.h[1:], 0.5, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(log.controller_info["k"], k)
    np.testing.assert_array_equal(log.controller_info["t"], log.t)
    np.testing.assert_array_equal(log.estimator_info["n"], np.arange(n, dtype=float))
    np.testing.assert_array_equal(log.x_hat[:, :6], log.y)  # the measured pose at the same step
    np.testing.assert_array_equal(log.x_hat[:, 6:], 0.0)
    assert np.all(log.qp_status == 0) and np.all(log.qp_iterations == 0)
    # the plant integrated what the controller commanded (allocation is exact: T_r T_r^+ = I)
    assert np.any(log.x[1:, 6:] != 0)


def test_plugins_through_the_cli(plugin_dir: Path) -> None:
    out = plugin_dir / "out"
    r = runner.invoke(app, ["run", str(plugin_dir / "scenario.yaml"), "--out", str(out), "--quiet"])
    assert r.exit_code == 0, r.output
    log = read_h5(out / "log.h5")
    _check_plugin_log(log)
    cfg = yaml.safe_load(log.config)
    assert cfg["controller"]["target"] == f"{(plugin_dir / 'ramp.py').resolve()}:RampThrust"
    assert cfg["controller"]["options"] == {"scale": 0.5}


def test_plugins_through_the_api(plugin_dir: Path) -> None:
    s = rovtrack.load_scenario(plugin_dir / "scenario.yaml")
    _check_plugin_log(rovtrack.simulate(s))
    # instances passed in replace the configured ones
    import importlib.util

    spec = importlib.util.spec_from_file_location("ramp_direct", plugin_dir / "ramp.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    log = rovtrack.simulate(load_scenario(NOISY, ["sim.duration=5"]), controller=mod.RampThrust(scale=0.5))
    np.testing.assert_array_equal(log.controller_info["k"], np.arange(1, 11, dtype=float))
    assert not log.diverged


@pytest.mark.parametrize(
    ("sets", "field", "text"),
    [
        (["controller.target=missing.py:X"], "controller.target", "no file"),
        (["controller.target=ramp.py:Nope"], "controller.target", "has no class 'Nope'"),
        (["controller.target=ramp.py:NoMethods"], "controller.target", "no method reset, make_step"),
        (["controller.target=ramp.py:NoPreview", "controller.options={}"], "controller.options",
         "preview must be"),
        (["controller.target=no_such_pkg.mod:X"], "controller.target", "importing no_such_pkg.mod"),
        (["controller.target=ramp.py"], "controller.target", "expected FILE.py:Class"),
        (["controller.options.gain=2"], "controller.options", "unexpected keyword argument 'gain'"),
        (["estimator.target=ramp.py:NoMethods"], "estimator.target", "no method reset, make_step"),
    ],
)
def test_bad_targets_exit_2_and_write_nothing(
    plugin_dir: Path, sets: list[str], field: str, text: str
) -> None:
    out = plugin_dir / "out"
    args = ["run", str(plugin_dir / "scenario.yaml"), "--out", str(out)]
    for s in sets:
        args += ["--set", s]
    r = runner.invoke(app, args)
    assert r.exit_code == 2, r.output
    assert f"{field}: " in r.output and text in r.output, r.output
    assert not out.exists()


def test_a_plugin_that_fails_to_import_is_an_input_error(plugin_dir: Path) -> None:
    (plugin_dir / "broken.py").write_text("raise RuntimeError('boom')\n")
    msg = r"controller\.target: importing .*broken\.py raised RuntimeError: boom"
    with pytest.raises(ConfigError, match=msg):
        load_scenario(plugin_dir / "scenario.yaml", ["controller.target=broken.py:X"])


def test_a_failing_controller_ends_the_run_and_keeps_the_log(plugin_dir: Path) -> None:
    (plugin_dir / "bad.py").write_text(textwrap.dedent('''
        import numpy as np
        class FailsAtThree:
            preview = 1
            def reset(self, setup):
                self.k = 0
            def make_step(self, t, estimate, ref, tau_prev):
                self.k += 1
                if self.k == 3:
                    raise KeyError("no such thing")
                return np.ones(6)
    '''))
    s = load_scenario(plugin_dir / "scenario.yaml", ["controller.target=bad.py:FailsAtThree",
                                                    "controller.options={}"])
    log = rovtrack.simulate(s)
    assert log.diverged and log.diverged_reason == "controller failed: KeyError: 'no such thing'"
    assert log.n == 3 and log.qp_status[2] == 2  # step 2 held the previous thrust
    np.testing.assert_array_equal(log.tau[2], log.tau[1])
    assert log.diverged_time == pytest.approx(1.5)


def test_kinds_come_from_the_registry() -> None:
    """The config unions hold exactly the registered kinds; an unknown kind names them."""
    from rovtrack.config import Scenario

    for field, kinds in (("controller", CONTROLLERS), ("estimator", ESTIMATORS)):
        names = {k.name for k in kinds}
        with pytest.raises(ConfigError) as err:
            load_scenario(NOISY, [f"{field}.kind=nope"])
        msg = str(err.value)
        assert f"{field}.kind: unknown kind 'nope'" in msg
        assert all(f"'{n}'" in msg for n in names)
        assert field in Scenario.model_fields
    assert load_scenario(NOISY).controller.kind == "mpc"  # the paper's MPC is the default
    # the unions spelled out for the type checker in registry.py are the registered ones
    import ast
    import inspect
    import typing

    import rovtrack.config.registry as reg

    src = inspect.getsource(reg)
    tree = ast.parse(src)
    spelled: dict[str, set[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for stmt in node.body:
                if isinstance(stmt, ast.Assign):
                    spelled[ast.unparse(stmt.targets[0])] = set(ast.unparse(stmt.value).split(" | "))
    for name, kinds in (("ControllerConfig", CONTROLLERS), ("EstimatorConfig", ESTIMATORS)):
        runtime = typing.get_args(typing.get_args(getattr(reg, name))[0])
        assert {c.__name__ for c in runtime} == {k.config.__name__ for k in kinds} == spelled[name]


class _Spy:
    """Records every argument an estimator is given; its estimate is the measured pose."""

    def __init__(self) -> None:
        self.received: list[Any] = []
        self.setup: Setup | None = None

    def reset(self, setup: Setup, y0: np.ndarray) -> rovtrack.Estimate:
        self.setup = setup
        self.received.append(np.array(y0))
        return rovtrack.Estimate(np.r_[y0, np.zeros(6)], np.zeros(6))

    def make_step(self, t: float, y: np.ndarray, tau_prev: np.ndarray) -> rovtrack.Estimate:
        self.received += [np.array(y), np.array(tau_prev)]
        return rovtrack.Estimate(np.r_[y, np.zeros(6)], np.zeros(6))


def test_a_non_oracle_estimator_never_receives_the_true_state() -> None:
    s = load_scenario(NOISY, ["sim.duration=10"])
    spy = _Spy()
    log = rovtrack.simulate(s, estimator=spy)
    assert spy.setup is not None and spy.setup.oracle is None
    truths = [log.x[k] for k in range(1, log.n)] + [log.x[k, :6] for k in range(1, log.n)]
    truths += [log.current_body[k] for k in range(log.n) if np.any(log.current_body[k] != 0)]
    for a in spy.received:
        for x in truths:
            assert a.shape != x.shape or not np.allclose(a, x, rtol=0, atol=1e-12)
    # and nothing in its setup is the truth after t_0 (x0 is the scenario's known start)
    for f in dataclasses.fields(spy.setup):
        v = getattr(spy.setup, f.name)
        if isinstance(v, np.ndarray):
            assert all(v.shape != x.shape or not np.array_equal(v, x) for x in truths)
    # what it did receive is the measurement and the applied force
    np.testing.assert_array_equal(spy.received[0], log.y[0])
    for k in range(1, log.n):
        np.testing.assert_array_equal(spy.received[2 * k - 1], log.y[k])
        np.testing.assert_array_equal(spy.received[2 * k], log.tau[k - 1])


def test_only_oracles_get_the_handle() -> None:
    """The ideal estimator and the MPC with the paper's noise term get the oracle; the
    ESKF and the honest MPC do not."""
    from rovtrack.estimation.eskf import EskfEstimator
    from rovtrack.estimation.ideal import IdealEstimator

    seen: dict[str, bool] = {}

    def spy(cls: type, name: str) -> Any:
        class Spied(cls):  # type: ignore[misc, valid-type]
            def reset(self, setup: Setup, *args: Any) -> Any:
                seen[name] = setup.oracle is not None
                return super().reset(setup, *args)

        return Spied

    for noise_in_cost in (False, True):
        s = load_scenario(NOISY, ["sim.duration=2", f"mpc.noise_in_cost={str(noise_in_cost).lower()}"])
        ctrl = spy(IncrementMpc, "mpc")(s.mpc)
        rovtrack.simulate(s, controller=ctrl, estimator=spy(EskfEstimator, "eskf")(s.estimator))
        assert seen["mpc"] is noise_in_cost and seen["eskf"] is False
        rovtrack.simulate(s, estimator=spy(IdealEstimator, "ideal")())
        assert seen["ideal"] is True


def test_noise_in_cost_reads_the_realised_noise() -> None:
    """The oracle path of eqs 60-72 sees exactly F n(k) of the logged measurement."""
    s = load_scenario(NOISY, ["sim.duration=3", "mpc.noise_in_cost=true"])
    offsets: list[np.ndarray] = []

    class Recording(IncrementMpc):
        def make_step(self, t: float, estimate: Any, ref: Any, tau_prev: Any) -> Any:
            assert self._truth is not None
            offsets.append(self._truth.noise.copy())
            return super().make_step(t, estimate, ref, tau_prev)

    log = rovtrack.simulate(s, controller=Recording(s.mpc))
    np.testing.assert_allclose(np.array(offsets), log.y - log.x[:-1, :6], rtol=0, atol=1e-12)


def test_simulate_with_the_configured_instances_equals_the_run() -> None:
    from rovtrack.estimation.eskf import EskfEstimator
    from rovtrack.sim.loop import run

    s = load_scenario(NOISY, ["sim.duration=10", "mpc.noise_in_cost=true"])
    a = run(s)
    b = rovtrack.simulate(s, controller=IncrementMpc(s.mpc), estimator=EskfEstimator(s.estimator))
    for name in ("x", "x_hat", "d_hat", "y", "tau", "h", "thrust", "qp_status"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def test_example_controller_runs() -> None:
    """examples/pd_spiral.yaml (the example plug-in) loads and tracks without diverging."""
    s = load_scenario(ROOT / "examples" / "pd_spiral.yaml", ["sim.duration=40"])
    log = rovtrack.simulate(s)
    m = rovtrack.metrics.compute(log, 20.0)
    assert not log.diverged and m["err_mean"] < 5.0  # from 5 m off at t = 0
    assert np.all(np.isfinite(log.controller_info["pose_error"]))


def test_an_edited_plugin_changes_the_resume_key(plugin_dir: Path) -> None:
    from rovtrack.experiment.resume import run_key

    s = load_scenario(plugin_dir / "scenario.yaml")
    k1 = run_key(s, "code")
    assert run_key(load_scenario(plugin_dir / "scenario.yaml"), "code") == k1
    (plugin_dir / "ramp.py").write_text(textwrap.dedent(CONTROLLER) + "\n# edited\n")
    assert run_key(load_scenario(plugin_dir / "scenario.yaml"), "code") != k1


def test_estimator_info_never_fills_the_solver_datasets(tmp_path: Path) -> None:
    (tmp_path / "est.py").write_text(textwrap.dedent('''
        import numpy as np
        from rovtrack import Estimate
        class Claims:
            def reset(self, setup, y0):
                return self.make_step(0.0, y0, None)
            def make_step(self, t, y, tau_prev):
                return Estimate(np.r_[y, np.zeros(6)], np.zeros(6), info={"qp_status": 7.0})
    '''))
    s = load_scenario(NOISY, ["sim.duration=2", "estimator.kind=python",
                              f"estimator.target={tmp_path / 'est.py'}:Claims"])
    log = rovtrack.simulate(s)
    np.testing.assert_array_equal(log.estimator_info["qp_status"], 7.0)
    assert np.all(log.qp_status != 7)


def test_the_log_names_the_components_that_ran(tmp_path: Path) -> None:
    from rovtrack.sim.log import write_h5

    s = load_scenario(NOISY, ["sim.duration=2"])
    log = rovtrack.simulate(s, estimator=_Spy())
    assert log.components == {
        "controller": "rovtrack.control.mpc.controller.IncrementMpc",
        "estimator": f"{__name__}._Spy",
    }
    assert read_h5(write_h5(log, tmp_path / "log.h5")).components == log.components
