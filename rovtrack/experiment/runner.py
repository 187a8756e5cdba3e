"""Run one scenario to its output folder: ``log.h5`` and ``metrics.csv``, both atomic."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rovtrack.config import Scenario
from rovtrack.sim import metrics
from rovtrack.sim.log import SimLog, write_h5
from rovtrack.sim.loop import run


@dataclass(frozen=True)
class RunOutput:
    log: SimLog
    metrics: dict[str, Any]
    log_path: Path | None
    metrics_path: Path


def run_to_dir(
    scenario: Scenario, out_dir: Path, progress: Callable[[int], None] | None = None,
    keep_log: bool = True,
) -> RunOutput:
    """Simulate ``scenario`` and write its log and metrics into ``out_dir``."""
    log = run(scenario, progress)
    row = metrics.compute(log, scenario.metrics.t_start)
    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = write_h5(log, out_dir / "log.h5") if keep_log else None
    metrics_path = metrics.write_csv(metrics.to_frame([row]), out_dir / "metrics.csv")
    return RunOutput(log, row, log_path, metrics_path)
