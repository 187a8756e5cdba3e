"""``rovtrack plot``: one page of figures per run, from the log alone; several runs together."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from mpl_toolkits.mplot3d import Axes3D
from typer.testing import CliRunner

from rovtrack.cli import app
from rovtrack.experiment import figstyle, plots
from rovtrack.sim.log import read_h5
from tests import figcheck

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
runner = CliRunner()


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A clean run and the noisy literal one (diverges at ~5.5 s), 12 s planned."""
    out = {}
    base = tmp_path_factory.mktemp("plot_runs")
    for cfg in ("spiral_random_clean", "spiral_random"):
        out[cfg] = base / cfg
        args = ["run", str(CONFIGS / f"{cfg}.yaml"), "--out", str(out[cfg]), "--quiet",
                "--set", "sim.duration=12"]
        assert runner.invoke(app, args).exit_code == 0
    return out


def _by_title(fig: object, start: str) -> object:
    return next(a for a in fig.axes if a.get_title().startswith(start))  # type: ignore[attr-defined]


def test_plot_a_run_and_a_diverged_run(two_runs: dict[str, Path], tmp_path: Path) -> None:
    for out in two_runs.values():
        res = runner.invoke(app, ["plot", str(out)])
        assert res.exit_code == 0, res.output
        figcheck.png_is_drawn(out / "run.png", (1000, 1000))
        assert (out / "run.pdf").stat().st_size > 1000
    # the noisy literal run diverges: it is drawn up to its end, into --out
    res = runner.invoke(app, ["plot", str(two_runs["spiral_random"] / "log.h5"), "--out",
                              str(tmp_path / "figs")])
    assert res.exit_code == 0 and (tmp_path / "figs" / "run.png").is_file()


@pytest.mark.parametrize("name", ["spiral_random_clean", "spiral_random"])
def test_run_page_as_drawn(two_runs: dict[str, Path], name: str) -> None:
    """No clipped or overlapping text, no empty panel, equal-aspect 3-D path with z down,
    the estimate beside the truth, the h bounds of the config, a diverged run's axes fitted
    to its data with the divergence marked inside them."""
    log = read_h5(two_runs[name] / "log.h5")
    with plt.rc_context(plots.RC):
        fig = plots.run_figure(log)
        try:
            assert figcheck.problems(fig) == []
            ax3 = next(a for a in fig.axes if isinstance(a, Axes3D))
            assert figcheck.axes_3d_problems(ax3) == []
            lims = np.array([ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim()])
            ranges = np.abs(lims[:, 1] - lims[:, 0])
            box = np.asarray(ax3._box_aspect)
            assert np.allclose(box / box.max(), ranges / ranges.max())
            assert ax3.zaxis_inverted() and ax3.get_zlabel() == "z (down) [m]"
            assert any("estimate" in lab for lab in figcheck.labels(ax3))
            h_ax = _by_title(fig, "increment h")
            assert sorted(figcheck.line_values(h_ax)) == [-300, -150, 150, 300]  # section 4 bounds
            thrust = _by_title(fig, "thruster forces")
            assert "no thrust limit" in thrust.get_legend().get_title().get_text()
            err = _by_title(fig, "position error")
            if log.diverged:
                assert err.get_xlim()[1] < 1.1 * log.diverged_time  # not the 12 s planned
                notes = [t.get_text() for t in err.texts]
                assert any(f"diverged at t = {log.diverged_time:g} s" in n for n in notes)
                assert "DIVERGED" in fig._suptitle.get_text()
            for line in err.get_lines():  # a log scale: nothing non-positive drawn
                if line.get_transform() != err.transData:
                    continue
                y = np.asarray(line.get_ydata(), dtype=float)
                assert not np.any(y[np.isfinite(y)] <= 0)
        finally:
            plt.close(fig)


def test_plot_several_runs(two_runs: dict[str, Path], tmp_path: Path) -> None:
    runs = [str(p) for p in two_runs.values()]
    res = runner.invoke(app, ["plot", *runs, runs[1], "--out", str(tmp_path / "cmp")])
    assert res.exit_code == 0, res.output
    figcheck.png_is_drawn(tmp_path / "cmp" / "runs.png")
    assert (tmp_path / "cmp" / "runs.pdf").is_file()
    # default folder: the one that holds the runs
    res = runner.invoke(app, ["plot", *runs])
    assert res.exit_code == 0 and (two_runs["spiral_random"].parent / "runs.png").is_file()
    assert not (two_runs["spiral_random"] / "runs.png").exists()

    logs = [read_h5(Path(p) / "log.h5") for p in (*runs, runs[1])]
    with plt.rc_context(plots.RC):
        fig = plots.runs_figure([(f"run {i}", lg) for i, lg in enumerate(logs)])
        try:
            assert figcheck.problems(fig) == []
            err = _by_title(fig, "position-error norm")
            labels = figcheck.labels(err)
            assert "median over the runs" in labels and "10-90 % of the runs" in labels
            assert err.get_yscale() == "log"
            title = err.get_legend().get_title().get_text()
            assert "counts as an infinite error" in title  # 2 of 3 runs diverge
            ax3 = next(a for a in fig.axes if isinstance(a, Axes3D))
            assert figcheck.axes_3d_problems(ax3) == []
        finally:
            plt.close(fig)
        # many runs (a Monte Carlo): one colour, no per-run legend, no estimates
        fig = plots.runs_figure([(f"seed {i}", logs[i % 2]) for i in range(plots.MAX_LABELLED_RUNS + 2)])
        try:
            assert figcheck.problems(fig) == []
            ax3 = next(a for a in fig.axes if isinstance(a, Axes3D))
            assert not any("estimate" in lab for lab in figcheck.labels(ax3))
        finally:
            plt.close(fig)


def test_plot_of_a_missing_log_exits_2(tmp_path: Path) -> None:
    res = runner.invoke(app, ["plot", str(tmp_path / "nothing")])
    assert res.exit_code == 2
    assert "not a readable rovtrack log" in res.output
    assert not (tmp_path / "run.png").exists()


def test_error_quantiles_count_a_diverged_run_as_infinite(two_runs: dict[str, Path]) -> None:
    clean = read_h5(two_runs["spiral_random_clean"] / "log.h5")
    div = read_h5(two_runs["spiral_random"] / "log.h5")
    t, q, n = plots.error_quantiles([clean, clean, div], (0.5, 1.0))
    _, e_clean = plots.error_norm(clean)
    assert np.allclose(q[0], e_clean)  # the median is the clean run's error throughout
    after = t > div.diverged_time + 1e-9
    assert after.any() and np.all(np.isinf(q[1][after])) and np.all(np.isfinite(q[1][~after]))
    assert np.all(n == 3)


def test_clip_polyline_cuts_at_the_frame() -> None:
    lo, hi = np.zeros(3), np.ones(3)
    p = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [0.5, 0.5, 0.5]])
    pts, exits = figstyle.clip_polyline(p, lo, hi)
    assert np.allclose(exits, [[1.0, 0.5, 0.5]])
    fin = pts[np.all(np.isfinite(pts), axis=1)]
    assert np.all(fin >= lo) and np.all(fin <= hi)
    assert math.isclose(fin[:, 0].max(), 1.0)
    # a flat path still gets a visible box, centred on it
    lo, hi = figstyle.path_frame([np.array([[0.0, 0, 0], [10.0, 0, 0]])])
    assert np.all(hi - lo >= 1.0) and np.allclose((lo + hi) / 2, [5, 0, 0])
