"""The report's section "Missions, thrusters, faults and vehicles": the examples of
``configs/examples/`` (globbed: ``catalogue.EXAMPLES``), run once each by ``make reproduce``
into ``results/examples_<stem>/``.

Per example a generated paragraph (what the scenario is, from its stored ``description`` and
``provenance``, its faults, and its measured metrics from ``metrics.csv``), the table
``table_examples.{csv,md}`` (the metrics.csv values as they are) and the figures of
:mod:`.world_figures`. The examples listed are the files of ``configs/examples/`` and any
``results/examples_<stem>/`` folder; one without results is *not run*, never an error.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from rovtrack.config import ConfigError, Scenario, load_scenario
from rovtrack.sim.log import atomic_write
from rovtrack.sim.metrics import write_csv
from rovtrack.study import world_figures
from rovtrack.study.catalogue import EXAMPLE_BASES, EXAMPLES
from rovtrack.study.loading import Run, as_float, load_run, usable, window_metrics
from rovtrack.study.montecarlo import RowStatus
from rovtrack.study.reproduce import group_stems
from rovtrack.study.tables import fmt, markdown_table

TITLE = "## Missions, thrusters, faults and vehicles"
TABLE = "table_examples"
PREFIX = f"{EXAMPLES.name}_"
#: the metrics.csv columns of the table, in order
METRICS = ("err_mean", "err_max", "thrust_peak", "sat_frac_max", "sat_thruster", "alloc_unachievable",
           "wrench_err_rms", "diverged", "diverged_time", "attitude_lost")
DOCS = ("trajectories", "thrusters", "faults", "vehicles")


@dataclass
class Example:
    """One example file: its stem, its results (``None``: not run), its scenario (stored in
    the log, else read from the file) and the run it is compared with."""

    stem: str
    run: Run | None
    scenario: Scenario | None
    base: str | None = None
    base_run: Run | None = None

    @property
    def name(self) -> str:
        return PREFIX + self.stem


@dataclass
class Section:
    markdown: str = ""
    written: list[Path] = field(default_factory=list)
    problems: list[str] = field(default_factory=list)
    found: list[str] = field(default_factory=list)
    table: pd.DataFrame = field(default_factory=pd.DataFrame)


def _load(results: Path, name: str) -> Run | None:
    run = load_run(results / name, name) if (results / name).is_dir() else None
    return run if usable(run) else None


def example_stems(results: Path, configs: Path) -> list[str]:
    """The files of ``configs/examples/`` and the ``results/examples_<stem>/`` folders."""
    stems = set(group_stems(configs, EXAMPLES))
    if results.is_dir():
        stems |= {p.name.removeprefix(PREFIX) for p in results.glob(PREFIX + "*") if p.is_dir()}
    return sorted(stems)


def load_examples(results: Path, configs: Path) -> list[Example]:
    out = []
    for stem in example_stems(results, configs):
        run = _load(results, PREFIX + stem)
        scenario = run.scenario if run is not None else None
        if scenario is None:
            try:
                scenario = load_scenario(configs / EXAMPLES.folder / f"{stem}.yaml")
            except (ConfigError, OSError):
                scenario = None
        base = EXAMPLE_BASES.get(stem)
        out.append(Example(stem, run, scenario, base, _load(results, base) if base else None))
    return out


def any_example_runs(results: Path) -> bool:
    return results.is_dir() and any(usable(_load(results, p.name)) for p in results.glob(PREFIX + "*"))


# --------------------------------------------------------------------------------------
# the table
# --------------------------------------------------------------------------------------
def table(examples: list[Example]) -> pd.DataFrame:
    """One row per example: the metrics.csv values as they are (NaN and *not run* without)."""
    rows = []
    for ex in examples:
        m = ex.run.metrics if ex.run is not None and ex.run.metrics is not None else None
        s = ex.scenario
        row: dict[str, Any] = {
            "example": ex.stem,
            "what": s.description if s is not None else "",
            "status": RowStatus.NOT_RUN if m is None
            else ("diverged" if int(as_float(m.get("diverged"))) else "ok"),
            "seed": s.seed if s is not None else math.nan,
            "t_start_s": as_float(m.get("t_start")) if m else math.nan,
        }
        row |= {k: as_float(m.get(k)) if m else math.nan for k in METRICS}
        row["base"] = ex.base or ""
        rows.append(row)
    return pd.DataFrame(rows, columns=["example", "what", "status", "seed", "t_start_s", *METRICS, "base"])


def _flag(v: float) -> str:
    return "–" if not math.isfinite(v) else ("yes" if v else "no")


def _saturation(r: Any) -> str:
    if not math.isfinite(r.sat_frac_max):
        return "–"
    return f"{r.sat_frac_max:.3g}" + (f" (thrust_{int(r.sat_thruster)})" if r.sat_frac_max > 0 else "")


def markdown(df: pd.DataFrame) -> str:
    header = ["example", "what", "err_mean [m]", "err_max [m]", "thrust_peak [N]",
              "saturation (sat_frac_max)", "diverged", "attitude lost"]
    rows = []
    r: Any
    for r in df.itertuples():
        if r.status == RowStatus.NOT_RUN:
            rows.append([f"`{r.example}`", r.what, RowStatus.NOT_RUN, "", "", "", "", ""])
            continue
        div = _flag(r.diverged) + (f" (t = {r.diverged_time:g} s)" if r.diverged else "")
        rows.append([f"`{r.example}`", r.what, fmt(r.err_mean), fmt(r.err_max), fmt(r.thrust_peak),
                     _saturation(r), div, _flag(r.attitude_lost)])
    return markdown_table(header, rows, "llrrrrll")


# --------------------------------------------------------------------------------------
# the paragraphs
# --------------------------------------------------------------------------------------
def _faults(run: Run | None) -> tuple[tuple[float, str], ...]:
    """(t [s], label) of each thruster loss of the run (the marks of the figures)."""
    s = run.scenario if run is not None else None
    return tuple((float(f.t), f"fault: thrust_{f.thruster} x {f.gain:g} from {f.t:g} s")
                 for f in (s.faults if s is not None else []) if f.kind == "thruster_loss")


def _fault_text(s: Scenario | None) -> str:
    parts = []
    for f in (s.faults if s is not None else []):
        if f.kind == "thruster_loss":
            parts.append(f"thruster {f.thruster} (0-based, `thrust_{f.thruster}`) delivers {f.gain:g}x its "
                         f"force from t = {f.t:g} s, {'known' if f.known_to_controller else 'unknown'} "
                         "to the controller")
        else:
            parts.append(f"a `{f.kind}` fault")
    return ("Fault: " + "; ".join(parts) + ". ") if parts else ""


def paragraph(ex: Example, row: Any) -> str:
    s = ex.scenario
    what = s.description if s is not None else "(configuration not readable)"
    head = f"**`{ex.stem}`**"
    if s is not None:
        head += f" (`provenance.label: {s.provenance.label}`, seed {s.seed})"
    text = f"{head}: {what}. "
    if s is not None and s.provenance.changes:
        text += f"Changes: {s.provenance.changes.rstrip('.')}. "
    text += _fault_text(s)
    if row.status == RowStatus.NOT_RUN:
        return text + f"*{RowStatus.NOT_RUN}* (no `{ex.name}/metrics.csv`; `make reproduce` runs it)."
    sat = (f"the most saturated thruster (`thrust_{int(row.sat_thruster)}`) at its limit "
           f"{row.sat_frac_max:.3g} of the steps" if row.sat_frac_max > 0 else "no thruster at its limit")
    text += (f"Measured over t ≥ {row.t_start_s:g} s (metrics.csv): err_mean {fmt(row.err_mean)} m, "
             f"err_max {fmt(row.err_max)} m; peak thrust {fmt(row.thrust_peak)} N, {sat}; "
             f"{int(row.alloc_unachievable)} steps whose wrench the allocation could not deliver, wrench "
             f"error RMS {fmt(row.wrench_err_rms)} N, N m; diverged: "
             + (f"yes, at t = {row.diverged_time:g} s" if row.diverged else "no")
             + f"; attitude lost: {_flag(row.attitude_lost)}.")
    for t, _label in _faults(ex.run):
        after = window_metrics(ex.run, t) if ex.run is not None else {}
        if after and math.isfinite(as_float(after.get("err_mean"))):
            text += (f" After the fault (t ≥ {t:g} s, from log.h5): err_mean "
                     f"{fmt(as_float(after['err_mean']))} m, err_max {fmt(as_float(after['err_max']))} m.")
    if ex.base:
        b = ex.base_run.metrics if ex.base_run is not None else None
        if b is None:
            text += f" Its base `{ex.base}` is *{RowStatus.NOT_RUN}*."
        else:
            be = as_float(b.get("err_mean"))
            bs = ex.base_run.scenario if ex.base_run is not None else None
            seed = f", seed {bs.seed}" if bs is not None else ""
            ratio = (f" ({ex.stem}'s is {row.err_mean / be:.3g} times it)"
                     if be > 0 and math.isfinite(row.err_mean) else "")
            text += (f" Beside its base `{ex.base}`{seed}: err_mean {fmt(be)} m there{ratio}, "
                     f"err_max {fmt(as_float(b.get('err_max')))} m.")
    return text


def _panels(examples: list[Example]) -> list[world_figures.Panel]:
    """One panel per example, with its base; an example that is another's base is drawn there."""
    bases = {ex.base for ex in examples if ex.base}
    out = []
    for ex in examples:
        if ex.name in bases:
            continue
        curves = [world_figures.Curve(ex.name, ex.stem, ex.run, _faults(ex.run))]
        if ex.base:
            curves.insert(0, world_figures.Curve(ex.base, ex.base.removeprefix(PREFIX), ex.base_run,
                                                 _faults(ex.base_run)))
        kind = ex.scenario.trajectory.kind if ex.scenario is not None else ""
        out.append(world_figures.Panel(ex.stem, tuple(curves), kind in world_figures.MISSION_KINDS))
    return out


def build_section(results: Path, out: Path, configs: Path, formats: tuple[str, ...],
                  docs_link: str) -> Section:
    """Table, figures and markdown of the section (see the module docstring)."""
    sec = Section()
    examples = load_examples(results, configs)
    if not examples:
        return sec
    df = sec.table = table(examples)
    write_csv(df, out / f"{TABLE}.csv")
    md_table = markdown(df)
    with atomic_write(out / f"{TABLE}.md") as tmp:
        tmp.write_text(md_table + "\n")
    sec.written += [out / f"{TABLE}.csv", out / f"{TABLE}.md"]
    drawn = world_figures.draw(_panels(examples), out, formats)
    sec.written += drawn.written
    sec.problems += drawn.problems
    sec.found = [ex.name for ex in examples if ex.run is not None]
    not_run = [ex.name for ex in examples if ex.run is None]
    if not_run:
        sec.problems.append("examples not run: " + ", ".join(f"`{n}`" for n in not_run))
    pages = ", ".join(f"[docs/{d}.md]({docs_link}/{d}.md)" for d in DOCS)
    L = [f"\n{TITLE}\n",
         f"**Not the paper's scenarios.** The files of `configs/examples/` ({pages}), each run once "
         f"at its own seed by `make reproduce` into `results/{PREFIX}<stem>/`: {len(sec.found)} of "
         f"{len(examples)} ran. Metres, newtons; the window of each is its `metrics.t_start`.\n",
         md_table + "\n", f"CSV (every metric shown, the seeds): [{TABLE}.csv]({TABLE}.csv).\n"]
    for ex, row in zip(examples, df.itertuples(), strict=True):
        L.append(paragraph(ex, row) + "\n")
    stems = {p.stem for p in drawn.written if p.suffix == ".png"}
    captions = {
        world_figures.PATHS_FIGURE: "Plan view of the missions: the reference (black) and the true path",
        world_figures.ERRORS_FIGURE: "Position-error norm (log scale) of every example; its base dashed, "
                                     "faults dotted",
    }
    for stem in (world_figures.PATHS_FIGURE, world_figures.ERRORS_FIGURE):
        if stem in stems:
            L.append(f"### {captions[stem]}\n\n![{stem}]({stem}.png)\n")
    for stem in sorted(s for s in stems if s.startswith(world_figures.THRUST_PREFIX)):
        what = stem.removeprefix(world_figures.THRUST_PREFIX)
        L.append(f"### Thrust of `{what}`: delivered against commanded, limits drawn\n\n"
                 f"![{stem}]({stem}.png)\n")
    sec.markdown = "\n".join(L)
    return sec
