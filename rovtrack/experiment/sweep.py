"""Parameter sweeps and Monte Carlo runs: a base scenario, a grid of overrides, one run per point.

A sweep file (YAML)::

    base: ../spiral_random.yaml      # a scenario file, relative to THIS sweep file
    description: horizon against current
    fixed:                           # dotted-key overrides applied to every point
      sim.duration: 60
    grid:                            # every combination of these values is one run
      mpc.horizon: [10, 20, 30]
      current.kind: [none, constant]
      seed: [0, 1, 2, 3]             # or {range: [0, 50]} for 0..49

``base`` is resolved against the sweep file's folder, as ``extends:`` is in a scenario (an
absolute path is used as is). Overrides act like ``--set``: a dotted key sets one field, a
``.kind`` key switches a section to another kind (starting from that kind's defaults), and the
``.kind`` keys of a point are applied before its other keys. The values are YAML values (a
vector is a list). Every point's resolved scenario is validated before anything runs or is
written; invalid input raises :class:`~rovtrack.config.ConfigError`.

Outputs in the sweep's folder ``DIR``:

* ``points/<key>.json``: one record per point, written atomically as the point completes;
  ``key`` hashes the resolved scenario (``Scenario.to_yaml()``) and the code version
  (``provenance.code_version()``: version, simulation-source digest, package versions).
  A re-run skips the points whose record exists, except
  those that raised (status ``error``), which are retried (with ``keep_logs``, also those
  whose log is missing). ``status`` is ``ok``,
  ``diverged`` (metrics of the run up to the divergence, ``error`` gives the reason) or
  ``error`` (the exception; no metrics).
* ``metrics.csv`` (and ``metrics.parquet`` if pyarrow is installed): the tidy table, one row
  per point: the grid parameters as columns (named by their dotted key; a list or mapping
  value as its JSON text), ``point``, ``status``, ``error``, the columns of
  :mod:`rovtrack.sim.metrics`, ``wall_time`` [s].
* ``summary.csv``: per grid point (every parameter except ``seed``) and metric: ``n``
  finite values, ``mean``, ``std`` (ddof 1), the 95 % confidence interval of the mean
  ``mean -+ t_{0.975, n-1} std / sqrt(n)`` (NaN for n < 2), and the point's ``runs``,
  ``diverged`` and ``errors`` counts. Diverged runs are included (their ``diverged`` metric
  makes ``mean`` of that row the divergence rate).
* ``err_mean.png``: the main metric against the swept parameters (line with 95 % CI for one
  parameter, heat-map for two, one line per combination of the others beyond).
* ``sweep.json``: the sweep as resolved (source, spec, code version, point keys).
* ``runs/<key>/log.h5`` only with ``keep_logs`` (needs a file system shared with remote
  Dask workers).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import os
import re
import socket
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from rovtrack.config import ConfigError, Scenario, format_errors, load_scenario, set_dotted
from rovtrack.experiment.executors import ExecutorKind, default_workers, limit_threads, open_executor
from rovtrack.experiment.provenance import code_version, run_key
from rovtrack.sim import metrics
from rovtrack.sim.log import atomic_write

MAIN_METRIC = "err_mean"
_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
#: metric columns that are not summarised (identifiers, constants, timing)
_NOT_SUMMARISED = ("name", "seed", "t_start", "n_steps_planned")
_MAX_PROBLEMS = 20


# --------------------------------------------------------------------------- sweep file


class SweepSpec(BaseModel):
    """The contents of a sweep file."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    base: str = Field(description="base scenario file, relative to the sweep file")
    description: str = Field(default="", description="free text")
    fixed: dict[str, Any] = Field(
        default_factory=dict, description="dotted-key overrides applied to every point"
    )
    grid: dict[str, list[Any]] = Field(
        description="dotted key -> list of values; every combination is one run"
    )

    @field_validator("grid", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        """``{range: [start, stop(, step)]}`` -> the integers of ``range(start, stop, step)``."""
        if not isinstance(v, dict):
            return v
        out = dict(v)
        for k, vals in v.items():
            if isinstance(vals, dict) and list(vals) == ["range"]:
                args = vals["range"]
                if not (isinstance(args, list) and 2 <= len(args) <= 3
                        and all(isinstance(a, int) and not isinstance(a, bool) for a in args)):
                    raise ValueError(f"{k}: range takes [start, stop] or [start, stop, step] "
                                     "integers")
                out[k] = list(range(*args))
        return out

    @field_validator("fixed", "grid")
    @classmethod
    def _keys(cls, v: dict[str, Any]) -> dict[str, Any]:
        bad = [k for k in v if not _KEY_RE.match(k)]
        if bad:
            raise ValueError(f"not a dotted key: {', '.join(map(repr, bad))}")
        return v

    @field_validator("grid")
    @classmethod
    def _grid(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        if not v:
            raise ValueError("the grid is empty: give at least one key with a list of values")
        empty = [k for k, vals in v.items() if not vals]
        if empty:
            raise ValueError(f"no values for {', '.join(map(repr, empty))}")
        keys = list(v)
        for a, b in itertools.permutations(keys, 2):
            if b.startswith(a + "."):
                raise ValueError(f"'{a}' and '{b}' overlap: sweep one or the other")
        return v


@dataclass(frozen=True)
class Point:
    """One run of a sweep: its grid values, resolved scenario and key."""

    params: dict[str, Any]
    scenario: Scenario
    key: str

    @property
    def label(self) -> str:
        return _label(self.params)


def _label(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in params.items())


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: every point resolved, nothing run yet."""

    source: str
    spec: SweepSpec
    points: list[Point]
    code_version: str

    @property
    def params(self) -> list[str]:
        return list(self.spec.grid)


def point_key(scenario: Scenario, code: str) -> str:
    """A hash of the resolved scenario and the code version (16 hex digits)."""
    return run_key(scenario.to_yaml(), code)[:16]


def _owner(path: str, keys: Iterable[str]) -> str | None:
    """The override key a validation problem at ``path`` comes from (``path`` may hold a
    union tag, as in ``current.constant.velocity`` for the key ``current.velocity``)."""
    parts = path.split(".")
    paths = {path} | {".".join(parts[:i] + parts[i + 1:]) for i in range(1, len(parts))}
    best = None
    for k in keys:
        for q in paths:
            if q == k or q.startswith(k + ".") or k.startswith(q + "."):
                if best is None or len(k) > len(best):
                    best = k
    return best


def plan(
    base: Scenario,
    grid: dict[str, list[Any]],
    fixed: dict[str, Any] | None = None,
    source: str = "sweep",
    code: str | None = None,
    spec: SweepSpec | None = None,
) -> SweepPlan:
    """Resolve and validate every point of ``grid`` over ``base`` (raises ConfigError)."""
    fixed = dict(fixed or {})
    code = code if code is not None else code_version()
    spec = spec or SweepSpec(base=base.name or "<scenario>", fixed=fixed, grid=grid)
    base_data = base.model_dump(mode="json")
    keys = list(grid)
    points: list[Point] = []
    problems: dict[str, list[str]] = {}
    n_total = math.prod(len(v) for v in grid.values())
    for combo in itertools.product(*grid.values()):
        params = dict(zip(keys, combo, strict=True))
        data = copy.deepcopy(base_data)
        overrides = list(fixed.items()) + list(params.items())
        overrides.sort(key=lambda kv: not kv[0].endswith(".kind"))  # stable: kinds first
        for k, v in overrides:
            set_dotted(data, k.split("."), v)
        label = _label(params)
        try:
            scenario = Scenario.model_validate(data)
        except ValidationError as exc:
            for msg in format_errors(exc):
                owner = _owner(msg.partition(":")[0], [*params, *fixed])
                where = f"grid key '{owner}'" if owner in params else (
                    f"fixed key '{owner}'" if owner else "the base scenario"
                )
                problems.setdefault(f"{msg} [{where}]", []).append(label)
            continue
        points.append(Point(params, scenario, point_key(scenario, code)))
    if problems:
        out = [
            f"{msg} ({len(labels)} of {n_total} grid points; e.g. at {labels[0]})"
            for msg, labels in itertools.islice(problems.items(), _MAX_PROBLEMS)
        ]
        if len(problems) > _MAX_PROBLEMS:
            out.append(f"... and {len(problems) - _MAX_PROBLEMS} more problems")
        raise ConfigError(source, out)
    return SweepPlan(source, spec, points, code)


def load_sweep(path: str | Path, code: str | None = None) -> SweepPlan:
    """Read a sweep file, resolve ``base`` against its folder and validate every point."""
    path = Path(path)
    src = str(path)
    try:
        data = json.loads(json.dumps(_read_yaml(path)))  # plain types only
    except (TypeError, ValueError) as exc:
        raise ConfigError(src, [f"<root>: {exc}"]) from None
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(src, _sweep_errors(exc)) from None
    base_path = Path(spec.base)
    if not base_path.is_absolute():
        base_path = path.parent / base_path
    if not base_path.is_file():
        raise ConfigError(src, [f"base: no scenario file {base_path} (paths are relative to the "
                                "sweep file)"])
    base = load_scenario(base_path)
    return plan(base, spec.grid, spec.fixed, src, code, spec)


def _read_yaml(path: Path) -> Any:
    import yaml

    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(str(path), [f"cannot read file: {exc.strerror or exc}"]) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(str(path), [f"not valid YAML: {exc}"]) from None
    if not isinstance(data, dict):
        raise ConfigError(str(path), ["<root>: the file must hold a mapping with base and grid"])
    return data


def _sweep_errors(exc: ValidationError) -> list[str]:
    out = []
    for e in exc.errors():
        path = ".".join(str(p) for p in e["loc"]) or "<root>"
        if e["type"] == "extra_forbidden":
            allowed = ", ".join(SweepSpec.model_fields)
            out.append(f"{path}: unknown key; allowed: {allowed}")
        elif e["type"] == "missing":
            out.append(f"{path}: required field is missing")
        else:
            msg = e["msg"].removeprefix("Value error, ")
            out.append(f"{path}: {msg}")
    return out


def parse_seeds(text: str) -> list[int]:
    """``'0:50'`` -> seeds 0..49 (half open, like Python); ``'3'``; ``'1,4,9'``."""
    try:
        if ":" in text:
            a, b = text.split(":")
            seeds = list(range(int(a), int(b)))
        else:
            seeds = [int(s) for s in text.split(",")]
    except ValueError:
        raise ConfigError("--seeds", [f"'{text}': expected A:B, N or a,b,c"]) from None
    if not seeds or min(seeds) < 0:
        raise ConfigError("--seeds", [f"'{text}': expected at least one seed, all >= 0"])
    return seeds


def monte_carlo_plan(
    config: str | Path, seeds: list[int], overrides: list[str] | None = None,
    code: str | None = None,
) -> SweepPlan:
    """The sweep over ``seed`` of one scenario (with ``--set`` overrides)."""
    base = load_scenario(config, overrides or [])
    source = str(config)
    spec = SweepSpec(base=str(config), description="Monte Carlo over seeds", grid={"seed": seeds})
    return plan(base, {"seed": seeds}, None, source, code, spec)


# --------------------------------------------------------------------------- one point


@dataclass(frozen=True)
class PointTask:
    """What a worker needs for one point (picklable)."""

    key: str
    scenario: Scenario
    log_path: str | None = None


def _plain(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def run_point(task: PointTask) -> dict[str, Any]:
    """Run one point in a worker; never raises: an exception becomes status ``error``."""
    from rovtrack.sim.loop import run

    limit_threads()
    t0 = time.perf_counter()
    row: dict[str, Any] = {}
    try:
        log = run(task.scenario)
        row = {k: _plain(v) for k, v in metrics.compute(log, task.scenario.metrics.t_start).items()}
        if task.log_path is not None:
            from rovtrack.sim.log import write_h5

            write_h5(log, task.log_path)
        status, error = ("diverged", log.diverged_reason) if log.diverged else ("ok", "")
    except Exception as exc:
        status = "error"
        error = f"{type(exc).__name__}: {exc}\n" + traceback.format_exc(limit=-3)
    return {
        "key": task.key,
        "status": status,
        "error": error,
        "metrics": row,
        "wall_time": time.perf_counter() - t0,
        "worker": f"{socket.gethostname()}:{os.getpid()}",
    }


def _write_json(obj: Any, path: Path) -> None:
    with atomic_write(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1))


def _read_record(path: Path) -> dict[str, Any] | None:
    try:
        rec = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return rec if isinstance(rec, dict) and "status" in rec else None


# --------------------------------------------------------------------------- the sweep


@dataclass
class SweepResult:
    out_dir: Path
    n_points: int
    computed: int = 0
    skipped: int = 0
    n_ok: int = 0
    n_diverged: int = 0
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
    on_point: Callable[[dict[str, Any]], None] | None = None,
) -> SweepResult:
    """Run the points of ``sweep`` not yet recorded in ``out_dir``, then write the tables.

    ``console``: where the progress bar goes (None: no bar). ``on_point`` is called in this
    process with each record as it is written.
    """
    out = Path(out_dir)
    points_dir = out / "points"
    tasks: dict[str, PointTask] = {}
    for p in sweep.points:
        if p.key in tasks:
            continue
        log_path = out / "runs" / p.key / "log.h5"
        rec = _read_record(points_dir / f"{p.key}.json")
        if rec is not None and rec["status"] != "error" and (not keep_logs or log_path.is_file()):
            continue
        tasks[p.key] = PointTask(p.key, p.scenario, str(log_path) if keep_logs else None)
    n_unique = len({p.key for p in sweep.points})
    result = SweepResult(out, len(sweep.points), skipped=n_unique - len(tasks))
    out.mkdir(parents=True, exist_ok=True)
    _write_json(_manifest(sweep, executor), out / "sweep.json")
    by_key = {p.key: p for p in sweep.points}
    if tasks:
        todo = list(tasks.values())
        n_workers = min(workers or default_workers(), len(todo))
        bar = _progress(console)
        with bar, open_executor(executor, n_workers, scheduler) as pool:
            task_id = bar.add_task("sweep", total=len(todo), failed=0)
            failed = 0
            for i, outcome in pool.imap_unordered(run_point, todo):
                t = todo[i]
                if isinstance(outcome, BaseException):
                    rec = {"key": t.key, "status": "error", "metrics": {}, "wall_time": math.nan,
                           "error": f"{type(outcome).__name__}: {outcome}", "worker": ""}
                else:
                    rec = outcome
                p = by_key[t.key]
                rec |= {"params": p.params, "code_version": sweep.code_version,
                        "config": p.scenario.to_yaml()}
                _write_json(rec, points_dir / f"{t.key}.json")
                result.computed += 1
                failed += rec["status"] == "error"  # a diverged run is a result, not a failure
                bar.update(task_id, advance=1, failed=failed)
                if on_point is not None:
                    on_point(rec)
    _assemble(sweep, out, result)
    return result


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


# --------------------------------------------------------------------------- tables, figure


def _cell(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, list | dict) else v


def build_table(sweep: SweepPlan, out_dir: str | Path) -> pd.DataFrame:
    """The tidy table of the points recorded so far, in grid order."""
    points_dir = Path(out_dir) / "points"
    rows = []
    for p in sweep.points:
        rec = _read_record(points_dir / f"{p.key}.json")
        if rec is None:
            continue
        row: dict[str, Any] = {k: _cell(v) for k, v in p.params.items()}
        row |= {"point": p.key, "status": rec["status"], "error": rec.get("error", ""),
                "name": p.scenario.name, "seed": p.scenario.seed}
        for k, v in rec.get("metrics", {}).items():
            row.setdefault(k, v)
        row["wall_time"] = rec.get("wall_time", math.nan)
        rows.append(row)
    head = [*sweep.params, "point", "status", "error"]
    cols = head + [c for c in metrics.COLUMNS if c not in head]
    for row in rows:  # metrics beyond metrics.COLUMNS, in their order
        cols += [c for c in row if c not in cols and c != "wall_time"]
    cols.append("wall_time")
    return pd.DataFrame(rows, columns=cols)


def ci95(values: Iterable[float]) -> tuple[int, float, float, float, float]:
    """``(n, mean, std, lo, hi)`` of the finite values: sample std and the t-interval."""
    from scipy import stats

    a = np.asarray([v for v in values if v is not None], dtype=float)
    a = a[np.isfinite(a)]
    n = a.size
    if n == 0:
        return 0, math.nan, math.nan, math.nan, math.nan
    mean = float(a.mean())
    if n < 2:
        return 1, mean, math.nan, math.nan, math.nan
    std = float(a.std(ddof=1))
    half = float(stats.t.ppf(0.975, n - 1)) * std / math.sqrt(n)
    return n, mean, std, mean - half, mean + half


def summarise(table: pd.DataFrame, params: list[str]) -> pd.DataFrame:
    """Per grid point (``params`` except seed) and metric: n, mean, std, 95 % CI."""
    groups = [p for p in params if p != "seed"]
    names = [c for c in metrics.COLUMNS if c not in _NOT_SUMMARISED and c in table]
    rows = []
    parts = table.groupby(groups, sort=False, dropna=False) if groups else [((), table)]
    for gkey, df in parts:
        gvals = gkey if isinstance(gkey, tuple) else (gkey,)
        head = dict(zip(groups, gvals, strict=True))
        counts = {"runs": len(df), "diverged": int((df["status"] == "diverged").sum()),
                  "errors": int((df["status"] == "error").sum())}
        for m in names:
            n, mean, std, lo, hi = ci95(pd.to_numeric(df[m], errors="coerce"))
            rows.append(head | {"metric": m, "n": n, "mean": mean, "std": std,
                                "ci95_low": lo, "ci95_high": hi} | counts)
    cols = [*groups, "metric", "n", "mean", "std", "ci95_low", "ci95_high", "runs", "diverged",
            "errors"]
    return pd.DataFrame(rows, columns=cols)


def _assemble(sweep: SweepPlan, out: Path, result: SweepResult) -> None:
    table = build_table(sweep, out)
    summary = summarise(table, sweep.params)
    result.table, result.summary = table, summary
    status = table["status"].value_counts()
    result.n_ok = int(status.get("ok", 0))
    result.n_diverged = int(status.get("diverged", 0))
    result.n_error = int(status.get("error", 0))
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


def _positions(values: list[Any]) -> tuple[np.ndarray, list[str] | None]:
    """Numeric x positions, or 0..n-1 with tick labels for categorical values."""
    try:
        return np.asarray(values, dtype=float), None
    except (TypeError, ValueError):
        return np.arange(len(values), dtype=float), [str(v) for v in values]


def plot_metric(
    table: pd.DataFrame, summary: pd.DataFrame, params: list[str], path: Path,
    metric: str = MAIN_METRIC,
) -> Path:
    """The main metric against the swept parameters (matplotlib Agg, no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    axes_params = [p for p in params if p != "seed" and table[p].nunique(dropna=False) > 1]
    s = summary[summary["metric"] == metric]
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if not axes_params:  # Monte Carlo: per-seed values, mean and its CI
        y = pd.to_numeric(table[metric], errors="coerce").to_numpy(dtype=float)
        x = table["seed"].to_numpy(dtype=float)
        ax.plot(x, y, "o", label="runs")
        if len(s):
            r = s.iloc[0]
            ax.axhline(r["mean"], color="C1", label=f"mean {r['mean']:.4g}")
            if np.isfinite(r["ci95_low"]):
                ax.axhspan(r["ci95_low"], r["ci95_high"], color="C1", alpha=0.2, label="95 % CI")
        ax.set_xlabel("seed")
        ax.legend()
    elif len(axes_params) == 2:  # heat-map of the mean
        pa, pb = axes_params
        grid = s.pivot_table(index=pa, columns=pb, values="mean", sort=False, dropna=False)
        im = ax.imshow(grid.to_numpy(dtype=float), aspect="auto", origin="lower", cmap="viridis")
        ax.set_yticks(range(len(grid.index)), [str(v) for v in grid.index])
        ax.set_xticks(range(len(grid.columns)), [str(v) for v in grid.columns])
        values = grid.to_numpy(dtype=float)
        mid = np.nanmean(values) if np.isfinite(values).any() else 0.0
        for (i, j), v in np.ndenumerate(values):
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=8,
                    color="k" if v > mid else "w")
        ax.set_ylabel(pa)
        ax.set_xlabel(pb)
        fig.colorbar(im, ax=ax, label=f"{metric} (mean over seeds)")
    else:  # one line per combination of the other parameters, with the 95 % CI
        px, others = axes_params[0], axes_params[1:]
        lines = s.groupby(others, sort=False, dropna=False) if others else [((), s)]
        for gkey, df in lines:
            x, labels = _positions(list(df[px]))
            yerr = np.vstack([df["mean"] - df["ci95_low"], df["ci95_high"] - df["mean"]])
            gvals = gkey if isinstance(gkey, tuple) else (gkey,)
            label = ", ".join(f"{k}={v}" for k, v in zip(others, gvals, strict=True)) or None
            ax.errorbar(x, df["mean"], yerr=np.nan_to_num(yerr), marker="o", capsize=3,
                        label=label)
            if labels is not None:
                ax.set_xticks(x, labels)
        ax.set_xlabel(px)
        if others:
            ax.legend(fontsize=8)
    if len(axes_params) != 2:
        ax.set_ylabel(f"{metric} [m]")
    ax.set_title(f"{metric} [m]: mean over seeds" + ("" if len(axes_params) == 2 else ", 95 % CI"))
    fig.savefig(path, dpi=110)
    return path
