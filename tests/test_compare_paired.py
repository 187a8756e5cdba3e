"""rovtrack.experiment.compare.paired: the seed-by-seed table of ``rovtrack compare`` on a
hand-made per-run table, its tests against closed forms (the sign test's binomial sum, the
signed-rank test's exact distribution by enumerating every sign pattern)."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pandas as pd
import pytest

from rovtrack.experiment.compare import paired


def _runs(label: str, rows: list[tuple[int, str, int, float]]) -> pd.DataFrame:
    return pd.DataFrame([{"config": label, "seed": s, "status": st, "attitude_lost": lost,
                          "err_mean": e} for s, st, lost, e in rows])


A = _runs("a", [(1, "ok", 0, 0.10), (2, "ok", 0, 0.20), (3, "diverged", 0, 5.0), (4, "ok", 1, 0.3),
                (5, "ok", 0, 0.16), (6, "ok", 0, 0.12), (7, "missing", 0, math.nan), (8, "ok", 0, 0.11)])
B = _runs("b", [(1, "ok", 0, 0.09), (2, "ok", 1, 0.25), (3, "ok", 0, 0.14), (4, "ok", 0, 0.13),
                (5, "ok", 0, 0.14), (6, "error", 0, math.nan), (7, "ok", 0, 0.1), (8, "ok", 0, 0.115)])
RUNS = pd.concat([A, B], ignore_index=True)


def _binomial_two_sided(k: int, n: int) -> float:
    """The exact two-sided sign test: twice the smaller tail of Binomial(n, 1/2), at most 1."""
    tail = sum(math.comb(n, i) for i in range(min(k, n - k) + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def _signed_rank_exact(d: np.ndarray) -> float:
    """Two-sided exact Wilcoxon signed-rank p without ties or zeros: the share of the 2^n sign
    patterns whose W+ is at least as far from n(n+1)/4 as the observed one."""
    ranks = np.argsort(np.argsort(np.abs(d))) + 1
    w = ranks[d > 0].sum()
    mid = len(d) * (len(d) + 1) / 4.0
    count = sum(1 for signs in itertools.product((0, 1), repeat=len(d))
                if abs(ranks[np.array(signs, dtype=bool)].sum() - mid) >= abs(w - mid) - 1e-9)
    return count / 2.0 ** len(d)


def test_failures_fixed_broken_and_missing_seeds():
    r = paired.pair(RUNS, "a", "b", "err_mean", None)
    assert r.seeds == 7  # seed 7 not run by a
    assert (r.fail_baseline, r.fail_config) == (2, 2)  # a: 3 diverged, 4 lost; b: 2 lost, 6 raised
    assert json.loads(r.fixed_seeds) == [3, 4] and json.loads(r.broken_seeds) == [2, 6]
    assert r.sign_p == pytest.approx(_binomial_two_sided(2, 4), rel=1e-12)
    assert r.sign_p == 1.0  # 2 against 2
    assert r.kept_both == 3  # seeds 1, 5, 8
    assert r.lower == 2 and r.median_diff == pytest.approx(-0.01)
    assert math.isnan(r.fail_above)


def test_fail_above_counts_a_kept_run_as_failing_but_keeps_its_difference():
    r = paired.pair(RUNS, "a", "b", "err_mean", 0.15)
    # a: 3, 4 and 2 (0.20), 5 (0.16); b: 2, 6 (0.14 on 5 is below)
    assert json.loads(r.fixed_seeds) == [3, 4, 5] and json.loads(r.broken_seeds) == [6]
    assert (r.fail_baseline, r.fail_config, r.fail_above) == (4, 2, 0.15)
    assert r.kept_both == 3  # the threshold does not drop a seed from the differences


@pytest.mark.parametrize(("fixed", "broken"), [(9, 4), (0, 5), (3, 3), (12, 0), (1, 0)])
def test_sign_test_is_the_binomial_sum(fixed, broken):
    assert paired.sign_test(fixed, broken) == pytest.approx(_binomial_two_sided(fixed, fixed + broken),
                                                            rel=1e-12)
    assert paired.sign_test(0, 0) == 1.0


@pytest.mark.parametrize("seed", range(4))
def test_signed_rank_p_is_the_exact_distribution(seed):
    d = np.random.default_rng(seed).normal(0.3, 1.0, size=9)
    assert paired.signed_rank_p(d) == pytest.approx(_signed_rank_exact(d), rel=1e-9)


def test_identical_configs_differ_nowhere():
    same = pd.concat([A, A.assign(config="c")], ignore_index=True)
    r = paired.pair(same, "a", "c", "err_mean", 0.15)
    assert (r.fixed, r.broken, r.sign_p) == (0, 0, 1.0)
    assert r.lower == 0 and r.median_diff == 0.0 and r.wilcoxon_p == 1.0
    assert math.isnan(paired.signed_rank_p(np.array([])))


def test_table_and_markdown():
    t = paired.table(RUNS, ["a", "b"], "err_mean", 0.15)
    assert list(t.columns) == list(paired.COLUMNS) and t["config"].tolist() == ["b"]
    md = "\n".join(paired.markdown(t))
    assert "## Paired against a" in md and "err_mean > 0.15" in md
    assert "| b | 7 | 4 / 2 | 3 (3, 4, 5) | 1 (6) |" in md
    assert paired.markdown(paired.table(RUNS, ["a"], "err_mean", None)) == []
