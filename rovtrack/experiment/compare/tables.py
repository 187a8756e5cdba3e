"""The tables of ``rovtrack compare``: per run (``runs.csv``), per config and metric
(``compare.csv``, long) and the readable ``compare.md`` (wide: a row per config).

* ``runs.csv``: one row per config and seed: ``config`` (the label), ``seed``, ``status``
  (``ok``, ``diverged``, ``error``: it raised; ``missing``: not run, e.g. interrupted),
  ``error``, the columns of the run's ``metrics.csv`` (:mod:`rovtrack.sim.metrics`) and
  ``wall_time`` [s].
* ``compare.csv``: one row per config and metric of ``--metric``: the statistics of
  :func:`rovtrack.experiment.sweep.tables.summarise` over the seeds (``n``, ``mean``,
  ``std``, ``ci95_low``/``ci95_high``: the 95 % bootstrap BCa CI of the mean,
  :func:`~rovtrack.experiment.sweep.tables.mean_ci`; ``median``, ``q25``, ``q75``,
  ``worst_seed``, ``worst``; the counts ``runs``, ``diverged``, ``attitude_lost``,
  ``errors`` and their seeds), the runs that diverged, lost their attitude or raised left
  out of the statistics and counted apart; then per config: ``step_time_median`` [s] (the
  median over its runs, diverged ones included, of each run's median control-step time:
  sensor + estimator + controller + allocation, ``SimLog.step_time``), ``crb`` and
  ``crb_track`` [m] (the estimation and tracking floors of a noisy config, :mod:`.floor`;
  empty for a clean one) and ``file``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from rovtrack.experiment import resume
from rovtrack.experiment.compare.floor import Floor
from rovtrack.experiment.compare.plan import ComparePlan, run_dir
from rovtrack.experiment.compare.worker import RUN_FILE
from rovtrack.experiment.sweep.tables import BOOTSTRAP_METHOD, N_RESAMPLES, summarise
from rovtrack.sim import metrics


def seed_table(plan: ComparePlan, out_dir: Path) -> pd.DataFrame:
    """One row per config and seed, from each run's ``run.json`` and ``metrics.csv``."""
    rows: list[dict[str, Any]] = []
    for e in plan.entries:
        for p in e.points:
            seed = p.scenario.seed
            d = run_dir(out_dir, e, seed)
            rec = resume.read(d / RUN_FILE)
            row: dict[str, Any] = {"config": e.label, "seed": seed}
            if rec is None or rec.key != p.key:
                rows.append(row | {"status": "missing", "error": "not run"})
                continue
            row |= {"status": rec.status, "error": rec.error}
            if rec.status != "error":
                m = pd.read_csv(d / "metrics.csv").iloc[0]
                row |= {str(k): v for k, v in m.items() if str(k) not in row}
            row["wall_time"] = rec.data.get("wall_time", math.nan)
            rows.append(row)
    cols = ["config", "seed", "status", "error", *[c for c in metrics.COLUMNS if c != "seed"]]
    for row in rows:
        cols += [c for c in row if c not in cols and c != "wall_time"]
    return pd.DataFrame(rows, columns=[*cols, "wall_time"])


def summary(plan: ComparePlan, table: pd.DataFrame, crb: dict[str, Floor]) -> pd.DataFrame:
    """``compare.csv``: per config and metric (see the module's docstring)."""
    ran = table[table["status"].isin(["ok", "diverged", "error"])]
    s = summarise(ran, ["config", "seed"])
    s = s[s["metric"].isin(plan.metrics)]
    rows: list[dict[str, Any]] = []
    for e in plan.entries:
        mine = table[table["config"] == e.label]
        st = pd.to_numeric(mine["step_time_median"], errors="coerce").dropna()
        fl = crb.get(e.label, Floor())
        extra = {"step_time_median": float(st.median()) if len(st) else math.nan,
                 "crb": fl.crb, "crb_track": fl.track, "file": str(e.path)}
        part = s[s["config"] == e.label]
        for m in plan.metrics:
            r = part[part["metric"] == m]
            if len(r):
                rows.append({str(k): v for k, v in r.iloc[0].items()} | extra)
            else:  # no run completed: counts only
                rows.append({"config": e.label, "metric": m, "n": 0,
                             "runs": int(len(mine)), "errors": int((mine["status"] == "error").sum()),
                             "diverged": 0, "attitude_lost": 0} | extra)
    out = pd.DataFrame(rows, columns=[*s.columns, "step_time_median", "crb", "crb_track", "file"])
    out["worst_seed"] = out["worst_seed"].astype("Int64")
    return out


def _num(v: Any, digits: int = 4) -> str:
    return "–" if v is None or pd.isna(v) else f"{float(v):.{digits}g}"


def _counted(r: pd.Series, what: str) -> str:
    import json

    n = int(r[what]) if not pd.isna(r[what]) else 0
    seeds = r.get(f"{what}_seeds")
    if n and isinstance(seeds, str):
        return f"{n} ({', '.join(str(v) for v in json.loads(seeds))})"
    return str(n)


def markdown(plan: ComparePlan, s: pd.DataFrame, t_start: dict[str, float]) -> str:
    """``compare.md``: one wide table (a row per config: counts, step time, floor, the mean
    and 95 % CI of each metric), then per metric the median and the worst seed."""
    seeds = plan.seeds
    if seeds == list(range(seeds[0], seeds[-1] + 1)):
        span = f"{seeds[0]}..{seeds[-1]}"
    elif len(seeds) > 12:  # a long list (e.g. tools/risky_seeds.py): its ends; runs.csv has all
        span = f"{', '.join(map(str, seeds[:5]))}, ..., {', '.join(map(str, seeds[-3:]))}"
    else:
        span = ", ".join(map(str, seeds))
    lines = [
        f"# compare: {len(plan.entries)} configs over {len(seeds)} seeds ({span})", "",
        "Statistics over the seeds that neither diverged, lost their attitude (error > 1 rad) "
        f"nor raised; mean with its 95 % bootstrap CI ({BOOTSTRAP_METHOD}, {N_RESAMPLES} "
        "resamples). Metrics over t >= t_start [m]; step time: the median control step "
        "(sensor + estimator + controller + allocation); crb: the estimation floor of a noisy "
        "scenario (mean-norm Cramer-Rao bound on |p_hat - p|, unknown start, docs/compare.md); "
        "tracking floor: its one-step-ahead form, the bound on |p - p_d| no causal controller "
        "beats, beside err_mean.",
        "",
    ]
    head = ["config", "seeds", "diverged (seeds)", "attitude lost (seeds)", "errors",
            "t_start [s]", "step time [ms]", "crb [m]", "tracking floor [m]"]
    head += [f"{m} mean [95 % CI]" for m in plan.metrics]
    lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for e in plan.entries:
        part = s[s["config"] == e.label].set_index("metric")
        r = part.iloc[0]
        cells = [e.label, str(int(r["runs"])), _counted(r, "diverged"),
                 _counted(r, "attitude_lost"), str(int(r["errors"])),
                 _num(t_start.get(e.label)), _num(r["step_time_median"] * 1e3, 3),
                 _num(r["crb"], 3), _num(r["crb_track"], 3)]
        for m in plan.metrics:
            q = part.loc[m]
            ci = ("" if pd.isna(q["ci95_low"]) else
                  f" [{_num(q['ci95_low'])}, {_num(q['ci95_high'])}]")
            cells.append(_num(q["mean"]) + ci)
        lines.append("| " + " | ".join(cells) + " |")
    for m in plan.metrics:
        lines += ["", f"## {m}", "", "| config | n | mean | median | q25-q75 | worst (seed) |",
                  "|---|---|---|---|---|---|"]
        for e in plan.entries:
            q = s[(s["config"] == e.label) & (s["metric"] == m)].iloc[0]
            worst = ("–" if pd.isna(q["worst_seed"])
                     else f"{_num(q['worst'])} ({int(q['worst_seed'])})")
            iqr = "–" if pd.isna(q["q25"]) else f"{_num(q['q25'])}-{_num(q['q75'])}"
            lines.append(f"| {e.label} | {int(q['n'])} | {_num(q['mean'])} | "
                         f"{_num(q['median'])} | {iqr} | {worst} |")
    lines += ["", "Files: " + ", ".join(f"`{e.label}` = {e.path}" for e in plan.entries), ""]
    return "\n".join(lines)

