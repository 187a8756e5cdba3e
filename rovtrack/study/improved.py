"""The report's section "Improved controller": the Monte Carlo tables, Figs 4-13 redrawn from
the improved runs, and the paragraph on what made the difference, generated from the data.

Inputs: ``results/mc/<group>/<stem>/metrics.csv`` (:mod:`.montecarlo`) and the single-seed
runs ``results/<group>_<stem>/`` of the groups with ``single_seed`` (the figures, and the
trajectory of the Cramer-Rao bound). Outputs into the report folder:
``table_mc_{spiral,sine}.{csv,md}`` and ``figNN_..._<group>.{png,pdf}``. Nothing here raises
on missing runs: a missing group row says "not run", a missing figure panel "missing".
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rovtrack.config import Scenario
from rovtrack.control.ltv.config import LtvMpcConfig
from rovtrack.sim.log import atomic_write
from rovtrack.sim.metrics import ATTITUDE_LOST_RAD, write_csv
from rovtrack.study.catalogue import MC_GROUPS, PAPER_SCENARIOS
from rovtrack.study.figures import FIGURE_GROUPS, GROUP_FIGURES, draw_group
from rovtrack.study.loading import Run, load_runs, usable
from rovtrack.study.montecarlo import MC_TABLES, RowStatus, mc_markdown, mc_table

TITLE = "## Improved controller (NOT the paper's controller)"
#: the group whose rows the paragraph is about, and the groups it compares with
IMPROVED, ORACLE, TUNED, LITERAL = "improved", "ideal estimator", "tuned", "literal"


@dataclass
class Section:
    markdown: str = ""
    written: list[Path] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)


def single_runs(results: Path, group: str) -> dict[str, Run]:
    """The single-seed runs ``<group>_<stem>`` of the paper's twelve stems that exist."""
    every = load_runs(results, [f"{group}_{s}" for s in PAPER_SCENARIOS]) if results.is_dir() else {}
    return {n: r for n, r in every.items() if usable(r)}


def build_section(results: Path, out: Path, formats: tuple[str, ...], doc_link: str) -> Section:
    """Tables, figures and the markdown of the section (see the module docstring)."""
    sec = Section()
    md: dict[str, str] = {}
    for traj, stem in MC_TABLES.items():
        df = sec.tables[traj] = mc_table(results, traj)
        write_csv(df, out / f"{stem}.csv")
        md[traj] = mc_markdown(df)
        path = out / f"{stem}.md"
        with atomic_write(path) as tmp:
            tmp.write_text(md[traj] + "\n")
        sec.written += [out / f"{stem}.csv", path]
    figs: dict[str, list[Any]] = {}
    scen: Scenario | None = None
    for g in FIGURE_GROUPS:
        runs = single_runs(results, g)
        drawn = draw_group(g, runs, out, formats)
        sec.written += drawn.written
        sec.problems += drawn.problems
        figs[g] = drawn.paper
        scen = scen or next((r.scenario for r in runs.values() if r.scenario is not None), None)
    L = [f"\n{TITLE}\n", intro(sec.tables, doc_link), difference(sec.tables, scen) + "\n"]
    for traj, title in (("spiral", "Table 2 (spiral)"), ("sine", "The sine numbers (section 4.1)")):
        L.append(f"### {title}: paper, literal, honest, tuned, improved, ideal estimator\n")
        L.append(md[traj] + "\n")
        df = sec.tables[traj]
        along = (df[((df.row == "paper") | (df.variant != "")) & (df.crb_run != "")]
                 if "crb_run" in df else df.iloc[:0])
        if len(along):
            named = [f"{cur} current" + (f" ({var})" if var else "") + f": `{run}`"
                     for cur, var, run in zip(along.current, along.variant, along.crb_run, strict=True)]
            L.append("Bounds along the run: " + "; ".join(named) + ".\n")
        csv = f"{MC_TABLES[traj]}.csv"
        L.append(f"CSV (every statistic, the seeds left out): [{csv}]({csv}).\n")
    for g, specs in figs.items():
        if not specs:
            continue
        L.append(f"### Figures {specs[0].number}-{specs[-1].number} redrawn: {g}\n")
        seeds = sorted({r.scenario.seed for r in single_runs(results, g).values() if r.scenario})
        L.append(f"The same figures as above, from the runs `{g}_<stem>` (seed "
                 f"{', '.join(map(str, seeds)) or '?'}, not a tuning seed).\n")
        for spec in specs:
            L.append(f"#### Fig. {spec.number} ({g}). {spec.caption}\n")
            L.append(f"![Fig. {spec.number} {g}]({spec.stem}.png)\n")
    missing = [f"Fig {s.number} ({g})" for g in FIGURE_GROUPS for s in GROUP_FIGURES[g]
               if s not in figs.get(g, [])]
    if missing:
        sec.problems.append(f"not drawn (no run `<group>_<stem>`): {', '.join(missing)}")
    sec.markdown = "\n".join(L)
    return sec


def _rows(dfs: dict[str, pd.DataFrame], row: str, noisy: bool | None = None,
          trajectory: str | None = None) -> pd.DataFrame:
    df = pd.concat(dfs.values(), ignore_index=True) if dfs else pd.DataFrame()
    if df.empty:
        return df
    keep = (df["row"] == row) & (df["status"] == RowStatus.OK)
    if noisy is not None:
        keep &= df["noise"] == ("with" if noisy else "without")
    if trajectory is not None:
        keep &= df["trajectory"] == trajectory
    return df[keep]


def _span(values: Iterable[float]) -> str:
    v = sorted(float(x) for x in values if math.isfinite(float(x)))
    if not v:
        return "–"
    a, b = f"{v[0]:.2g}", f"{v[-1]:.2g}"
    return a if a == b else f"{a} to {b}"


def intro(dfs: dict[str, pd.DataFrame], doc_link: str) -> str:
    df = pd.concat(dfs.values(), ignore_index=True) if dfs else pd.DataFrame()
    runs = df[df["status"] == RowStatus.OK] if not df.empty else df
    n_rows = len(runs)
    not_run = int(df["status"].map(lambda v: RowStatus(v).missing).sum()) if not df.empty else 0
    seeds = sorted(set(runs["seeds"])) if n_rows else []
    t = float(runs["t_start_s"].max()) if n_rows else math.nan
    groups = ", ".join(f"*{g.label}* ({g.description})" for g in MC_GROUPS)
    return (
        "**Not the paper's controller.** `controller.kind: ltv_mpc` with `estimator.kind: ekf` "
        "(clean files) or `mhe` (noisy files) "
        f"(`configs/improved/`, `provenance.label: improved`; [docs/improved.md]({doc_link})). "
        f"Each row is a Monte Carlo over seeds {', '.join(seeds) or '?'} (not the seeds any "
        f"setting was tuned on) of one scenario file: {groups}. {n_rows} rows ran, {not_run} "
        "are *not run* (no results in `results/mc/`; *skipped* where the group's package is "
        "not installed). Statistics of the seeds that neither "
        "diverged nor lost the attitude (`attitude_lost`: attitude error above "
        f"{ATTITUDE_LOST_RAD:g} rad after the window start, the metric of every table): mean "
        "with its 95 % bootstrap (BCa) interval, median, worst seed; *err_mean* over "
        f"t ≥ {t:g} s and over the whole run (t ≥ 0, the window of the paper's average). "
        "*CRB*: the causal Cramer-Rao bound on the position estimation error with the known "
        "start (`study/crb.py`), along the named run of the case, over the same window: the "
        "floor of any estimator, beside every noisy row; *tracking floor*: its one-step-ahead "
        "form, the floor of any causal controller's err_mean (the position at the next "
        "control instant is decided by the data up to now). Along a run of the case that "
        "tracked the reference (a `_trackable` row: along its own scenario's run); *not "
        "computed* where every run of the case rolled over. The ideal-estimator rows are an "
        "oracle (the true state and current), a reference point, not a result. Metres.\n"
    )


def difference(dfs: dict[str, pd.DataFrame], scenario: Scenario | None) -> str:
    """One paragraph: what made the difference, every number from the tables."""
    S: list[str] = []
    c = scenario.controller if scenario is not None else None
    if scenario is not None and isinstance(c, LtvMpcConfig):
        S.append(
            "What differs from the paper's MPC (read from the improved runs' stored "
            f"configuration): the prediction is the plant's own step ({scenario.plant.integrator.value}, "
            f"{scenario.plant.substeps} sub-steps, relinearised along the plan, up to "
            f"{c.sqp_iterations} passes a step) instead of eq 21's Euler model; the cost weights the "
            f"velocity error too (`Q_vel` up to {max(c.Q_vel):.0e}), not the pose alone; "
            f"the terminal cost is `{c.terminal.value}`"
            + (" (the DARE of the augmented model)" if c.terminal.value == "riccati" else "")
            + "; the inverse-dynamics feed-forward is "
            + ("on" if c.feedforward else "off")
            + f"; and the estimator is `{scenario.estimator.kind}`, on the same exact model."
        )
    for traj in ("spiral", "sine"):
        imp, tun, lit = (_rows(dfs, r, False, traj) for r in (IMPROVED, TUNED, LITERAL))
        if imp.empty:
            continue
        parts = [f"On the clean {traj} the improved means are {_span(imp.err_mean_mean)} m"]
        if not tun.empty:
            parts.append(f"the tuned paper MPC's {_span(tun.err_mean_mean)} m")
        if not lit.empty:
            parts.append(f"the literal's {_span(lit.err_mean_mean)} m"
                         + (f" ({int(lit.diverged.sum())} of {int(lit.runs.sum())} literal runs diverged)"
                            if lit.diverged.sum() else ""))
        S.append(", against ".join(parts) + ".")
    ora = _rows(dfs, ORACLE, False)
    imp_c = _rows(dfs, IMPROVED, False)
    if not ora.empty and not imp_c.empty:
        both = imp_c.merge(ora, on=["trajectory", "current"], suffixes=("", "_o"))
        ratio = (both.err_mean_mean / both.err_mean_mean_o).dropna()
        if len(ratio):
            worst: Any = both.loc[ratio.index[int(np.argmax(ratio.to_numpy()))]]
            tail = ("on clean data the estimator costs little: the floor there is the controller's"
                    if ratio.max() < 3 else
                    f"the estimator costs up to a factor {ratio.max():.2g} on clean data (the "
                    f"{worst.trajectory}, {worst.current} current)")
            S.append(f"With the ideal estimator instead of the `ekf` the clean means are a factor "
                     f"{_span(ratio)} lower (improved / ideal estimator): {tail}.")
    noisy = _rows(dfs, IMPROVED, True)
    if not noisy.empty:
        for traj in ("spiral", "sine"):
            n = noisy[noisy.trajectory == traj]
            if n.empty:
                continue
            lost = int(n.attitude_lost.sum() + n.diverged.sum())
            runs = int(n.runs.sum())
            crb = n.crb_mean_m[n.crb_mean_m.notna()]
            kept = n.err_mean_mean.notna()
            txt = f"With measurement noise on the {traj}: " + (
                f"improved means {_span(n.err_mean_mean)} m" if kept.any() else
                f"no improved run kept for the statistics (of {runs})")
            if len(crb):
                txt += f" beside an estimation floor (CRB) of {_span(crb)} m"
                if kept.any():
                    txt += f", {_span(n.err_mean_mean / n.crb_mean_m)} times it"
            floor = n.crb_track_m[n.crb_track_m.notna()]
            if len(floor) and kept.any():
                txt += (f", and a tracking floor (the one-step-ahead bound no causal controller "
                        f"beats) of {_span(floor)} m, {_span(n.err_mean_mean / n.crb_track_m)} times it")
            if lost:
                txt += f"; {lost} of {runs} runs diverged or lost the attitude"
            S.append(txt + ".")
    S.append("The ablation of each ingredient (terminal cost, feed-forward, velocity weight, "
             "estimator) is in docs/improved.md, sections Decisions and What did not work.")
    return " ".join(S)
