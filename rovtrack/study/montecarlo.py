"""The Monte Carlo side-by-side tables of the report's section "Improved controller".

For each trajectory (``table_mc_spiral``: Table 2's cases; ``table_mc_sine``: section 4.1's)
and each case (current x with/without measurement noise) the rows are: the paper's own
number, then one row per group of :data:`rovtrack.study.catalogue.MC_GROUPS` (literal, honest,
tuned, improved, ideal estimator, and any group added there) from
``results/mc/<group>/<stem>/metrics.csv`` (one row per seed, written by ``make reproduce``).

A row's statistics are :func:`rovtrack.experiment.sweep.tables.summarise` of that file:
diverged and attitude-lost seeds (the metric ``attitude_lost`` of :mod:`rovtrack.sim.metrics`,
the one definition) are counted apart and left out; of the rest the mean with its 95 %
bootstrap (BCa) interval, the median and the worst seed, of ``err_mean`` over the Monte Carlo
window (``t >= metrics.t_start``) and of ``err_mean_all`` (the whole run, the window of the
paper's numbers). A group without results for a case is a row with status ``not run``
(``skipped (<package> not installed)`` when the group ``requires`` a package this Python
lacks: ``dompc`` without do-mpc); a group with a fixed list of stems (honest: the noisy
cases only) has rows only for those.
A stem with more than its case in its name (``sine_none_clean_trackable``) is one more row,
labelled with the rest (``improved (trackable)``).

Noisy rows carry the causal Cramer-Rao bound of the case (:func:`case_crb`) and its tracking
floor (``crb_track_m``: the one-step-ahead bound on ``|p - p_d|`` of any causal controller,
:mod:`rovtrack.study.crb`), both with the known start, along a run of the case that tracked
the reference (a variant row: along its own scenario's run); ``not computed`` where every such
run rolled over.
"""

from __future__ import annotations

import importlib.util
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import Any

import pandas as pd

from rovtrack.experiment.sweep.tables import summarise
from rovtrack.sim import metrics
from rovtrack.study.catalogue import (
    CASE_PATTERN,
    CURRENT_LABEL,
    CURRENTS,
    HONEST_SUFFIX,
    MC_FOLDER,
    MC_GROUPS,
    PAPER,
    TUNED_PREFIX,
    Group,
)
from rovtrack.study.crb import cached_crb
from rovtrack.study.loading import load_run, usable
from rovtrack.study.tables import fmt, markdown_table

#: file stems of the tables, by trajectory
MC_TABLES = {traj: f"table_mc_{traj}" for traj in ("spiral", "sine")}


class RowStatus(StrEnum):
    """The ``status`` of a row of the tables (a ``str``: the CSV holds its value, and
    ``RowStatus(value)`` reads it back, raising on any other)."""

    PAPER = "paper"  # the paper's own number
    OK = "ok"  # a group's results
    NOT_RUN = "not run"  # no results in results/mc/
    SKIPPED = "skipped"  # the group's package is not installed (the row's ``requires``)

    @property
    def missing(self) -> bool:
        """A row without results."""
        return self in (RowStatus.NOT_RUN, RowStatus.SKIPPED)


def missing_row(group: Group) -> dict[str, str]:
    """The status columns of a row without results: ``not run``, or ``skipped`` with
    ``requires`` the pip name of ``group.requires`` when it is not importable (its files
    cannot run here)."""
    if group.requires is not None and importlib.util.find_spec(group.requires) is None:
        return {"status": RowStatus.SKIPPED, "requires": group.requires.replace("_", "-")}
    return {"status": RowStatus.NOT_RUN, "requires": ""}


def status_text(status: str, requires: object = "") -> str:
    """How a row's status reads in a table: ``skipped (do-mpc not installed)``, ``not run``, ..."""
    st = RowStatus(status)
    if st is RowStatus.SKIPPED:
        package = requires if isinstance(requires, str) and requires else "a package"
        return f"skipped ({package} not installed)"
    return str(st)


#: the statistics shown of a row, by metric
METRICS = ("err_mean", "err_mean_all", "rms_axis_mean_all")


@dataclass(frozen=True)
class McCase:
    trajectory: str
    current: str
    noisy: bool

    @property
    def stem(self) -> str:
        return f"{self.trajectory}_{self.current}{'' if self.noisy else '_clean'}"


def parse_stem(stem: str) -> tuple[McCase, str] | None:
    """``(case, variant)`` of a scenario file's stem; None if it names no case."""
    m = re.search(CASE_PATTERN, stem)
    if m is None:
        return None
    variant = (stem[: m.start()] + stem[m.end():]).strip("_")
    return McCase(m["trajectory"], m["current"], m["clean"] is None), variant


def group_results(results: Path, group: Group) -> dict[str, pd.DataFrame]:
    """``stem -> metrics.csv`` (one row per seed) of the group's sweeps in ``results/mc/``."""
    out: dict[str, pd.DataFrame] = {}
    folder = results / MC_FOLDER / group.name
    for csv in sorted(folder.glob("*/metrics.csv")) if folder.is_dir() else []:
        try:
            df = pd.read_csv(csv)
        except Exception:  # an unreadable table is a row not run
            continue
        if len(df) and {"seed", "status"} <= set(df.columns):
            out[csv.parent.name] = df
    return out


def any_results(results: Path) -> bool:
    """Has ``results/mc/`` any group's per-seed table?"""
    return any((Path(results) / MC_FOLDER).glob("*/*/metrics.csv"))


def seeds_text(seeds: Sequence[int]) -> str:
    """``100-119`` for a contiguous range, else the list."""
    s = sorted(int(v) for v in seeds)
    if not s:
        return ""
    if s == list(range(s[0], s[-1] + 1)) and len(s) > 2:
        return f"{s[0]}-{s[-1]}"
    return ", ".join(map(str, s))


def row_stats(table: pd.DataFrame) -> dict[str, Any]:
    """The statistics of one group row from its per-seed table (see the module docstring)."""
    summ = summarise(table, ["seed"]).set_index("metric")
    first = summ.iloc[0]
    row: dict[str, Any] = {
        "status": RowStatus.OK, "runs": int(first["runs"]), "diverged": int(first["diverged"]),
        "attitude_lost": int(first["attitude_lost"]), "errors": int(first["errors"]),
        "diverged_seeds": first["diverged_seeds"], "attitude_lost_seeds": first["attitude_lost_seeds"],
        "seeds": seeds_text(table["seed"].tolist()),
        "t_start_s": float(pd.to_numeric(table["t_start"], errors="coerce").max())
        if "t_start" in table else math.nan,
    }
    for m in METRICS:
        st = summ.loc[m] if m in summ.index else None
        for k in ("n", "mean", "ci95_low", "ci95_high", "median", "worst", "worst_seed"):
            v = st[k] if st is not None else math.nan
            row[f"{m}_{k}"] = math.nan if v is pd.NA else v
    return row


def case_crb(results: Path, case: McCase, t_start: float,
             variant: str = "") -> tuple[dict[str, float], str] | None:
    """The case's bounds (crb.py, cached) along a single-seed run of its scenario that tracked
    the reference: a group's ``<group>_<stem>``, then the tuned, the honest and the literal run,
    in this order; for a ``variant`` row (``trackable``: another scenario) the group's
    ``<group>_<stem>_<variant>`` alone. The first that neither diverged nor lost the attitude
    (after ``t_start``, the tables' window: a single-seed run's own metrics are over the whole
    run), with its name; None if there is none: a bound along a run that rolled over is not a floor
    of tracking the reference (the sine on the literal plant: every run rolls over)."""
    suffix = f"_{variant}" if variant else ""
    names = [f"{g.name}_{case.stem}{suffix}" for g in MC_GROUPS if g.single_seed is not None]
    if not variant:
        names += [TUNED_PREFIX + case.stem, case.stem + HONEST_SUFFIX, case.stem]
    for name in names:
        folder = results / name
        if not (folder / "log.h5").is_file():
            continue
        run = load_run(folder, name)
        if not usable(run) or run.log is None or run.scenario is None or run.diverged:
            continue
        if not metrics.compute(run.log, t_start)["attitude_lost"]:  # in the tables' window
            return cached_crb(folder, run.log, run.scenario, t_start), name
    return None


def _bound_columns(crb: tuple[dict[str, float], str] | None) -> dict[str, Any]:
    """A row's bound columns (NaN and no run where there is none)."""
    return {"crb_mean_m": crb[0]["crb_mean_known"] if crb else math.nan,
            "crb_rms_m": crb[0]["crb_rms_known"] if crb else math.nan,
            "crb_track_m": crb[0]["track_floor_mean_known"] if crb else math.nan,
            "crb_run": crb[1] if crb else ""}


def mc_table(results: Path, trajectory: str, groups: Sequence[Group] = MC_GROUPS,
             with_crb: bool = True) -> pd.DataFrame:
    """The side-by-side table of ``trajectory`` (a row per case and group, see the module)."""
    found = {g.name: group_results(results, g) for g in groups}
    rows: list[dict[str, Any]] = []
    t_starts = [float(df["t_start"].max()) for d in found.values() for df in d.values()
                if "t_start" in df]
    t_mc = max(t_starts) if t_starts else math.nan
    for cur in CURRENTS:
        for noisy in (False, True):
            case = McCase(trajectory, cur, noisy)
            bounded = with_crb and noisy and math.isfinite(t_mc)
            head = {"trajectory": trajectory, "current": cur, "noise": "with" if noisy else "without"}
            extra = _bound_columns(case_crb(results, case, t_mc) if bounded else None)
            by_variant = {"": extra}  # a variant's own bound columns, computed once per case
            p_avg, p_rms = PAPER[(trajectory, cur, noisy)]
            rows.append(head | {"row": "paper", "variant": "", "scenario": "Long et al. (2021)",
                                "status": RowStatus.PAPER, "paper_average_m": p_avg, "paper_rms_m": p_rms}
                        | extra)
            for g in groups:
                if g.stems is not None and not any((pc := parse_stem(st)) is not None and pc[0] == case
                                                   for st in g.stems):  # dompc_<case> names its case too
                    continue
                hits = sorted(((v, stem) for stem in found[g.name]
                               if (pc := parse_stem(stem)) is not None and pc[0] == case
                               for v in [pc[1]]), key=lambda t: (t[0] != "", t))
                for variant, stem in hits or [("", case.stem)]:
                    # the group's own name in a stem (pid_spiral_none) is no variant
                    variant = "_".join(t for t in variant.split("_") if t and t != g.name)
                    label = g.label + (f" ({variant})" if variant else "")
                    if variant not in by_variant:
                        by_variant[variant] = _bound_columns(
                            case_crb(results, case, t_mc, variant) if bounded else None)
                    base = head | {"row": label, "variant": variant,
                                   "scenario": f"{g.folder}/{stem}.yaml".removeprefix("./")}
                    base |= by_variant[variant]
                    df = found[g.name].get(stem)
                    rows.append(base | (row_stats(df) if df is not None else missing_row(g)))
    return pd.DataFrame(rows)


def _mean_ci(r: Any, m: str) -> str:
    mean = getattr(r, f"{m}_mean")
    if not math.isfinite(mean):
        return "–"
    lo, hi = getattr(r, f"{m}_ci95_low"), getattr(r, f"{m}_ci95_high")
    ci = f" [{fmt(lo, 3)}, {fmt(hi, 3)}]" if math.isfinite(lo) else ""
    return f"{fmt(mean, 3)}{ci}"


def _bound_cell(noise: str, value: float) -> str:
    if noise == "without":
        return "–"
    return fmt(value, 3) if math.isfinite(value) else "not computed"


def mc_markdown(df: pd.DataFrame) -> str:
    t = df["t_start_s"].dropna().max() if "t_start_s" in df else math.nan
    w = f"t ≥ {t:g} s" if isinstance(t, float) and math.isfinite(t) else "window"
    header = ["case", "row", "seeds (kept / runs)", f"err_mean, {w}: mean [95 % CI]", "median",
              "worst (seed)", "err_mean, t ≥ 0: mean [95 % CI]", "diverged", "attitude lost",
              f"CRB mean \\|p̂ - p\\|, {w}", f"tracking floor \\|p - p_d\\|, {w}"]
    rows, last = [], None
    tuples: Any = df.itertuples(index=False)
    for r in tuples:
        case = (r.current, r.noise)
        name = f"{CURRENT_LABEL[r.current]}, {r.noise} noise" if case != last else ""
        last = case
        crb = _bound_cell(r.noise, r.crb_mean_m)
        floor = _bound_cell(r.noise, r.crb_track_m)
        status = RowStatus(r.status)
        if status is RowStatus.PAPER:
            rows.append([name, "paper (its average, whole run)", "–", "–", "–", "–",
                         fmt(r.paper_average_m, 3), "–", "–", crb, floor])
        elif status.missing:
            rows.append([name, r.row, status_text(status, r.requires), "", "", "", "", "", "", crb,
                         floor])
        else:
            n = r.err_mean_n if math.isfinite(r.err_mean_n) else 0
            worst = (f"{fmt(r.err_mean_worst, 3)} ({int(r.err_mean_worst_seed)})"
                     if math.isfinite(r.err_mean_worst) else "–")
            rows.append([name, r.row, f"{r.seeds} ({int(n)} / {int(r.runs)})", _mean_ci(r, "err_mean"),
                         fmt(r.err_mean_median, 3), worst, _mean_ci(r, "err_mean_all"),
                         r.diverged, r.attitude_lost, crb, floor])
    return markdown_table(header, rows, "llllrrlrrrr")
