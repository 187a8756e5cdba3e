"""Sweeps: local processes vs a real Dask LocalCluster, resumption, validation, Monte Carlo."""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats
from typer.testing import CliRunner

from rovtrack.cli import app
from rovtrack.config import ConfigError, load_scenario
from rovtrack.experiment import executors, resume
from rovtrack.experiment.executors import ExecutorKind
from rovtrack.experiment.sweep import engine, spec, tables, worker
from rovtrack.sim import metrics
from rovtrack.sim.log import read_h5
from rovtrack.sim.loop import run

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "configs" / "spiral_random.yaml"
SHORT = {"sim.duration": 5.0}  # 10 control steps
#: wall-clock columns differ from run to run
TIMING = ["step_time_median", "step_time_p95", "wall_time"]


@pytest.fixture(scope="module")
def base():
    return load_scenario(BASE)


def small_plan(base, seeds=(0, 1), horizons=(5, 10), **kw):
    grid = {"mpc.horizon": list(horizons), "seed": list(seeds)}
    return spec.plan(base, grid, SHORT, "test", code="test", **kw)


def _write_sweep(tmp_path: Path, grid: dict, **extra) -> Path:
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump({"base": str(BASE), "fixed": SHORT, "grid": grid, **extra}))
    return f


# --------------------------------------------------------------------------- planning


def test_points_resolve_like_set_overrides(base):
    # the .kind key is applied first, so current.velocity sets the constant current's field
    p = spec.plan(base, {"current.kind": ["constant"]}, {"current.velocity": [0.1, 0, 0]},
                   code="t")
    assert p.points[0].scenario.current.velocity == [0.1, 0.0, 0.0]
    # and for kind none the same fixed key is an error naming it
    with pytest.raises(ConfigError, match="fixed key 'current.velocity'"):
        spec.plan(base, {"current.kind": ["none"]}, {"current.velocity": 0.1}, code="t")
    p = spec.plan(base, {"current.kind": ["none", "constant"], "mpc.horizon": [3, 7]}, SHORT,
                   code="t")
    assert [pt.params for pt in p.points] == [
        {"current.kind": k, "mpc.horizon": n} for k in ("none", "constant") for n in (3, 7)
    ]
    for pt in p.points:
        ref = load_scenario(BASE, ["sim.duration=5.0", f"current.kind={pt.params['current.kind']}",
                                   f"mpc.horizon={pt.params['mpc.horizon']}"])
        assert pt.scenario == ref
    assert len({pt.key for pt in p.points}) == 4


def test_key_depends_on_config_and_code(base):
    a = small_plan(base).points[0]
    assert resume.run_key(a.scenario, "test") == a.key
    assert a.config == a.scenario.to_yaml()  # made once, stored in the record
    assert resume.run_key(a.scenario, "other") != a.key
    b = small_plan(base).points[1]
    assert b.key != a.key


@pytest.mark.parametrize(
    ("text", "seeds"), [("0:3", [0, 1, 2]), ("5", [5]), ("1,4,9", [1, 4, 9]), ("2:4", [2, 3])]
)
def test_parse_seeds(text, seeds):
    assert spec.parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["3:3", "a:b", "-1:2", "1,x"])
def test_parse_seeds_rejects(text):
    with pytest.raises(ConfigError):
        spec.parse_seeds(text)


def _scipy_ci(x):
    """The reference: scipy's bootstrap of the mean with the documented settings."""
    r = stats.bootstrap((np.asarray(x, dtype=float),), np.mean, n_resamples=tables.N_RESAMPLES,
                        confidence_level=0.95, method=tables.BOOTSTRAP_METHOD,
                        rng=np.random.default_rng(tables.BOOTSTRAP_SEED))
    return r.confidence_interval.low, r.confidence_interval.high


def test_bootstrap_ci_equals_scipy():
    x = np.random.default_rng(7).lognormal(size=25)
    y = np.random.default_rng(8).normal(3.0, 1.0, size=25)
    lo, hi = tables.mean_ci(np.vstack([x, y]))
    # each row is the interval scipy gives for that sample alone, with the same seed
    assert (lo[0], hi[0]) == pytest.approx(_scipy_ci(x), rel=1e-12)
    assert (lo[1], hi[1]) == pytest.approx(_scipy_ci(y), rel=1e-12)
    assert lo[0] < x.mean() < hi[0] and tables.CONFIDENCE == 0.95
    # the same input gives the same interval, call after call (to the last bit)
    one = tables.mean_ci(x[None, :])
    assert np.array_equal(one, tables.mean_ci(x[None, :]))
    assert (one[0][0], one[1][0]) == pytest.approx((lo[0], hi[0]), rel=1e-14)


def test_bootstrap_ci_stays_in_the_metric_range():
    # the reported case: a non-negative error with one large outlier; the t-interval of these
    # values (mean -+ t std / sqrt(n)) goes below 0, the bootstrap one cannot
    x = np.r_[np.full(39, 0.2) + 0.01 * np.arange(39) % 0.05, 90.0]
    t_lo = x.mean() - stats.t.ppf(0.975, x.size - 1) * stats.sem(x)
    assert t_lo < 0
    lo, hi = tables.mean_ci(x[None, :])
    assert x.min() <= lo[0] <= hi[0] <= x.max()


@pytest.mark.parametrize(
    ("x", "expected"),
    [([], (math.nan, math.nan)), ([0.3], (math.nan, math.nan)), ([0.1] * 7, (0.1, 0.1)),
     ([0.0, 0.0], (0.0, 0.0))],
)
def test_bootstrap_ci_degenerate_samples(x, expected):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning, no exception
        lo, hi = tables.mean_ci(np.asarray(x, dtype=float).reshape(1, -1))
    np.testing.assert_array_equal([lo[0], hi[0]], expected)


def _hand_table() -> pd.DataFrame:
    """A metrics table built by hand: four grid points of mpc.horizon, runs by seed."""
    rows = [  # (horizon, seed, status, err_mean, attitude_lost)
        (5, 0, "ok", 0.10, 0), (5, 1, "ok", 0.30, 0), (5, 2, "diverged", 26.0, 1),
        (5, 3, "ok", 0.20, 0), (5, 4, "ok", 86.0, 1), (5, 5, "error", math.nan, math.nan),
        (5, 6, "ok", 0.25, 0),
        (10, 0, "ok", 0.5, 0), (10, 1, "ok", 0.5, 0), (10, 2, "ok", 0.5, 0),
        (20, 0, "diverged", 3.0, 0), (20, 1, "ok", 0.7, 0),
        (30, 0, "diverged", 3.0, 0), (30, 1, "ok", 9.0, 1),
    ]
    out = []
    for h, seed, status, err, lost in rows:
        row = {c: math.nan for c in metrics.COLUMNS}
        row |= {"mpc.horizon": h, "seed": seed, "point": f"k{h}_{seed}", "status": status,
                "error": "", "err_mean": err, "attitude_lost": lost,
                "diverged": int(status == "diverged")}
        out.append(row)
    return pd.DataFrame(out)


def test_summary_counts_failures_apart_and_describes_the_rest():
    s = tables.summarise(_hand_table(), ["mpc.horizon", "seed"])
    assert list(s.columns) == ["mpc.horizon", *tables.SUMMARY_COLUMNS]
    assert not s["metric"].isin(["diverged", "diverged_time", "attitude_lost"]).any()
    e = s[s["metric"] == "err_mean"].set_index("mpc.horizon")
    # horizon 5: seed 2 diverged, seed 4 lost its attitude, seed 5 raised; 0, 1, 3, 6 kept
    r = e.loc[5]
    assert (r["runs"], r["diverged"], r["attitude_lost"], r["errors"]) == (7, 1, 1, 1)
    assert json.loads(r["diverged_seeds"]) == [2] and json.loads(r["attitude_lost_seeds"]) == [4]
    kept = np.array([0.10, 0.30, 0.20, 0.25])
    assert r["n"] == 4
    assert r["mean"] == pytest.approx(kept.mean()) and r["std"] == pytest.approx(kept.std(ddof=1))
    assert (r["ci95_low"], r["ci95_high"]) == pytest.approx(_scipy_ci(kept), rel=1e-12)
    assert r["median"] == pytest.approx(0.225)
    assert (r["q25"], r["q75"]) == pytest.approx(tuple(np.percentile(kept, [25, 75])))
    assert (r["worst_seed"], r["worst"]) == (1, 0.30)
    # horizon 10: all equal -> the CI is the point
    r = e.loc[10]
    assert (r["n"], r["mean"], r["ci95_low"], r["ci95_high"]) == (3, 0.5, 0.5, 0.5)
    assert r["diverged_seeds"] == "[]" and r["worst_seed"] == 0  # first on a tie
    # horizon 20: one run kept -> mean and worst, no spread, no CI
    r = e.loc[20]
    assert (r["n"], r["mean"], r["worst_seed"], r["diverged"]) == (1, 0.7, 1, 1)
    assert math.isnan(r["std"]) and math.isnan(r["ci95_low"]) and math.isnan(r["ci95_high"])
    # horizon 30: nothing kept -> NaN, no worst seed
    r = e.loc[30]
    assert r["n"] == 0 and math.isnan(r["mean"]) and pd.isna(r["worst_seed"])
    assert json.loads(r["attitude_lost_seeds"]) == [1] and json.loads(r["diverged_seeds"]) == [0]
    # a metric with no finite value at all: n = 0 everywhere, no exception
    assert (s[s["metric"] == "tau_rms"]["n"] == 0).all()


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("grid", "needle"),
    [
        ({"mpc.horzon": [5, 10]}, "mpc.horzon"),
        ({"mpc.horizon": [10, 0]}, "mpc.horizon"),  # only the second point is invalid
        ({"mpc.horizon": [10], "estimatr.kind": ["eskf"]}, "estimatr.kind"),
    ],
)
def test_bad_grid_key_fails_before_any_run(tmp_path, grid, needle):
    f = _write_sweep(tmp_path, grid)
    out = tmp_path / "out"
    res = CliRunner().invoke(app, ["sweep", str(f), "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert f"grid key '{needle}'" in res.output
    assert not out.exists()


@pytest.mark.parametrize(
    ("doc", "needle"),
    [
        ({"base": str(BASE), "grid": {}}, "grid is empty"),
        ({"base": str(BASE), "grid": {"seed": []}}, "no values for 'seed'"),
        ({"base": str(BASE), "grid": {"seed": [0]}, "gird": 1}, "gird: unknown key"),
        ({"grid": {"seed": [0]}}, "base: required"),
        ({"base": "nope.yaml", "grid": {"seed": [0]}}, "relative to the sweep file"),
        ({"base": str(BASE), "grid": {"mpc": [1], "mpc.horizon": [2]}}, "overlap"),
        ({"base": str(BASE), "grid": {"mpc horizon": [1]}}, "not a dotted key"),
        ({"base": str(BASE), "grid": {"seed": {"range": [0]}}}, "range takes"),
        ({"base": str(BASE), "grid": {"seed": 3}}, "grid.seed: Input should be a valid list"),
    ],
)
def test_bad_sweep_file(tmp_path, doc, needle):
    f = tmp_path / "s.yaml"
    f.write_text(yaml.safe_dump(doc))
    res = CliRunner().invoke(app, ["sweep", str(f), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    assert needle in res.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        (f"base: {BASE}\ngrid: {{seed: [0]}}\ngrid: {{seed: [1]}}\n", "duplicate key 'grid'"),
        ("- base\n- grid\n", "the file must hold a mapping with base and grid"),
        ("", "empty file"),
        ("base: [\n", "not valid YAML"),
    ],
)
def test_sweep_file_is_read_strictly(tmp_path, text, needle):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=needle) as err:
        spec.load_sweep(f, code="t")
    assert err.value.source == str(f)


def test_grid_range(tmp_path):
    f = _write_sweep(tmp_path, {"seed": {"range": [2, 8, 3]}, "mpc.horizon": [4]})
    p = spec.load_sweep(f, code="t")
    assert [pt.params for pt in p.points] == [{"seed": 2, "mpc.horizon": 4},
                                              {"seed": 5, "mpc.horizon": 4}]


def test_base_is_relative_to_the_sweep_file():
    p = spec.load_sweep(ROOT / "configs" / "sweeps" / "spiral_horizon.yaml", code="t")
    assert len(p.points) == 3 * 2 * 4
    assert p.points[0].scenario.name == "tuned_spiral_random"
    assert p.points[0].scenario.provenance.label == "tuned"


# --------------------------------------------------------------------------- running


def _metrics_only(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=TIMING).reset_index(drop=True)


def test_dask_local_cluster_matches_local_executor(base, tmp_path):
    distributed = pytest.importorskip("distributed")
    p = small_plan(base)
    local = engine.run_sweep(p, tmp_path / "local", ExecutorKind.local, workers=2)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None,
    ) as cluster:
        dask = engine.run_sweep(
            p, tmp_path / "dask", ExecutorKind.dask, scheduler=cluster.scheduler_address
        )
    assert local.computed == dask.computed == 4
    assert local.n_ok == dask.n_ok == 4
    a, b = _metrics_only(local.table), _metrics_only(dask.table)
    assert len(a) == 4 and list(a["mpc.horizon"]) == [5, 5, 10, 10]
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    # and both equal a run in this process
    pt = p.points[3]
    direct = metrics.compute(run(pt.scenario), pt.scenario.metrics.t_start)
    row = a.iloc[3]
    for k in ("err_mean", "err_rms", "tau_rms", "qp_iter_mean"):
        assert row[k] == direct[k]
    for name in ("metrics.csv", "summary.csv", "err_mean.png", "sweep.json"):
        assert (tmp_path / "dask" / name).is_file()
    assert not (tmp_path / "dask" / "runs").exists()  # no logs without keep_logs


def test_interrupted_sweep_resumes_without_recomputing(base, tmp_path):
    out = tmp_path / "out"
    done: list[str] = []
    first = small_plan(base, seeds=(0,))  # "interrupted": only part of the grid ran
    r = engine.run_sweep(first, out, workers=2, on_point=lambda rec: done.append(rec.key))
    assert r.computed == 2 and sorted(done) == sorted(pt.key for pt in first.points)

    full = small_plan(base, seeds=(0, 1))
    done.clear()
    r = engine.run_sweep(full, out, workers=2, on_point=lambda rec: done.append(rec.key))
    new = {pt.key for pt in full.points} - {pt.key for pt in first.points}
    assert r.computed == 2 and r.skipped == 2 and set(done) == new
    table = r.table

    # lose one record: only that point is run again, the others keep their files untouched
    lost = full.points[1].key
    files = {f.name: f.stat().st_mtime_ns for f in (out / "points").iterdir()}
    (out / "points" / f"{lost}.json").unlink()
    done.clear()
    r = engine.run_sweep(full, out, workers=1, on_point=lambda rec: done.append(rec.key))
    assert done == [lost] and r.computed == 1 and r.skipped == 3
    for f in (out / "points").iterdir():
        if f.name != f"{lost}.json":
            assert f.stat().st_mtime_ns == files[f.name]
    pd.testing.assert_frame_equal(_metrics_only(r.table), _metrics_only(table), check_exact=True)

    # nothing left: nothing runs
    r = engine.run_sweep(full, out, workers=1)
    assert r.computed == 0 and r.skipped == 4 and len(r.table) == 4

    # a point recorded as raised is retried on the next run
    rec = json.loads((out / "points" / f"{lost}.json").read_text())
    rec |= {"status": "error", "error": "RuntimeError: boom", "metrics": {}}
    (out / "points" / f"{lost}.json").write_text(json.dumps(rec))
    done.clear()
    r = engine.run_sweep(full, out, workers=1, on_point=lambda rec: done.append(rec.key))
    assert done == [lost] and r.n_error == 0


def test_diverged_and_raising_points_are_recorded(base, tmp_path, monkeypatch):
    # a tiny divergence limit ends the first point's run at its first step
    p = spec.plan(base, {"sim.divergence_error": [0.01, 1000.0]}, SHORT, code="t")
    r = engine.run_sweep(p, tmp_path, workers=1, keep_logs=True)
    assert list(r.table["status"]) == ["diverged", "ok"]
    assert "sim.divergence_error" in r.table["error"].iloc[0]
    assert r.table["diverged"].tolist() == [1, 0]
    assert all((tmp_path / "runs" / pt.key / "log.h5").is_file() for pt in p.points)
    # asking for logs again re-runs only the point whose log is missing
    (tmp_path / "runs" / p.points[1].key / "log.h5").unlink()
    r = engine.run_sweep(p, tmp_path, workers=1, keep_logs=True)
    assert r.computed == 1 and (tmp_path / "runs" / p.points[1].key / "log.h5").is_file()
    assert engine.run_sweep(p, tmp_path, workers=1).computed == 0

    # an exception inside a run becomes an error record, not a crash
    def boom(scenario):
        raise RuntimeError("boom")

    monkeypatch.setattr("rovtrack.sim.loop.run", boom)
    rec = worker.run_point(worker.PointTask("k", p.points[0].scenario))
    assert rec.status == "error" and "RuntimeError: boom" in rec.error
    assert rec.data["metrics"] == {}


def test_monte_carlo_seeds_cli(tmp_path):
    # the clean spiral with the random current: the seed draws the current, no run diverges
    base = ROOT / "configs" / "spiral_random_clean.yaml"
    out = tmp_path / "mc"
    res = CliRunner().invoke(app, ["run", str(base), "--seeds", "0:3", "--set", "sim.duration=5",
                                   "--out", str(out), "--workers", "2", "--quiet"])
    assert res.exit_code == 0, res.output
    table = pd.read_csv(out / "metrics.csv")
    assert list(table["seed"]) == [0, 1, 2] and set(table["status"]) == {"ok"}
    one = load_scenario(base, ["sim.duration=5", "seed=1"])
    assert table["err_mean"].iloc[1] == pytest.approx(
        metrics.compute(run(one))["err_mean"], rel=1e-12
    )
    summary = pd.read_csv(out / "summary.csv").set_index("metric")
    for m in ("err_mean", "err_rms", "tau_rms"):
        x = table[m].to_numpy()
        s = summary.loc[m]
        assert s["n"] == 3 and s["runs"] == 3 and s["diverged"] == 0 and s["attitude_lost"] == 0
        assert s["mean"] == pytest.approx(x.mean(), rel=1e-12)
        assert s["std"] == pytest.approx(x.std(ddof=1), rel=1e-12)
        assert (s["ci95_low"], s["ci95_high"]) == pytest.approx(_scipy_ci(x), rel=1e-12)
        assert s["worst_seed"] == table["seed"][np.argmax(x)] and s["worst"] == x.max()
    assert (out / "err_mean.png").is_file()
    assert not (out / "runs").exists()  # no logs without --keep-logs


def test_monte_carlo_keep_logs_writes_every_seed_log(tmp_path):
    base = ROOT / "configs" / "spiral_random_clean.yaml"
    out = tmp_path / "mc"
    args = ["run", str(base), "--seeds", "0:3", "--set", "sim.duration=5", "--out", str(out),
            "--workers", "2", "--keep-logs"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    table = pd.read_csv(out / "metrics.csv")
    for _, row in table.iterrows():  # OUT/runs/<point>/log.h5, point = the run's key
        log = read_h5(out / "runs" / row["point"] / "log.h5")
        assert log.seed == row["seed"]
        assert metrics.compute(log)["err_mean"] == row["err_mean"]
    assert len(list((out / "runs").glob("*/log.h5"))) == 3
    assert "rovtrack plot" in res.output  # where the worst seed's log is
    # a single run always writes its log: --keep-logs without --seeds is an input error
    res = CliRunner().invoke(app, ["run", str(base), "--keep-logs", "--out", str(tmp_path / "one")])
    assert res.exit_code == 2 and "--keep-logs needs --seeds" in res.output
    assert not (tmp_path / "one").exists()


def test_monte_carlo_names_the_seeds_left_out(tmp_path):
    # a tiny divergence limit: every seed diverges at its first step; nothing is left to
    # summarise, and that is said, not an exception or a made-up interval
    base = ROOT / "configs" / "spiral_random_clean.yaml"
    out = tmp_path / "mc"
    res = CliRunner().invoke(app, ["run", str(base), "--seeds", "3,5", "--set", "sim.duration=5",
                                   "--set", "sim.divergence_error=0.01", "--out", str(out),
                                   "--workers", "1"])
    assert res.exit_code == 0, res.output
    assert "left out of the statistics: 2 diverged (seeds 3, 5)" in res.output
    s = pd.read_csv(out / "summary.csv").set_index("metric").loc["err_mean"]
    assert s["n"] == 0 and s["runs"] == 2 and s["diverged"] == 2
    assert json.loads(s["diverged_seeds"]) == [3, 5] and math.isnan(s["ci95_low"])


@pytest.mark.parametrize("method", ["fork", "spawn"])
def test_local_pool_gives_the_records_of_a_serial_run(base, method, monkeypatch):
    # 40 short points in chunks of 3 (the last one of 1) on 2 workers
    p = spec.plan(base, {"seed": list(range(40))}, {"sim.duration": 1.5}, code="t")
    tasks = [worker.PointTask(pt.key, pt.scenario) for pt in p.points]
    monkeypatch.setattr(executors, "chunk_size", lambda n, w: 3)  # called in this process
    serial = [worker.run_point(t) for t in tasks]
    with executors.open_executor(ExecutorKind.local, 2, initializer=engine._INIT,
                                 method=method) as pool:
        pooled = dict(pool.imap_unordered(worker.run_point, tasks))
    assert sorted(pooled) == list(range(40))
    pids = set()
    for i, rec in enumerate(serial):
        other = pooled[i]
        assert isinstance(other, resume.Record)
        assert (other.key, other.status, other.error) == (rec.key, rec.status, rec.error)
        a, b = rec.data["metrics"], other.data["metrics"]
        assert a.keys() == b.keys()
        for k in a.keys() - set(TIMING):
            assert a[k] == b[k] or (math.isnan(a[k]) and math.isnan(b[k])), k
        pids.add(int(other.data["worker"].rpartition(":")[2]))
    assert os.getpid() not in pids  # (how many workers got a chunk depends on timing)


def test_run_chunk_returns_exceptions_as_outcomes():
    def f(x):
        if x == 2:
            raise ValueError("two")
        return x * 10

    out = executors._run_chunk(f, [(5, 1), (6, 2), (7, 3)])
    assert [i for i, _ in out] == [5, 6, 7]
    assert out[0][1] == 10 and out[2][1] == 30 and isinstance(out[1][1], ValueError)
    size = executors.chunk_size
    assert size(1, 2) == size(40, 2) == 1 and size(128, 2) == 2
    assert size(10**6, 2) == executors.MAX_CHUNK
