"""``rovtrack compare``: its table and figure, its statistics recomputed from the per-seed
metrics.csv files with pandas (the CI by a direct call of the bootstrap), the CRB column
recomputed from the run's log, resume (nothing re-simulated), bad input exits 2, nothing
written. Short runs: 6 s of the spiral (12 steps), 3 seeds."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from rovtrack.cli import app
from rovtrack.config import load_scenario
from rovtrack.experiment.compare import worker
from rovtrack.experiment.compare.figures import error_figure
from rovtrack.experiment.compare.plan import build_plan
from rovtrack.experiment.sweep.tables import mean_ci
from rovtrack.sim.log import read_h5
from rovtrack.study.crb import crb_series
from tests.figcheck import png_is_drawn, problems

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
NOISY = CONFIGS / "tuned" / "spiral_random.yaml"      # name tuned_spiral_random
CLEAN = CONFIGS / "tuned" / "spiral_random_clean.yaml"  # name tuned_spiral_random_clean
PLUGIN = CONFIGS.parent / "examples" / "pd_spiral.yaml"  # kind: python, name example_pd_spiral
SEEDS = [3, 4, 5]
SHORT = ["--set", "sim.duration=6", "--t-start", "1", "--seeds", "3:6", "--jobs", "2"]


def _diverging(tmp: Path) -> Path:
    """The noisy spiral with a divergence limit below its initial 5 m error: every run
    diverges at its first step."""
    f = tmp / "diverging.yaml"
    f.write_text(f"extends: {NOISY}\nname: diverging\nsim: {{divergence_error: 1.0}}\n")
    return f


def _compare(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(app, ["compare", *args])
    return res.exit_code, res.output


@pytest.fixture(scope="module")
def done(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[Path], str]:
    tmp = tmp_path_factory.mktemp("compare")
    configs = [NOISY, CLEAN, _diverging(tmp), PLUGIN]
    out = tmp / "out"
    code, text = _compare(*map(str, configs), *SHORT, "--out", str(out))
    assert code == 0, text
    return out, configs, text


LABELS = ["tuned_spiral_random", "tuned_spiral_random_clean", "diverging", "example_pd_spiral"]


def _per_seed(out: Path, label: str) -> pd.DataFrame:
    return pd.concat([pd.read_csv(out / label / f"seed_{s}" / "metrics.csv") for s in SEEDS],
                     ignore_index=True)


def test_writes_logs_table_and_figure(done):
    out, _, text = done
    for label in LABELS:
        for s in SEEDS:
            d = out / label / f"seed_{s}"
            assert (d / "log.h5").is_file() and (d / "metrics.csv").is_file()
            assert json.loads((d / "run.json").read_text())["status"] in ("ok", "diverged")
    for f in ("compare.csv", "compare.md", "runs.csv", "compare_error.png", "compare_error.pdf"):
        assert (out / f).is_file(), f
    s = pd.read_csv(out / "compare.csv")
    assert list(s["config"].unique()) == LABELS
    assert list(s["metric"].unique()) == ["err_mean", "err_rms", "err_max", "est_err_mean"]
    md = (out / "compare.md").read_text()
    assert all(f"| {label} |" in md for label in LABELS)
    assert "12 runs: 12 computed, 0 already done, 0 raised" in text
    png_is_drawn(out / "compare_error.png")


def test_figure_is_clean(done):
    out, _, _ = done
    runs = [(lab, [read_h5(out / lab / f"seed_{s}" / "log.h5") for s in SEEDS]) for lab in LABELS]
    fig = error_figure(runs, [1.0])
    assert problems(fig, min_cover=None) == []
    ax = fig.axes[0]
    assert ax.get_yscale() == "log"
    labels = ax.get_legend_handles_labels()[1]
    assert any(lab.startswith("tuned_spiral_random: 3 seeds") for lab in labels)
    assert any(lab.startswith("diverging: 3 seeds, 3 diverged") for lab in labels)


@pytest.mark.parametrize("label", [LABELS[0], LABELS[1], LABELS[3]])
@pytest.mark.parametrize("metric", ["err_mean", "err_max", "est_err_mean"])
def test_statistics_equal_a_direct_computation(done, label, metric):
    out, _, _ = done
    m = _per_seed(out, label)
    row = pd.read_csv(out / "compare.csv").set_index(["config", "metric"]).loc[(label, metric)]
    kept = m[(m["diverged"] == 0) & (m["attitude_lost"] == 0)]
    v = kept[metric].to_numpy(dtype=float)
    assert row["n"] == len(v) == 3
    assert row["mean"] == pytest.approx(v.mean(), rel=1e-12)
    assert row["median"] == pytest.approx(np.median(v), rel=1e-12)
    assert row["worst"] == pytest.approx(v.max(), rel=1e-12)
    assert row["worst_seed"] == int(kept["seed"].iloc[int(np.argmax(v))])
    lo, hi = mean_ci(v[None, :])
    assert (row["ci95_low"], row["ci95_high"]) == pytest.approx((lo[0], hi[0]), rel=1e-9)
    if np.ptp(v) > 0:  # the seeds differ (random current, noise)
        assert lo[0] < v.mean() < hi[0]
    else:  # the ideal estimator's error is 0 on every seed: the point interval
        assert lo[0] == hi[0] == v[0] == 0.0 and (label, metric) == ("example_pd_spiral", "est_err_mean")
    assert row["diverged"] == int(m["diverged"].sum()) == 0
    assert row["attitude_lost"] == int(m["attitude_lost"].sum())
    assert row["step_time_median"] == pytest.approx(m["step_time_median"].median(), rel=1e-12)


def test_diverged_runs_are_counted_not_averaged(done):
    out, _, _ = done
    m = _per_seed(out, "diverging")
    assert m["diverged"].tolist() == [1, 1, 1]
    row = pd.read_csv(out / "compare.csv").set_index(["config", "metric"]).loc[("diverging", "err_mean")]
    assert row["diverged"] == 3 and row["n"] == 0 and math.isnan(row["mean"])
    assert json.loads(row["diverged_seeds"]) == SEEDS


def test_crb_of_the_noisy_config_only(done):
    out, configs, _ = done
    table = pd.read_csv(out / "compare.csv").groupby("config", sort=False)
    s, track = table["crb"].first(), table["crb_track"].first()
    assert math.isnan(s["tuned_spiral_random_clean"])  # clean: no floor
    assert math.isnan(track["tuned_spiral_random_clean"])
    # the lowest seed that did not diverge, its log, the unknown-start bound over t >= 1 s
    scen = load_scenario(configs[0], ["sim.duration=6", "metrics.t_start=1", "seed=3"])
    b = crb_series(read_h5(out / "tuned_spiral_random" / "seed_3" / "log.h5"), scen)
    w = b["t"] >= 1.0
    assert s["tuned_spiral_random"] == pytest.approx(float(np.mean(b["mean"][w])), rel=1e-9)
    assert track["tuned_spiral_random"] == pytest.approx(float(np.mean(b["track_mean"][w])), rel=1e-9)
    assert 0 < s["tuned_spiral_random"] < track["tuned_spiral_random"] < 1.0  # noise std 0.3-0.4 m
    assert "tracking floor [m]" in (out / "compare.md").read_text()


def test_rerun_skips_and_resumes(done):
    out, configs, _ = done
    logs = sorted(out.glob("*/seed_*/log.h5"))
    before = {p: p.stat().st_mtime_ns for p in logs}
    code, text = _compare(*map(str, configs), *SHORT, "--out", str(out))
    assert code == 0 and "12 runs: 0 computed, 12 already done" in text
    assert {p: p.stat().st_mtime_ns for p in logs} == before
    # a run without its record runs again, alone
    (out / "tuned_spiral_random" / "seed_4" / "run.json").unlink()
    code, text = _compare(*map(str, configs), *SHORT, "--out", str(out))
    assert code == 0 and "12 runs: 1 computed, 11 already done" in text
    after = {p: p.stat().st_mtime_ns for p in logs}
    assert [p for p in logs if after[p] != before[p]] == [out / "tuned_spiral_random" / "seed_4" / "log.h5"]


@pytest.mark.parametrize("seeds", ["5:3", "a:b", "1:2:3", "-1:2", "1,1", ""])
def test_bad_seeds_exit_2(tmp_path, seeds):
    out = tmp_path / "out"
    code, text = _compare(str(NOISY), "--seeds", seeds, "--out", str(out))
    assert code == 2 and "--seeds" in text
    assert not out.exists()


@pytest.mark.parametrize(("args", "needle"), [
    ([str(CONFIGS / "nope.yaml")], "nope.yaml"),
    ([str(NOISY), "--set", "mpc.horizon=-1"], "mpc.horizon"),
    ([str(NOISY), "--metric", "err_nope"], "--metric"),
    ([str(NOISY), "--t-start", "1e4"], "metrics.t_start"),
    ([str(NOISY), str(NOISY)], "given twice"),
    ([str(NOISY), "--fail-above", "nan"], "--fail-above"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, args, needle):
    out = tmp_path / "out"
    code, text = _compare(*args, "--seeds", "0:2", "--out", str(out))
    assert code == 2 and needle in text, text
    assert not out.exists()


def test_paired_table_equals_a_direct_count(done):
    """paired.csv: each config against the first, recounted from the per-seed metrics."""
    out, _, text = done
    p = pd.read_csv(out / "paired.csv").set_index("config")
    assert p.index.tolist() == LABELS[1:] and set(p["baseline"]) == {LABELS[0]}
    assert p["fail_above"].isna().all() and set(p["metric"]) == {"err_mean"}
    base = _per_seed(out, LABELS[0]).set_index("seed")
    for label in LABELS[1:]:
        m = _per_seed(out, label).set_index("seed")
        fa = (base["diverged"] == 1) | (base["attitude_lost"] == 1)
        fb = (m["diverged"] == 1) | (m["attitude_lost"] == 1)
        r = p.loc[label]
        assert r["seeds"] == 3 and (r["fail_baseline"], r["fail_config"]) == (fa.sum(), fb.sum())
        assert json.loads(r["fixed_seeds"]) == [s for s in SEEDS if fa[s] and not fb[s]]
        assert json.loads(r["broken_seeds"]) == [s for s in SEEDS if fb[s] and not fa[s]]
        kept = [s for s in SEEDS if not fa[s] and not fb[s]]
        d = m.loc[kept, "err_mean"] - base.loc[kept, "err_mean"]
        assert r["kept_both"] == len(kept) and r["lower"] == int((d < 0).sum())
        if kept:
            assert r["median_diff"] == pytest.approx(float(np.median(d)), rel=1e-12)
    assert p.loc["diverging", "broken"] == 3 - p.loc["diverging", "fail_baseline"]
    assert p.loc["diverging", "kept_both"] == 0 and math.isnan(p.loc["diverging", "wilcoxon_p"])
    assert "## Paired against tuned_spiral_random" in (out / "compare.md").read_text()
    assert "example_pd_spiral against tuned_spiral_random on 3 seeds" in " ".join(text.split())


def test_labels_of_configs_with_one_name():
    p = build_plan([CONFIGS / "improved" / "spiral_random.yaml", NOISY], [0], ["name=same"],
                   code="t")
    assert [e.label for e in p.entries] == ["improved_spiral_random", "tuned_spiral_random"]
    p = build_plan([CONFIGS / "improved" / "spiral_random.yaml", NOISY], [0], code="t")
    assert [e.label for e in p.entries] == ["improved_spiral_random", "tuned_spiral_random"]


def test_a_raising_run_is_an_error_record(tmp_path, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("boom")

    monkeypatch.setattr("rovtrack.experiment.runner.run", boom)
    s = load_scenario(NOISY, ["sim.duration=6"])
    rec = worker.run_seed(worker.SeedTask("k", s, str(tmp_path / "r")))
    assert rec.status == "error" and "RuntimeError: boom" in rec.error


def test_title_of_a_long_seed_list(tmp_path):
    """A long list of seeds (tools/risky_seeds.py) is shown by its ends in compare.md's title."""
    from rovtrack.experiment.compare import tables

    seeds = list(range(0, 40, 2))
    plan = build_plan([NOISY], seeds, code="t")
    runs = tables.seed_table(plan, tmp_path)  # nothing ran: every seed missing
    md = tables.markdown(plan, tables.summary(plan, runs, {}), {"tuned_spiral_random": 0.0})
    assert md.splitlines()[0] == "# compare: 1 configs over 20 seeds (0, 2, 4, 6, 8, ..., 34, 36, 38)"
    short = build_plan([NOISY], [1, 5, 9], code="t")
    md = tables.markdown(short, tables.summary(short, tables.seed_table(short, tmp_path), {}),
                         {"tuned_spiral_random": 0.0})
    assert md.splitlines()[0] == "# compare: 1 configs over 3 seeds (1, 5, 9)"


def test_fail_above_reaches_the_paired_table(done, tmp_path):
    """--fail-above on the same runs (a copy of the folder: nothing re-runs): a kept run above the
    threshold fails; the threshold is recorded and stated in compare.md."""
    import shutil

    src, configs, _ = done
    out = tmp_path / "out"
    shutil.copytree(src, out)
    base = _per_seed(out, LABELS[0]).set_index("seed")
    thr = float(base["err_mean"].median())  # splits the baseline's three kept runs: one above it
    code, text = _compare(*map(str, configs), *SHORT, "--out", str(out), "--fail-above", repr(thr))
    assert code == 0 and "12 runs: 0 computed, 12 already done" in text, text
    p = pd.read_csv(out / "paired.csv").set_index("config")
    fa = (base["diverged"] == 1) | (base["attitude_lost"] == 1) | (base["err_mean"] > thr)
    assert int(fa.sum()) == 1
    assert (p["fail_above"] == thr).all() and (p["fail_baseline"] == 1).all()
    for label in LABELS[1:]:
        m = _per_seed(out, label).set_index("seed")
        fb = (m["diverged"] == 1) | (m["attitude_lost"] == 1) | (m["err_mean"] > thr)
        assert p.loc[label, "fail_config"] == int(fb.sum())
        assert json.loads(p.loc[label, "fixed_seeds"]) == [s for s in SEEDS if fa[s] and not fb[s]]
    assert f"or err_mean > {thr:g}" in (out / "compare.md").read_text()
