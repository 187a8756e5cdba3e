"""rovtrack.study.report and rovtrack.study.reproduce on short runs in a temporary folder.

All 18 runs (12 paper scenarios + 6 honest variants) are made once per module with
``sim.duration=10`` (the literal noisy runs still diverge inside that window).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image
from typer.testing import CliRunner

from rovtrack.cli import app
from rovtrack.study import report
from rovtrack.study.reproduce import Job, paper_jobs, reproduce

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
def built(results: Path) -> report.ReportResult:
    res = report.build(results, configs=CONFIGS, formats=("png",))
    assert res.built and res.missing == report.expected_tuned_runs(), res.problems  # no tuned run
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


def test_every_output_is_written(built: report.ReportResult) -> None:
    out = built.out
    for spec in report.FIGURES:
        assert (out / f"{spec.stem}.png").is_file(), spec
    for name in ("fig_feasibility.png", "table2_spiral.csv", "table2_spiral.md", "table_sine.csv",
                 "table_sine.md", "feasibility.csv", "feasibility.md", "report.md"):
        assert (out / name).is_file(), name
    md = (out / "report.md").read_text()
    for spec in report.FIGURES:  # every figure embedded, every embedded file present
        assert f"({spec.stem}.png)" in md
    assert "docs/paper.md" in md and "Interpretation choices" in md
    assert "rms_axis_mean" in md and "err_rms" in md
    # every point of PAPER_NOTES (1-20) is listed with its decision
    assert "Every decision, from docs/paper.md" in md
    for point in range(1, 21):
        assert f"\n| {point} | " in md, point


def test_pngs_are_readable_sized_and_not_blank(built: report.ReportResult) -> None:
    pngs = [p for p in built.written if p.suffix == ".png"]
    assert len(pngs) == len(report.FIGURES) + 2  # + feasibility + the literal-ESKF figure
    for p in pngs:
        with Image.open(p) as im:
            w, h = im.size
            a = np.asarray(im.convert("RGB"), dtype=np.int64)
        assert w >= 1000 and h >= 400, (p.name, im.size)  # 7.2 in at 200 dpi
        assert a.var() > 0, p.name
        colours = np.unique((a[..., 0] << 16) | (a[..., 1] << 8) | a[..., 2])
        assert len(colours) > 20, p.name  # lines and text, not one colour
        ink = np.mean(a.sum(axis=2) < 600)  # share of non-white pixels
        assert ink > 0.005, (p.name, ink)


def test_tables_set_ours_beside_the_paper(results: Path, built: report.ReportResult) -> None:
    df = pd.read_csv(built.out / "table2_spiral.csv")
    assert len(df) == 9  # 3 currents x (clean, noisy literal, noisy honest)
    for r in df.itertuples():
        paper = report.PAPER[("spiral", r.current, r.noise == "with")]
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


def test_divergence_is_shown(built: report.ReportResult) -> None:
    df = pd.read_csv(built.out / "table_sine.csv")
    div = df[df.diverged]
    assert len(div) > 0  # the literal noisy sine diverges within 10 s
    md = (built.out / "report.md").read_text()
    assert "## Diverged runs" in md
    for t in div.diverged_time_s:
        assert f"at t = {t:g} s" in md


def test_feasibility_table_flags_the_sine(built: report.ReportResult) -> None:
    f = pd.read_csv(built.out / "feasibility.csv")
    sine_y = f[(f.trajectory == "sine") & (f.current == "none") & (f.axis == "Y")].iloc[0]
    assert sine_y.ratio > 3 and sine_y.steps_over > 0
    assert (f[f.trajectory == "spiral"].ratio < 1).all()


def test_empty_folder_builds_nothing_and_exits_1(tmp_path: Path) -> None:
    res = report.build(tmp_path, configs=CONFIGS)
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


def test_eskf_diagnostic_figure(built: report.ReportResult) -> None:
    """The literal-ESKF figure is drawn from the honest noisy spiral runs and embedded (its
    pixels are checked with the others in test_pngs_are_readable_sized_and_not_blank)."""
    png = built.out / f"{report.ESKF_FIGURE}.png"
    assert png in built.written and png.is_file()
    assert f"({report.ESKF_FIGURE}.png)" in (built.out / "report.md").read_text()
