"""The report (rovtrack.study.build) and rovtrack.study.reproduce on short runs in a temporary folder.

All 18 runs (12 paper scenarios + 6 honest variants) are made once per module with
``sim.duration=10`` (the literal noisy runs still diverge inside that window).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest
from mpl_toolkits.mplot3d import Axes3D
from typer.testing import CliRunner

from rovtrack.cli import app
from rovtrack.config import load_scenario
from rovtrack.sim.log import read_h5
from rovtrack.study import build, catalogue, figures, loading, tables
from rovtrack.study.reproduce import Job, paper_jobs, reproduce
from tests import figcheck

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
SHORT = ["sim.duration=10"]


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("results")
    done = reproduce(paper_jobs(CONFIGS, SHORT), out, n_workers=2)
    assert sorted(r.status for r in done) == ["ran"] * 18, [r.message for r in done]
    return out


@pytest.fixture(scope="module")
def built(results: Path) -> build.ReportResult:
    res = build.build(results, configs=CONFIGS, formats=("png",))
    assert res.built and res.missing == loading.expected_tuned_runs(), res.problems  # no tuned run
    return res


def test_reproduce_skips_unchanged_and_reruns_changed(results: Path) -> None:
    again = reproduce(paper_jobs(CONFIGS, SHORT), results)
    assert {r.status for r in again} == {"skipped"}
    job = Job("spiral_none_clean", CONFIGS / "spiral_none_clean.yaml", ("sim.duration=10",))
    changed = Job(job.name, job.config, ("sim.duration=10", "mpc.horizon=5"))
    assert [r.status for r in reproduce([changed], results)] == ["ran"]
    assert [r.status for r in reproduce([job], results)] == ["ran"]  # back to the original
    (results / job.name / "run.json").write_text("{not json")
    assert [r.status for r in reproduce([job], results)] == ["ran"]
    assert [r.status for r in reproduce([job], results)] == ["skipped"]


def test_reproduce_reports_a_bad_config_without_stopping(tmp_path: Path) -> None:
    jobs = [Job("bad", tmp_path / "nope.yaml"),
            Job("ok", CONFIGS / "spiral_none_clean.yaml", ("sim.duration=1",))]
    done = {r.name: r for r in reproduce(jobs, tmp_path / "res", n_workers=1)}
    assert done["bad"].status == "failed" and "nope.yaml" in done["bad"].message
    assert done["ok"].status == "ran"


def test_every_output_is_written(built: build.ReportResult) -> None:
    out = built.out
    for spec in figures.FIGURES:
        assert (out / f"{spec.stem}.png").is_file(), spec
    for name in ("fig_feasibility.png", "table2_spiral.csv", "table2_spiral.md", "table_sine.csv",
                 "table_sine.md", "feasibility.csv", "feasibility.md", "report.md"):
        assert (out / name).is_file(), name
    md = (out / "report.md").read_text()
    for spec in figures.FIGURES:  # every figure embedded, every embedded file present
        assert f"({spec.stem}.png)" in md
    assert "docs/paper.md" in md and "Interpretation choices" in md
    assert "rms_axis_mean" in md and "err_rms" in md
    # every point of PAPER_NOTES (1-20) is listed with its decision
    assert "Every decision, from docs/paper.md" in md
    for point in range(1, 21):
        assert f"\n| {point} | " in md, point


def test_pngs_are_readable_sized_and_not_blank(built: build.ReportResult) -> None:
    pngs = [p for p in built.written if p.suffix == ".png"]
    assert len(pngs) == len(figures.FIGURES) + 2  # + feasibility + the literal-ESKF figure
    for p in pngs:
        figcheck.png_is_drawn(p)  # 7.2 in at 200 dpi, lines and text, not one colour


@pytest.fixture(scope="module")
def drawn(results: Path) -> dict[str, object]:
    """Every report figure as drawn (matplotlib figures, closed at the end)."""
    every = loading.load_runs(results, loading.expected_runs())
    runs = {n: r for n, r in every.items() if loading.usable(r)}
    cases = tables.feasibility_cases(runs, CONFIGS)
    out: dict[str, object] = {}
    with plt.rc_context(figures.STYLE):
        for m in figures.makers(runs, {}, cases):
            fig, n = m.make()
            if n:
                out[m.stem] = fig
            else:
                plt.close(fig)
        yield out
    for fig in out.values():
        plt.close(fig)  # type: ignore[arg-type]


def test_every_figure_as_drawn(drawn: dict[str, object]) -> None:
    """No text clipped, overlapping or running into another panel, >= 7 pt, no empty axes,
    no 5 s of data on a 200 s axis, 3-D axes equal-aspect with z down."""
    assert set(drawn) == {s.stem for s in figures.FIGURES} | {figures.FEASIBILITY_FIGURE,
                                                               figures.ESKF_FIGURE}
    for stem, fig in drawn.items():
        assert figcheck.problems(fig) == [], stem


def test_3d_paths_equal_aspect_z_down_estimate_drawn(drawn: dict[str, object]) -> None:
    for spec in figures.FIGURES:
        if spec.kind != "trajectories":
            continue
        axes = [a for a in drawn[spec.stem].axes if isinstance(a, Axes3D)]  # type: ignore[attr-defined]
        assert len(axes) == 3, spec.stem
        for ax in axes:
            lims = np.array([ax.get_xlim(), ax.get_ylim(), ax.get_zlim()])
            ranges = np.abs(lims[:, 1] - lims[:, 0])
            box = np.asarray(ax._box_aspect)
            assert np.allclose(box / box.max(), ranges / ranges.max()), spec.stem
            assert ax.zaxis_inverted() and ax.get_zlabel() == "z (down) [m]"
            estimates = [lab for lab in figcheck.labels(ax) if lab.startswith("estimate")]
            assert len(estimates) == (2 if spec.noisy else 1), (spec.stem, estimates)
            # the frame holds the true paths: the diverging estimate does not stretch it
            for line in ax.get_lines():
                pts = np.column_stack(line.get_data_3d())
                pts = pts[np.all(np.isfinite(pts), axis=1)]
                lo, hi = lims.min(axis=1), lims.max(axis=1)
                assert np.all(pts >= lo - 1e-6) and np.all(pts <= hi + 1e-6), spec.stem
        if spec.noisy:  # the literal ESKF's estimates run off: their exits are marked
            fig = drawn[spec.stem]
            labels = [t.get_text() for leg in fig.legends for t in leg.get_texts()]  # type: ignore[attr-defined]
            assert "estimate leaves the frame (triangle)" in labels


def test_diverged_time_axes_fit_the_data(results: Path, drawn: dict[str, object]) -> None:
    """Figs 7, 12 and 13: the noisy runs diverge at 5.5 s of 10: the axes end there, the
    divergence is marked inside each panel, its reason under the figure."""
    for stem in ("fig07_sine_errors_noisy", "fig12_spiral_errors_noisy", "fig13_spiral_thrust_noisy"):
        fig = drawn[stem]
        panels = [a for a in fig.axes if a.get_lines()]  # type: ignore[attr-defined]
        assert len(panels) in (3, 6)
        for ax in panels:
            name = ax.get_title().split("(")[-1].rstrip(")") if "thrust" in stem else None
            xmax = ax.get_xlim()[1]
            assert xmax < 7.0, (stem, xmax)  # 5.5 s + margin, not the 10 s planned
            notes = [t for t in ax.texts if t.get_text().startswith("diverged at t = ")]
            assert len(notes) == 1, stem
            if name:
                log = read_h5(results / name / "log.h5")
                assert f"diverged at t = {log.diverged_time:g} s" in notes[0].get_text()
        assert any(t.get_text().startswith("Divergence: ") for t in fig.texts), stem  # type: ignore[attr-defined]


def test_thrust_figures_say_there_is_no_thrust_limit(drawn: dict[str, object]) -> None:
    for stem in ("fig08_sine_thrust_clean", "fig13_spiral_thrust_noisy"):
        leg = drawn[stem].legends[0]  # type: ignore[attr-defined]
        assert "no thrust limit in the runs' config" in leg.get_title().get_text()


def test_eskf_figure_log_scale_and_legend(drawn: dict[str, object]) -> None:
    """Nothing non-positive on its log scales; the legend lists only lines drawn (the zero
    true current of the no-current run is not drawn and a note says so)."""
    fig = drawn[figures.ESKF_FIGURE]
    legend = [t.get_text() for leg in fig.legends for t in leg.get_texts()]  # type: ignore[attr-defined]
    drawn_labels = set()
    for ax in fig.axes:  # type: ignore[attr-defined]
        assert ax.get_yscale() == "log"
        for line in ax.get_lines():
            if line.get_transform() != ax.transData:
                continue
            y = np.asarray(line.get_ydata(), dtype=float)
            assert np.isfinite(y).any() and not np.any(y[np.isfinite(y)] <= 0), line.get_label()
            drawn_labels.add(line.get_label())
    assert set(legend) - {"divergence (dotted line)"} <= drawn_labels
    assert "true, no current" not in legend
    assert any("'no current' is 0" in t.get_text() for t in fig.texts)  # type: ignore[attr-defined]


def test_feasibility_figure_draws_the_bound(drawn: dict[str, object]) -> None:
    for ax in drawn[figures.FEASIBILITY_FIGURE].axes:  # type: ignore[attr-defined]
        assert figcheck.line_values(ax) == [1.0]


def test_tables_set_ours_beside_the_paper(results: Path, built: build.ReportResult) -> None:
    df = pd.read_csv(built.out / "table2_spiral.csv")
    assert len(df) == 9  # 3 currents x (clean, noisy literal, noisy honest)
    for r in df.itertuples():
        paper = catalogue.PAPER[("spiral", r.current, r.noise == "with")]
        assert (r.paper_average_m, r.paper_rms_m) == paper
        m = pd.read_csv(results / r.scenario / "metrics.csv").iloc[0]
        assert r.err_mean_m == pytest.approx(m.err_mean)
        assert r.rms_axis_mean_m == pytest.approx(m.rms_axis_mean)
        assert r.err_rms_m == pytest.approx(m.err_rms)
        assert r.ratio_mean == pytest.approx(m.err_mean / paper[0])
        assert r.ratio_rms == pytest.approx(m.rms_axis_mean / paper[1])
    honest = df[df.variant == "honest"]
    assert len(honest) == 3 and not honest.noise_in_cost.any()
    assert df[(df.variant == "literal") & (df.noise == "with")].noise_in_cost.all()


def test_table2_gives_no_ratio_for_diverged_runs(built: build.ReportResult) -> None:
    md = (built.out / "table2_spiral.md").read_text()
    df = pd.read_csv(built.out / "table2_spiral.csv")
    rows = [line for line in md.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == len(df) == 9
    for line, r in zip(rows, df.itertuples(), strict=True):
        cells = [c.strip() for c in line.strip("|").split("|")]
        if r.diverged:
            assert cells[5] == cells[8] == tables.DIVERGED_RATIO
            assert "(to the divergence)" in cells[10]
        else:
            assert cells[5].endswith("x") and cells[8].endswith("x")
    assert f"{tables.DIVERGED_RATIO}: no ratio for a diverged run" in md
    assert tables.DIVERGED_RATIO in (built.out / "report.md").read_text()


def test_csv_counts_are_integers(built: build.ReportResult) -> None:
    """Step counts as ``20``, not ``20.0`` (pandas reads them back as integers)."""
    for name, cols in (("table2_spiral.csv", ("n_steps", "n_steps_planned")),
                       ("table_sine.csv", ("n_steps", "n_steps_planned")),
                       ("feasibility.csv", ("steps_over", "n_steps", "ramp_steps"))):
        text = pd.read_csv(built.out / name, dtype=str)
        for c in cols:
            assert text[c].str.fullmatch(r"\d+").all(), (name, c, list(text[c]))
    t2 = pd.read_csv(built.out / "table2_spiral.csv")
    assert set(t2.n_steps_planned) == {20} and set(t2[t2.diverged].n_steps) == {11}


def test_divergence_is_shown(built: build.ReportResult) -> None:
    df = pd.read_csv(built.out / "table_sine.csv")
    div = df[df.diverged]
    assert len(div) > 0  # the literal noisy sine diverges within 10 s
    md = (built.out / "report.md").read_text()
    assert "## Diverged runs" in md
    for t in div.diverged_time_s:
        assert f"at t = {t:g} s" in md


def test_feasibility_table_flags_the_sine(built: build.ReportResult) -> None:
    f = pd.read_csv(built.out / "feasibility.csv")
    sine_y = f[(f.trajectory == "sine") & (f.current == "none") & (f.axis == "Y")].iloc[0]
    assert sine_y.ratio > 3 and sine_y.steps_over > 0
    assert (f[f.trajectory == "spiral"].ratio < 1).all()


def test_empty_folder_builds_nothing_and_exits_1(tmp_path: Path) -> None:
    res = build.build(tmp_path, configs=CONFIGS)
    assert not res.built and len(res.missing) == 18 + 12 and not (tmp_path / "report").exists()
    r = CliRunner().invoke(app, ["report", str(tmp_path / "does-not-exist")])
    assert r.exit_code == 1 and isinstance(r.exception, SystemExit)
    assert "nothing to report" in r.output


def test_partial_folder_builds_what_it_can(results: Path, tmp_path: Path) -> None:
    part = tmp_path / "partial"
    for name in ("spiral_random_clean", "sine_none"):
        shutil.copytree(results / name, part / name)
    (part / "sine_none" / "metrics.csv").unlink()  # recomputed from log.h5
    (part / "spiral_none").mkdir(parents=True)
    (part / "spiral_none" / "log.h5").write_text("not an HDF5 file")
    r = CliRunner().invoke(app, ["report", str(part)])
    assert r.exit_code == 0, r.output
    assert isinstance(r.exception, SystemExit) or r.exception is None
    out = part / "report"
    md = (out / "report.md").read_text()
    assert "## What is missing" in md and "`spiral_constant_clean`" in md
    assert "unreadable" in md and "recomputed" in md
    assert (out / "fig09_spiral_trajectories_clean.png").is_file()
    assert (out / "fig09_spiral_trajectories_clean.pdf").is_file()
    assert not (out / "fig04_sine_trajectories_clean.png").exists()  # no clean sine run
    t2 = pd.read_csv(out / "table2_spiral.csv")
    assert set(t2[t2.status == "ok"].scenario) == {"spiral_random_clean"}


def test_eskf_diagnostic_figure(built: build.ReportResult) -> None:
    """The literal-ESKF figure is drawn from the honest noisy spiral runs and embedded (its
    pixels are checked with the others in test_pngs_are_readable_sized_and_not_blank)."""
    png = built.out / f"{figures.ESKF_FIGURE}.png"
    assert png in built.written and png.is_file()
    assert f"({figures.ESKF_FIGURE}.png)" in (built.out / "report.md").read_text()


def test_prose_numbers_come_from_the_runs(results: Path, built: build.ReportResult) -> None:
    """The measured numbers and quoted settings of report.md's sentences are those of the runs
    (here 10 s long, not the paper's 100 s / 200 s)."""
    md = (built.out / "report.md").read_text()
    assert "## Table 2: spiral (eq 80, 0 <= t < 10 s)" in md  # sim.duration of the stored config
    assert "## Sine (eq 79, 0 <= t < 10 s)" in md
    df = pd.concat([pd.read_csv(built.out / f) for f in ("table2_spiral.csv", "table_sine.csv")])
    clean = df[df.noise == "without"]
    assert f"grows to {clean.err_max_m.min():.3g} – {clean.err_max_m.max():.3g} m (note 12)" in md
    div = df[df.diverged].diverged_time_s
    assert f"(here the first {div.min():g}" in md
    peaks, true = [], []
    for cur in catalogue.CURRENTS:
        log = read_h5(results / f"spiral_{cur}_honest" / "log.h5")
        peaks.append(np.nanmax(np.linalg.norm(log.d_hat[:, :3], axis=1)))
        true.append(np.max(np.linalg.norm(log.current_body[:, :3], axis=1)))
    assert f"peaks at {min(peaks):.2g} – {max(peaks):.2g} m/s" in md
    assert f"the true current is at most {max(true):.2g} m/s" in md
    s = load_scenario(CONFIGS / "spiral_none.yaml")
    ratio = np.square(s.noise.F) / np.asarray(s.estimator.R0)  # type: ignore[union-attr]
    assert f"`R0` is {ratio.min():.0f}-{ratio.max():.0f}x below the simulated noise variance" in md


def test_prose_follows_other_results(tmp_path: Path) -> None:
    """Other settings, other results: no run diverges, the sine is trackable, the offset can
    be removed in the paper's 5 s; the report no longer says otherwise."""
    sets = ("sim.duration=4", "mpc.h_max=[1500, 1500, 1500, 750, 750, 750]",
            "mpc.Q_y=[10, 10, 10, 1, 1, 1]", "estimator={kind: ideal}")
    jobs = [Job(n, CONFIGS / f"{n}.yaml", sets) for n in ("sine_none_clean", "sine_none")]
    assert [r.status for r in reproduce(jobs, tmp_path, n_workers=1)] == ["ran", "ran"]
    res = build.build(tmp_path, configs=CONFIGS, formats=("png",))
    md = (res.out / "report.md").read_text()
    summary = md[md.index("## Summary"):md.index("## Table 2")]
    assert "diverged; the logged reason" not in summary and "## Diverged runs" not in md
    assert "0 of 1 runs diverged" in summary
    assert "every reference is trackable within `|h| <= h_max`" in summary
    assert "not trackable" not in summary and "cannot be removed" not in summary
    assert "1 m error costs as much as a 1 N increment" not in summary  # Q_y != Q_u
    assert "`Q_y = [10, 10, 10, 1, 1, 1]`" in summary and "reaches 8.66 m" in summary  # not "grows"
    assert "R0" not in summary  # no ESKF
    assert "0 <= t < 4 s" in md and "mostly the initial transient" not in md
