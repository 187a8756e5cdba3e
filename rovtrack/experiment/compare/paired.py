"""Seed-by-seed comparison of ``rovtrack compare``: every config against the first (the
baseline) on the seeds both ran (docs/compare.md, "Paired against the first config").

Two controllers run on the same seeds meet the same currents and the same noise, so the
question "is B better than A?" is answered by the pairs, not by two overlapping confidence
intervals:

* **Failures.** A run *fails* if it diverged, lost its attitude or raised, or (with
  ``fail_above``) if its first ``--metric`` exceeds that threshold (e.g. ``err_mean`` > 0.15 m,
  issue 8's worst-seed target). *fixed*: the seeds where the baseline fails and the config does
  not; *broken*: the reverse. Under "no difference" each of the ``fixed + broken`` discordant
  seeds is either with probability 1/2: ``sign_p`` is the exact two-sided binomial (sign, or
  exact McNemar) test of that, :func:`scipy.stats.binomtest`; 1 without discordant seeds.
* **The metric.** On the seeds that neither run left out of the statistics (diverged, attitude
  lost, raised; ``fail_above`` does not remove a seed here), the differences ``d = config -
  baseline`` of the first metric: their median, the count of seeds where the config is lower,
  and the two-sided Wilcoxon signed-rank test :func:`scipy.stats.wilcoxon` (zero differences
  dropped, exact for small samples; ``wilcoxon_p`` 1 when every difference is zero, NaN with no
  pair).

Seeds one of the two did not run (``missing``) are not paired.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd
from scipy import stats

from rovtrack.experiment.sweep.tables import failure

#: the columns of ``paired.csv``, in order (one row per config after the first)
COLUMNS = ("config", "baseline", "metric", "fail_above", "seeds", "fail_baseline", "fail_config",
           "fixed", "broken", "fixed_seeds", "broken_seeds", "sign_p", "kept_both", "lower",
           "median_diff", "wilcoxon_p")


@dataclass(frozen=True)
class Paired:
    """One config against the baseline (see the module's docstring); ``*_seeds`` are JSON lists."""

    config: str
    baseline: str
    metric: str
    fail_above: float
    seeds: int
    fail_baseline: int
    fail_config: int
    fixed: int
    broken: int
    fixed_seeds: str
    broken_seeds: str
    sign_p: float
    kept_both: int
    lower: int
    median_diff: float
    wilcoxon_p: float


def fails(runs: pd.DataFrame, left_out: np.ndarray, metric: str, fail_above: float | None) -> np.ndarray:
    """Whether each run fails: ``left_out`` of the statistics (diverged, attitude lost, raised)
    or, with ``fail_above``, ``metric`` above it (a NaN metric of a kept run is not above)."""
    if fail_above is None:
        return left_out
    return left_out | (pd.to_numeric(runs[metric], errors="coerce") > fail_above).to_numpy()


def sign_test(fixed: int, broken: int) -> float:
    """The exact two-sided binomial test of ``fixed`` against ``broken`` discordant pairs."""
    n = fixed + broken
    return 1.0 if n == 0 else float(stats.binomtest(fixed, n, 0.5).pvalue)


def signed_rank_p(d: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p of the paired differences ``d`` (zeros dropped)."""
    if d.size == 0:
        return math.nan
    if not np.any(d != 0):
        return 1.0
    return float(stats.wilcoxon(d, zero_method="wilcox", alternative="two-sided").pvalue)


def pair(runs: pd.DataFrame, baseline: str, config: str, metric: str,
         fail_above: float | None) -> Paired:
    """``config`` against ``baseline`` from the per-run table of :func:`.tables.seed_table`."""
    ran = runs[runs["status"] != "missing"]
    a = ran[ran["config"] == baseline].set_index("seed")
    b = ran[ran["config"] == config].set_index("seed")
    seeds = a.index.intersection(b.index).sort_values()
    a, b = a.loc[seeds], b.loc[seeds]
    out_a, out_b = (failure(a) != "").to_numpy(), (failure(b) != "").to_numpy()
    fa, fb = fails(a, out_a, metric, fail_above), fails(b, out_b, metric, fail_above)
    fixed, broken = seeds[fa & ~fb], seeds[fb & ~fa]
    kept = ~out_a & ~out_b
    va = pd.to_numeric(a[metric], errors="coerce").to_numpy(dtype=float)[kept]
    vb = pd.to_numeric(b[metric], errors="coerce").to_numpy(dtype=float)[kept]
    finite = np.isfinite(va) & np.isfinite(vb)
    d = vb[finite] - va[finite]
    return Paired(
        config=config, baseline=baseline, metric=metric,
        fail_above=math.nan if fail_above is None else float(fail_above),
        seeds=len(seeds), fail_baseline=int(fa.sum()), fail_config=int(fb.sum()),
        fixed=len(fixed), broken=len(broken),
        fixed_seeds=json.dumps([int(s) for s in fixed]),
        broken_seeds=json.dumps([int(s) for s in broken]),
        sign_p=sign_test(len(fixed), len(broken)), kept_both=int(d.size), lower=int((d < 0).sum()),
        median_diff=float(np.median(d)) if d.size else math.nan, wilcoxon_p=signed_rank_p(d))


def table(runs: pd.DataFrame, labels: list[str], metric: str,
          fail_above: float | None) -> pd.DataFrame:
    """``paired.csv``: every label after the first against the first."""
    rows = [asdict(pair(runs, labels[0], lab, metric, fail_above)) for lab in labels[1:]]
    return pd.DataFrame(rows, columns=list(COLUMNS))


def _seed_list(text: str, limit: int = 12) -> str:
    seeds = json.loads(text)
    shown = ", ".join(map(str, seeds[:limit]))
    return shown + (f", ... ({len(seeds)})" if len(seeds) > limit else "")


def markdown(p: pd.DataFrame) -> list[str]:
    """The section of ``compare.md`` (no lines without a second config)."""
    if p.empty:
        return []
    r0 = p.iloc[0]
    rule = "diverged, lost its attitude or raised"
    if not math.isnan(float(r0["fail_above"])):
        rule += f", or {r0['metric']} > {float(r0['fail_above']):g}"
    lines = ["", f"## Paired against {r0['baseline']}", "",
             f"Seed by seed on the seeds both ran. A run fails if it {rule}; fixed: the baseline "
             "fails and this config not, broken: the reverse; sign test: the exact two-sided "
             f"binomial test of fixed against broken. {r0['metric']}: the difference this config "
             "- baseline on the seeds both kept (median; lower: on how many this config is "
             "lower; two-sided Wilcoxon signed-rank p).", "",
             "| config | seeds | failing: baseline / this | fixed (seeds) | broken (seeds) "
             f"| sign test p | kept by both | lower | median difference of {r0['metric']} "
             "| Wilcoxon p |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for _, r in p.iterrows():
        fixed = f"{int(r['fixed'])}" + (f" ({_seed_list(r['fixed_seeds'])})" if r["fixed"] else "")
        broken = f"{int(r['broken'])}" + (f" ({_seed_list(r['broken_seeds'])})" if r["broken"] else "")
        med = "–" if math.isnan(float(r["median_diff"])) else f"{float(r['median_diff']):.4g}"
        wp = "–" if math.isnan(float(r["wilcoxon_p"])) else f"{float(r['wilcoxon_p']):.3g}"
        lines.append(f"| {r['config']} | {int(r['seeds'])} | {int(r['fail_baseline'])} / "
                     f"{int(r['fail_config'])} | {fixed} | {broken} | {float(r['sign_p']):.3g} | "
                     f"{int(r['kept_both'])} | {int(r['lower'])} | {med} | {wp} |")
    return lines
