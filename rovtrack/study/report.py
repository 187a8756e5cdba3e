"""The paper's simulation section from the run folders: Figures 4-13, Table 2, report.md.

Reads ``<results>/<scenario>/log.h5`` and ``metrics.csv`` of the twelve paper scenarios and
the six honest variants (see :mod:`rovtrack.study.reproduce`) and writes into ``<out>``:

* ``figNN_<trajectory>_<what>_<noise>.png`` and ``.pdf``: Figures 4-13 (3D trajectories,
  position errors, desired forces of the 7 thrusters), plus ``fig_feasibility``;
* ``table2_spiral.{csv,md}`` and ``table_sine.{csv,md}``: ours beside the paper's numbers;
* ``feasibility.{csv,md}``: inverse dynamics along each reference against the h bounds;
* the twelve *tuned* runs ``tuned_<stem>`` (configs/tuned/, NOT the paper's settings, in a
  section of their own): ``table_tuned_{spiral,sine}.{csv,md}`` (whole run and ``t >= 30 s``
  from the log, the literal run's ``err_mean``, ``provenance.changes``) and
  ``fig_tuned_{spiral,sine}_errors`` (error norm, log scale);
* ``report.md`` embedding all of them.

**Which metric is set against the paper** (PAPER_NOTES 18): the paper's "average" against
``err_mean`` (mean of the position-error norm ``|p_d - p|``), its "RMS" against
``rms_axis_mean`` (RMS per axis, averaged over x, y, z: the only reading under which an RMS
can fall below the average as Table 2's does); ``err_rms`` (RMS of the norm) is shown too.
The window is the scenario's ``metrics.t_start`` (0 s in the paper scenarios: the whole run)
up to the last state; for a diverged run, up to the divergence.

**Partial results.** Missing or unreadable runs are listed; every figure and table is
built from what exists (a missing panel says so). :func:`build` returns a
:class:`ReportResult`; the ``report`` command exits 0 if anything was built and 1 if no
run of any scenario (paper or tuned) was found (then nothing is written).
"""

from __future__ import annotations

import datetime as _dt
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import yaml  # noqa: E402

from rovtrack.config import ConfigError, Scenario, scenario_from_dict  # noqa: E402
from rovtrack.sim.log import SimLog, atomic_write, read_h5  # noqa: E402
from rovtrack.sim.metrics import compute as compute_metrics  # noqa: E402
from rovtrack.sim.metrics import write_csv  # noqa: E402
from rovtrack.study import feasibility  # noqa: E402
from rovtrack.study.catalogue import CURRENTS, HONEST_SUFFIX, PAPER_SCENARIOS, TUNED_PREFIX  # noqa: E402

#: one feasibility case: (trajectory, current label, current [m/s] or None, result)
Case = tuple[str, str, np.ndarray | None, feasibility.Feasibility]
CURRENT_LABEL = {"none": "no current", "constant": "constant current", "random": "random current"}

#: the paper's numbers (PAPER_NOTES "The paper's reported numbers"): (average, RMS) [m]
PAPER: dict[tuple[str, str, bool], tuple[float, float]] = {
    ("sine", "none", False): (0.0031, 0.0019),
    ("sine", "constant", False): (0.0032, 0.0021),
    ("sine", "random", False): (0.0033, 0.0018),
    ("sine", "none", True): (0.0871, 0.0550),
    ("sine", "constant", True): (0.1009, 0.0657),
    ("sine", "random", True): (0.1014, 0.0588),
    ("spiral", "none", False): (0.00030, 0.00035),
    ("spiral", "constant", False): (0.00032, 0.00029),
    ("spiral", "random", False): (0.00035, 0.00034),
    ("spiral", "none", True): (0.1001, 0.0731),
    ("spiral", "constant", True): (0.1076, 0.0730),
    ("spiral", "random", True): (0.1143, 0.0654),
}


@dataclass(frozen=True)
class FigureSpec:
    number: int
    kind: str  # "trajectories", "errors", "thrust"
    trajectory: str  # "sine", "spiral"
    noisy: bool
    caption: str

    @property
    def stem(self) -> str:
        return f"fig{self.number:02d}_{self.trajectory}_{self.kind}_{'noisy' if self.noisy else 'clean'}"


FIGURES = (
    FigureSpec(4, "trajectories", "sine", False,
               "ROV trajectories for the 3D sine curve, without measurement noise"),
    FigureSpec(5, "trajectories", "sine", True,
               "ROV trajectories for the 3D sine curve, with measurement noise"),
    FigureSpec(6, "errors", "sine", False,
               "Position tracking errors, 3D sine curve, without measurement noise"),
    FigureSpec(7, "errors", "sine", True,
               "Position tracking errors, 3D sine curve, with measurement noise"),
    FigureSpec(8, "thrust", "sine", False,
               "Desired forces of the 7 thrusters, 3D sine curve (without noise)"),
    FigureSpec(9, "trajectories", "spiral", False,
               "ROV trajectories for the 3D spiral curve, without measurement noise"),
    FigureSpec(10, "trajectories", "spiral", True,
               "ROV trajectories for the 3D spiral curve, with measurement noise"),
    FigureSpec(11, "errors", "spiral", False,
               "Position tracking errors, 3D spiral curve, without measurement noise"),
    FigureSpec(12, "errors", "spiral", True,
               "Position tracking errors, 3D spiral curve, with measurement noise"),
    FigureSpec(13, "thrust", "spiral", True,
               "Desired forces of the 7 thrusters, 3D spiral curve, with measurement noise"),
)

STYLE: dict[str, Any] = {
    "font.size": 8, "axes.titlesize": 8.5, "axes.labelsize": 8, "legend.fontsize": 7,
    "xtick.labelsize": 7, "ytick.labelsize": 7, "lines.linewidth": 1.1, "figure.dpi": 100,
    "savefig.dpi": 200, "axes.grid": True, "grid.alpha": 0.3,
}
WIDTH = 7.2  # inches: a two-column page width


# --------------------------------------------------------------------------------------
# loading
# --------------------------------------------------------------------------------------
@dataclass
class Run:
    """What exists of one scenario's results."""

    name: str
    log: SimLog | None = None
    metrics: dict[str, Any] | None = None
    scenario: Scenario | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def diverged(self) -> bool:
        if self.log is not None:
            return self.log.diverged
        return bool(self.metrics and int(self.metrics.get("diverged", 0)))

    @property
    def diverged_time(self) -> float:
        if self.log is not None:
            return self.log.diverged_time
        return float(self.metrics["diverged_time"]) if self.metrics else math.nan


def expected_runs() -> list[str]:
    """The twelve paper scenarios and the honest variants of the six noisy ones."""
    out: list[str] = []
    for name in PAPER_SCENARIOS:
        out.append(name)
        if not name.endswith("_clean"):
            out.append(name + HONEST_SUFFIX)
    return out


def load_run(folder: Path, name: str) -> Run:
    """Read ``folder/log.h5`` and ``folder/metrics.csv``; problems become notes, not errors."""
    run = Run(name)
    log_path, csv_path = folder / "log.h5", folder / "metrics.csv"
    if log_path.is_file():
        try:
            run.log = read_h5(log_path)
        except Exception as exc:  # a damaged file must not stop the report
            run.notes.append(f"{log_path} unreadable ({type(exc).__name__}: {exc})")
    else:
        run.notes.append(f"{log_path} missing")
    if csv_path.is_file():
        try:
            rows = pd.read_csv(csv_path).to_dict("records")
            if not rows:
                raise ValueError("no rows")
            run.metrics = {str(k): v for k, v in rows[0].items()}
        except Exception as exc:
            run.notes.append(f"{csv_path} unreadable ({type(exc).__name__}: {exc})")
    else:
        run.notes.append(f"{csv_path} missing")
    if run.log is not None:
        try:
            run.scenario = scenario_from_dict(yaml.safe_load(run.log.config), str(log_path))
        except (ConfigError, yaml.YAMLError, TypeError) as exc:
            run.notes.append(f"{log_path}: stored config not usable ({exc})")
        if run.metrics is None:
            t_start = run.scenario.metrics.t_start if run.scenario else 0.0
            run.metrics = compute_metrics(run.log, t_start)
            run.notes.append("metrics recomputed from log.h5")
    return run


def load_runs(results: Path, names: Iterable[str]) -> dict[str, Run]:
    return {n: load_run(results / n, n) for n in names}


def _usable(run: Run | None) -> bool:
    return run is not None and (run.log is not None or run.metrics is not None)


# --------------------------------------------------------------------------------------
# tables
# --------------------------------------------------------------------------------------
def _f(v: Any) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def comparison_table(runs: dict[str, Run], trajectory: str) -> pd.DataFrame:
    """Table 2 (spiral) or the section 4.1 numbers (sine): ours beside the paper's.

    One row per current and noise case; the noisy cases twice, with the noise in the MPC
    cost as eqs 60-72 (literal) and without (honest).
    """
    rows: list[dict[str, Any]] = []
    for cur in CURRENTS:
        for noisy, variant, suffix in (
            (False, "literal", "_clean"), (True, "literal", ""), (True, "honest", HONEST_SUFFIX),
        ):
            name = f"{trajectory}_{cur}{suffix}"
            p_avg, p_rms = PAPER[(trajectory, cur, noisy)]
            run = runs.get(name)
            m = run.metrics if run is not None and run.metrics is not None else {}
            div = run.diverged if run is not None and m else False
            ours_mean, ours_rms = _f(m.get("err_mean")), _f(m.get("rms_axis_mean"))
            t_start = _f(m.get("t_start"))
            n, n_plan = _f(m.get("n_steps")), _f(m.get("n_steps_planned"))
            dt = run.log.dt if run is not None and run.log is not None else math.nan
            rows.append({
                "current": cur,
                "noise": "with" if noisy else "without",
                "noise_in_cost": (variant == "literal") if noisy else False,
                "variant": variant,
                "scenario": name,
                "paper_average_m": p_avg,
                "err_mean_m": ours_mean,
                "ratio_mean": ours_mean / p_avg,
                "paper_rms_m": p_rms,
                "rms_axis_mean_m": ours_rms,
                "ratio_rms": ours_rms / p_rms,
                "err_rms_m": _f(m.get("err_rms")),
                "err_max_m": _f(m.get("err_max")),
                "err_final_m": _f(m.get("err_final")),
                "window_start_s": t_start,
                "window_end_s": n * dt if math.isfinite(dt) else math.nan,
                "diverged": bool(div),
                "diverged_time_s": _f(m.get("diverged_time")) if div else math.nan,
                "n_steps": n,
                "n_steps_planned": n_plan,
                "status": "ok" if m else "missing",
            })
    return pd.DataFrame(rows)


def _fmt(v: Any, digits: int = 4) -> str:
    if isinstance(v, bool | np.bool_):
        return "yes" if v else "no"
    if isinstance(v, int | np.integer):
        return str(v)
    if isinstance(v, float | np.floating):
        x = float(v)
        if not math.isfinite(x):
            return "–"
        if abs(x) >= 1e5:
            return f"{x:.{digits - 1}e}"
        return f"{x:.{digits}g}"
    return str(v)


def markdown_table(header: list[str], rows: list[list[Any]], align: str | None = None) -> str:
    align = align or "l" * len(header)
    sep = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(sep) + " |"]
    lines += ["| " + " | ".join(_fmt(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def comparison_markdown(df: pd.DataFrame) -> str:
    header = [
        "current", "noise", "MPC cost", "paper average", "ours err_mean", "ratio",
        "paper RMS", "ours rms_axis_mean", "ratio", "ours err_rms", "window [s]", "diverged",
    ]
    rows = []
    tuples: Any = df.itertuples(index=False)
    for r in tuples:
        if r.status == "missing":
            rows.append([
                CURRENT_LABEL[r.current], r.noise, _cost_label(r), r.paper_average_m,
                "missing", "", r.paper_rms_m, "missing", "", "", "", "",
            ])
            continue
        if r.diverged:
            div = f"**at t = {r.diverged_time_s:g} s** ({int(r.n_steps)}/{int(r.n_steps_planned)} steps)"
        else:
            div = "no"
        window = f"{r.window_start_s:g} – {r.window_end_s:g}"
        rows.append([
            CURRENT_LABEL[r.current], r.noise, _cost_label(r), r.paper_average_m, r.err_mean_m,
            _ratio(r.ratio_mean), r.paper_rms_m, r.rms_axis_mean_m, _ratio(r.ratio_rms),
            r.err_rms_m, window, div,
        ])
    return markdown_table(header, rows, "lllrrrrrrrll")


def _cost_label(r: Any) -> str:
    if r.noise == "without":
        return "–"
    return "n(k) in cost (eqs 60-72)" if r.variant == "literal" else "honest (no n(k))"


def _ratio(v: float) -> str:
    if not math.isfinite(v):
        return "–"
    return f"{v:.3g}x" if v < 1e4 else f"{v:.2e}x"


# --------------------------------------------------------------------------------------
# feasibility
# --------------------------------------------------------------------------------------
def _reference_scenario(runs: dict[str, Run], trajectory: str, configs: Path | None) -> Scenario | None:
    for cur in CURRENTS:
        for suffix in ("_clean", "", HONEST_SUFFIX):
            run = runs.get(f"{trajectory}_{cur}{suffix}")
            if run is not None and run.scenario is not None:
                return run.scenario
    if configs is not None:
        from rovtrack.config import load_scenario

        try:
            return load_scenario(configs / f"{trajectory}_none_clean.yaml")
        except ConfigError:
            return None
    return None


def _vec(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{a:.2f}" for a in v) + ")"


def feasibility_cases(
    runs: dict[str, Run], configs: Path | None
) -> list[Case]:
    """(trajectory, current label, current, result) along each reference."""
    out = []
    for traj in ("sine", "spiral"):
        s = _reference_scenario(runs, traj, configs)
        if s is None:
            continue
        cases: list[tuple[str, np.ndarray | None]] = [("none", None)]
        const = runs.get(f"{traj}_constant_clean")
        cur_const = np.array([-0.3, 0.3, 0.3])
        if const is not None and const.log is not None and len(const.log.current):
            cur_const = const.log.current[0, :3]
        cases.append((f"constant {_vec(cur_const)} m/s", cur_const))
        rnd = runs.get(f"{traj}_random_clean")
        if rnd is not None and rnd.log is not None and len(rnd.log.current):
            c = rnd.log.current[:, :3]
            if np.allclose(c, c[0]):  # drawn once per run: a constant current
                cases.append((f"random, as drawn {_vec(c[0])} m/s", c[0]))
        for label, cur in cases:
            out.append((traj, label, cur, feasibility.check_scenario(s, cur)))
    return out


def feasibility_frame(cases: list[Case]) -> pd.DataFrame:
    frames = []
    for traj, label, _cur, res in cases:
        df = res.frame()
        df.insert(0, "current", label)
        df.insert(0, "trajectory", traj)
        frames.append(df)
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def feasibility_markdown(df: pd.DataFrame) -> str:
    header = [
        "reference", "current", "axis", "max abs tau_d", "max abs step change",
        "bound h_max", "change / bound", "steps over bound", "steps to build tau_d(0)",
    ]
    rows = []
    tuples: Any = df.itertuples(index=False)
    for r in tuples:
        over = f"**{r.steps_over}/{r.n_steps}**" if r.steps_over else f"0/{r.n_steps}"
        ratio = f"**{r.ratio:.2f}**" if r.ratio > 1 else f"{r.ratio:.2f}"
        rows.append([
            r.trajectory, r.current, f"{r.axis} [{r.unit}]", f"{r.tau_max_abs:.0f}",
            f"{r.dtau_max_abs:.1f}", f"{r.h_max:g}", ratio, over, r.ramp_steps,
        ])
    return markdown_table(header, rows, "lllrrrrrr")


# --------------------------------------------------------------------------------------
# figures
# --------------------------------------------------------------------------------------
def _desired_path(run: Run) -> np.ndarray | None:
    """The whole planned reference (also past a divergence), from the stored config."""
    if run.scenario is not None:
        s = run.scenario
        return s.trajectory.pose(s.sim.dt * np.arange(s.sim.n_steps + 1))
    if run.log is not None:
        return run.log.ref
    return None


def _finite_states(log: SimLog) -> np.ndarray:
    ok = np.all(np.isfinite(log.x[:, :3]), axis=1)
    return log.x[ok]


def _duration(run: Run) -> float:
    if run.scenario is not None:
        return run.scenario.sim.duration
    assert run.log is not None
    return run.log.n_steps_planned * run.log.dt


def _missing_panel(ax: Any, text: str) -> None:
    put = ax.text2D if hasattr(ax, "text2D") else ax.text  # 3D axes place 2D text apart
    put(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, fontsize=7,
            color="0.4", wrap=True)


def _names(spec: FigureSpec, cur: str) -> list[tuple[str, str, str]]:
    """(run name, label, line style) of the curves in one panel."""
    if not spec.noisy:
        return [(f"{spec.trajectory}_{cur}_clean", "actual", "-")]
    return [
        (f"{spec.trajectory}_{cur}", "actual, n(k) in MPC cost (literal)", "-"),
        (f"{spec.trajectory}_{cur}{HONEST_SUFFIX}", "actual, honest MPC", "--"),
    ]


def _legend_below(fig: Any, axes: Iterable[Any], ncol: int = 4) -> None:
    """One figure legend (unique labels over all panels) under the panels."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    if seen:
        fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=ncol,
                   fontsize=7, frameon=False)


def _fig_trajectories(spec: FigureSpec, runs: dict[str, Run]) -> tuple[Any, int]:
    fig = plt.figure(figsize=(WIDTH, 3.0))
    n_curves = 0
    axes = []
    for i, cur in enumerate(CURRENTS):
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        axes.append(ax)
        ax.set_title(CURRENT_LABEL[cur], y=0.92)
        names = _names(spec, cur)
        present = [(n, lab, ls) for n, lab, ls in names if runs.get(n) and runs[n].log is not None]
        if not present:
            ax.set_axis_off()
            _missing_panel(ax, "missing:\n" + "\n".join(n for n, _, _ in names))
            continue
        ref = _desired_path(runs[present[0][0]])
        if ref is not None:
            ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], color="k", lw=1.0, label="desired")
            ax.scatter([ref[0, 0]], [ref[0, 1]], [ref[0, 2]], marker="o", color="k", s=10,
                       label="desired start")
        for j, (name, label, ls) in enumerate(present):
            run = runs[name]
            assert run.log is not None
            x = _finite_states(run.log)
            ax.plot(x[:, 0], x[:, 1], x[:, 2], ls, color=f"C{j}", label=label)
            n_curves += 1
            if run.diverged:
                ax.scatter([x[-1, 0]], [x[-1, 1]], [x[-1, 2]], marker="x", color="r", s=30,
                           label="divergence (run ends)")
        x0 = runs[present[0][0]].log.x[0]  # type: ignore[union-attr]
        ax.scatter([x0[0]], [x0[1]], [x0[2]], marker="o", facecolors="none", edgecolors="C0",
                   s=14, label="ROV start")
        ax.set_xlabel("x [m]", labelpad=-5)
        ax.set_ylabel("y [m]", labelpad=-5)
        ax.set_zlabel("z [m] (down)", labelpad=-6)
        ax.tick_params(pad=-3)
        ax.set_box_aspect(None, zoom=0.9)
    fig.subplots_adjust(left=0.0, right=0.95, bottom=0.08, top=1.0, wspace=0.1)
    _legend_below(fig, axes, ncol=3)
    return fig, n_curves


def _mark_divergence(ax: Any, run: Run, color: str) -> None:
    if run.diverged and math.isfinite(run.diverged_time):
        ax.axvline(run.diverged_time, color=color, ls=":", lw=1)
        ax.text(run.diverged_time, 0.5, f"  diverged at t = {run.diverged_time:g} s\n"
                f"  ({run.log.diverged_reason if run.log is not None else 'see log'})",
                transform=ax.get_xaxis_transform(), va="center", ha="left", fontsize=7,
                color="r")


def _fig_errors(spec: FigureSpec, runs: dict[str, Run]) -> tuple[Any, int]:
    cols = 2 if spec.noisy else 1
    fig, axes = plt.subplots(3, cols, figsize=(WIDTH, 6.2), squeeze=False, sharex=True)
    n_curves = 0
    for i, cur in enumerate(CURRENTS):
        for j, (name, label, _ls) in enumerate(_names(spec, cur)):
            ax = axes[i, j]
            what = label.removeprefix("actual, ")
            ax.set_title(f"{CURRENT_LABEL[cur]}: {what}" if spec.noisy else CURRENT_LABEL[cur])
            run = runs.get(name)
            if run is None or run.log is None:
                _missing_panel(ax, f"missing: {name}/log.h5")
                continue
            log = run.log
            t = log.dt * np.arange(len(log.x))
            e = log.ref[:, :3] - log.x[:, :3]
            for k, axis in enumerate("xyz"):
                ax.plot(t, e[:, k], lw=0.9, color=f"C{k}", label=f"$e_{axis}$")
            ax.plot(t, np.linalg.norm(e, axis=1), color="k", lw=1.1, label="$|e|$")
            ax.set_xlim(0, _duration(run))
            _mark_divergence(ax, run, "r")
            ax.set_ylabel("$p_d - p$ [m]")
            n_curves += 1
        for j in range(cols):
            axes[-1, j].set_xlabel("time t [s]")
    fig.tight_layout(rect=(0, 0.03, 1, 1), h_pad=0.6)
    _legend_below(fig, axes.flat, ncol=4)
    return fig, n_curves


def _fig_thrust(spec: FigureSpec, runs: dict[str, Run]) -> tuple[Any, int]:
    fig, axes = plt.subplots(3, 1, figsize=(WIDTH, 6.0), sharex=True)
    n_curves = 0
    for i, cur in enumerate(CURRENTS):
        ax = axes[i]
        name = _names(spec, cur)[0][0]
        ax.set_title(f"{CURRENT_LABEL[cur]} ({name})")
        run = runs.get(name)
        if run is None or run.log is None:
            _missing_panel(ax, f"missing: {name}/log.h5")
            continue
        log = run.log
        for k in range(7):
            kind = "horizontal" if k < 4 else "vertical"
            ax.plot(log.t, log.thrust[:, k], lw=0.9, color=f"C{k}", label=f"$F_{k + 1}$ ({kind})")
        ax.set_xlim(0, _duration(run))
        _mark_divergence(ax, run, "r")
        ax.set_ylabel("thrust [N]")
        n_curves += 1
    axes[-1].set_xlabel("time t [s]")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    _legend_below(fig, axes, ncol=4)
    return fig, n_curves


def _fig_feasibility(cases: list[Case]) -> Any:
    trajs = [c for c in ("sine", "spiral") if any(t == c for t, *_ in cases)]
    fig, axes = plt.subplots(1, len(trajs), figsize=(WIDTH, 2.8), squeeze=False, sharey=True)
    for ax, traj in zip(axes[0], trajs, strict=True):
        for ci, (_t, label, _c, res) in enumerate(c for c in cases if c[0] == traj):
            worst = np.max(np.abs(res.dtau) / res.h_max, axis=1)
            ax.plot(res.t[1:], worst, color=f"C{ci}", label=label)
        ax.axhline(1.0, color="r", ls="--", lw=1, label="bound $|h| \\leq h_{max}$")
        ax.set_yscale("log")
        ax.set_title(f"{traj}: required per-step change of $\\tau_d$")
        ax.set_xlabel("time t [s]")
    axes[0, 0].set_ylabel("max over axes of\n$|\\Delta\\tau_{d,i}| / h_{max,i}$ [-]")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    _legend_below(fig, axes.flat, ncol=4)
    return fig


def _save(fig: Any, out: Path, stem: str, formats: tuple[str, ...] = ("png", "pdf")) -> list[Path]:
    paths = [out / f"{stem}.{ext}" for ext in formats]
    for p in paths:
        with atomic_write(p) as tmp:
            fig.savefig(tmp, format=p.suffix[1:])
    plt.close(fig)
    return paths


#: the diagnostic figure of the literal ESKF in the noisy runs (report section "Diverged runs")
ESKF_FIGURE = "fig_eskf_literal"


def _fig_eskf_literal(runs: dict[str, Run]) -> tuple[Any, int]:
    """What the literal ESKF estimates before the noisy runs diverge: the body-frame current
    estimate against the true one, and the position estimation error (spiral, honest runs)."""
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 3.2), squeeze=False)
    n_curves = 0
    for i, cur in enumerate(CURRENTS):
        name = f"spiral_{cur}{HONEST_SUFFIX}"
        run = runs.get(name)
        if run is None or run.log is None or run.log.n == 0:
            continue
        log = run.log
        t = log.t
        d_est = np.linalg.norm(log.d_hat[:, :3], axis=1)
        d_true = np.linalg.norm(log.current_body[:, :3], axis=1)
        e_pos = np.linalg.norm(log.x_hat[:, :3] - log.x[: log.n, :3], axis=1)
        lab = CURRENT_LABEL[cur]
        axes[0, 0].plot(t, d_est, color=f"C{i}", lw=1.0, label=f"estimate, {lab}")
        axes[0, 0].plot(t, d_true, color=f"C{i}", lw=0.8, ls=":", label=f"true, {lab}")
        axes[0, 1].plot(t, e_pos, color=f"C{i}", lw=1.0, label=lab)
        n_curves += 1
    axes[0, 0].set_title("current estimate $|\\hat d_{1:3}|$ vs true $|\\nu_c|$")
    axes[0, 0].set_ylabel("current [m/s]")
    axes[0, 1].set_title("position estimation error $|\\hat p - p|$")
    axes[0, 1].set_ylabel("error [m]")
    for ax in axes.flat:
        ax.set_xlabel("time t [s]")
        ax.set_yscale("log")
    fig.suptitle("Literal ESKF (section 4 constants) in the noisy spiral runs (honest "
                 "controller), up to the divergence", fontsize=9)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    _legend_below(fig, axes.flat[:1], ncol=3)
    return fig, n_curves


# --------------------------------------------------------------------------------------
# tuned scenarios (NOT the paper's settings: configs/tuned/, docs/tuned.md)
# --------------------------------------------------------------------------------------
#: start of the "after the transient" window of the tuned tables [s] (docs/tuned.md)
TUNED_WINDOW = 30.0
#: attitude error RMS over t >= TUNED_WINDOW [rad] above which a run that is not flagged as
#: diverged has lost its attitude ("tumbles" in docs/tuned.md); the working runs stay below 0.1
TUMBLE_ATT_RMS = 1.0
TUNED_FIGURES = {traj: f"fig_tuned_{traj}_errors" for traj in ("spiral", "sine")}
TUNED_TABLES = {traj: f"table_tuned_{traj}" for traj in ("spiral", "sine")}
TUNED_TITLE = "## Tuned scenarios (NOT the paper's settings)"


def expected_tuned_runs() -> list[str]:
    """``tuned_<stem>`` for the twelve paper stems (configs/tuned/<stem>.yaml)."""
    return [TUNED_PREFIX + n for n in PAPER_SCENARIOS]


def _window(run: Run, t_start: float) -> dict[str, Any]:
    """Metrics over ``t >= t_start``: from the log, else from metrics.csv if its window is it."""
    if run.log is not None:
        return compute_metrics(run.log, t_start)
    if run.metrics is not None and math.isclose(_f(run.metrics.get("t_start")), t_start):
        return run.metrics
    return {}


def tuned_table(tuned: dict[str, Run], runs: dict[str, Run], trajectory: str) -> pd.DataFrame:
    """One row per current and noise case: the tuned run (whole run and ``t >= 30 s``) beside
    the paper's numbers and the literal run's ``err_mean`` (its window, t >= 0)."""
    rows: list[dict[str, Any]] = []
    for cur in CURRENTS:
        for noisy in (False, True):
            stem = f"{trajectory}_{cur}{'' if noisy else '_clean'}"
            name = TUNED_PREFIX + stem
            p_avg, p_rms = PAPER[(trajectory, cur, noisy)]
            lit = runs.get(stem)
            lm = lit.metrics if lit is not None and lit.metrics is not None else {}
            run = tuned.get(name)
            a = _window(run, 0.0) if run is not None and _usable(run) else {}
            b = _window(run, TUNED_WINDOW) if run is not None and a else {}
            sc = run.scenario if run is not None else None
            div = bool(a) and run is not None and run.diverged
            dt = run.log.dt if run is not None and run.log is not None else math.nan
            att = _f(b.get("att_err_rms"))
            rows.append({
                "scenario": name,
                "label": sc.provenance.label if sc is not None else "",
                "current": cur,
                "noise": "with" if noisy else "without",
                "paper_average_m": p_avg,
                "paper_rms_m": p_rms,
                "literal_scenario": stem,
                "literal_err_mean_m": _f(lm.get("err_mean")),
                "literal_t_start_s": _f(lm.get("t_start")),
                "literal_diverged_time_s": (
                    _f(lm.get("diverged_time")) if lit is not None and lm and lit.diverged else math.nan
                ),
                "err_mean_m": _f(a.get("err_mean")),
                "rms_axis_mean_m": _f(a.get("rms_axis_mean")),
                "err_max_m": _f(a.get("err_max")),
                "err_mean_30_m": _f(b.get("err_mean")),
                "rms_axis_mean_30_m": _f(b.get("rms_axis_mean")),
                "err_max_30_m": _f(b.get("err_max")),
                "att_err_rms_30_rad": att,
                "attitude_lost": bool(math.isfinite(att) and att > TUMBLE_ATT_RMS),
                "window_end_s": _f(a.get("n_steps")) * dt,
                "diverged": div,
                "diverged_time_s": _f(a.get("diverged_time")) if div else math.nan,
                "diverged_reason": (run.log.diverged_reason if div and run is not None
                                    and run.log is not None else ""),
                "changes": " ".join(sc.provenance.changes.split()) if sc is not None else "",
                "status": "ok" if a else "missing",
            })
    return pd.DataFrame(rows)


def tuned_markdown(df: pd.DataFrame) -> str:
    w0, w1 = "t ≥ 0", f"t ≥ {TUNED_WINDOW:g} s"
    header = [
        "scenario (TUNED)", "current", "noise", "paper average", "paper RMS",
        f"literal err_mean ({w0})", f"tuned err_mean ({w0})", f"tuned rms_axis_mean ({w0})",
        f"tuned err_max ({w0})", f"tuned err_mean ({w1})", f"tuned rms_axis_mean ({w1})",
        f"tuned err_max ({w1})", "diverged",
    ]
    rows = []
    tuples: Any = df.itertuples(index=False)
    for r in tuples:
        if math.isfinite(r.literal_err_mean_m):
            lit = _fmt(r.literal_err_mean_m)
            if math.isfinite(r.literal_diverged_time_s):
                lit += f" (diverged at {r.literal_diverged_time_s:g} s)"
        else:
            lit = "missing"
        head = [f"`{r.scenario}`", CURRENT_LABEL[r.current], r.noise, r.paper_average_m,
                r.paper_rms_m, lit]
        if r.status == "missing":
            rows.append([*head, "missing", "", "", "", "", "", ""])
            continue
        if r.diverged:
            div = f"**yes, at t = {r.diverged_time_s:g} s**" + (
                f" ({r.diverged_reason})" if r.diverged_reason else "")
        elif r.attitude_lost:
            div = (f"no, but attitude lost (attitude error RMS {r.att_err_rms_30_rad:.2g} rad "
                   f"for {w1})")
        else:
            div = "no"
        rows.append([*head, r.err_mean_m, r.rms_axis_mean_m, r.err_max_m, r.err_mean_30_m,
                     r.rms_axis_mean_30_m, r.err_max_30_m, div])
    table = markdown_table(header, rows, "lllrrrrrrrrrl")
    by_text: dict[str, list[str]] = {}  # scenarios with the same changes share one line
    every: Any = df.itertuples(index=False)
    for r in every:
        if r.status == "ok":
            by_text.setdefault(f"(provenance.label: {r.label or '?'}): {r.changes}", []).append(r.scenario)
    changes = [", ".join(f"`{n}`" for n in ns) + f" {text}" for text, ns in by_text.items()]
    return (table + "\n\nWhat the tuned scenarios change (`provenance.changes` of the stored "
            "configuration):\n\n" + "\n".join(f"- {c}" for c in changes))


def _tuned_section(
    tuned: dict[str, Run], md: dict[str, str], figs: list[str], tuned_doc: str
) -> str:
    n_div = sum(r.diverged for r in tuned.values())
    L = [f"\n{TUNED_TITLE}\n"]
    L.append(
        "**These runs do not use the paper's settings.** `configs/tuned/<stem>.yaml` "
        "(`provenance.label: tuned`, run as `tuned_<stem>`) extend the literal scenario and "
        "change the MPC weights and horizon, the ESKF's noise model and linearisation and, for "
        "the sine, the increment bounds (each scenario's `provenance.changes` is listed under "
        "its table; the reasons and a three-seed study are in "
        f"[docs/tuned.md]({tuned_doc})). Plant, vehicle, references, initial states, currents "
        "and measurement noise are the paper's, and no tuned run puts the realised noise in "
        "the MPC cost (`mpc.noise_in_cost: false`). They show what the method gives once "
        "tuned, not what the paper's settings give; seed 0 only.\n"
    )
    L.append(
        f"{len(tuned)} of {len(expected_tuned_runs())} tuned runs found, {n_div} diverged. "
        "Metrics from each `log.h5` with `rovtrack.sim.metrics.compute(log, t_start)`: over the "
        f"whole run (t ≥ 0, the window of the paper tables above, including the 5 m / 8.7 m "
        f"initial offset) and after the transient (t ≥ {TUNED_WINDOW:g} s). *literal err_mean* "
        "is the paper-settings run of the same scenario (noisy: with n(k) in the MPC cost), "
        "over its own window, up to its divergence. *attitude lost*: not flagged as "
        f"diverged but the attitude error RMS over t ≥ {TUNED_WINDOW:g} s exceeds "
        f"{TUMBLE_ATT_RMS:g} rad (the working runs stay below 0.1 rad): the vehicle tumbles. "
        "Metres unless stated.\n"
    )
    for traj, title in (("spiral", "spiral (eq 80, 0 <= t < 200 s)"),
                        ("sine", "sine (eq 79, 0 <= t < 100 s)")):
        L.append(f"### TUNED {title}\n")
        L.append(md[traj] + "\n")
        L.append(f"CSV: [{TUNED_TABLES[traj]}.csv]({TUNED_TABLES[traj]}.csv).\n")
    for stem in figs:
        traj = next(t for t, st in TUNED_FIGURES.items() if st == stem)
        L.append(f"### TUNED {traj}: position-error norm, without and with noise\n")
        L.append(f"![TUNED {traj} position errors]({stem}.png)\n")
    return "\n".join(L)


def _fig_tuned_errors(trajectory: str, tuned: dict[str, Run]) -> tuple[Any, int]:
    """|p_d - p| of the six tuned runs of one trajectory, without and with noise (log y)."""
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 3.4), squeeze=False, sharey=True)
    n_curves = 0
    for j, noisy in enumerate((False, True)):
        ax = axes[0, j]
        ax.set_title(f"TUNED {trajectory}, {'with' if noisy else 'without'} measurement noise")
        missing, duration = [], 0.0
        for i, cur in enumerate(CURRENTS):
            name = f"{TUNED_PREFIX}{trajectory}_{cur}{'' if noisy else '_clean'}"
            run = tuned.get(name)
            if run is None or run.log is None:
                missing.append(name)
                continue
            log = run.log
            t = log.dt * np.arange(len(log.x))
            e = np.linalg.norm(log.ref[:, :3] - log.x[:, :3], axis=1)
            ax.plot(t, e, color=f"C{i}", lw=0.9, label=f"tuned, {CURRENT_LABEL[cur]}")
            ax.axhline(PAPER[(trajectory, cur, noisy)][0], color=f"C{i}", ls=":", lw=0.9,
                       label="paper's average (dotted, per current)" if i == 0 else None)
            if run.diverged:
                ok = np.flatnonzero(np.isfinite(e))
                if ok.size:
                    ax.plot(t[ok[-1]], e[ok[-1]], "x", color="r", ms=6, label="divergence (run ends)")
            duration = max(duration, _duration(run))
            n_curves += 1
        if missing:
            _missing_panel(ax, "missing:\n" + "\n".join(missing))
        if duration > 0:
            ax.set_yscale("log")
            ax.set_xlim(0, duration)
            if duration > TUNED_WINDOW:
                ax.axvline(TUNED_WINDOW, color="0.4", ls="--", lw=0.8,
                           label=f"t = {TUNED_WINDOW:g} s (start of the after-transient window)")
        ax.set_xlabel("time t [s]")
    axes[0, 0].set_ylabel("position error $|p_d - p|$ [m]")
    fig.suptitle(f"TUNED settings (configs/tuned/, NOT the paper's): {trajectory}, "
                 "position-error norm", fontsize=9)
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    _legend_below(fig, axes.flat, ncol=3)
    return fig, n_curves


# --------------------------------------------------------------------------------------
# the report
# --------------------------------------------------------------------------------------
@dataclass
class ReportResult:
    out: Path
    written: list[Path] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    found: list[str] = field(default_factory=list)

    @property
    def built(self) -> bool:
        return bool(self.written)


def _write_text(path: Path, text: str, res: ReportResult) -> None:
    with atomic_write(path) as tmp:
        tmp.write_text(text)
    res.written.append(path)


def _span(lo: float, hi: float, fmt: str = ".3g", unit: str = "") -> str:
    a, b = format(lo, fmt), format(hi, fmt)
    return f"{a}{unit}" if a == b else f"{a} – {b}{unit}"


def _summary_lines(tables: dict[str, pd.DataFrame]) -> list[str]:
    lines = []
    for traj, df in tables.items():
        ok = df[df.status == "ok"]
        if ok.empty:
            continue
        clean = ok[ok.noise == "without"]
        noisy = ok[ok.noise == "with"]
        if not clean.empty:
            lines.append(
                f"- **{traj}, without noise**: err_mean "
                f"{_span(clean.err_mean_m.min(), clean.err_mean_m.max(), unit=' m')} against the "
                f"paper's {_span(clean.paper_average_m.min(), clean.paper_average_m.max(), 'g', ' m')}"
                f" (ours / paper: {_span(clean.ratio_mean.min(), clean.ratio_mean.max())}); "
                f"{int(clean.diverged.sum())} of {len(clean)} runs diverged."
            )
        if not noisy.empty:
            div = noisy[noisy.diverged]
            when = sorted({f"{v:g}" for v in div.diverged_time_s})
            lines.append(
                f"- **{traj}, with noise**: {len(div)} of {len(noisy)} runs diverged"
                + (f" (at t = {', '.join(when)} s)" if when else "")
                + "; err_mean over what exists "
                f"{_span(noisy.err_mean_m.min(), noisy.err_mean_m.max(), unit=' m')} against the "
                f"paper's {_span(noisy.paper_average_m.min(), noisy.paper_average_m.max(), 'g', ' m')}."
            )
    return lines


def _divergence_lines(runs: dict[str, Run]) -> list[str]:
    reasons: dict[str, list[str]] = {}
    for n, r in runs.items():
        if r.diverged:
            why = r.log.diverged_reason if r.log is not None else "reason not logged"
            reasons.setdefault(why, []).append(n)
    return [
        f"- {len(ns)} run(s) ended with *{why}*: " + ", ".join(f"`{n}`" for n in ns) + "."
        for why, ns in reasons.items()
    ]


def _honest_lines(tables: dict[str, pd.DataFrame]) -> list[str]:
    out = []
    for traj, df in tables.items():
        lit = df[(df.noise == "with") & (df.variant == "literal") & (df.status == "ok")]
        hon = df[(df.noise == "with") & (df.variant == "honest") & (df.status == "ok")]
        pairs = lit.merge(hon, on="current", suffixes=("_lit", "_hon"))
        if pairs.empty:
            continue
        rel = (pairs.err_mean_m_hon / pairs.err_mean_m_lit - 1) * 100
        rel_rms = (pairs.rms_axis_mean_m_hon / pairs.rms_axis_mean_m_lit - 1) * 100
        t_lit = pairs.diverged_time_s_lit.fillna(-1.0)
        t_hon = pairs.diverged_time_s_hon.fillna(-1.0)
        differ = pairs[(pairs.diverged_lit != pairs.diverged_hon) | (t_lit != t_hon)]
        if differ.empty:
            div = "every run diverges (or not) at the same time."
        else:
            div = "divergence differs: " + ", ".join(
                f"{CURRENT_LABEL.get(str(r.current), r.current)} at t = "
                f"{_fmt(r.diverged_time_s_lit)} s with the term, "
                f"{_fmt(r.diverged_time_s_hon)} s without" for r in differ.itertuples()
            ) + "."
        out.append(
            f"- {traj}: without the oracle noise term in the MPC cost (`*_honest`), err_mean "
            f"changes by {rel.min():+.1f}% to {rel.max():+.1f}% and rms_axis_mean by "
            f"{rel_rms.min():+.1f}% to {rel_rms.max():+.1f}%; " + div
        )
    return out


def _choices(runs: dict[str, Run], paper_md: str) -> str:
    """The interpretation choices behind these runs, with their values as run."""
    s = next((r.scenario for r in runs.values() if r.scenario is not None), None)
    noisy = next((r.scenario for n, r in runs.items()
                  if r.scenario is not None and not n.endswith("_clean")), None)
    rnd = next((r.scenario for n, r in runs.items()
                if r.scenario is not None and "_random" in n), None)

    def val(sc: Scenario | None, path: str) -> str:
        if sc is None:
            return "(no run)"
        node: Any = sc
        for part in path.split("."):
            node = getattr(node, part, None)
        if isinstance(node, list | tuple):
            return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in node) + "]"
        return str(getattr(node, "value", node))

    rows = [
        ["Table 2's RMS below its average: which definitions are compared", "(report)",
         "err_mean vs 'average', rms_axis_mean vs 'RMS'; err_rms shown", "18"],
        ["Metrics window ('after 5 minutes' / 'in about 5 seconds')", "metrics.t_start",
         val(s, "metrics.t_start") + " s", "18"],
        ["Realised noise n(k) in the MPC cost (eqs 60-72)", "mpc.noise_in_cost",
         f"{val(noisy, 'mpc.noise_in_cost')} in the literal noisy runs, False in *_honest", "11"],
        ["Literal weights Q_y, Q_u", "mpc.Q_y, mpc.Q_u",
         f"{val(s, 'mpc.Q_y')}, {val(s, 'mpc.Q_u')}", "12"],
        ["Increment bounds only (no absolute thrust limit)", "mpc.h_max",
         val(s, "mpc.h_max"), "13, 19, 20"],
        ["F(k) printed with 7 entries", "noise.F", val(noisy, "noise.F"), "15"],
        ["Random current drawn once per run or every step", "current.resample",
         val(rnd, "current.resample"), "16"],
        ["Truth plant integrator (controller model: Euler, eq 21)",
         "plant.integrator, plant.substeps",
         f"{val(s, 'plant.integrator')}, {val(s, 'plant.substeps')}", "4"],
        ["M dV/dt (paper) or M dV_r/dt (Fossen)", "plant.dynamics", val(s, "plant.dynamics"), "2"],
        ["Restoring forces (eq 17 says R = 0; Table 1 has z_b)", "plant.restoring",
         val(s, "plant.restoring"), "3"],
        ["Desired attitude never given", "trajectory.attitude", val(s, "trajectory.attitude"), "10"],
        ["ESKF weights R0, theta0, q_k", "estimator.R0, estimator.theta0, estimator.q_k",
         f"{val(s, 'estimator.R0')}, {val(s, 'estimator.theta0')}, {val(s, 'estimator.q_k')}",
         "6-8"],
        ["Initial estimate (not given)", "estimator.x0", val(s, "estimator.x0"), "7"],
        ["Fig 8 (sine thrust) from the runs without noise, Fig 13 (spiral) with noise",
         "(report)", "as the captions say", "–"],
    ]
    table = markdown_table(["choice", "config field", "value in these runs", "PAPER_NOTES"], rows)
    return (
        f"Every choice, why it was taken and how to change it: [docs/paper.md]({paper_md}), "
        "reproduced in full below. The ones that shape these numbers, with the values the runs "
        "used (read from the resolved configuration stored in each `log.h5`):\n\n" + table
        + "\n\n" + _all_decisions()
    )


def _all_decisions() -> str:
    """Every decision of docs/paper.md (its sections from "Model" on, headings demoted)."""
    path = Path(__file__).resolve().parents[2] / "docs" / "paper.md"
    try:
        text = path.read_text()
    except OSError:
        return "(docs/paper.md is not beside this installation: see the source repository)"
    start = text.find("\n## ")
    body = text[start + 1:] if start >= 0 else text
    body = "\n".join("###" + line[2:] if line.startswith("## ") else line for line in body.splitlines())
    return "### Every decision, from docs/paper.md\n\n" + body.strip()


def _outputs(out: Path) -> list[Path]:
    """Every file name :func:`build` may write (and so may replace) in ``out``."""
    stems = [spec.stem for spec in FIGURES] + ["fig_feasibility", ESKF_FIGURE]
    names = [f"{st}.{ext}" for st in stems for ext in ("png", "pdf")]
    names += [f"{st}.{ext}" for st in TUNED_FIGURES.values() for ext in ("png", "pdf")]
    names += [f"{t}.{ext}" for t in ("table2_spiral", "table_sine", "feasibility",
                                     *TUNED_TABLES.values()) for ext in ("csv", "md")]
    return [out / n for n in [*names, "report.md"]]


def build(
    results: Path, out: Path | None = None, configs: Path | None = None,
    paper_md: Path | None = None, formats: tuple[str, ...] = ("png", "pdf"),
) -> ReportResult:
    """Build everything that the runs in ``results`` allow (see the module docstring)."""
    results = Path(results)
    out = Path(out) if out is not None else results / "report"
    res = ReportResult(out)
    names, tuned_names = expected_runs(), expected_tuned_runs()
    if results.is_dir():
        every = load_runs(results, [*names, *tuned_names])
    else:
        every = {n: Run(n, notes=[f"{results} does not exist"]) for n in [*names, *tuned_names]}
    for n, r in every.items():
        if _usable(r):
            res.found.append(n)
            res.problems += [f"{n}: {note}" for note in r.notes]
        else:
            res.missing.append(n)
            res.problems += [f"{n}: {note}" for note in r.notes if "unreadable" in note]
    if not res.found:
        return res
    out.mkdir(parents=True, exist_ok=True)
    for old in _outputs(out):  # no stale figure survives a rebuild from fewer runs
        old.unlink(missing_ok=True)
    runs = {n: every[n] for n in names if _usable(every[n])}
    tuned = {n: every[n] for n in tuned_names if _usable(every[n])}
    for n, r in runs.items():
        label = r.scenario.provenance.label if r.scenario is not None else None
        if label is not None and not n.endswith(HONEST_SUFFIX) and label != "paper":
            res.problems.append(f"{n}: provenance.label is '{label}', not 'paper': not the "
                                "paper's literal settings")
    for n, r in tuned.items():
        label = r.scenario.provenance.label if r.scenario is not None else None
        if label is not None and label != "tuned":
            res.problems.append(f"{n}: provenance.label is '{label}', not 'tuned'")

    with plt.rc_context(STYLE):  # type: ignore[arg-type]
        figures: list[tuple[FigureSpec | None, str, str]] = []
        for spec in FIGURES:
            maker = {"trajectories": _fig_trajectories, "errors": _fig_errors,
                     "thrust": _fig_thrust}[spec.kind]
            try:
                fig, n_curves = maker(spec, runs)
            except Exception as exc:  # one bad figure must not stop the rest
                plt.close("all")
                res.problems.append(f"Fig {spec.number}: not drawn ({type(exc).__name__}: {exc})")
                continue
            if n_curves == 0:
                plt.close(fig)
                res.problems.append(f"Fig {spec.number}: no run to draw (all its scenarios missing)")
                continue
            res.written += _save(fig, out, spec.stem, formats)
            figures.append((spec, spec.stem, spec.caption))
        cases = feasibility_cases(runs, configs)
        if cases:
            res.written += _save(_fig_feasibility(cases), out, "fig_feasibility", formats)
        try:
            fig, n_curves = _fig_eskf_literal(runs)
            if n_curves:
                res.written += _save(fig, out, ESKF_FIGURE, formats)
            else:
                plt.close(fig)
        except Exception as exc:  # a diagnostic figure must not stop the report
            plt.close("all")
            res.problems.append(f"ESKF figure: not drawn ({type(exc).__name__}: {exc})")
        tuned_figs: list[str] = []
        for traj, stem in TUNED_FIGURES.items():
            try:
                fig, n_curves = _fig_tuned_errors(traj, tuned)
            except Exception as exc:
                plt.close("all")
                res.problems.append(f"tuned {traj} figure: not drawn ({type(exc).__name__}: {exc})")
                continue
            if n_curves == 0:
                plt.close(fig)
                res.problems.append(f"tuned {traj} figure: no run to draw (all tuned {traj} runs missing)")
                continue
            res.written += _save(fig, out, stem, formats)
            tuned_figs.append(stem)

    tables: dict[str, pd.DataFrame] = {}
    md_tables: dict[str, str] = {}
    for traj, stem in (("spiral", "table2_spiral"), ("sine", "table_sine")):
        df = comparison_table(runs, traj)
        tables[traj] = df
        write_csv(df, out / f"{stem}.csv")
        res.written.append(out / f"{stem}.csv")
        md_tables[traj] = comparison_markdown(df)
        _write_text(out / f"{stem}.md", md_tables[traj] + "\n", res)
    tuned_md: dict[str, str] = {}
    for traj, stem in TUNED_TABLES.items():
        tdf = tuned_table(tuned, runs, traj)
        write_csv(tdf, out / f"{stem}.csv")
        res.written.append(out / f"{stem}.csv")
        tuned_md[traj] = tuned_markdown(tdf)
        _write_text(out / f"{stem}.md", f"{TUNED_TITLE}: {traj}\n\n{tuned_md[traj]}\n", res)
    feas_md = ""
    if cases:
        fdf = feasibility_frame(cases)
        write_csv(fdf, out / "feasibility.csv")
        res.written.append(out / "feasibility.csv")
        feas_md = feasibility_markdown(fdf)
        _write_text(out / "feasibility.md", feas_md + "\n", res)

    if paper_md is None:
        candidates = [Path.cwd() / "docs" / "paper.md",
                      Path(__file__).resolve().parents[2] / "docs" / "paper.md"]
        paper_md = next((c for c in candidates if c.is_file()), candidates[0])
    link = Path(os.path.relpath(paper_md.resolve(), out.resolve())).as_posix()
    tuned_doc = Path(os.path.relpath(paper_md.resolve().with_name("tuned.md"), out.resolve())).as_posix()
    md = _report_md(res, runs, tables, md_tables, feas_md, cases, figures, link, results)
    md += _tuned_section(tuned, tuned_md, tuned_figs, tuned_doc)
    _write_text(out / "report.md", md, res)
    return res


def _report_md(
    res: ReportResult, runs: dict[str, Run], tables: dict[str, pd.DataFrame],
    md_tables: dict[str, str], feas_md: str,
    cases: list[Case],
    figures: list[tuple[FigureSpec | None, str, str]], paper_link: str, results: Path,
) -> str:
    commits = sorted({r.log.git_commit for r in runs.values() if r.log is not None})
    versions = sorted({r.log.version for r in runs.values() if r.log is not None})
    L: list[str] = []
    L.append("# Reproduction of Long et al. (2021), section 4: ESKF-based MPC for ROV tracking\n")
    L.append(
        f"Generated by `rovtrack report` on {_dt.datetime.now().strftime('%Y-%m-%d %H:%M')} "
        f"from `{results}`: {len(runs)} of {len(expected_runs())} paper runs found "
        f"(rovtrack {', '.join(versions) or '?'}, code at {', '.join(commits) or '?'}). "
        "All runs up to the last section use the paper's literal section-4 settings "
        "(`provenance.label: paper`); the `*_honest` runs differ only in "
        "`mpc.noise_in_cost: false`. The `tuned_*` runs of the last section, **Tuned "
        "scenarios (NOT the paper's settings)**, do not.\n"
    )
    if res.missing or res.problems:
        L.append("## What is missing\n")
        if res.missing:
            L.append("Not found (run `make reproduce` or `rovtrack reproduce`): "
                     + ", ".join(f"`{n}`" for n in res.missing) + ".\n")
        for p in res.problems:
            L.append(f"- {p}")
        L.append("")
    L.append("## Summary\n")
    L += _summary_lines(tables)
    L.append(
        "\nWhy the literal settings do not give the paper's numbers (PAPER_NOTES): with "
        "`Q_y = Q_u = I` a 1 m error costs as much as a 1 N increment, so the controller "
        "barely moves and errors grow to metres and tens of metres (note 12); the sine is "
        "not trackable at all within `|h| <= h_max` (feasibility check below, note 20); a "
        "5 m initial offset cannot be removed in 5 s with 300 N per step against about "
        "7,400 kg of surge mass (note 19). The noisy runs end where the run is declared "
        "diverged; the logged reason is below (PAPER_NOTES 6-8 discuss the ESKF's weights: "
        "`theta0 = 1e-6` inflates the disturbance process noise a million-fold, `R0` is "
        "44-178x below the simulated noise variance).\n"
    )
    L += _divergence_lines(runs)
    L += _honest_lines(tables)
    L.append("")
    L.append("## Table 2: spiral (eq 80, 0 <= t < 200 s)\n")
    L.append(md_tables["spiral"] + "\n")
    L.append("CSV: [table2_spiral.csv](table2_spiral.csv).\n")
    L.append("## Sine (eq 79, 0 <= t < 100 s): the numbers of section 4.1\n")
    L.append(md_tables["sine"] + "\n")
    L.append("CSV: [table_sine.csv](table_sine.csv).\n")
    L.append("### What is compared\n")
    L.append(
        "- *paper average* is set beside **`err_mean`**: the mean over the window of the "
        "position-error norm `|p_d(t_k) - p(t_k)|` (true state, not the estimate).\n"
        "- *paper RMS* is set beside **`rms_axis_mean`**: the RMS of each of `e_x, e_y, e_z` "
        "over the window, averaged over the three axes. Table 2 prints an RMS below the "
        "average, impossible for the RMS of the error norm; the per-axis reading is the one "
        "consistent with it (PAPER_NOTES 18).\n"
        "- **`err_rms`**, the RMS of the error norm (always >= `err_mean`), is shown for "
        "completeness.\n"
        "- Window: `t >= metrics.t_start` (0 s here: the whole run, including the initial "
        "transient) up to the last state; the paper's window is unclear (note 18). For a "
        "diverged run the metrics are over the states before the divergence only (mostly "
        "the initial transient), so they are not comparable with a full run's: read them "
        "with the divergence time. Ratio = ours / paper.\n"
    )
    diverged = [(n, r) for n, r in runs.items() if r.diverged]
    if diverged:
        L.append("## Diverged runs\n")
        rows = []
        for n, r in diverged:
            reason = r.log.diverged_reason if r.log is not None else "(log missing)"
            steps = f"{r.log.n}/{r.log.n_steps_planned}" if r.log is not None else "?"
            rows.append([n, f"{r.diverged_time:g}", steps, reason])
        L.append(markdown_table(["run", "diverged at t [s]", "steps done", "reason"], rows) + "\n")
        if (res.out / f"{ESKF_FIGURE}.png").is_file():
            L.append(
                "What the literal ESKF does before the end (noisy spiral, honest controller): "
                "with `R0 = 9e-4` against noise variances of 0.04-0.16 and a process variance "
                "of 2.4e4 per step on the current, the current estimate (left) jumps to "
                "several metres per second within 2 s while the true current is at most "
                "0.5 m/s (zero, not drawn on the log scale, without current); `A(k)` is built "
                "from the estimate, and the position estimate (right) drifts away from the "
                "vehicle: metres by t = 2-3 s, tens to hundreds of metres by 5 s; the run is declared "
                "diverged once it is more than `sim.divergence_error` off (PAPER_NOTES 8).\n"
            )
            L.append(f"![literal ESKF]({ESKF_FIGURE}.png)\n")
    if feas_md:
        L.append("## Reference feasibility (PAPER_NOTES 20)\n")
        L.append(
            "Inverse dynamics along each reference (`rovtrack/feasibility.py`): the force "
            "`tau_d = M nu_d_dot + C(nu_r) nu_r + D(nu_r) nu_r` (zero attitude, R = 0, "
            "Table 1) a vehicle exactly on the reference needs, its largest change per 0.5 s "
            "step against the increment bound `h_max` (change / bound > 1: no controller "
            "within the bounds can follow the reference on that axis), and how many steps "
            "it takes to build `tau_d(0)` from rest.\n"
        )
        verdicts = []
        for traj, label, _c, fr in cases:
            worst = int(np.argmax(fr.ratio))
            verdicts.append(
                f"- {traj}, {label}: **{'feasible' if fr.feasible else 'infeasible'}** "
                f"(worst axis {feasibility.AXES[worst]}: {fr.ratio[worst]:.2f} x the bound)"
            )
        L += verdicts
        L.append("\n" + feas_md + "\n")
        L.append("![feasibility](fig_feasibility.png)\n")
        L.append("CSV: [feasibility.csv](feasibility.csv).\n")
    L.append("## Figures 4-13\n")
    L.append(
        "Desired path in black (the whole planned reference, also past a divergence); a red "
        "x and a dotted line mark a divergence. Noisy figures show the literal run (noise in "
        "the MPC cost) and the honest one. Each figure is also written as PDF.\n"
    )
    for spec, stem, caption in figures:
        num = f"Fig. {spec.number}" if spec is not None else "Fig."
        L.append(f"### {num}. {caption}\n")
        L.append(f"![{num}]({stem}.png)\n")
    L.append("## Interpretation choices\n")
    L.append(_choices(runs, paper_link) + "\n")
    return "\n".join(L)
