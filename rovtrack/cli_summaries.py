"""What the commands of :mod:`rovtrack.cli` print after a run: the summary of one run and of a
Monte Carlo or sweep (the runs left out, the worst seed, how to plot them)."""

from __future__ import annotations

import numpy as np
from rich.markup import escape
from rich.table import Table

from rovtrack.cli_support import console


def run_summary(m: dict[str, object], qp_status: np.ndarray, reason: str = "") -> None:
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


def sweep_summary(result: object, names: tuple[str, ...]) -> None:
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
    left_out(s.drop_duplicates(subset=groups) if groups else s.head(1), groups)
    console.print(
        f"{result.n_points} points: {result.computed} computed, {result.skipped} already done; "
        f"{result.n_ok} ok ({result.n_attitude_lost} of them lost their attitude), "
        f"{result.n_diverged} diverged, {result.n_error} raised"
    )
    if (result.out_dir / "runs").is_dir():
        log_hints(result, groups, MAIN_METRIC)
    console.print("wrote " + ", ".join(str(p) for p in result.files.values()))


def left_out(per_point: object, groups: list[str], limit: int = 20) -> None:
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


def log_hints(result: object, groups: list[str], metric: str, limit: int = 10) -> None:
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


# --- compare (rovtrack.experiment.compare) ---------------------------------------------------------


def compare_summary(result: object) -> None:
    """Per config and metric: n, mean [95 % CI], median, worst (seed); per config the runs
    left out; then what was written (the wide table is compare.md)."""
    import pandas as pd

    from rovtrack.experiment.compare.engine import CompareResult

    assert isinstance(result, CompareResult)
    s = result.summary
    t = Table(title="over the seeds that neither diverged, lost their attitude nor raised")
    for c in ("config", "metric", "n", "mean", "95 % CI", "median", "worst (seed)"):
        t.add_column(c, justify="right" if c not in ("config", "metric") else "left")

    def num(v: float) -> str:
        return "–" if pd.isna(v) else f"{v:.4g}"

    lines = []
    for label, part in s.groupby("config", sort=False):
        for i, (_, q) in enumerate(part.iterrows()):
            ci = "–" if pd.isna(q["ci95_low"]) else escape(f"[{q['ci95_low']:.4g}, {q['ci95_high']:.4g}]")
            worst = "–" if pd.isna(q["worst_seed"]) else f"{q['worst']:.4g} ({q['worst_seed']})"
            t.add_row(escape(str(label)) if i == 0 else "", str(q["metric"]), str(q["n"]),
                      num(q["mean"]), ci, num(q["median"]), worst)
        r = part.iloc[0]
        lines.append(f"{label}: {r['runs']} runs, {r['diverged']} diverged, "
                     f"{r['attitude_lost']} lost their attitude, {r['errors']} raised")
    for _, r in result.paired.iterrows():
        med = "–" if pd.isna(r["median_diff"]) else f"{r['median_diff']:.4g}"
        lines.append(f"{r['config']} against {r['baseline']} on {r['seeds']} seeds: failing "
                     f"{r['fail_baseline']} / {r['fail_config']}, fixed {r['fixed']}, broken "
                     f"{r['broken']} (sign test p {r['sign_p']:.3g}); {r['metric']} lower on "
                     f"{r['lower']} of {r['kept_both']}, median difference {med} (Wilcoxon p "
                     f"{r['wilcoxon_p']:.3g})")
    console.print(t)
    for line in lines:
        console.print(line, highlight=False, markup=False)
    console.print(f"{result.n_runs} runs: {result.computed} computed, {result.skipped} already "
                  f"done, {result.n_error} raised", highlight=False)
    console.print("wrote " + ", ".join(str(p) for p in result.files), highlight=False,
                  markup=False)
