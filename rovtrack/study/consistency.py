"""Filter consistency from logs: the average NEES and NIS against their chi-square bounds.

A consistent filter's NEES ``e^T P^-1 e`` (the loop's ``estimator_info/nees``, 12 degrees of
freedom: the state ``[eta; nu]``) and NIS ``nu^T S^-1 nu`` (``estimator_info/nis``, 6: the
measured pose) are chi-square distributed with that many degrees of freedom. The average of
``N`` independent samples then lies, with probability ``level``, in
``[chi2.ppf((1 - level)/2, N dof) / N, chi2.ppf((1 + level)/2, N dof) / N]``
(Bar-Shalom, Li, Kirubarajan 2001, section 5.4).

Two readings, both returned:

* ``<name>_mean`` with ``<name>_lo``/``<name>_hi``: the average over every step of the window
  and every run, with the bounds for that many samples treated as independent. Exact for the
  NIS of a consistent filter (its innovations are white); for the NEES, correlated from step
  to step, the true interval is wider: read it as an indication.
* ``<name>_in_bounds``: with ``M > 1`` runs, the fraction of steps whose average over the
  runs that reached that step (at least 2) lies in the bounds for that many samples
  (independent across runs: exact); about ``level`` for a consistent filter. NaN with a
  single run.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.stats import chi2

from rovtrack.sim.log import SimLog

#: degrees of freedom of the logged statistics: the state (12) and the pose measurement (6)
DOF = {"nees": 12, "nis": 6}


def chi2_bounds(dof: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The ``level`` interval of the average of ``n`` independent chi-square(``dof``) samples."""
    if n < 1:
        return math.nan, math.nan
    a = (1.0 - level) / 2.0
    return float(chi2.ppf(a, n * dof) / n), float(chi2.ppf(1.0 - a, n * dof) / n)


def consistency_of(values: Sequence[np.ndarray], dof: int, level: float = 0.95) -> dict[str, float]:
    """``mean, lo, hi, median, median_chi2, n, dof, in_bounds`` of a statistic: one array per
    run (NaN steps dropped). ``median`` beside the chi-square's own ``median_chi2`` is robust
    to a few diverging steps, which dominate the mean."""
    flat = np.concatenate([np.asarray(v, dtype=np.float64).ravel() for v in values] or [np.zeros(0)])
    flat = flat[np.isfinite(flat)]
    lo, hi = chi2_bounds(dof, flat.size, level)
    out = {"mean": float(flat.mean()) if flat.size else math.nan, "lo": lo, "hi": hi,
           "median": float(np.median(flat)) if flat.size else math.nan,
           "median_chi2": float(chi2.median(dof)),
           "n": float(flat.size), "dof": float(dof), "in_bounds": math.nan}
    if len(values) > 1:
        n = max(len(v) for v in values)
        stack = np.full((len(values), n), np.nan)  # (M, n): a shorter (diverged) run is NaN after its end
        for i, v in enumerate(values):
            stack[i, : len(v)] = v
        ok = np.isfinite(stack)
        m_k = ok.sum(axis=0)
        steps = m_k >= 2
        if steps.any():
            mean_k = np.where(ok, stack, 0.0).sum(axis=0)[steps] / m_k[steps]
            inside = [lo_m <= v <= hi_m for v, (lo_m, hi_m) in
                      zip(mean_k, (chi2_bounds(dof, int(m), level) for m in m_k[steps]), strict=True)]
            out["in_bounds"] = float(np.mean(inside))
    return out


def consistency(
    logs: SimLog | Sequence[SimLog], t_start: float = 0.0, level: float = 0.95
) -> dict[str, Any]:
    """NEES and NIS consistency of the run(s) ``logs`` over ``t >= t_start``.

    Keys ``nees_mean``, ``nees_lo``, ``nees_hi``, ``nees_median``, ``nees_median_chi2``,
    ``nees_n`` (samples), ``nees_dof``, ``nees_in_bounds`` and the same for ``nis`` (NaN
    where the logs carry no such statistic), and ``level``.
    """
    if isinstance(logs, SimLog):
        logs = [logs]
    out: dict[str, Any] = {"level": level}
    for name, dof in DOF.items():
        series = []
        for log in logs:
            v = log.estimator_info.get(name)
            if v is None:
                continue
            series.append(np.asarray(v)[log.t >= t_start - 1e-9])
        for key, val in consistency_of(series, dof, level).items():
            out[f"{name}_{key}"] = val
    return out
