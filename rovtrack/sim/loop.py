"""The closed loop: scenario -> world + components -> :class:`~rovtrack.sim.log.SimLog`.

One control step k reads as do-mpc's user loop::

    y     = sensor.measure(x, n_k)                        # eq 22
    est   = estimator.make_step(t_k, y, tau_prev)         # (reset at k = 0)
    tau   = controller.make_step(t_k, est, ref, tau_prev) # tau(k) over [t_k, t_k+1)
    F_p   = allocator.allocate(tau)                       # eq 75 (allocation.method)
    F     = thrusters.deliver(F_p)                        # saturation, rate limit, faults
    x     = plant.step(x, T_r F, current_k)               # truth, eqs 1 and 5: tau_applied
    log.record(...)

``y`` is ``None`` at a step of a ``sensor_dropout`` fault. The controller's ``tau_prev`` is its
own command ``tau(k-1)``; the estimator's is what the allocation expects its command to produce
(``Allocator.expected_force``): ``tau(k-1)`` itself for the paper's unlimited pseudo-inverse,
``T F_p(k-1)`` with the allocator's own model ``T`` for the bounded allocation (whose command
respects the limits it knows) and while a known thruster fault is active. An unknown fault, or
thrusters that saturate a pseudo-inverse command beyond limits it was not given, are not told.

The controller and the estimator come from the scenario's ``controller:`` and ``estimator:``
sections (:mod:`rovtrack.config.registry`) unless instances are passed to :func:`simulate`.
Each owns its models; the truth reaches only a component that declares ``oracle = True``,
through :class:`~rovtrack.model.setup.Oracle`.

A controller that raises at a step holds the previous thrust (``qp_status`` 2 for that step)
and ends the run; a non-finite state or estimate, the pitch singularity or a position error
beyond ``sim.divergence_error`` ends the run as diverged, with everything up to that step
kept. Nothing numerical raises out of :func:`simulate`.

A ``KeyboardInterrupt`` during the steps (Ctrl-C; the CLI turns SIGTERM into one too) ends the
run after the last completed step: the log is truncated to those steps, marked
``interrupted`` and raised as :class:`Interrupted` (a ``KeyboardInterrupt`` carrying it), so
the caller can still write it (``rovtrack.experiment.runner.run_to_dir`` does).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rovtrack._types import Array, arr
from rovtrack._version import __version__
from rovtrack.config import Scenario
from rovtrack.config.registry import build_controller, build_estimator
from rovtrack.control.base import Command, Controller
from rovtrack.control.mpc.common import QP_FAILED
from rovtrack.estimation.base import Estimate, Estimator
from rovtrack.experiment.provenance import git_commit, versions
from rovtrack.model.allocation import Allocator, build_allocator, residual_tolerance
from rovtrack.model.faults import Schedule, first_step, schedule
from rovtrack.model.kinematics import COS_THETA_MIN, KinematicSingularityError, wrap_angle
from rovtrack.model.plant import Plant
from rovtrack.model.sensors import Sensor
from rovtrack.model.setup import Dims, Oracle, Setup, wants_oracle
from rovtrack.model.thrusters import ThrusterBank
from rovtrack.model.vehicle import RovModel
from rovtrack.sim.log import SimLog

Progress = Callable[[int], None]


class Interrupted(KeyboardInterrupt):
    """The run was interrupted; ``log`` holds the completed steps, ``log.interrupted`` set."""

    def __init__(self, log: SimLog) -> None:
        super().__init__(f"interrupted after {log.n} of {log.n_steps_planned} steps")
        self.log = log


@dataclass
class ClosedLoop:
    """One run: the world (plant, sensor, random series) and the two components."""

    scenario: Scenario
    setup: Setup  # what the components are told (without the oracle)
    model: RovModel  # the truth's vehicle model
    plant: Plant
    sensor: Sensor
    allocator: Allocator
    thrusters: ThrusterBank  # the truth's actuators
    faults: Schedule  # per-step fault arrays
    controller: Controller
    estimator: Estimator
    current: Array  # (n, 6) inertial current series (after any current_step fault)
    noise: Array  # (n, 6) standard-normal measurement noise series
    ref: Array  # (n + preview + 1, 6) desired pose at t_0 .. t_{n+preview}


def random_streams(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    """The run's two independent random streams from ``seed``: the ocean current's and the
    measurement noise's (:func:`build` draws both series from them; a tool that wants a seed's
    current without simulating draws from the first)."""
    current_ss, noise_ss = np.random.SeedSequence(seed).spawn(2)
    return np.random.default_rng(current_ss), np.random.default_rng(noise_ss)


def build(
    scenario: Scenario, controller: Controller | None = None, estimator: Estimator | None = None
) -> ClosedLoop:
    """Construct the world and the components and draw every random series from
    ``scenario.seed``; ``controller``/``estimator`` replace the configured ones."""
    s = scenario
    n, dt = s.sim.n_steps, s.sim.dt
    current_rng, noise_rng = random_streams(s.seed)
    drawn = s.current.series(n, dt, current_rng)
    sensor = Sensor(arr(s.noise.F))
    noise = sensor.noise_series(n, noise_rng)
    # the truth integrates plant.vehicle (x vehicle_scale); the components believe vehicle
    model = RovModel(s.truth_vehicle, restoring=s.restoring_on)
    allocator = build_allocator(s.allocation, dt)
    layout = s.allocation.layout()
    faults = schedule(list(s.faults), n, layout.n, dt, drawn)
    controller = build_controller(s) if controller is None else controller
    estimator = build_estimator(s) if estimator is None else estimator
    setup = Setup(
        dt=dt, vehicle=RovModel(s.vehicle, restoring=s.restoring_on), trajectory=s.trajectory,
        allocation=allocator, dims=Dims(n_thrusters=allocator.T_r.shape[1]),
        x0=np.concatenate([arr(s.initial.eta), arr(s.initial.nu)]), duration=n * dt,
        integrator=s.plant.integrator,
        substeps=s.plant.substeps,
        dynamics=s.plant.dynamics,
    )
    return ClosedLoop(
        scenario=s, setup=setup, model=model,
        plant=Plant(model, dt, s.plant.integrator, s.plant.substeps, s.plant.dynamics),
        sensor=sensor, allocator=allocator, thrusters=ThrusterBank(layout, dt), faults=faults,
        controller=controller, estimator=estimator, current=faults.current, noise=noise,
        ref=s.trajectory.pose(dt * np.arange(n + controller.preview + 1)),
    )


def simulate(
    scenario: Scenario, *, controller: Controller | None = None, estimator: Estimator | None = None,
    progress: Progress | None = None,
) -> SimLog:
    """Simulate the closed loop of ``scenario``; never raises on numerical failure.

    ``controller`` / ``estimator``: instances that replace the configured ones (any object
    with the interface of :mod:`rovtrack.control.base` / :mod:`rovtrack.estimation.base`).
    ``progress(k)`` is called after every completed step.
    """
    return run_loop(build(scenario, controller, estimator), progress)


def run(scenario: Scenario, progress: Progress | None = None) -> SimLog:
    """:func:`simulate` with the configured components."""
    return simulate(scenario, progress=progress)


def run_loop(loop: ClosedLoop, progress: Progress | None = None) -> SimLog:
    s = loop.scenario
    n, dt = s.sim.n_steps, s.sim.dt
    log = SimLog.allocate(n, loop.setup.dims)
    log.alloc_residual_tol = residual_tolerance(s.allocation)
    log.warnings = s.allocation.layout_warnings()
    log.faults = [{**f.model_dump(mode="json"), "step": first_step(getattr(f, "t", 0.0), dt)
                   if not hasattr(f, "t0") else first_step(f.t0, dt)} for f in s.faults]
    log.config, log.name, log.seed, log.dt, log.n_steps_planned = s.to_yaml(), s.name, s.seed, dt, n
    log.version, log.versions, log.git_commit = __version__, versions(), git_commit()
    log.components = {name: f"{type(c).__module__}.{type(c).__qualname__}"
                      for name, c in (("controller", loop.controller), ("estimator", loop.estimator))}
    x = loop.setup.x0.copy()
    log.x[0] = x
    log.ref[: n + 1] = loop.ref[: n + 1]
    oracle = Oracle(loop.setup.dims)
    truth = dataclasses.replace(loop.setup, oracle=oracle)
    c_setup = truth if wants_oracle(loop.controller) else loop.setup
    e_setup = truth if wants_oracle(loop.estimator) else loop.setup
    loop.controller.reset(c_setup)
    tau_prev = np.zeros(loop.setup.dims.n_tau)
    tau_est = tau_prev  # the estimator's tau(k-1) (see the module docstring)
    n_done, reason = n, ""
    completed = 0  # steps whose row and next state are in the log
    try:
        with np.errstate(all="ignore"):
            for k in range(n):
                try:
                    reason = _step(loop, log, oracle, e_setup, k, x, tau_prev, tau_est)
                except (ArithmeticError, np.linalg.LinAlgError, ValueError, RuntimeError) as exc:
                    # an unforeseen numerical failure ends the run as diverged; the log is kept
                    reason = f"numerical failure: {type(exc).__name__}: {exc}"
                if reason:
                    n_done = k + (0 if reason.startswith(_AT_START) else 1)
                    break
                completed = k + 1
                x, tau_prev = log.x[k + 1], log.tau[k]
                # what the allocation expects its command to produce (module docstring)
                tau_est = loop.allocator.expected_force(tau_prev, log.thrust_cmd[k])
                if progress is not None:
                    progress(k + 1)
            else:  # the last state has no next step to check it
                reason = _check_state(x, loop.ref[n], s.sim.divergence_error)
    except KeyboardInterrupt:
        # keep the steps completed so far: a partial step k (its row, not its next state) is
        # dropped; a divergence found in the same step is dropped with it
        log.interrupted = True
        log.truncate(completed)
        raise Interrupted(log) from None
    if reason:
        log.diverged, log.diverged_time = True, n_done * dt
        log.diverged_reason = reason.removeprefix(_AT_START)
    if n_done < n:
        log.truncate(n_done)
    return log


#: a reason found at the start of step k (from the state x(t_k) or its estimate): the run
#: ends at t_k with k steps logged; otherwise it ends after step k, at t_{k+1}
_AT_START = "@start:"


def _step(
    loop: ClosedLoop, log: SimLog, oracle: Oracle, e_setup: Setup, k: int, x: Array,
    tau_prev: Array, tau_est: Array,
) -> str:
    """Control step k: measure, estimate, control, allocate, integrate; logs row k and the
    state k + 1. Returns the reason the run ends here, or ``""``."""
    s = loop.scenario
    dt = s.sim.dt
    if k > 0 and not np.isfinite(x).all():
        return _AT_START + "non-finite true state"
    noise = loop.noise[k]
    oracle.x[...] = x
    oracle.current_body[...] = loop.model.nu_c_body(x[:6], loop.current[k])
    np.multiply(loop.sensor.F, noise, out=oracle.noise)
    t0 = time.perf_counter()
    y = loop.sensor.measure(x, noise)
    measured = bool(loop.faults.measured[k])
    try:
        est = (loop.estimator.reset(e_setup, y) if k == 0
               else loop.estimator.make_step(k * dt, y if measured else None, tau_est))
    except KinematicSingularityError:
        return _AT_START + "estimated pitch at the +-90 deg singularity"
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        return _AT_START + f"numerical failure: {type(exc).__name__}: {exc}"
    except Exception as exc:  # the estimator's failure ends the run, the log is kept
        return _AT_START + f"estimator failed: {type(exc).__name__}: {exc}"
    if k > 0:
        reason = _check_estimate(x, est, s.sim.divergence_error) or _check_state(
            x, loop.ref[k], s.sim.divergence_error
        )
        if reason:
            return _AT_START + reason
    log.t[k] = k * dt
    log.x_hat[k], log.d_hat[k] = est.x, est.current
    log.y[k] = y if measured else np.nan
    log.measured[k] = measured
    log.record_info(k, est.info, log.estimator_info)
    preview = loop.controller.preview
    reason = ""
    try:
        out = loop.controller.make_step(k * dt, est, loop.ref[k + 1 : k + 1 + preview], tau_prev)
    except KinematicSingularityError:
        out, reason = Command(tau_prev), "estimated pitch at the +-90 deg singularity"
    except Exception as exc:  # a controller's failure ends the run, the log is kept
        out, reason = Command(tau_prev), f"controller failed: {type(exc).__name__}: {exc}"
    cmd = out if isinstance(out, Command) else Command(np.asarray(out, dtype=np.float64))
    tau = cmd.tau
    if k in loop.faults.known_changes:  # a known thruster fault: re-allocate from this step
        loop.allocator.set_effectiveness(loop.faults.known[k])
    F_p = loop.allocator.allocate(tau)
    log.step_time[k] = time.perf_counter() - t0
    if est.P is not None:  # an offline diagnostic, outside step_time: never fed back
        log.record_info(k, {"nees": nees(x, est.x, est.P)}, log.estimator_info)
    log.tau[k], log.thrust_cmd[k] = tau, F_p
    log.alloc_residual[k] = loop.allocator.residual(tau, F_p)
    loop.thrusters.gain = loop.faults.gain[k]
    log.thrust[k] = F = loop.thrusters.deliver(F_p, log.thrust_saturated[k])
    log.tau_applied[k] = tau_applied = loop.allocator.generalised_force(F)
    if cmd.h is None:
        np.subtract(tau, tau_prev, out=log.h[k])
    else:
        log.h[k] = cmd.h
    log.record_info(k, cmd.info, log.controller_info)
    log.current[k] = loop.current[k]
    log.current_body[k] = oracle.current_body
    if reason:
        log.qp_status[k] = QP_FAILED
        return reason
    try:
        log.x[k + 1] = loop.plant.step(x, tau_applied, loop.current[k])
    except KinematicSingularityError:
        return "pitch reached the +-90 deg kinematic singularity"
    return ""


def nees(x: Array, x_hat: Array, P: Array) -> float:
    """Normalised estimation error squared ``e^T P^-1 e`` of the state (12 degrees of freedom:
    the leading 12x12 block of ``P``; angle errors wrapped), NaN if ``P`` is singular."""
    n = len(x_hat)
    e = x - x_hat
    e[3:6] = wrap_angle(e[3:6])
    try:
        return float(e @ np.linalg.solve(P[:n, :n], e))
    except np.linalg.LinAlgError:
        return math.nan


def _check_estimate(x: Array, est: Estimate, limit: float) -> str:
    if not (np.isfinite(est.x).all() and np.isfinite(est.current).all()):
        return "non-finite estimate"
    xh = est.x
    if math.hypot(xh[0] - x[0], xh[1] - x[1], xh[2] - x[2]) > limit:
        return f"position estimate more than sim.divergence_error = {limit:g} m off the vehicle"
    return ""


def _check_state(x: Array, ref: Array, limit: float) -> str:
    if not np.isfinite(x).all():
        return "non-finite true state"
    if abs(math.cos(x[4])) < COS_THETA_MIN:
        return "pitch reached the +-90 deg kinematic singularity"
    if math.hypot(x[0] - ref[0], x[1] - ref[1], x[2] - ref[2]) > limit:
        return f"position error beyond sim.divergence_error = {limit:g} m"
    return ""
