"""The report's figures (matplotlib, Agg), each written as ``<stem>.png`` and ``.pdf``.

* ``figNN_<trajectory>_<what>_<noise>``: the paper's Figures 4-13 (3D trajectories, position
  errors, desired forces of the 7 thrusters; numbers and captions in
  :data:`rovtrack.study.catalogue.PAPER_FIGURES`);
* ``fig_feasibility``: the per-step change of the force each reference needs, against the
  bound;
* ``fig_eskf_literal``: what the literal ESKF estimates in the noisy spiral runs;
* ``fig_tuned_{spiral,sine}_errors``: the error norm of the tuned runs (log scale).

**Partial results.** Every figure is drawn from the runs that exist (a missing panel says
so); a figure with no run to draw, or one that fails, is left out and named in
:attr:`Drawn.problems`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rovtrack._types import Array  # noqa: E402
from rovtrack.sim.log import SimLog, atomic_write  # noqa: E402
from rovtrack.study.catalogue import (  # noqa: E402
    CURRENT_LABEL,
    CURRENTS,
    HONEST_SUFFIX,
    PAPER,
    PAPER_FIGURES,
    TRAJECTORIES,
    TUNED_PREFIX,
)
from rovtrack.study.loading import TUNED_WINDOW, Run, estimate_errors, planned_duration  # noqa: E402
from rovtrack.study.tables import Case  # noqa: E402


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


FIGURES = tuple(FigureSpec(*f) for f in PAPER_FIGURES)
FEASIBILITY_FIGURE = "fig_feasibility"
#: the diagnostic figure of the literal ESKF in the noisy runs (report section "Diverged runs")
#: and the runs it draws (noisy spiral, honest controller)
ESKF_FIGURE = "fig_eskf_literal"
ESKF_RUNS = tuple(f"spiral_{cur}{HONEST_SUFFIX}" for cur in CURRENTS)
TUNED_FIGURES = {traj: f"fig_tuned_{traj}_errors" for traj in ("spiral", "sine")}

STYLE: dict[str, Any] = {
    "font.size": 8, "axes.titlesize": 8.5, "axes.labelsize": 8, "legend.fontsize": 7,
    "xtick.labelsize": 7, "ytick.labelsize": 7, "lines.linewidth": 1.1, "figure.dpi": 100,
    "savefig.dpi": 200, "axes.grid": True, "grid.alpha": 0.3,
}
WIDTH = 7.2  # inches: a two-column page width


def figure_stems() -> list[str]:
    """Every figure stem :func:`draw` may write."""
    return [spec.stem for spec in FIGURES] + [FEASIBILITY_FIGURE, ESKF_FIGURE, *TUNED_FIGURES.values()]


@dataclass
class Drawn:
    """What :func:`draw` wrote: the files, the Figures 4-13 and tuned figures drawn, problems."""

    written: list[Path] = field(default_factory=list)
    paper: list[FigureSpec] = field(default_factory=list)
    tuned: list[str] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)


def draw(
    runs: dict[str, Run], tuned: dict[str, Run], cases: list[Case], out: Path,
    formats: tuple[str, ...] = ("png", "pdf"),
) -> Drawn:
    """Every figure the runs allow, into ``out``; one failing figure does not stop the rest."""
    res = Drawn()
    with plt.rc_context(STYLE):  # type: ignore[arg-type]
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
            res.paper.append(spec)
        if cases:
            res.written += _save(_fig_feasibility(cases), out, FEASIBILITY_FIGURE, formats)
        try:
            fig, n_curves = _fig_eskf_literal(runs)
            if n_curves:
                res.written += _save(fig, out, ESKF_FIGURE, formats)
            else:
                plt.close(fig)
        except Exception as exc:  # a diagnostic figure must not stop the report
            plt.close("all")
            res.problems.append(f"ESKF figure: not drawn ({type(exc).__name__}: {exc})")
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
            res.tuned.append(stem)
    return res


def _save(fig: Any, out: Path, stem: str, formats: tuple[str, ...]) -> list[Path]:
    paths = [out / f"{stem}.{ext}" for ext in formats]
    for p in paths:
        with atomic_write(p) as tmp:
            fig.savefig(tmp, format=p.suffix[1:])
    plt.close(fig)
    return paths


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------
def _desired_path(run: Run) -> Array | None:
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


def _mark_divergence(ax: Any, run: Run, color: str) -> None:
    if run.diverged and math.isfinite(run.diverged_time):
        ax.axvline(run.diverged_time, color=color, ls=":", lw=1)
        ax.text(run.diverged_time, 0.5, f"  diverged at t = {run.diverged_time:g} s\n"
                f"  ({run.log.diverged_reason if run.log is not None else 'see log'})",
                transform=ax.get_xaxis_transform(), va="center", ha="left", fontsize=7,
                color="r")


# --------------------------------------------------------------------------------------
# Figures 4-13
# --------------------------------------------------------------------------------------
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
            ax.set_xlim(0, planned_duration(run))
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
        ax.set_xlim(0, planned_duration(run))
        _mark_divergence(ax, run, "r")
        ax.set_ylabel("thrust [N]")
        n_curves += 1
    axes[-1].set_xlabel("time t [s]")
    fig.tight_layout(rect=(0, 0.06, 1, 1))
    _legend_below(fig, axes, ncol=4)
    return fig, n_curves


# --------------------------------------------------------------------------------------
# feasibility and the literal ESKF
# --------------------------------------------------------------------------------------
def _fig_feasibility(cases: list[Case]) -> Any:
    trajs = [c for c in TRAJECTORIES if any(t == c for t, *_ in cases)]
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


def _fig_eskf_literal(runs: dict[str, Run]) -> tuple[Any, int]:
    """What the literal ESKF estimates before the noisy runs diverge: the body-frame current
    estimate against the true one, and the position estimation error (spiral, honest runs)."""
    fig, axes = plt.subplots(1, 2, figsize=(WIDTH, 3.2), squeeze=False)
    n_curves, n_diverged = 0, 0
    for i, (cur, name) in enumerate(zip(CURRENTS, ESKF_RUNS, strict=True)):
        run = runs.get(name)
        if run is None or run.log is None or run.log.n == 0:
            continue
        t, d_est, d_true, e_pos = estimate_errors(run.log)
        lab = CURRENT_LABEL[cur]
        axes[0, 0].plot(t, d_est, color=f"C{i}", lw=1.0, label=f"estimate, {lab}")
        axes[0, 0].plot(t, d_true, color=f"C{i}", lw=0.8, ls=":", label=f"true, {lab}")
        axes[0, 1].plot(t, e_pos, color=f"C{i}", lw=1.0, label=lab)
        n_curves += 1
        n_diverged += run.diverged
    axes[0, 0].set_title("current estimate $|\\hat d_{1:3}|$ vs true $|\\nu_c|$")
    axes[0, 0].set_ylabel("current [m/s]")
    axes[0, 1].set_title("position estimation error $|\\hat p - p|$")
    axes[0, 1].set_ylabel("error [m]")
    for ax in axes.flat:
        ax.set_xlabel("time t [s]")
        ax.set_yscale("log")
    until = ", up to the divergence" if n_curves and n_diverged == n_curves else ""
    fig.suptitle("Literal ESKF (section 4 constants) in the noisy spiral runs (honest "
                 f"controller){until}", fontsize=9)
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    _legend_below(fig, axes.flat[:1], ncol=3)
    return fig, n_curves


# --------------------------------------------------------------------------------------
# tuned scenarios (NOT the paper's settings: configs/tuned/, docs/tuned.md)
# --------------------------------------------------------------------------------------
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
            duration = max(duration, planned_duration(run))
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
