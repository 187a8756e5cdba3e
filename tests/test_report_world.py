"""The world examples of `make reproduce` (configs/examples/) and the report's section
"Missions, thrusters, faults and vehicles" (rovtrack.study.world, world_figures).

The plan globs configs/examples/ (a new file appears in it); the section builds from a tiny
results folder of short runs (``sim.duration=3``, the thruster loss moved to t = 1 s), its
table equals the metrics.csv values, an example without results and a missing base say
"not run", and every figure passes tests/figcheck.py.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from rovtrack.sim.log import read_h5
from rovtrack.study import build, catalogue, figures, reproduce, world, world_figures
from rovtrack.study.montecarlo import RowStatus
from tests import figcheck

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SHORT = ("sim.duration=3",)
#: left out of the fixture's runs: the section must say "not run"
SKIPPED = "waypoints_mission"


def test_every_example_file_is_planned_once_at_its_own_seed() -> None:
    stems = sorted(p.stem for p in (CONFIGS / "examples").glob("*.yaml"))
    assert {"bluerov2_waypoints", "thruster_loss_known", "lawnmower_survey"} <= set(stems)
    jobs = reproduce.example_jobs(CONFIGS)
    assert [j.name for j in jobs] == [f"examples_{s}" for s in stems]
    assert all(j.overrides == () for j in jobs)  # no seed override: the file's own seed
    assert not any(j.name.startswith("examples_") for j in reproduce.single_jobs(CONFIGS))
    assert catalogue.EXAMPLES not in catalogue.MC_GROUPS  # once each, no Monte Carlo


def test_catalogue_globs_the_examples_folder(tmp_path: Path) -> None:
    (tmp_path / "examples").mkdir()
    src = CONFIGS / "examples" / "thruster_loss.yaml"
    (tmp_path / "examples" / "a.yaml").write_text(f"extends: {src}\n")
    assert [j.name for j in reproduce.example_jobs(tmp_path, ["sim.duration=1"])] == ["examples_a"]
    (tmp_path / "examples" / "b.yaml").write_text(f"extends: {src}\n")
    jobs = reproduce.example_jobs(tmp_path, ["sim.duration=1"])
    assert [j.name for j in jobs] == ["examples_a", "examples_b"]
    assert jobs[1].config == tmp_path / "examples" / "b.yaml" and jobs[1].overrides == ("sim.duration=1",)


def _job(j: reproduce.Job) -> reproduce.Job:
    fault = ("faults.0.t=1.0",) if "thruster_loss" in j.name else ()
    return reproduce.Job(j.name, j.config, (*j.overrides, *fault))


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("world")
    jobs = [_job(j) for j in reproduce.example_jobs(CONFIGS, SHORT) if j.name != f"examples_{SKIPPED}"]
    done = reproduce.reproduce(jobs, out, n_workers=2)
    assert [r.status for r in done] == ["ran"] * len(jobs), [r.message for r in done]
    return out


@pytest.fixture(scope="module")
def built(results: Path) -> build.ReportResult:
    res = build.build(results, configs=CONFIGS, formats=("png",))
    assert res.built  # from the examples alone: no paper run, no Monte Carlo
    return res


def test_table_equals_the_metrics_csv(results: Path, built: build.ReportResult) -> None:
    df = pd.read_csv(built.out / f"{world.TABLE}.csv").set_index("example")
    stems = sorted(p.stem for p in (CONFIGS / "examples").glob("*.yaml"))
    assert sorted(df.index) == stems
    for stem in stems:
        row = df.loc[stem]
        if stem == SKIPPED:
            continue
        m = pd.read_csv(results / f"examples_{stem}" / "metrics.csv").iloc[0]
        assert row.status == "ok", stem
        for col in world.METRICS:
            assert row[col] == pytest.approx(m[col], nan_ok=True), (stem, col)
        assert row.seed == 0 and row.t_start_s == m.t_start
    # an independent reading of one metric: the peak of the delivered thrust in the log
    log = read_h5(results / "examples_thruster_loss" / "log.h5")
    assert df.loc["thruster_loss"].thrust_peak == pytest.approx(np.abs(log.thrust).max())
    assert np.all(log.thrust[log.t >= 1.0, 0] == 0.0)  # the moved fault acted: the table saw it
    md = (built.out / "report.md").read_text()
    assert world.TITLE in md
    line = next(ln for ln in md.splitlines() if ln.startswith("| `thruster_loss_known`"))
    r = df.loc["thruster_loss_known"]
    for v in (r.err_mean, r.err_max, r.thrust_peak):
        assert f"{v:.4g}" in line, (v, line)


def test_missing_runs_say_not_run(results: Path, built: build.ReportResult) -> None:
    df = pd.read_csv(built.out / f"{world.TABLE}.csv").set_index("example")
    row = df.loc[SKIPPED]
    assert row.status == RowStatus.NOT_RUN and math.isnan(row.err_mean)
    assert isinstance(row.what, str) and "waypoints" in row.what  # read from the file
    md = (built.out / "report.md").read_text()
    table_row = next(ln for ln in md.splitlines() if ln.startswith(f"| `{SKIPPED}`"))
    assert RowStatus.NOT_RUN in table_row
    assert f"**`{SKIPPED}`**" in md and f"no `examples_{SKIPPED}/metrics.csv`" in md
    # model_mismatch ran, its base (improved_spiral_none_clean) did not
    assert "Its base `improved_spiral_none_clean` is *not run*" in md
    # the thruster-loss pair: compared with its base, the ratio from the two metrics.csv
    a, b = df.loc["thruster_loss_known"].err_mean, df.loc["thruster_loss"].err_mean
    assert f"(thruster_loss_known's is {a / b:.3g} times it)" in md
    assert any(f"examples_{SKIPPED}" in p for p in built.problems)
    # the window after the (moved) fault, recomputed from the log by the metrics' own definition
    log = read_h5(results / "examples_thruster_loss" / "log.h5")
    t = log.dt * np.arange(len(log.x))
    e = np.linalg.norm(log.ref[:, :3] - log.x[:, :3], axis=1)[t >= 1.0]
    assert f"After the fault (t ≥ 1 s, from log.h5): err_mean {e.mean():.4g} m, err_max {e.max():.4g} m" in md


def test_section_from_nothing_says_not_run(tmp_path: Path) -> None:
    sec = world.build_section(tmp_path / "none", tmp_path, CONFIGS, ("png",), "docs")
    assert set(sec.table.status) == {RowStatus.NOT_RUN}
    assert not [p for p in sec.written if p.suffix == ".png"]
    assert not sec.found and "0 of" in sec.markdown


def test_figures_pass_figcheck(results: Path, built: build.ReportResult) -> None:
    panels = world._panels(world.load_examples(results, CONFIGS))
    # one panel per example, the pair's base inside its panel, the mission kinds in the plan view
    assert [p.stem for p in panels] == sorted({p.stem for p in (CONFIGS / "examples").glob("*.yaml")}
                                              - {"thruster_loss"})
    by = {p.stem: p for p in panels}
    assert [c.name for c in by["thruster_loss_known"].curves] == ["examples_thruster_loss",
                                                                  "examples_thruster_loss_known"]
    assert by["thruster_loss_known"].faults == [(1.0, "fault: thrust_0 x 0 from 1 s")]
    assert {p.stem for p in panels if p.mission} == {"bluerov2_waypoints", "lawnmower_survey", SKIPPED}
    ms = world_figures.makers(panels)
    assert {m.stem for m in ms} == {world_figures.PATHS_FIGURE, world_figures.ERRORS_FIGURE, *(
        world_figures.THRUST_PREFIX + s
        for s in ("bluerov2_spiral", "bluerov2_waypoints", "thruster_loss_known"))}
    with plt.rc_context(figures.STYLE):  # type: ignore[arg-type]
        for m in ms:
            fig, n = m.make()
            assert n > 0, m.stem
            cover = None if m.stem == world_figures.PATHS_FIGURE else 0.7  # a plan view: no time axis
            assert figcheck.problems(fig, min_cover=cover) == [], m.stem
            plt.close(fig)
    for m in ms:
        assert (built.out / f"{m.stem}.png").is_file()
        assert f"]({m.stem}.png)" in (built.out / "report.md").read_text()
