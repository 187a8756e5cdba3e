"""The floors of a noisy config in ``rovtrack compare``: the ``crb`` and ``crb_track`` columns.

For a config whose sensor has noise (any ``noise.F`` > 0), ``crb`` is the causal Cramer-Rao
bound of :func:`rovtrack.study.crb.crb_series` (docs/ekf.md) along the true trajectory of
ONE run: the config's lowest seed that completed without diverging (else its lowest seed
that ran), with the initial state unknown (``prior="unknown"``) and the current as the
scenario's ``current:`` models it (``current="unknown"``): its ``mean`` reading, ``E|e|``
for ``e ~ N(0, P_pos)``, averaged over the window ``t >= metrics.t_start``. It is the mean
position *estimation* error ``|p_hat - p|`` (``est_err_mean``) an efficient estimator
attains, the number to set beside ``est_err_mean``. ``crb_track`` is the same run's tracking
floor (``track_mean`` of :func:`~rovtrack.study.crb.crb_series`): the one-step-ahead bound on
``|p - p_d|``, which no causal controller acting at the control rate beats (the position at
``k + 1`` is decided by data up to ``k``), the number to set beside ``err_mean``.

One run rather than every seed: the bound hardly depends on the trajectory (docs/ekf.md:
0.097-0.115 m over 20 seeds of the random-current spiral) and costs about 0.25 s per
400-step run. It is cached in ``DIR/<label>/crb.json`` under the run's key and the window;
a clean config (``F = 0``) has none (its bound is 0 up to the variance floor).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from rovtrack.experiment.compare.plan import ComparePlan, Entry, run_dir
from rovtrack.sim.log import atomic_write, read_h5

CACHE = "crb.json"


@dataclass(frozen=True)
class Floor:
    """A config's two floors [m] (NaN where there is none)."""

    crb: float = math.nan  #: estimation floor, beside est_err_mean
    track: float = math.nan  #: tracking floor, beside err_mean


def _pick(entry: Entry, out_dir: Path, statuses: dict[int, str]) -> tuple[int, str] | None:
    """The seed and key of the run the bound is computed along."""
    for wanted in (("ok",), ("ok", "diverged")):
        for p in entry.points:
            seed = p.scenario.seed
            if statuses.get(seed) in wanted and (run_dir(out_dir, entry, seed) / "log.h5").is_file():
                return seed, p.key
    return None


def crb_of(entry: Entry, out_dir: Path, statuses: dict[int, str]) -> Floor:
    """The floors of ``entry`` (NaN if clean or no run has a log), cached."""
    if not entry.noisy:
        return Floor()
    picked = _pick(entry, out_dir, statuses)
    if picked is None:
        return Floor()
    seed, key = picked
    point = next(p for p in entry.points if p.key == key)
    t_start = point.scenario.metrics.t_start
    cache = out_dir / entry.label / CACHE
    try:
        c = json.loads(cache.read_text())
        if c["key"] == key and c["t_start"] == t_start:
            return Floor(float(c["crb"]), float(c["crb_track"]))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    from rovtrack.study.crb import crb_series, window_means

    log = read_h5(run_dir(out_dir, entry, seed) / "log.h5")
    m = window_means(crb_series(log, point.scenario, prior="unknown", current="unknown"), t_start)
    value = Floor(m["mean"], m["track_mean"])
    with atomic_write(cache) as tmp:
        tmp.write_text(json.dumps({"key": key, "seed": seed, "t_start": t_start,
                                   "prior": "unknown", "current": "unknown", "crb": value.crb,
                                   "crb_track": value.track}, indent=1))
    return value


def floors(plan: ComparePlan, out_dir: Path, statuses: dict[str, dict[int, str]]) -> dict[str, Floor]:
    """``label -> floors`` for every entry (NaN where there is none)."""
    return {e.label: crb_of(e, out_dir, statuses.get(e.label, {})) for e in plan.entries}
