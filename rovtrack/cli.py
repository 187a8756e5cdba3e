"""The ``rovtrack`` command line: thin typer commands that delegate and map errors to exit codes.

Exit codes: 0 success, 2 invalid input (config, overrides, arguments), 1 anything else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from rovtrack import __version__
from rovtrack.config import ConfigError, load_scenario
from rovtrack.experiment.executors import ExecutorKind

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Reproducible ESKF-based MPC trajectory-tracking experiments for ROVs.",
)
console = Console()
err_console = Console(stderr=True, soft_wrap=True)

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


def _check_out_dir(path: Path) -> Path:
    """An output folder must be a folder, or creatable: exit 2 before anything is written."""
    existing = next((p for p in (path, *path.parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        what = "is a file" if existing == path else f"is inside the file {existing}"
        msg = f"output folder {path} {what}"
        err_console.print(f"[red]error:[/red] {escape(msg)}", highlight=False)
        raise typer.Exit(code=2)
    return path


def _fail_config(exc: ConfigError) -> typer.Exit:
    err_console.print("[red]error:[/red] invalid configuration", highlight=False)
    for p in exc.problems:
        err_console.print(f"  {exc.source}: {p}", highlight=False, markup=False)
    return typer.Exit(code=2)


@app.command()
def validate(config: ConfigArg, set_: SetOpt = None) -> None:
    """Check a scenario file (and overrides) without running anything."""
    try:
        s = load_scenario(config, set_ or [])
    except ConfigError as exc:
        raise _fail_config(exc) from None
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
    """Run one scenario: writes log.h5 and metrics.csv, prints a summary."""
    from rovtrack.experiment.runner import run_to_dir

    if seeds is not None:
        _monte_carlo(config, seeds, set_ or [], out, workers, quiet, keep_logs)
        return
    if keep_logs:
        err_console.print("[red]error:[/red] --keep-logs needs --seeds (a single run always "
                          "writes its log.h5)", highlight=False)
        raise typer.Exit(code=2)
    try:
        scenario = load_scenario(config, set_ or [])
    except ConfigError as exc:
        raise _fail_config(exc) from None
    out_dir = _check_out_dir(out if out is not None else Path("results") / config.stem)
    n = scenario.sim.n_steps
    if quiet:
        result = run_to_dir(scenario, out_dir)
    else:
        with Progress(
            TextColumn("[bold]{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
            TimeRemainingColumn(), console=err_console, transient=True,
        ) as bar:
            task = bar.add_task(scenario.name, total=n)
            result = run_to_dir(scenario, out_dir, progress=lambda k: bar.update(task, completed=k))
    if not quiet:
        _summary(result.metrics, result.log.qp_status, result.log.diverged_reason)
        console.print(f"wrote {result.log_path} and {result.metrics_path}")


@app.command()
def plot(
    run: Annotated[Path, typer.Argument(help="a run folder (with log.h5) or a log.h5 file")],
    out: Annotated[Path | None, typer.Option(help="output folder (default: the run folder)")] = None,
) -> None:
    """Draw one run (path, errors, attitude, current estimate, forces) into run.png/.pdf."""
    from rovtrack.experiment.plots import plot_run
    from rovtrack.sim.log import read_h5

    path = run / "log.h5" if run.is_dir() else run
    try:
        log = read_h5(path)
    except (OSError, KeyError) as exc:
        msg = f"{path}: not a readable rovtrack log ({exc})"
        err_console.print(f"[red]error:[/red] {escape(msg)}", highlight=False)
        raise typer.Exit(code=2) from None
    for p in plot_run(log, _check_out_dir(out) if out is not None else path.parent):
        console.print(f"wrote {p}")


def _summary(m: dict[str, object], qp_status: np.ndarray, reason: str = "") -> None:
    t = Table(title=f"{m['name']} (metrics for t >= {m['t_start']} s)")
    t.add_column("metric")
    t.add_column("value", justify="right")

    def f(key: str, scale: float = 1.0, unit: str = "") -> None:
        v = m[key]
        t.add_row(key, f"{float(v) * scale:.4g} {unit}".strip())  # type: ignore[arg-type]

    for key in ("err_mean", "err_rms", "rms_axis_mean", "err_max", "err_final"):
        f(key, unit="m")
    f("att_err_rms", unit="rad")
    counts = np.bincount(qp_status.astype(int), minlength=3)
    t.add_row("QP solved / max-iter / failed", f"{counts[0]} / {counts[1]} / {counts[2]}")
    f("step_time_median", 1e6, "us")
    f("step_time_p95", 1e6, "us")
    div = "no" if not m["diverged"] else f"yes, at t = {m['diverged_time']} s: {reason}"
    t.add_row("diverged", div)
    console.print(t)


# --- sweeps and Monte Carlo (rovtrack.experiment.sweep) ---------------------------------------------


def _monte_carlo(
    config: Path, seeds: str, set_: list[str], out: Path | None, workers: int | None, quiet: bool,
    keep_logs: bool,
) -> None:
    from rovtrack.experiment.sweep.engine import run_sweep
    from rovtrack.experiment.sweep.spec import monte_carlo_plan, parse_seeds

    try:
        plan = monte_carlo_plan(config, parse_seeds(seeds), set_)
    except ConfigError as exc:
        raise _fail_config(exc) from None
    # beside, not inside, the single run's folder: its metrics.csv has one row per seed
    out_dir = _check_out_dir(out if out is not None else Path("results") / f"{config.stem}_seeds")
    result = run_sweep(plan, out_dir, workers=workers, keep_logs=keep_logs,
                       console=None if quiet else err_console)
    if not quiet:
        _sweep_summary(result, ("err_mean", "err_rms", "rms_axis_mean", "err_max"))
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

    Exit code 1 if any point raised (recorded in its row; re-running retries it).
    """
    from rovtrack.experiment.sweep.engine import run_sweep
    from rovtrack.experiment.sweep.spec import load_sweep
    from rovtrack.experiment.sweep.tables import MAIN_METRIC

    if scheduler is not None and executor is not ExecutorKind.dask:
        err_console.print("[red]error:[/red] --scheduler needs --executor dask", highlight=False)
        raise typer.Exit(code=2)
    try:
        plan = load_sweep(sweep_file)
    except ConfigError as exc:
        raise _fail_config(exc) from None
    out_dir = _check_out_dir(out if out is not None else Path("results") / "sweeps" / sweep_file.stem)
    try:
        result = run_sweep(
            plan, out_dir, executor=executor, workers=workers, scheduler=scheduler,
            keep_logs=keep_logs, console=None if quiet else err_console,
        )
    except (OSError, TimeoutError) as exc:  # e.g. no Dask scheduler at --scheduler
        where = f" (scheduler {scheduler})" if scheduler else ""
        err_console.print(f"[red]error:[/red] the executor failed{escape(where)}: "
                          f"{type(exc).__name__}: {escape(str(exc))}", highlight=False)
        raise typer.Exit(code=1) from None
    if not quiet:
        _sweep_summary(result, (MAIN_METRIC,))
    raise typer.Exit(code=1 if result.n_error else 0)


def _sweep_summary(result: object, names: tuple[str, ...]) -> None:
    import pandas as pd

    from rovtrack.experiment.sweep.engine import SweepResult
    from rovtrack.experiment.sweep.tables import BOOTSTRAP_METHOD, MAIN_METRIC, N_RESAMPLES

    assert isinstance(result, SweepResult)
    s = result.summary
    groups = [c for c in s.columns[: list(s.columns).index("metric")]]
    s = s[s["metric"].isin(names)]
    if len(s) <= 40:
        t = Table(title="over the seeds that neither diverged nor lost their attitude (mean: "
                        f"95 % bootstrap CI, {BOOTSTRAP_METHOD}, {N_RESAMPLES} resamples)")
        for c in [*groups, "metric", "n", "mean", "95 % CI", "median", "IQR", "worst (seed)"]:
            t.add_column(c, justify="right")
        def num(v: float) -> str:
            return "–" if pd.isna(v) else f"{v:.4g}"

        def span(a: float, b: float) -> str:  # escaped: [nan, ...] would read as markup
            return "–" if pd.isna(a) else escape(f"[{a:.4g}, {b:.4g}]")

        for _, r in s.iterrows():
            worst = "–" if pd.isna(r["worst_seed"]) else f"{r['worst']:.4g} ({r['worst_seed']})"
            t.add_row(*[escape(str(r[g])) for g in groups], str(r["metric"]), str(r["n"]),
                      num(r["mean"]), span(r["ci95_low"], r["ci95_high"]), num(r["median"]),
                      span(r["q25"], r["q75"]), worst)
        console.print(t)
    _left_out(s.drop_duplicates(subset=groups) if groups else s.head(1), groups)
    console.print(
        f"{result.n_points} points: {result.computed} computed, {result.skipped} already done; "
        f"{result.n_ok} ok ({result.n_attitude_lost} of them lost their attitude), "
        f"{result.n_diverged} diverged, {result.n_error} raised"
    )
    if (result.out_dir / "runs").is_dir():
        _log_hints(result, groups, MAIN_METRIC)
    console.print("wrote " + ", ".join(str(p) for p in result.files.values()))


def _left_out(per_point: object, groups: list[str], limit: int = 20) -> None:
    """Per grid point (one summary row each), the seeds left out of the statistics."""
    import json

    import pandas as pd

    assert isinstance(per_point, pd.DataFrame)
    lines = []
    for _, r in per_point.iterrows():
        parts = [f"{r[what]} {label} (seed{'s' if r[what] > 1 else ''} "
                 f"{', '.join(str(v) for v in json.loads(r[f'{what}_seeds']))})"
                 for what, label in (("diverged", "diverged"), ("attitude_lost", "lost attitude"))
                 if r[what]]
        if parts:
            where = ", ".join(f"{g}={r[g]}" for g in groups)
            lines.append((f"{where}: " if where else "") + "; ".join(parts))
    if len(lines) == 1:
        console.print(f"left out of the statistics: {lines[0]}", highlight=False, markup=False)
    elif lines:
        console.print("left out of the statistics:")
        for line in lines[:limit]:
            console.print(f"  {line}", highlight=False, markup=False)
        if len(lines) > limit:
            console.print(f"  ... and {len(lines) - limit} more grid points (summary.csv)")


def _log_hints(result: object, groups: list[str], metric: str, limit: int = 10) -> None:
    """With --keep-logs: how to plot the seeds left out and the worst seed of ``metric``."""
    import pandas as pd

    from rovtrack.experiment.sweep.engine import SweepResult
    from rovtrack.experiment.sweep.tables import failure

    assert isinstance(result, SweepResult)
    table = result.table
    parts = table.groupby(groups, sort=False, dropna=False) if groups else [((), table)]
    hints = []
    for _, df in parts:
        why = failure(df)
        kept = pd.to_numeric(df.loc[why == "", metric], errors="coerce").dropna()
        worst = {kept.idxmax(): f"worst {metric}"} if len(kept) else {}
        for i, label in {**why[why.isin(["diverged", "attitude lost"])].to_dict(), **worst}.items():
            log = result.out_dir / "runs" / str(df.at[i, "point"]) / "log.h5"
            if log.is_file():
                where = "".join(f", {g}={df.at[i, g]!s}" for g in groups)
                hints.append(f"  seed {df.at[i, 'seed']!s}{where} ({label}): "
                             f"rovtrack plot {log.parent}")
    if hints:
        console.print("logs:")
        for h in hints[:limit]:
            console.print(h, highlight=False, markup=False)
        if len(hints) > limit:
            console.print(f"  ... and {len(hints) - limit} more")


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
) -> None:
    """Run the 12 paper scenarios + 6 honest variants (+ the 12 tuned scenarios as
    tuned_<stem>) in parallel (unchanged ones are skipped), then build the report. Exit 1 if
    a run failed."""
    from rovtrack.study.reproduce import paper_jobs, reproduce, tuned_jobs

    def show(r: object) -> None:
        from rovtrack.study.reproduce import JobResult

        assert isinstance(r, JobResult)
        extra = f", diverged at t = {r.diverged_time:g} s" if r.diverged_time is not None else ""
        note = f" ({r.seconds:.1f} s{extra})" if r.status == "ran" else f" ({r.message})"
        console.print(f"{r.status:>7} {r.name}{note}", highlight=False, markup=False)

    job_list = paper_jobs(configs, set_ or [])
    if tuned:
        job_list += tuned_jobs(configs / "tuned", set_ or [])
    done = reproduce(job_list, results, jobs, force, show)
    failed = [r for r in done if r.status == "failed"]
    console.print(
        f"{len(done)} runs: {sum(r.status == 'ran' for r in done)} ran, "
        f"{sum(r.status == 'skipped' for r in done)} skipped, {len(failed)} failed"
    )
    if report:
        _build_report(results, None, configs)
    raise typer.Exit(code=1 if failed else 0)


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
    if out is not None:
        _check_out_dir(out)
    raise typer.Exit(code=0 if _build_report(results, out, configs) else 1)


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
