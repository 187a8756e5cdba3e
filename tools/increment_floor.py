"""The tracking floor with the increment bound, per seed (docs/improved.md, "The tracking floor
with the increment bound"; :mod:`rovtrack.study.increment_floor`): along the reference perfectly
tracked with the seed's drawn current, the current unknown (its distribution's prior), the start
known, the lower bound on the RMS position tracking error over t >= T of any causal controller whose
increments obey |h| <= s h_max (h_max the config's controller.h_max), for each scale s, with its
mean-norm proxy, and the same with no bound.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python tools/increment_floor.py OUT.csv CONFIG SEEDS \
        [--scales 0.2,1,2] [--t-start 30] [--current unknown|known] [--jobs 2] [--set K=V ...]

SEEDS: A:B (A..B-1) or a,b,c. One CSV row per seed and scale; a Markdown summary on stdout.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))


def one_seed(config: str, overrides: list[str], seed: int, scales: list[float], t_start: float,
             current: str) -> list[dict[str, Any]]:
    from sine_tolerance import drawn_current

    import rovtrack
    from rovtrack.study.increment_floor import increment_floor, linear_run

    s = rovtrack.load_scenario(config, overrides=[*overrides, f"seed={seed}"])
    v = drawn_current(s)
    h_max = np.asarray(s.controller.h_max, dtype=np.float64)
    rows = []
    for sc in scales:
        fl = increment_floor(linear_run(s, v, sc * h_max, t_start=t_start, current=current))  # type: ignore[arg-type]
        rows.append({
            "seed": seed, "h_scale": sc, "current": current, "v_x": v[0], "v_y": v[1], "v_z": v[2],
            "horizontal": float(np.hypot(v[0], v[1])), "floor_rms": fl.rms, "floor_mean": fl.mean,
            "free_rms": fl.rms_free, "free_mean": fl.mean_free, "converged": fl.converged,
            "u_over_c_min": float(np.min(fl.u_rms / fl.sqrt_c)),
        })
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("config")
    ap.add_argument("seeds", help="A:B (A..B-1) or a,b,c")
    ap.add_argument("--scales", default="1", help="comma-separated multiples of controller.h_max")
    ap.add_argument("--t-start", type=float, default=30.0)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--current", choices=["unknown", "known"], default="unknown",
                    help="unknown: the current's prior (a Bayesian bound, averaged over currents); "
                         "known: told the current (a bound for each seed's own current)")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    a = ap.parse_args()
    from rovtrack.experiment.sweep.spec import parse_seeds

    seeds = parse_seeds(a.seeds)
    scales = [float(x) for x in a.scales.split(",")]
    rows: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        for r in ex.map(one_seed, [a.config] * len(seeds), [a.overrides] * len(seeds), seeds,
                        [scales] * len(seeds), [a.t_start] * len(seeds), [a.current] * len(seeds)):
            rows.extend(r)
    df = pd.DataFrame(rows)
    df.to_csv(a.out, index=False)
    print("| h_max scale | seeds | floor mean proxy: median / max [m] | seeds with proxy > 0.15 m | "
          "RMS floor: median / max [m] | free (no bound) proxy: median / max [m] | not converged |")
    print("|---|---|---|---|---|---|---|")
    for sc, g in df.groupby("h_scale"):
        print(f"| {sc:g} | {len(g)} | {g.floor_mean.median():.4f} / {g.floor_mean.max():.4f} | "
              f"{int((g.floor_mean > 0.15).sum())} | {g.floor_rms.median():.4f} / {g.floor_rms.max():.4f} | "
              f"{g.free_mean.median():.4f} / {g.free_mean.max():.4f} | {int((~g.converged).sum())} |")


if __name__ == "__main__":
    main()
