"""Run a sweep: the points not yet done, on local processes or Dask, then its tables and figure.

Outputs in the sweep's folder ``DIR``:

* ``points/<key>.json``: one record per point (:class:`rovtrack.experiment.resume.Record`),
  written atomically by this process as the point completes; ``key`` is the point's
  :func:`~rovtrack.experiment.resume.run_key` (resolved scenario and code version). A re-run
  skips the points that are done (:func:`rovtrack.experiment.resume.is_done`): those that
  raised (status ``error``) are retried, and with ``keep_logs`` also those whose log is
  missing. ``status`` is ``ok``, ``diverged`` (metrics of the run up to the divergence,
  ``error`` gives the reason) or ``error`` (the exception; no metrics); the record also holds
  ``metrics``, ``params``, ``config`` (resolved YAML), ``code_version``, ``wall_time`` [s] and
  ``worker``.
* ``metrics.csv``, ``metrics.parquet`` and ``summary.csv``: see :mod:`.tables`.
* ``err_mean.png``: see :mod:`.figures`.
* ``sweep.json``: the sweep as resolved (source, spec, code version, point keys).
* ``runs/<key>/log.h5`` only with ``keep_logs`` (needs a file system shared with remote
  Dask workers); ``key`` is the ``point`` column of ``metrics.csv``.

The points run in :mod:`.worker` (:func:`~.worker.run_point`, one validated scenario each);
the local executor's pool is started once per sweep, before the progress bar, with
:func:`.worker.init` as its initializer.

An interrupt (KeyboardInterrupt: Ctrl-C, or SIGTERM through the CLI) stops the workers; the
records of the points that completed are kept, the tables are written from them and
:class:`SweepInterrupted` is raised with the result (a re-run computes the rest).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from rovtrack.experiment import resume
from rovtrack.experiment.executors import ExecutorKind, default_workers, open_executor
from rovtrack.experiment.sweep.figures import plot_metric
from rovtrack.experiment.sweep.spec import SweepPlan
from rovtrack.experiment.sweep.tables import (
    MAIN_METRIC,
    build_table,
    failure,
    record_path,
    summarise,
)
from rovtrack.experiment.sweep.worker import PointTask, init, run_point, warm_up
from rovtrack.sim import metrics
from rovtrack.sim.log import atomic_write

#: the local pool's initializer, by name
_INIT = f"{init.__module__}:{init.__qualname__}"


class SweepInterrupted(KeyboardInterrupt):
    """The sweep was interrupted; ``result`` holds what completed (its tables written)."""

    def __init__(self, result: SweepResult) -> None:
        super().__init__(f"interrupted after {result.computed} computed points")
        self.result = result


@dataclass
class SweepResult:
    out_dir: Path
    n_points: int
    computed: int = 0
    skipped: int = 0
    n_ok: int = 0
    n_diverged: int = 0
    n_attitude_lost: int = 0  # of the n_ok
    n_error: int = 0
    table: pd.DataFrame = field(default_factory=pd.DataFrame)
    summary: pd.DataFrame = field(default_factory=pd.DataFrame)
    files: dict[str, Path] = field(default_factory=dict)


def run_sweep(
    sweep: SweepPlan,
    out_dir: str | Path,
    executor: ExecutorKind = ExecutorKind.local,
    workers: int | None = None,
    scheduler: str | None = None,
    keep_logs: bool = False,
    console: Console | None = None,
    on_point: Callable[[resume.Record], None] | None = None,
) -> SweepResult:
    """Run the points of ``sweep`` not yet done in ``out_dir``, then write the tables.

    ``console``: where the progress bar goes (None: no bar). ``on_point`` is called in this
    process with each record as it is written.
    """
    out = Path(out_dir)
    tasks: dict[str, PointTask] = {}
    for p in sweep.points:
        if p.key in tasks:
            continue
        log_path = out / "runs" / p.key / "log.h5"
        if resume.is_done(record_path(out, p.key), p.key, [log_path] if keep_logs else []):
            continue
        tasks[p.key] = PointTask(p.key, p.scenario, str(log_path) if keep_logs else None)
    n_unique = len({p.key for p in sweep.points})
    result = SweepResult(out, len(sweep.points), skipped=n_unique - len(tasks))
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(out / "sweep.json") as tmp:
        tmp.write_text(json.dumps(_manifest(sweep, executor), indent=1))
    by_key = {p.key: p for p in sweep.points}
    if tasks:
        todo = list(tasks.values())
        n_workers = min(workers or default_workers(), len(todo))
        warm_up()  # here, so that forked workers have it done
        bar = _progress(console)
        keep = _keep_on_interrupt(sweep, out, result)
        with keep, open_executor(executor, n_workers, scheduler, _INIT) as pool, bar:
            task_id = bar.add_task("sweep", total=len(todo), failed=0)
            failed = 0
            for i, outcome in pool.imap_unordered(run_point, todo):
                t = todo[i]
                if isinstance(outcome, BaseException):
                    rec = resume.Record(t.key, "error", f"{type(outcome).__name__}: {outcome}",
                                        {"metrics": {}, "wall_time": math.nan, "worker": ""})
                else:
                    rec = outcome
                p = by_key[t.key]
                rec = dataclasses.replace(rec, data=rec.data | {
                    "params": p.params, "code_version": sweep.code_version,
                    "config": p.config,
                })
                resume.write(record_path(out, t.key), rec)
                result.computed += 1
                failed += rec.status == "error"  # a diverged run is a result, not a failure
                bar.update(task_id, advance=1, failed=failed)
                if on_point is not None:
                    on_point(rec)
    _assemble(sweep, out, result)
    return result


@contextlib.contextmanager
def _keep_on_interrupt(sweep: SweepPlan, out: Path, result: SweepResult) -> Iterator[None]:
    """On an interrupt (the pool already stopped): the tables of the points recorded so far,
    then :class:`SweepInterrupted`."""
    try:
        yield
    except KeyboardInterrupt:
        with contextlib.suppress(Exception):  # the records are kept; a re-run rebuilds the tables
            _assemble(sweep, out, result)
        raise SweepInterrupted(result) from None


def _progress(console: Console | None) -> Progress:
    return Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
        TextColumn("[red]{task.fields[failed]} failed"), TimeElapsedColumn(),
        TextColumn("ETA"), TimeRemainingColumn(),
        console=console, disable=console is None, transient=False,
    )


def _manifest(sweep: SweepPlan, executor: ExecutorKind) -> dict[str, Any]:
    return {
        "source": sweep.source,
        "spec": sweep.spec.model_dump(mode="json"),
        "code_version": sweep.code_version,
        "executor": ExecutorKind(executor).value,
        "points": [{"key": p.key, "params": p.params} for p in sweep.points],
    }


def _assemble(sweep: SweepPlan, out: Path, result: SweepResult) -> None:
    table = build_table(sweep, out)
    summary = summarise(table, sweep.params)
    result.table, result.summary = table, summary
    status = table["status"].value_counts()
    result.n_ok = int(status.get("ok", 0))
    result.n_diverged = int(status.get("diverged", 0))
    result.n_error = int(status.get("error", 0))
    result.n_attitude_lost = int((failure(table) == "attitude lost").sum())
    files = result.files
    files["metrics"] = metrics.write_csv(table, out / "metrics.csv")
    files["summary"] = metrics.write_csv(summary, out / "summary.csv")
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        pass
    else:
        with atomic_write(out / "metrics.parquet") as tmp:
            table.to_parquet(tmp, index=False)
        files["parquet"] = out / "metrics.parquet"
    files["figure"] = plot_metric(table, summary, sweep.params, out / f"{MAIN_METRIC}.png")
