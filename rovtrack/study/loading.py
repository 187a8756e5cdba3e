"""The report's input: what exists of each run folder, and metrics over a window of a run.

Reads ``<results>/<scenario>/log.h5`` and ``metrics.csv`` of the twelve paper scenarios,
the six honest variants (see :mod:`rovtrack.study.reproduce`) and the twelve tuned runs
``tuned_<stem>`` (configs/tuned/). **Partial results:** a missing or unreadable file becomes
a note of its :class:`Run`, never an error; the metrics are recomputed from ``log.h5`` when
``metrics.csv`` is missing.

**Windows.** A run's metrics cover the scenario's ``metrics.t_start`` (0 s in the paper
scenarios: the whole run) up to the last state; for a diverged run, up to the divergence.
The tuned tables add the window ``t >= TUNED_WINDOW`` (:func:`window_metrics`), computed from the log.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml

from rovtrack._types import Array
from rovtrack.config import ConfigError, Scenario, scenario_from_dict
from rovtrack.sim.log import SimLog, read_h5
from rovtrack.sim.metrics import compute as compute_metrics
from rovtrack.study.catalogue import HONEST_SUFFIX, PAPER_SCENARIOS, TUNED_PREFIX

#: start of the "after the transient" window of the tuned tables [s] (docs/tuned.md)
TUNED_WINDOW = 30.0


@dataclass
class Run:
    """What exists of one scenario's results."""

    name: str
    log: SimLog | None = None
    metrics: dict[str, Any] | None = None
    scenario: Scenario | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def diverged(self) -> bool:
        if self.log is not None:
            return self.log.diverged
        return bool(self.metrics and int(self.metrics.get("diverged", 0)))

    @property
    def diverged_time(self) -> float:
        if self.log is not None:
            return self.log.diverged_time
        return float(self.metrics["diverged_time"]) if self.metrics else math.nan


def expected_runs() -> list[str]:
    """The twelve paper scenarios and the honest variants of the six noisy ones."""
    out: list[str] = []
    for name in PAPER_SCENARIOS:
        out.append(name)
        if not name.endswith("_clean"):
            out.append(name + HONEST_SUFFIX)
    return out


def expected_tuned_runs() -> list[str]:
    """``tuned_<stem>`` for the twelve paper stems (configs/tuned/<stem>.yaml)."""
    return [TUNED_PREFIX + n for n in PAPER_SCENARIOS]


def load_run(folder: Path, name: str) -> Run:
    """Read ``folder/log.h5`` and ``folder/metrics.csv``; problems become notes, not errors."""
    run = Run(name)
    log_path, csv_path = folder / "log.h5", folder / "metrics.csv"
    if log_path.is_file():
        try:
            run.log = read_h5(log_path)
        except Exception as exc:  # a damaged file must not stop the report
            run.notes.append(f"{log_path} unreadable ({type(exc).__name__}: {exc})")
    else:
        run.notes.append(f"{log_path} missing")
    if csv_path.is_file():
        try:
            rows = pd.read_csv(csv_path).to_dict("records")
            if not rows:
                raise ValueError("no rows")
            run.metrics = {str(k): v for k, v in rows[0].items()}
        except Exception as exc:
            run.notes.append(f"{csv_path} unreadable ({type(exc).__name__}: {exc})")
    else:
        run.notes.append(f"{csv_path} missing")
    if run.log is not None:
        try:
            run.scenario = scenario_from_dict(yaml.safe_load(run.log.config), str(log_path))
        except (ConfigError, yaml.YAMLError, TypeError) as exc:
            run.notes.append(f"{log_path}: stored config not usable ({exc})")
        if run.metrics is None:
            t_start = run.scenario.metrics.t_start if run.scenario else 0.0
            run.metrics = compute_metrics(run.log, t_start)
            run.notes.append("metrics recomputed from log.h5")
    return run


def load_runs(results: Path, names: Iterable[str]) -> dict[str, Run]:
    return {n: load_run(results / n, n) for n in names}


def usable(run: Run | None) -> bool:
    """Has the run a log or metrics (anything a table or figure can use)?"""
    return run is not None and (run.log is not None or run.metrics is not None)


def as_float(v: Any) -> float:
    """``float(v)``, NaN for anything that is not a number (a missing metric)."""
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def window_metrics(run: Run, t_start: float) -> dict[str, Any]:
    """Metrics over ``t >= t_start``: from the log, else from metrics.csv if its window is it."""
    if run.log is not None:
        return compute_metrics(run.log, t_start)
    if run.metrics is not None and math.isclose(as_float(run.metrics.get("t_start")), t_start):
        return run.metrics
    return {}


def estimate_errors(log: SimLog) -> tuple[Array, Array, Array, Array]:
    """``(t, |d_hat_1:3|, |nu_c|, |p_hat - p|)`` at the control instants of ``log``: the
    estimator's current estimate, the true body-frame current, the position estimation error."""
    d_est = np.linalg.norm(log.d_hat[:, :3], axis=1)
    d_true = np.linalg.norm(log.current_body[:, :3], axis=1)
    e_pos = np.linalg.norm(log.x_hat[:, :3] - log.x[: log.n, :3], axis=1)
    return log.t, d_est, d_true, e_pos


def planned_duration(run: Run) -> float:
    """The planned length of the run [s] (also past a divergence)."""
    if run.scenario is not None:
        return run.scenario.sim.duration
    assert run.log is not None
    return run.log.n_steps_planned * run.log.dt
