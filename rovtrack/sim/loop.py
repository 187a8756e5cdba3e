"""The closed loop: scenario -> components -> SimLog.

One control step k reads as (do-mpc style)::

    y      = sensor.measure(x, n_k)                 # eq 22
    model.update(x_hat, d_hat)                      # eqs 24-26 at the estimate
    result = mpc.solve(model, x_hat, d_hat, tau_prev, ref)   # eqs 41-73
    tau    = tau_prev + result.h                    # eq 74
    F_p    = allocator.allocate(tau)                # eq 75
    x      = plant.step(x, T_r F_p, current_k)      # truth, eqs 1 and 5
    estimator.update(y, tau, model, ...)            # eqs 29-32

A failed QP holds the previous thrust (counted); a non-finite state or estimate, the pitch
singularity or a position error beyond ``sim.divergence_error`` ends the run as diverged,
with everything up to that step kept.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rovtrack import __version__
from rovtrack._types import Array, arr
from rovtrack.config import Scenario
from rovtrack.control.mpc.condensed import Mpc, make_mpc
from rovtrack.estimation.eskf import Eskf, EskfConfig, Estimator, IdealEstimator
from rovtrack.experiment.provenance import git_commit, versions
from rovtrack.model.allocation import PseudoInverseAllocator
from rovtrack.model.discrete import DiscreteModel
from rovtrack.model.kinematics import COS_THETA_MIN, KinematicSingularityError
from rovtrack.model.plant import Plant
from rovtrack.model.sensors import Sensor
from rovtrack.model.vehicle import RovModel
from rovtrack.sim.log import SimLog


@dataclass
class ClosedLoop:
    """The components of one run, built from a scenario (no shared mutable state)."""

    scenario: Scenario
    model: RovModel
    plant: Plant
    discrete: DiscreteModel
    sensor: Sensor
    estimator: Estimator
    mpc: Mpc  # CondensedMpc or SparseMpc, by mpc.formulation
    allocator: PseudoInverseAllocator
    current: Array  # (n, 6) inertial current series
    noise: Array  # (n, 6) standard-normal measurement noise series
    ref: Array  # (n + N + 1, 6) desired pose at t_0 .. t_{n+N}


def build(scenario: Scenario) -> ClosedLoop:
    """Construct every component and draw every random series from ``scenario.seed``."""
    s = scenario
    n, dt = s.sim.n_steps, s.sim.dt
    # separate, independent streams for the current and the measurement noise
    current_ss, noise_ss = np.random.SeedSequence(s.seed).spawn(2)
    current = s.current.series(n, dt, np.random.default_rng(current_ss))
    sensor = Sensor(arr(s.noise.F))
    noise = sensor.noise_series(n, np.random.default_rng(noise_ss))
    ref = s.trajectory.pose(dt * np.arange(n + s.mpc.horizon + 1))
    model = RovModel(s.vehicle, restoring=s.plant.restoring)
    x0 = np.concatenate([arr(s.initial.eta), arr(s.initial.nu)])
    estimator: Estimator
    if isinstance(s.estimator, EskfConfig):
        xh0 = x0.copy()
        xh0[6:] = 0.0
        if s.estimator.x0 == "measurement":
            xh0[:6] = sensor.measure(x0, noise[0])
        estimator = Eskf.from_config(s.estimator, xh0)
    else:
        estimator = IdealEstimator(x0, model.nu_c_body(x0[:6], current[0]))
    return ClosedLoop(
        scenario=s,
        model=model,
        plant=Plant(model, dt, s.plant.integrator, s.plant.substeps, s.plant.dynamics),
        discrete=DiscreteModel(model, dt),
        sensor=sensor,
        estimator=estimator,
        mpc=make_mpc(s.mpc),
        allocator=PseudoInverseAllocator.from_config(s.allocation),
        current=current,
        noise=noise,
        ref=ref,
    )


def run(scenario: Scenario, progress: Callable[[int], None] | None = None) -> SimLog:
    """Simulate the closed loop of ``scenario``; never raises on numerical failure."""
    loop = build(scenario)
    return run_loop(loop, progress)


def run_loop(loop: ClosedLoop, progress: Callable[[int], None] | None = None) -> SimLog:
    s = loop.scenario
    n, dt = s.sim.n_steps, s.sim.dt
    log = SimLog.allocate(n)
    log.config, log.name, log.seed, log.dt, log.n_steps_planned = s.to_yaml(), s.name, s.seed, dt, n
    log.version, log.versions, log.git_commit = __version__, versions(), git_commit()
    x = np.concatenate([arr(s.initial.eta), arr(s.initial.nu)])
    log.x[0] = x
    log.ref[: n + 1] = loop.ref[: n + 1]
    tau_prev = np.zeros(6)
    n_done = n
    with np.errstate(all="ignore"):
        for k in range(n):
            try:
                reason = _step(loop, log, k, x, tau_prev, progress)
            except (ArithmeticError, np.linalg.LinAlgError, ValueError, RuntimeError) as exc:
                # an unforeseen numerical failure ends the run as diverged; the log is kept
                reason = f"numerical failure: {type(exc).__name__}: {exc}"
            if reason:
                n_done = k + 1
                _diverge(log, (k + 1) * dt, reason)
                break
            x, tau_prev = log.x[k + 1], log.tau[k]
    if n_done < n:
        log.truncate(n_done)
    return log


def _step(
    loop: ClosedLoop, log: SimLog, k: int, x: Array, tau_prev: Array,
    progress: Callable[[int], None] | None,
) -> str:
    """Control step k: measure, solve, allocate, integrate, estimate; logs row k and state
    k + 1. Returns the reason the run ends here, or ``""``."""
    s = loop.scenario
    dt, N = s.sim.dt, s.mpc.horizon
    est, model, mpc = loop.estimator, loop.discrete, loop.mpc
    F = loop.sensor.F
    t0 = time.perf_counter()
    y = loop.sensor.measure(x, loop.noise[k])
    xh, dh = est.x_hat, est.d_hat
    log.x_hat[k], log.d_hat[k] = xh, dh
    reason = ""
    try:
        model.update(xh, dh)
    except KinematicSingularityError:
        reason = "estimated pitch at the +-90 deg singularity"
    if reason:
        res = None
        h = np.zeros(6)
    else:
        offset = F * loop.noise[k] if mpc.noise_in_cost else None
        res = mpc.solve(model, xh, dh, tau_prev, loop.ref[k + 1 : k + 1 + N], offset)
        h = res.h
    tau = tau_prev + h
    F_p = loop.allocator.allocate(tau)
    t1 = time.perf_counter()
    log.t[k] = k * dt
    log.y[k], log.h[k], log.tau[k], log.thrust[k] = y, h, tau, F_p
    log.current[k] = loop.current[k]
    log.current_body[k] = loop.model.nu_c_body(x[:6], loop.current[k])
    if res is not None:
        log.qp_status[k], log.qp_iterations[k], log.qp_time[k] = (
            res.status, res.iterations, res.solve_time,
        )
    else:
        log.qp_status[k] = 2
    if reason:
        log.step_time[k] = t1 - t0
        return reason
    try:
        x_next = loop.plant.step(x, loop.allocator.generalised_force(F_p), loop.current[k])
    except KinematicSingularityError:
        x_next = np.full(12, np.nan)
        reason = "pitch reached the +-90 deg kinematic singularity"
    log.x[k + 1] = x_next
    t2 = time.perf_counter()
    if not reason:
        k_next = min(k + 1, len(loop.current) - 1)
        d_next = loop.model.nu_c_body(x_next[:6], loop.current[k_next])
        est.update(y, tau, model, x_next, d_next)
    t3 = time.perf_counter()
    log.step_time[k] = (t1 - t0) + (t3 - t2)
    if progress is not None:
        progress(k + 1)
    if not reason:
        reason = _check(x_next, est, loop.ref[k + 1], s.sim.divergence_error)
    return reason


def _check(x: Array, est: Estimator, ref: Array, limit: float) -> str:
    if not np.isfinite(x).all():
        return "non-finite true state"
    if not (np.isfinite(est.x_hat).all() and np.isfinite(est.d_hat).all()):
        return "non-finite estimate"
    e_est = math.hypot(est.x_hat[0] - x[0], est.x_hat[1] - x[1], est.x_hat[2] - x[2])
    if e_est > limit:
        return f"position estimate more than sim.divergence_error = {limit:g} m off the vehicle"
    if abs(math.cos(x[4])) < COS_THETA_MIN:
        return "pitch reached the +-90 deg kinematic singularity"
    err = math.hypot(x[0] - ref[0], x[1] - ref[1], x[2] - ref[2])
    if err > limit:
        return f"position error beyond sim.divergence_error = {limit:g} m"
    return ""


def _diverge(log: SimLog, t: float, reason: str) -> None:
    log.diverged, log.diverged_time, log.diverged_reason = True, t, reason
