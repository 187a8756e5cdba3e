"""The Monte Carlo groups of `make reproduce` and the report's section "Improved controller".

The catalogue globs its folders; the side-by-side table's statistics equal a direct pandas /
scipy computation from the per-seed metrics.csv (a short real Monte Carlo and hand-written
tables with diverged and attitude-lost seeds); rows without results say "not run"; the
attitude-lost rule is the one of rovtrack.sim.metrics everywhere.
"""

from __future__ import annotations

import json
import math
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from rovtrack.sim import metrics
from rovtrack.sim.log import SimLog
from rovtrack.study import build, catalogue, reproduce
from rovtrack.study.catalogue import DOMPC_STEMS, MC_GROUPS, Group
from rovtrack.study.loading import Run
from rovtrack.study.montecarlo import RowStatus, mc_markdown, mc_table, parse_stem, status_text
from rovtrack.study.tables import tuned_table

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
GROUPS = {g.name: g for g in MC_GROUPS}
SEEDS = (100, 101, 102)


def _touch(path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("{}\n")


def test_catalogue_globs_the_improved_folders(tmp_path: Path) -> None:
    for rel in ("improved/spiral_none_clean.yaml", "improved/oracle/spiral_none_clean.yaml",
                "tuned/sine_none.yaml"):
        _touch(tmp_path / rel)
    names = [j.name for j in reproduce.mc_jobs(tmp_path)]
    assert "mc/improved/spiral_none_clean" in names and "mc/oracle/spiral_none_clean" in names
    assert "mc/improved/sine_none_clean_trackable" not in names
    _touch(tmp_path / "improved" / "sine_none_clean_trackable.yaml")  # another engineer's new file
    jobs = {j.name: j for j in reproduce.mc_jobs(tmp_path)}
    new = jobs["mc/improved/sine_none_clean_trackable"]
    assert new.seeds == catalogue.MC_SEEDS == tuple(range(100, 120))
    assert new.config == tmp_path / "improved" / "sine_none_clean_trackable.yaml"
    assert "improved_sine_none_clean_trackable" in [j.name for j in reproduce.single_jobs(tmp_path)]
    # the literal and honest groups are the paper's files, with or without the folder listing
    assert sum(n.startswith("mc/literal/") for n in jobs) == 12
    assert sum(n.startswith("mc/honest/") for n in jobs) == 6
    # a new group (the peers of issue 9) is one entry
    peers = Group("pid", "pid", "peers", "a PID peer", pattern="*.yaml")
    _touch(tmp_path / "peers" / "spiral_random.yaml")
    more = [j.name for j in reproduce.mc_jobs(tmp_path, (*MC_GROUPS, peers))]
    assert "mc/pid/spiral_random" in more


def test_every_improved_file_of_the_repository_is_planned() -> None:
    names = {j.name for j in reproduce.mc_jobs(CONFIGS)}
    for path in [*(CONFIGS / "improved").glob("*.yaml"), *(CONFIGS / "improved" / "oracle").glob("*.yaml")]:
        group = "oracle" if path.parent.name == "oracle" else "improved"
        assert f"mc/{group}/{path.stem}" in names


def test_parse_stem() -> None:
    assert parse_stem("spiral_random") == (parse_stem("spiral_random_x")[0], "")  # type: ignore[index]
    case, variant = parse_stem("sine_none_clean_trackable")  # type: ignore[misc]
    assert (case.trajectory, case.current, case.noisy, variant) == ("sine", "none", False, "trackable")
    assert parse_stem("pid_spiral_constant")[1] == "pid"  # type: ignore[index]
    assert parse_stem("paper_base") is None


def _fake_table(seeds: list[int], status: list[str], err: list[float], lost: list[int]) -> pd.DataFrame:
    rows = []
    for s, st, e, a in zip(seeds, status, err, lost, strict=True):
        row: dict = {c: math.nan for c in metrics.COLUMNS}
        row |= {"name": "fake", "seed": s, "status": st, "error": "", "point": f"k{s}",
                "t_start": 30.0, "err_mean": e, "err_mean_all": 10 * e, "rms_axis_mean_all": 5 * e,
                "attitude_lost": a, "diverged": int(st == "diverged")}
        rows.append(row)
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mc_results")
    # a real (short) Monte Carlo of one literal file, its window moved into the 3 s run
    job = reproduce.McJob(GROUPS["literal"], "spiral_random_clean", CONFIGS / "spiral_random_clean.yaml",
                          SEEDS, ("sim.duration=3",))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(reproduce, "MC_T_START", 1.0)
        done = reproduce.run_monte_carlo([job], out, n_workers=2)
        assert [r.status for r in done] == ["ran"] and done[0].computed == 3
        again = reproduce.run_monte_carlo([job], out, n_workers=2)
        assert [r.status for r in again] == ["skipped"] and again[0].computed == 0
    # hand-written tables: a diverged and an attitude-lost seed, and a variant file
    fake = _fake_table([100, 101, 102, 103, 104, 105], ["ok", "ok", "diverged", "ok", "ok", "ok"],
                       [0.10, 0.30, 5.0, 9.0, 0.20, 0.25], [0, 0, 0, 1, 0, 0])
    for stem, df in (("spiral_none", fake), ("spiral_none_clean_trackable", fake.assign(err_mean=1e-3))):
        folder = out / "mc" / "improved" / stem
        folder.mkdir(parents=True)
        metrics.write_csv(df, folder / "metrics.csv")
    return out


def _direct(csv: Path) -> dict:
    """The statistics computed here from the per-seed file, independently of the report."""
    df = pd.read_csv(csv)
    kept = df[(df.status == "ok") & (df.attitude_lost == 0)]
    v = kept.err_mean.to_numpy()
    ci = stats.bootstrap((v,), np.mean, n_resamples=9999, confidence_level=0.95, method="BCa",
                         rng=np.random.default_rng(0)).confidence_interval
    return {"mean": v.mean(), "median": float(np.median(v)), "worst": v.max(),
            "worst_seed": int(kept.seed.iloc[int(np.argmax(v))]), "n": len(v), "runs": len(df),
            "diverged": int((df.status == "diverged").sum()),
            "lost": int(((df.status == "ok") & (df.attitude_lost == 1)).sum()),
            "ci": (ci.low, ci.high), "all_mean": kept.err_mean_all.mean()}


def test_table_statistics_equal_a_direct_computation(results: Path) -> None:
    df = mc_table(results, "spiral", with_crb=False)
    for row_name, stem in (("improved", "mc/improved/spiral_none"),
                           ("literal", "mc/literal/spiral_random_clean")):
        cur, noise = ("none", "with") if row_name == "improved" else ("random", "without")
        r = df[(df.row == row_name) & (df.current == cur) & (df.noise == noise)].iloc[0]
        d = _direct(results / stem / "metrics.csv")
        assert r.status == "ok" and r.runs == d["runs"] and r.err_mean_n == d["n"]
        assert (r.diverged, r.attitude_lost) == (d["diverged"], d["lost"])
        assert r.err_mean_mean == pytest.approx(d["mean"], rel=1e-12)
        assert r.err_mean_median == pytest.approx(d["median"], rel=1e-12)
        assert (r.err_mean_worst, r.err_mean_worst_seed) == (pytest.approx(d["worst"]), d["worst_seed"])
        assert (r.err_mean_ci95_low, r.err_mean_ci95_high) == pytest.approx(d["ci"], rel=1e-9)
        assert r.err_mean_all_mean == pytest.approx(d["all_mean"], rel=1e-12)
    imp = df[(df.row == "improved") & (df.current == "none") & (df.noise == "with")].iloc[0]
    assert (imp.diverged, imp.attitude_lost, imp.err_mean_n, imp.seeds) == (1, 1, 4, "100-105")
    assert json.loads(imp.attitude_lost_seeds) == [103] and json.loads(imp.diverged_seeds) == [102]
    lit = df[(df.row == "literal") & (df.current == "random") & (df.noise == "without")].iloc[0]
    assert lit.seeds == "100-102" and lit.t_start_s == 1.0
    # the variant file is a row of its own, its case's
    var = df[df.row == "improved (trackable)"]
    assert list(zip(var.current, var.noise, strict=True)) == [("none", "without")]
    assert var.iloc[0].err_mean_mean == pytest.approx(1e-3)


def test_rows_without_results_say_not_run(results: Path) -> None:
    peers = Group("pid", "pid", "peers", "a PID peer")
    groups = (*(g for g in MC_GROUPS if g.name != "pid" and g.requires is None), peers)
    df = mc_table(results, "sine", groups, with_crb=False)
    assert set(df[df.row != "paper"].status) == {RowStatus.NOT_RUN}  # no sine result at all
    assert len(df[df.row == "pid"]) == 6 and len(df[df.row == "paper"]) == 6
    peer_dir = results / "mc" / "pid" / "pid_sine_random"  # a peer's file named after it
    peer_dir.mkdir(parents=True)
    metrics.write_csv(_fake_table([100, 101], ["ok", "ok"], [1.0, 2.0], [0, 0]), peer_dir / "metrics.csv")
    with_peer = mc_table(results, "sine", groups, with_crb=False)
    got = with_peer[(with_peer.row == "pid") & (with_peer.current == "random") & (with_peer.noise == "with")]
    assert len(got) == 1 and got.iloc[0].status == "ok" and got.iloc[0].err_mean_mean == pytest.approx(1.5)
    shutil.rmtree(results / "mc" / "pid")
    assert len(df[df.row == "honest"]) == 3  # the honest group is the noisy files only
    md = mc_markdown(df)
    assert md.count(RowStatus.NOT_RUN) == len(df) - 6
    assert "| paper (its average, whole run) |" in md


def test_rows_of_a_group_whose_package_is_missing_say_skipped(results: Path, tmp_path: Path) -> None:
    absent = Group("nlp", "nlp", "peers", "a peer on a package not installed", pattern="dompc_*.yaml",
                   requires="rovtrack_no_such_package")
    present = Group("nlp2", "nlp2", "peers", "a peer on an installed package", pattern="dompc_*.yaml",
                    requires="numpy")
    df = mc_table(results, "spiral", (absent, present), with_crb=False)
    skipped = "skipped (rovtrack-no-such-package not installed)"
    nlp = df[df.row == "nlp"]
    assert list(nlp.status) == [RowStatus.SKIPPED] * 6  # every case, noisy and clean
    assert list(nlp.requires) == ["rovtrack-no-such-package"] * 6
    assert list(df[df.row == "nlp2"].status) == [RowStatus.NOT_RUN] * 6
    md = mc_markdown(df)
    assert md.count(skipped) == 6 and md.count(RowStatus.NOT_RUN) == 6
    # the same table read back from its CSV: the statuses parse, the text is the same
    df.to_csv(tmp_path / "t.csv", index=False)
    back = pd.read_csv(tmp_path / "t.csv")
    assert {RowStatus(v) for v in back.status} == {RowStatus.PAPER, RowStatus.SKIPPED, RowStatus.NOT_RUN}
    assert mc_markdown(back) == md


def test_a_status_outside_the_enum_is_refused() -> None:
    assert RowStatus("skipped").missing and RowStatus("not run").missing
    assert not RowStatus("ok").missing and not RowStatus("paper").missing
    assert status_text("skipped", "do-mpc") == "skipped (do-mpc not installed)"
    assert status_text("not run") == "not run"
    with pytest.raises(ValueError, match="skipped \\(do-mpc not installed\\)"):
        RowStatus("skipped (do-mpc not installed)")  # the text is not a status


def test_a_group_of_named_peer_files_has_rows_for_their_cases_only(results: Path) -> None:
    peers = Group("nlp", "nlp", "peers", "a peer on two files",
                  stems=("nlp_spiral_none", "nlp_spiral_random_clean"))
    df = mc_table(results, "spiral", (peers,), with_crb=False)
    rows = df[df.row == "nlp"]
    assert sorted(zip(rows.current, rows.noise, strict=True)) == [("none", "with"), ("random", "without")]
    assert len(mc_table(results, "sine", (peers,), with_crb=False).query("row == 'nlp'")) == 0
    assert all(parse_stem(s) is not None for s in DOMPC_STEMS) and len(DOMPC_STEMS) == 9
    assert not any(s.startswith("dompc_sine") and not s.endswith("_clean") for s in DOMPC_STEMS)


def test_report_builds_the_section_from_monte_carlo_only(results: Path) -> None:
    res = build.build(results, configs=None, formats=("png",))
    assert res.built
    md = (res.out / "report.md").read_text()
    assert "## Improved controller" in md and RowStatus.NOT_RUN in md
    spiral = pd.read_csv(res.out / "table_mc_spiral.csv")
    assert "improved (trackable)" in set(spiral.row)
    assert not re.search(r"\bnan\b", md, flags=re.IGNORECASE)


def test_one_attitude_lost_rule() -> None:
    """metrics.ATTITUDE_LOST_RAD is the only threshold on the attitude error in rovtrack (and
    in its tools and benchmarks)."""
    defs, compares = [], []
    for path in [p for d in ("rovtrack", "tools", "benchmarks") for p in (ROOT / d).rglob("*.py")]:
        text = path.read_text()
        name = r"^\s*[A-Z_]*(ATTITUDE|TUMBLE|ATT_ERR)[A-Z_]*\s*="
        defs += [path.name for _ in re.finditer(name, text, re.M)]
        compares += [f"{path.name}: {m.group(0)}"
                     for m in re.finditer(r"att\w*\s*[<>]=?\s*[\d.]+", text)]
    assert defs == ["metrics.py"], defs
    assert compares == [], compares


def test_tuned_table_counts_attitude_lost_as_the_metric_does() -> None:
    """One state at 1.5 rad in a 50 s run: attitude lost by the metric (its RMS is far below 1)."""
    n = 100
    log = SimLog.allocate(n)
    log.dt, log.name, log.seed, log.n_steps_planned = 0.5, "tuned_spiral_none_clean", 0, n
    log.t[:] = 0.5 * np.arange(n)
    log.ref[:], log.x[:] = 0.0, 0.0
    log.x[80, 3] = 1.5  # roll error 1.5 rad at t = 40 s
    m = metrics.compute(log, 30.0)
    assert m["attitude_lost"] == 1 and m["att_err_rms"] < 1.0
    df = tuned_table({log.name: Run(log.name, log=log, metrics=m)}, {}, "spiral")
    row = df[df.scenario == log.name].iloc[0]
    assert bool(row.attitude_lost) and row.att_err_max_30_rad == pytest.approx(1.5)


def test_improved_figures_redrawn_from_the_single_runs(tmp_path: Path) -> None:
    """Figs 9 and 11 of the improved group from three short runs: drawn by the paper's figure
    code (one run per panel), nothing clipped or empty (figcheck)."""
    import matplotlib.pyplot as plt

    from rovtrack.study import figures
    from rovtrack.study.improved import single_runs
    from tests import figcheck

    stems = [f"spiral_{c}_clean" for c in catalogue.CURRENTS]
    jobs = [j for j in reproduce.single_jobs(CONFIGS, overrides=["sim.duration=3"])
            if j.name.removeprefix("improved_") in stems]
    assert [r.status for r in reproduce.reproduce(jobs, tmp_path, n_workers=2)] == ["ran"] * 3
    runs = single_runs(tmp_path, "improved")
    assert sorted(runs) == sorted(f"improved_{s}" for s in stems)
    assert {r.scenario.seed for r in runs.values() if r.scenario} == {catalogue.MC_SEEDS[0]}
    specs = [s for s in figures.GROUP_FIGURES["improved"] if s.number in (9, 11)]
    with plt.rc_context(figures.STYLE):  # type: ignore[arg-type]
        for m in figures._paper_makers(specs, runs):
            fig, n = m.make()
            assert n == 3 and m.stem.endswith("_improved"), m.stem
            assert figcheck.problems(fig) == [], m.stem
            plt.close(fig)
        fig, n = figures._paper_makers([figures.GROUP_FIGURES["improved"][0]], runs)[0].make()
        assert n == 0  # the sine: no run
        plt.close(fig)


def test_crb_beside_the_noisy_rows_cached(tmp_path: Path) -> None:
    """The noisy rows carry crb_for_run of the case's single-seed run over the Monte Carlo
    window, cached in the run's crb.json (a second table reads the cache)."""
    from rovtrack.study.crb import CACHE_FILE, crb_for_run
    from rovtrack.study.loading import load_run

    jobs = [j for j in reproduce.single_jobs(CONFIGS, overrides=["sim.duration=3"])
            if j.name == "improved_spiral_none"]
    assert [r.status for r in reproduce.reproduce(jobs, tmp_path, n_workers=1)] == ["ran"]
    fake = _fake_table([100, 101], ["ok", "ok"], [0.1, 0.2], [0, 0]).assign(t_start=1.0)
    (tmp_path / "mc" / "improved" / "spiral_none").mkdir(parents=True)
    metrics.write_csv(fake, tmp_path / "mc" / "improved" / "spiral_none" / "metrics.csv")
    df = mc_table(tmp_path, "spiral")
    run = load_run(tmp_path / "improved_spiral_none", "improved_spiral_none")
    assert run.log is not None and run.scenario is not None
    bound = crb_for_run(run.log, run.scenario, 1.0)
    want = bound["crb_mean_known"]
    noisy_none = df[(df.current == "none") & (df.noise == "with")]
    assert len(noisy_none) > 2 and np.allclose(noisy_none.crb_mean_m, want, rtol=1e-12)
    # the tracking floor beside it: the one-step-ahead bound, never below the estimation floor
    assert np.allclose(noisy_none.crb_track_m, bound["track_floor_mean_known"], rtol=1e-12)
    assert (noisy_none.crb_track_m > noisy_none.crb_mean_m).all()
    assert set(noisy_none.crb_run) == {"improved_spiral_none"}
    assert df[df.noise == "without"].crb_mean_m.isna().all()
    cache = tmp_path / "improved_spiral_none" / CACHE_FILE
    obj = json.loads(cache.read_text())
    obj["values"]["crb_mean_known"] = 123.0  # the cache is what a second build reads
    cache.write_text(json.dumps(obj))
    again = mc_table(tmp_path, "spiral")
    assert (again[(again.current == "none") & (again.noise == "with")].crb_mean_m == 123.0).all()


def test_no_bound_along_a_rolled_over_run_and_a_variant_row_has_its_own(tmp_path: Path) -> None:
    """A case whose every run lost the attitude in the window has no bound (``not computed``:
    a bound along a roll-over is no floor of tracking the reference); a variant row
    (``_trackable``, another scenario) carries the bound along its own scenario's run."""
    from rovtrack.sim.log import read_h5, write_h5
    from rovtrack.study.crb import crb_for_run
    from rovtrack.study.loading import load_run

    names = ("improved_sine_none", "improved_sine_none_trackable")
    jobs = [j for j in reproduce.single_jobs(CONFIGS, overrides=["sim.duration=3"]) if j.name in names]
    assert sorted(r.status for r in reproduce.reproduce(jobs, tmp_path, n_workers=1)) == ["ran", "ran"]
    path = tmp_path / "improved_sine_none" / "log.h5"
    log = read_h5(path)
    log.x[log.t.size // 2:, 3] = 2.0  # rolled over (2 rad) from 1.5 s
    write_h5(log, path)
    for stem in ("sine_none", "sine_none_trackable"):
        (tmp_path / "mc" / "improved" / stem).mkdir(parents=True)
        fake = _fake_table([100, 101], ["ok", "ok"], [0.1, 0.2], [0, 0]).assign(t_start=1.0)
        metrics.write_csv(fake, tmp_path / "mc" / "improved" / stem / "metrics.csv")
    df = mc_table(tmp_path, "sine")
    case = df[(df.current == "none") & (df.noise == "with")]
    plain, variant = case[case.variant.fillna("") == ""], case[case.variant == "trackable"]
    assert len(plain) > 2 and plain.crb_mean_m.isna().all() and plain.crb_track_m.isna().all()
    assert set(plain.crb_run.fillna("")) == {""}
    run = load_run(tmp_path / names[1], names[1])
    assert run.log is not None and run.scenario is not None
    want = crb_for_run(run.log, run.scenario, 1.0)
    assert list(variant.crb_run) == [names[1]]
    assert variant.crb_mean_m.iloc[0] == pytest.approx(want["crb_mean_known"], rel=1e-12)
    assert variant.crb_track_m.iloc[0] == pytest.approx(want["track_floor_mean_known"], rel=1e-12)
    md = mc_markdown(df)
    line = next(x for x in md.splitlines() if "no current, with noise" in x)  # its paper row
    assert line.rstrip(" |").endswith("not computed")
