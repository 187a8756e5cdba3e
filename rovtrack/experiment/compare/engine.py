"""Run a comparison: the runs not yet done, on the sweeps' local process pool, then its tables
and figure (docs/compare.md).

Outputs in ``DIR``:

* ``<label>/seed_<n>/log.h5``, ``metrics.csv`` (as ``rovtrack run`` writes them) and
  ``run.json`` (the run's :class:`~rovtrack.experiment.resume.Record`: key, status ``ok``,
  ``diverged`` or ``error``, wall time, worker), each written atomically. A re-run skips
  every run whose ``run.json`` holds its key (the resolved scenario and the code version,
  :func:`~rovtrack.experiment.resume.run_key`, as sweeps and ``reproduce``) and whose
  outputs exist; a run that raised is retried.
* ``runs.csv``, ``compare.csv``, ``compare.md`` (:mod:`.tables`), with two configs or more
  ``paired.csv`` and its section of ``compare.md`` (:mod:`.paired`), ``compare_error.png`` /
  ``.pdf`` (:mod:`.figures`), ``<label>/crb.json`` (:mod:`.floor`).

An interrupt stops the workers (the runs recorded are kept, a re-run computes the rest) and
propagates, before any table is written.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from rovtrack.experiment import resume
from rovtrack.experiment.compare import floor, paired, tables
from rovtrack.experiment.compare.figures import plot_compare
from rovtrack.experiment.compare.plan import ComparePlan, run_dir
from rovtrack.experiment.compare.worker import RUN_FILE, SeedTask, is_done, run_seed
from rovtrack.experiment.executors import ExecutorKind, default_workers, open_executor
from rovtrack.experiment.sweep.worker import init, warm_up
from rovtrack.sim import metrics
from rovtrack.sim.log import atomic_write, read_h5

_INIT = f"{init.__module__}:{init.__qualname__}"


@dataclass
class CompareResult:
    out_dir: Path
    n_runs: int
    computed: int = 0
    skipped: int = 0
    n_error: int = 0
    runs: pd.DataFrame = field(default_factory=pd.DataFrame)
    summary: pd.DataFrame = field(default_factory=pd.DataFrame)
    paired: pd.DataFrame = field(default_factory=pd.DataFrame)
    files: list[Path] = field(default_factory=list)


def run_compare(
    plan: ComparePlan, out_dir: str | Path, workers: int | None = None,
    console: Console | None = None,
    on_run: Callable[[str, int, resume.Record], None] | None = None,
) -> CompareResult:
    """Run what is not done, then write the tables and the figure. ``console``: where the
    progress bar goes (None: none); ``on_run(label, seed, record)`` is called in this process
    as each run completes."""
    out = Path(out_dir)
    todo: list[tuple[str, int, SeedTask]] = []
    for e in plan.entries:
        for p in e.points:
            d = run_dir(out, e, p.scenario.seed)
            if not is_done(d, p.key):
                todo.append((e.label, p.scenario.seed, SeedTask(p.key, p.scenario, str(d))))
    result = CompareResult(out, plan.n_runs, skipped=plan.n_runs - len(todo))
    out.mkdir(parents=True, exist_ok=True)
    if todo:
        warm_up()  # here, so that forked workers have it done
        n_workers = min(workers or default_workers(), len(todo))
        bar = Progress(TextColumn("[bold]compare"), BarColumn(), MofNCompleteColumn(),
                       TextColumn("[red]{task.fields[failed]} raised"), TimeRemainingColumn(),
                       console=console, disable=console is None)
        # the pool first: its workers fork before the bar starts its thread
        with open_executor(ExecutorKind.local, n_workers, None, _INIT) as pool, bar:
            bar_id = bar.add_task("compare", total=len(todo), failed=0)
            for i, outcome in pool.imap_unordered(run_seed, [t for _, _, t in todo]):
                label, seed, task = todo[i]
                if isinstance(outcome, BaseException):  # the worker died
                    rec = resume.Record(task.key, "error", f"{type(outcome).__name__}: {outcome}",
                                        {"wall_time": math.nan, "worker": ""})
                else:
                    rec = outcome
                rec = dataclasses.replace(rec, data=rec.data | {
                    "config": str(next(e.path for e in plan.entries if e.label == label)),
                    "label": label, "code_version": plan.code_version})
                resume.write(Path(task.out_dir) / RUN_FILE, rec)
                result.computed += 1
                result.n_error += rec.status == "error"
                bar.update(bar_id, advance=1, failed=result.n_error)
                if on_run is not None:
                    on_run(label, seed, rec)
    _assemble(plan, out, result)
    return result


def _assemble(plan: ComparePlan, out: Path, result: CompareResult) -> None:
    runs = tables.seed_table(plan, out)
    statuses: dict[str, dict[int, str]] = {e.label: {} for e in plan.entries}
    for label, seed, status in zip(runs["config"], runs["seed"], runs["status"], strict=True):
        statuses[str(label)][int(seed)] = str(status)
    crb = floor.floors(plan, out, statuses)
    summary = tables.summary(plan, runs, crb)
    result.runs, result.summary = runs, summary
    result.n_error = int((runs["status"] == "error").sum())
    files = [metrics.write_csv(runs, out / "runs.csv"), metrics.write_csv(summary, out / "compare.csv")]
    labels = [e.label for e in plan.entries]
    pairs = paired.table(runs, labels, plan.metrics[0], plan.fail_above)
    result.paired = pairs
    if len(labels) > 1:
        files.append(metrics.write_csv(pairs, out / "paired.csv"))
    t_start = {e.label: e.points[0].scenario.metrics.t_start for e in plan.entries}
    with atomic_write(out / "compare.md") as tmp:
        text = tables.markdown(plan, summary, t_start) + "\n".join([*paired.markdown(pairs), ""])
        tmp.write_text(text, encoding="utf-8")
    files.append(out / "compare.md")
    logs = []
    for e in plan.entries:
        mine = []
        for p in e.points:
            path = run_dir(out, e, p.scenario.seed) / "log.h5"
            if statuses[e.label].get(p.scenario.seed) in ("ok", "diverged") and path.is_file():
                mine.append(read_h5(path))
        logs.append((e.label, mine))
    files += plot_compare(logs, list(t_start.values()), out)
    result.files = files
