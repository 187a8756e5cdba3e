"""What a worker process runs for a sweep: one point, from its validated scenario.

Kept apart from :mod:`.engine` so that a worker loads only what a run needs (the simulation,
its metrics and the HDF5 writer: no pandas, rich or matplotlib). Everything is imported once,
when a worker loads this module (a forked worker has it from its parent already);
:func:`init`, the local pool's initializer, also limits BLAS to one thread and fills the
per-process caches of what every log records (versions, git commit). A task carries the
:class:`~rovtrack.config.Scenario` the plan validated, pickled: nothing is parsed or
validated again in the worker.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from dataclasses import dataclass
from typing import Any

import numpy as np

from rovtrack.config import Scenario
from rovtrack.experiment import provenance, resume
from rovtrack.experiment.executors import limit_threads
from rovtrack.sim import loop, metrics
from rovtrack.sim.log import write_h5


@dataclass(frozen=True)
class PointTask:
    """What a worker needs for one point (picklable)."""

    key: str
    scenario: Scenario
    log_path: str | None = None


def warm_up() -> None:
    """Fill this process's caches of what :func:`rovtrack.sim.loop.run` records in every log
    (package versions, the git commit: two ``git`` calls), so that no run pays for them."""
    provenance.versions()
    provenance.git_commit()


def init() -> None:
    """The local pool's worker initializer: one BLAS thread, the caches filled."""
    limit_threads()
    warm_up()


def _plain(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def run_point(task: PointTask) -> resume.Record:
    """Run one point in a worker; never raises: an exception becomes status ``error``."""
    limit_threads()  # once per process (a no-op after the initializer; Dask has none)
    t0 = time.perf_counter()
    row: dict[str, Any] = {}
    try:
        log = loop.run(task.scenario)
        row = {k: _plain(v) for k, v in metrics.compute(log, task.scenario.metrics.t_start).items()}
        if task.log_path is not None:
            write_h5(log, task.log_path)
        status, error = ("diverged", log.diverged_reason) if log.diverged else ("ok", "")
    except Exception as exc:
        status = "error"
        error = f"{type(exc).__name__}: {exc}\n" + traceback.format_exc(limit=-3)
    return resume.Record(task.key, status, error, {
        "metrics": row,
        "wall_time": time.perf_counter() - t0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    })
