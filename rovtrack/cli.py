"""The ``rovtrack`` command line: thin typer commands that delegate and map errors to exit codes.

Exit codes: 0 success, 2 invalid input (config, overrides, arguments, an output folder that
cannot be written: checked before anything runs), 130 interrupted (Ctrl-C or SIGTERM: what
completed is written, marked ``interrupted``), 1 anything else.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

from rovtrack._version import __version__
from rovtrack.cli_summaries import compare_summary, run_summary, sweep_summary
from rovtrack.cli_support import (
    check_out_dir,
    console,
    err_console,
    error,
    exit_interrupted,
    fail_config,
    interruptible,
    print_warnings,
)
from rovtrack.config import ConfigError, load_scenario
from rovtrack.experiment.executors import ExecutorKind

if TYPE_CHECKING:
    from rovtrack.sim.log import SimLog

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Reproducible ESKF-based MPC trajectory-tracking experiments for ROVs.",
)

ConfigArg = Annotated[Path, typer.Argument(help="scenario YAML file", show_default=False)]
SetOpt = Annotated[
    list[str] | None,
    typer.Option("--set", help="override a config field, e.g. --set mpc.horizon=20 (repeatable)"),
]


def _version(value: bool) -> None:
    if value:
        console.print(f"rovtrack {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="print the version")
    ] = False,
) -> None:
    """rovtrack: run, validate and report closed-loop ROV tracking experiments."""


@app.command()
def validate(config: ConfigArg, set_: SetOpt = None) -> None:
    """Check a scenario file (and overrides) without running anything."""
    try:
        s = load_scenario(config, set_ or [])
    except ConfigError as exc:
        raise fail_config(exc) from None
    print_warnings(config, s)
    console.print(f"{config}: valid ({s.name}: {s.sim.n_steps} steps of {s.sim.dt} s)")


@app.command("run")
def run_cmd(
    config: ConfigArg,
    out: Annotated[
        Path | None, typer.Option(help="output folder (default: results/<config stem>/)")
    ] = None,
    set_: SetOpt = None,
    quiet: Annotated[bool, typer.Option(help="no progress bar or summary")] = False,
    seeds: Annotated[
        str | None,
        typer.Option(help="Monte Carlo: run these seeds (A:B = A..B-1, or a,b,c) in parallel; "
                     "writes one metrics row per seed and summary.csv (diverged and "
                     "attitude-lost seeds counted apart; of the rest: mean with bootstrap "
                     "95 % CI, median, IQR, worst seed) "
                     "(default folder: results/<config stem>_seeds/)"),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(min=1, help="worker processes for --seeds (default: usable CPUs)")
    ] = None,
    keep_logs: Annotated[
        bool, typer.Option(help="with --seeds: also write every seed's log, OUT/runs/<point>/log.h5")
    ] = False,
) -> None:
    """Run one scenario: writes log.h5 and metrics.csv, prints a summary.

    Interrupted (Ctrl-C, SIGTERM): writes the steps completed, marked interrupted; exit 130.
    """
    with interruptible():
        _run(config, out, set_ or [], quiet, seeds, workers, keep_logs)


def _run(
    config: Path, out: Path | None, set_: list[str], quiet: bool, seeds: str | None,
    workers: int | None, keep_logs: bool,
) -> None:
    from rovtrack.experiment.runner import RunInterrupted, run_to_dir

    if seeds is not None:
        _monte_carlo(config, seeds, set_ or [], out, workers, quiet, keep_logs)
        return
    if keep_logs:
        raise error("--keep-logs needs --seeds (a single run always writes its log.h5)")
    try:
        scenario = load_scenario(config, set_)
    except ConfigError as exc:
        raise fail_config(exc) from None
    print_warnings(config, scenario)
    out_dir = check_out_dir(out if out is not None else Path("results") / config.stem)
    n = scenario.sim.n_steps
    try:
        if quiet:
            result = run_to_dir(scenario, out_dir)
        else:
            err_console.print(f"running {scenario.name}: {n} steps of {scenario.sim.dt:g} s",
                              highlight=False, markup=False)
            with Progress(
                TextColumn("[bold]{task.description}"), BarColumn(),
                TextColumn("{task.completed}/{task.total}"), TimeRemainingColumn(),
                console=err_console, transient=True,
            ) as bar:
                task = bar.add_task(escape(scenario.name), total=n)
                result = run_to_dir(scenario, out_dir, progress=lambda k: bar.update(task, completed=k))
    except RunInterrupted as exc:
        o = exc.output
        raise exit_interrupted(
            f"interrupted at t = {o.log.n * scenario.sim.dt:g} s after {o.log.n} of {n} steps: "
            f"wrote {o.log_path} and {o.metrics_path} (marked interrupted)"
        ) from None
    except KeyboardInterrupt:
        raise exit_interrupted("interrupted before the first step: nothing written") from None
    except OSError as exc:  # the folder was checked; e.g. the disk filled up during the run
        raise error(f"could not write the results to {out_dir}: {exc}", code=1) from None
    if not quiet:
        run_summary(result.metrics, result.log.qp_status, result.log.diverged_reason)
        console.print(f"wrote {result.log_path} and {result.metrics_path}")


@app.command()
def plot(
    runs: Annotated[
        list[Path],
        typer.Argument(help="run folders (with log.h5) or log.h5 files; several are drawn together",
                       show_default=False),
    ],
    out: Annotated[
        Path | None,
        typer.Option(help="output folder (default: the run folder; for several runs the folder "
                     "that holds them all)"),
    ] = None,
) -> None:
    """Draw one run (path, errors, attitude, current estimate, forces, increments and their
    bounds) into run.png/.pdf; several runs together (3-D paths overlaid, error norm per run
    and, from 3 runs, their median and 10-90 % band) into runs.png/.pdf."""
    from rovtrack.experiment.plots import plot_run, plot_runs
    from rovtrack.sim.log import read_h5

    paths = [r / "log.h5" if r.is_dir() else r for r in runs]
    logs = []
    for path in paths:
        try:
            logs.append(read_h5(path))
        except (OSError, KeyError) as exc:
            raise error(f"{path}: not a readable rovtrack log ({exc})") from None
    if out is not None:
        out_dir = out
    elif len(paths) == 1:
        out_dir = paths[0].parent
    else:
        out_dir = Path(os.path.commonpath([p.parent.resolve() for p in paths]))
    out_dir = check_out_dir(out_dir)
    with interruptible():
        if len(logs) == 1:
            written = plot_run(logs[0], out_dir)
        else:
            written = plot_runs(list(zip(_run_labels(paths, logs), logs, strict=True)), out_dir)
        for p in written:
            console.print(f"wrote {p}")


def _run_labels(paths: list[Path], logs: list[SimLog]) -> list[str]:
    """A distinct legend label per run: its name, with its seed, else its folder."""
    names = [lg.name or p.parent.name for p, lg in zip(paths, logs, strict=True)]
    if len(set(names)) < len(names):
        names = [f"{n} (seed {lg.seed})" for n, lg in zip(names, logs, strict=True)]
    if len(set(names)) < len(names):
        names = [str(p.parent) for p in paths]
    return names


def _monte_carlo(
    config: Path, seeds: str, set_: list[str], out: Path | None, workers: int | None, quiet: bool,
    keep_logs: bool,
) -> None:
    from rovtrack.experiment.sweep.engine import SweepInterrupted, run_sweep
    from rovtrack.experiment.sweep.spec import monte_carlo_plan, parse_seeds

    try:
        plan = monte_carlo_plan(config, parse_seeds(seeds), set_)
    except ConfigError as exc:
        raise fail_config(exc) from None
    # beside, not inside, the single run's folder: its metrics.csv has one row per seed
    out_dir = check_out_dir(out if out is not None else Path("results") / f"{config.stem}_seeds")
    try:
        result = run_sweep(plan, out_dir, workers=workers, keep_logs=keep_logs,
                           console=None if quiet else err_console)
    except SweepInterrupted as exc:
        raise _sweep_interrupted(exc) from None
    if not quiet:
        sweep_summary(result, ("err_mean", "err_rms", "rms_axis_mean", "err_max"))
    raise typer.Exit(code=1 if result.n_error else 0)


@app.command("sweep")
def sweep_cmd(
    sweep_file: Annotated[Path, typer.Argument(help="sweep YAML file (base + grid)", show_default=False)],
    out: Annotated[
        Path | None, typer.Option(help="output folder (default: results/sweeps/<sweep stem>/)")
    ] = None,
    executor: Annotated[ExecutorKind, typer.Option(help="where the runs execute")] = ExecutorKind.local,
    scheduler: Annotated[
        str | None,
        typer.Option(help="Dask scheduler address, e.g. tcp://host:8786 (default: a LocalCluster)"),
    ] = None,
    workers: Annotated[
        int | None,
        typer.Option(min=1, help="worker processes, local or in the LocalCluster (default: usable CPUs)"),
    ] = None,
    keep_logs: Annotated[bool, typer.Option(help="also write runs/<point>/log.h5 per run")] = False,
    quiet: Annotated[bool, typer.Option(help="no progress bar or summary")] = False,
) -> None:
    """Run every combination of a grid of overrides over a base scenario (resumable).

    Exit code 1 if any point raised (recorded in its row; re-running retries it); 130 if
    interrupted (the points that completed are kept and tabled; re-running resumes).
    """
    with interruptible():
        _sweep(sweep_file, out, executor, scheduler, workers, keep_logs, quiet)


def _sweep(
    sweep_file: Path, out: Path | None, executor: ExecutorKind, scheduler: str | None,
    workers: int | None, keep_logs: bool, quiet: bool,
) -> None:
    from rovtrack.experiment.sweep.engine import SweepInterrupted, run_sweep
    from rovtrack.experiment.sweep.spec import load_sweep
    from rovtrack.experiment.sweep.tables import MAIN_METRIC

    if scheduler is not None and executor is not ExecutorKind.dask:
        err_console.print("[red]error:[/red] --scheduler needs --executor dask", highlight=False)
        raise typer.Exit(code=2)
    try:
        plan = load_sweep(sweep_file)
    except ConfigError as exc:
        raise fail_config(exc) from None
    out_dir = check_out_dir(out if out is not None else Path("results") / "sweeps" / sweep_file.stem)
    try:
        result = run_sweep(
            plan, out_dir, executor=executor, workers=workers, scheduler=scheduler,
            keep_logs=keep_logs, console=None if quiet else err_console,
        )
    except SweepInterrupted as exc:
        raise _sweep_interrupted(exc) from None
    except (OSError, TimeoutError) as exc:  # e.g. no Dask scheduler at --scheduler
        where = f" (scheduler {scheduler})" if scheduler else ""
        err_console.print(f"[red]error:[/red] the executor failed{escape(where)}: "
                          f"{type(exc).__name__}: {escape(str(exc))}", highlight=False)
        raise typer.Exit(code=1) from None
    if not quiet:
        sweep_summary(result, (MAIN_METRIC,))
    raise typer.Exit(code=1 if result.n_error else 0)


def _sweep_interrupted(exc: object) -> typer.Exit:
    from rovtrack.experiment.sweep.engine import SweepInterrupted

    assert isinstance(exc, SweepInterrupted)
    r = exc.result
    done = r.skipped + r.computed
    tables = ", ".join(str(p) for p in r.files.values()) or "no tables"
    return exit_interrupted(
        f"interrupted: {r.computed} points computed now, {done} done in all; records kept in "
        f"{r.out_dir / 'points'}, wrote {tables}; re-run the same command to resume"
    )


@app.command("compare")
def compare_cmd(
    configs: Annotated[list[Path], typer.Argument(help="scenario YAML files", show_default=False)],
    seeds: Annotated[
        str, typer.Option(help="seeds of every config: A:B = A..B-1 (half open), N, or a,b,c")
    ] = "100:120",
    set_: SetOpt = None,
    out: Annotated[
        Path | None, typer.Option(help="output folder (default: results/compare/<labels>/)")
    ] = None,
    jobs: Annotated[int | None, typer.Option(min=1, help="worker processes (default: usable CPUs)")] = None,
    t_start: Annotated[
        float | None,
        typer.Option(help="metrics window t >= S seconds (= --set metrics.t_start=S; default: "
                     "each config's own)"),
    ] = None,
    metric: Annotated[
        list[str] | None,
        typer.Option(help="metric to table (repeatable; default: err_mean, err_rms, err_max, "
                     "est_err_mean)"),
    ] = None,
    fail_above: Annotated[float | None, typer.Option(
        help="paired table: a run also fails if its first --metric is above this (e.g. 0.15 m)")] = None,
    quiet: Annotated[bool, typer.Option(help="no progress bar or table")] = False,
) -> None:
    """Run several configs over the same seeds (resumable) and table them side by side:
    OUT/compare.csv (long), compare.md, compare_error.png/.pdf, and each config against the
    first seed by seed: paired.csv (docs/compare.md). Exit 1 if a run raised (counted in its
    row; a re-run retries it)."""
    from rovtrack.experiment.compare.engine import run_compare
    from rovtrack.experiment.compare.plan import DEFAULT_METRICS, build_plan, parse_compare_seeds

    with interruptible():
        try:
            plan = build_plan(configs, parse_compare_seeds(seeds), set_ or [], t_start,
                              metric or DEFAULT_METRICS, fail_above=fail_above)
        except ConfigError as exc:
            raise fail_config(exc) from None
        labels = "_vs_".join(e.label for e in plan.entries)[:120]
        out_dir = check_out_dir(out if out is not None else Path("results") / "compare" / labels)
        try:
            result = run_compare(plan, out_dir, jobs, None if quiet else err_console)
        except KeyboardInterrupt:
            raise exit_interrupted(f"interrupted: the runs completed are kept in {out_dir} "
                                   "(no tables); re-run the same command to resume") from None
        if not quiet:
            compare_summary(result)
    raise typer.Exit(code=1 if result.n_error else 0)


@app.command("reproduce")
def reproduce_cmd(
    configs: Annotated[Path, typer.Option(help="folder of the paper scenarios")] = Path("configs"),
    results: Annotated[Path, typer.Option(help="results folder (one sub-folder per run)")] = Path(
        "results"
    ),
    jobs: Annotated[
        int | None, typer.Option(help="worker processes (default: one per core)", min=1)
    ] = None,
    force: Annotated[bool, typer.Option(help="re-run even if config and code are unchanged")] = False,
    set_: SetOpt = None,
    report: Annotated[bool, typer.Option(help="build the report afterwards")] = True,
    tuned: Annotated[
        bool, typer.Option(help="also run the 12 tuned scenarios CONFIGS/tuned/ (not the paper's settings)")
    ] = True,
    monte_carlo: Annotated[
        bool, typer.Option(help="also run the Monte Carlo groups (paper literal, honest, tuned, "
                           "improved, ideal estimator: study/catalogue.py MC_GROUPS) into RESULTS/mc/, "
                           "the improved files once and the examples CONFIGS/examples/ once each")
    ] = True,
    mc_seeds: Annotated[
        str | None, typer.Option(help="seeds of every Monte Carlo group (A:B or a,b,c; default: "
                                 "each group's, 100:120)")
    ] = None,
) -> None:
    """Run the 12 paper scenarios + 6 honest variants (+ the 12 tuned scenarios as
    tuned_<stem>, the improved files once as improved_<stem>, the examples CONFIGS/examples/ once
    as examples_<stem>) in parallel, then every Monte
    Carlo group over its seeds (RESULTS/mc/<group>/<stem>/; unchanged runs and seeds are
    skipped), then build the report. Exit 1 if a run failed; 130 if interrupted (the finished
    runs are kept, the report is built from what exists, a re-run resumes)."""
    from rovtrack.experiment.sweep.spec import parse_seeds
    from rovtrack.study.reproduce import (
        JobResult,
        McResult,
        example_jobs,
        mc_jobs,
        paper_jobs,
        reproduce,
        run_monte_carlo,
        single_jobs,
        tuned_jobs,
    )

    done: list[JobResult] = []

    def show(r: JobResult) -> None:
        done.append(r)
        extra = f", diverged at t = {r.diverged_time:g} s" if r.diverged_time is not None else ""
        note = f" ({r.seconds:.1f} s{extra})" if r.status == "ran" else f" ({r.message})"
        console.print(f"{r.status:>7} {r.name}{note}", highlight=False, markup=False)

    mc_done: list[McResult] = []

    def show_mc(r: McResult) -> None:
        mc_done.append(r)
        counts = (f"{r.runs} seeds, {r.computed} ran, {r.diverged} diverged, "
                  f"{r.attitude_lost} attitude lost" if r.status != "failed" or r.runs else "")
        note = "; ".join(x for x in (counts, f"{r.seconds:.1f} s" if r.computed else "", r.message) if x)
        console.print(f"{r.status:>7} {r.name} ({note})", highlight=False, markup=False)

    with interruptible():
        check_out_dir(results, "results folder")
        try:
            seeds = parse_seeds(mc_seeds) if mc_seeds is not None else None
        except ConfigError as exc:
            raise fail_config(exc) from None
        t0 = time.perf_counter()
        job_list = paper_jobs(configs, set_ or [])
        if tuned:
            job_list += tuned_jobs(configs / "tuned", set_ or [])
        if monte_carlo:
            job_list += single_jobs(configs, overrides=set_ or [])
            job_list += example_jobs(configs, set_ or [])
        interrupted = False
        try:
            reproduce(job_list, results, jobs, force, show)
            if monte_carlo:
                run_monte_carlo(mc_jobs(configs, overrides=set_ or [], seeds=seeds), results, jobs,
                                force, show_mc)
        except KeyboardInterrupt:
            interrupted = True
        failed = [r for r in done if r.status == "failed"]
        mc_failed = [r for r in mc_done if r.status == "failed"]
        summary = (
            f"{len(done)} runs: {sum(r.status == 'ran' for r in done)} ran, "
            f"{sum(r.status == 'skipped' for r in done)} skipped, {len(failed)} failed"
        )
        if interrupted:
            summary += f", {sum(r.status == 'interrupted' for r in done)} interrupted"
        if monte_carlo:
            summary += (f"; Monte Carlo: {len(mc_done)} scenarios, "
                        f"{sum(r.computed for r in mc_done)} seeds ran, {len(mc_failed)} failed")
        console.print(summary + f"; {time.perf_counter() - t0:.0f} s", highlight=False)
        if report:
            _build_report(results, None, configs)
        if interrupted:
            raise exit_interrupted(f"interrupted: the finished runs are kept in {results}; "
                               "re-run the same command to resume")
    raise typer.Exit(code=1 if failed or mc_failed else 0)


@app.command("report")
def report_cmd(
    results: Annotated[Path, typer.Argument(help="results folder")] = Path("results"),
    out: Annotated[Path | None, typer.Option(help="output folder (default: RESULTS/report/)")] = None,
    configs: Annotated[
        Path, typer.Option(help="scenario folder (feasibility check when no run has a config)")
    ] = Path("configs"),
) -> None:
    """Figures 4-13, Table 2, the sine table, the feasibility check, the tuned-scenario
    tables and figures and report.md from the run folders. Builds what exists and lists what
    is missing; exit 1 if no run was found."""
    with interruptible():
        if out is not None:
            check_out_dir(out)
        elif results.is_dir():  # otherwise there is nothing to report (exit 1 below)
            check_out_dir(results / "report")
        ok = _build_report(results, out, configs)
    raise typer.Exit(code=0 if ok else 1)


def _build_report(results: Path, out: Path | None, configs: Path) -> bool:
    from rovtrack.study.build import build

    try:
        res = build(results, out, configs)
    except Exception as exc:  # the report must never end in a traceback
        err_console.print(f"[red]error:[/red] report failed: {type(exc).__name__}: {escape(str(exc))}")
        return False
    if res.missing:
        err_console.print(f"missing ({len(res.missing)}): {', '.join(res.missing)}",
                          highlight=False, markup=False)
    for p in res.problems:
        err_console.print(f"  {p}", highlight=False, markup=False)
    if not res.built:
        err_console.print(f"[red]error:[/red] no run found in {results}: nothing to report "
                          "(run `make reproduce` or `rovtrack reproduce`)")
        return False
    console.print(f"report: {len(res.found)} runs, {len(res.written)} files in {res.out} "
                  f"(open {res.out / 'report.md'})", highlight=False)
    return True


def run() -> None:  # pragma: no cover
    app()


# --- exports and editor support (rovtrack.sim.export, rovtrack.config.schema) ----------------------


@app.command("export")
def export_cmd(
    run: Annotated[
        Path, typer.Argument(help="a run folder (with log.h5) or a log.h5 file", show_default=False)
    ],
    format_: Annotated[
        str | None,
        typer.Option("--format", help="parquet | csv | mat (default: from the suffix of --out)"),
    ] = None,
    out: Annotated[Path | None, typer.Option(help="output file (default: RUN/log.<ext>)")] = None,
) -> None:
    """Write a run's log as one tidy table (a row per step: Parquet, or CSV + .meta.json) or a
    MATLAB struct (.mat), with its provenance (config, seed, versions, commit, divergence)."""
    from rovtrack.sim.export import ExportError, MissingDependency, export

    try:
        written = export(run, format_, out)
    except ExportError as exc:
        raise error(str(exc)) from None
    except MissingDependency as exc:
        err_console.print(f"[red]error:[/red] {escape(str(exc))}", highlight=False)
        raise typer.Exit(code=1) from None
    for p in written:
        console.print(f"wrote {p}", highlight=False, markup=False, soft_wrap=True)


@app.command("schema")
def schema_cmd(
    out: Annotated[Path | None, typer.Option(help="output file (default: standard output)")] = None,
) -> None:
    """Write the JSON Schema of scenario files (for an editor's YAML language server)."""
    from rovtrack.config.schema import schema_json
    from rovtrack.sim.export import ExportError, check_writable
    from rovtrack.sim.log import atomic_write

    text = schema_json()
    if out is None:
        typer.echo(text, nl=False)
        return
    try:
        check_writable(out)
    except ExportError as exc:
        raise error(str(exc)) from None
    with atomic_write(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
    console.print(f"wrote {out}", highlight=False, markup=False, soft_wrap=True)
