"""Run one scenario to its output folder: ``log.h5`` and ``metrics.csv``, both atomic.

An interrupted run (Ctrl-C, or SIGTERM through the CLI: :class:`rovtrack.sim.loop.Interrupted`)
still writes both files, for the steps completed, marked ``interrupted`` (the log's root
attribute and the metrics column), then raises :class:`RunInterrupted` with what it wrote.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rovtrack.config import Scenario
from rovtrack.sim import metrics
from rovtrack.sim.log import SimLog, write_h5
from rovtrack.sim.loop import Interrupted, run


@dataclass(frozen=True)
class RunOutput:
    log: SimLog
    metrics: dict[str, Any]
    log_path: Path | None
    metrics_path: Path


class RunInterrupted(KeyboardInterrupt):
    """The run was interrupted; ``output`` is what was written (the completed steps)."""

    def __init__(self, output: RunOutput) -> None:
        super().__init__(f"interrupted after {output.log.n} of {output.log.n_steps_planned} steps")
        self.output = output


@contextlib.contextmanager
def ignored_interrupts() -> Iterator[None]:
    """Ignore SIGINT and SIGTERM while the block runs (writing what an interrupt left: the
    run is being stopped already, a second Ctrl-C must not lose the log), then restore their
    handlers. Outside the main thread (which cannot set handlers) it does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h if h is not None else signal.SIG_DFL)


def run_to_dir(
    scenario: Scenario, out_dir: Path, progress: Callable[[int], None] | None = None,
    keep_log: bool = True,
) -> RunOutput:
    """Simulate ``scenario`` and write its log and metrics into ``out_dir``; if interrupted,
    write the completed steps and raise :class:`RunInterrupted`."""
    try:
        log = run(scenario, progress)
    except Interrupted as exc:
        with ignored_interrupts():  # a second Ctrl-C must not lose the first one's log
            output = _write(exc.log, scenario, out_dir, keep_log)
        raise RunInterrupted(output) from None
    return _write(log, scenario, out_dir, keep_log)


def _write(log: SimLog, scenario: Scenario, out_dir: Path, keep_log: bool) -> RunOutput:
    row = metrics.compute(log, scenario.metrics.t_start)
    out_dir.mkdir(parents=True, exist_ok=True)
    log_path = write_h5(log, out_dir / "log.h5") if keep_log else None
    metrics_path = metrics.write_csv(metrics.to_frame([row]), out_dir / "metrics.csv")
    return RunOutput(log, row, log_path, metrics_path)
