"""The ``rovtrack`` command line: thin typer commands that delegate and map errors to exit codes.

Exit codes: 0 success, 2 invalid input (config, overrides, arguments), 1 anything else.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import numpy as np
import typer
from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from rovtrack import __version__
from rovtrack.config import ConfigError, load_scenario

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


def _fail_config(exc: ConfigError) -> typer.Exit:
    err_console.print(f"[red]error:[/red] invalid configuration", highlight=False)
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
        Path | None, typer.Option(help="output folder [default: results/<config stem>/]")
    ] = None,
    set_: SetOpt = None,
    quiet: Annotated[bool, typer.Option(help="no progress bar or summary")] = False,
) -> None:
    """Run one scenario: writes log.h5 and metrics.csv, prints a summary."""
    from rovtrack.runner import run_to_dir

    try:
        scenario = load_scenario(config, set_ or [])
    except ConfigError as exc:
        raise _fail_config(exc) from None
    out_dir = out if out is not None else Path("results") / config.stem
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
        _summary(result.metrics, result.log.qp_status)
        console.print(f"wrote {result.log_path} and {result.metrics_path}")


def _summary(m: dict[str, object], qp_status: np.ndarray) -> None:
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
    div = "no" if not m["diverged"] else f"yes, at t = {m['diverged_time']} s"
    t.add_row("diverged", div)
    console.print(t)


def run() -> None:  # pragma: no cover
    app()
