"""Sweeps: local processes vs a real Dask LocalCluster, resumption, validation, Monte Carlo."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml
from scipy import stats
from typer.testing import CliRunner

from rovtrack.cli import app
from rovtrack.config import ConfigError, load_scenario
from rovtrack.experiment import resume
from rovtrack.experiment.executors import ExecutorKind
from rovtrack.experiment.sweep import engine, spec, tables
from rovtrack.sim import metrics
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


def test_ci95_against_scipy():
    x = np.array([1.0, 2.5, 2.0, 4.0, np.nan])
    n, mean, std, lo, hi = tables.ci95(x)
    f = x[np.isfinite(x)]
    assert n == 4 and mean == pytest.approx(f.mean()) and std == pytest.approx(f.std(ddof=1))
    ref = stats.t.interval(0.95, 3, loc=f.mean(), scale=stats.sem(f))
    assert (lo, hi) == pytest.approx(ref)
    assert math.isnan(tables.ci95([3.0])[2])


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
    rec = engine.run_point(engine.PointTask("k", p.points[0].scenario))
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
        assert s["n"] == 3 and s["runs"] == 3
        assert s["mean"] == pytest.approx(x.mean(), rel=1e-12)
        assert s["std"] == pytest.approx(x.std(ddof=1), rel=1e-12)
        lo, hi = stats.t.interval(0.95, 2, loc=x.mean(), scale=stats.sem(x))
        assert (s["ci95_low"], s["ci95_high"]) == pytest.approx((lo, hi), rel=1e-12)
    assert (out / "err_mean.png").is_file()
