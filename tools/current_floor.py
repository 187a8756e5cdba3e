"""Which random-current seeds excite the Munk roll/pitch mode, and the estimation floor there
(docs/improved.md, "Large horizontal currents"): per seed, without simulating, the current the
loop draws (:func:`sine_tolerance.drawn_current`), its horizontal magnitude, and along the
perfectly tracked reference with that current (:func:`rovtrack.study.sine_mode.mode_series`:
the plant's own step, the ltv_mpc feed-forward force) the unstable mode's rate and the best
filter's posterior (exact model, the force and the current known, no process noise, known
start: a lower bound on any estimator's error along that trajectory), medians over t >= 30 s.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python tools/current_floor.py CONFIG SEEDS [--set K=V ...]

SEEDS: A:B (A..B-1) or a,b,c. One Markdown row per seed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sine_tolerance import drawn_current  # noqa: E402

import rovtrack  # noqa: E402
from rovtrack.experiment.sweep.spec import parse_seeds  # noqa: E402
from rovtrack.study.sine_mode import mode_series  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config")
    ap.add_argument("seeds", help="A:B (A..B-1) or a,b,c")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    a = ap.parse_args()
    seeds = parse_seeds(a.seeds)
    print("| seed | current [m/s] | horizontal [m/s] | mode rate, median / max [1/s] "
          "| best filter: roll / pitch std [rad] | position std [m] |")
    print("|---|---|---|---|---|---|")
    for seed in seeds:
        s = rovtrack.load_scenario(a.config, overrides=[*a.overrides, f"seed={seed}"])
        v = drawn_current(s)
        ms = mode_series(s, v)
        m = ms.t >= 30.0 - 1e-9
        pos = np.sqrt(np.trace(ms.P[m, :3, :3], axis1=1, axis2=2))
        print(f"| {seed} | {np.round(v, 2).tolist()} | {np.hypot(v[0], v[1]):.2f} | "
              f"{np.median(ms.rate_d[m]):.2f} / {ms.rate_d[m].max():.2f} | "
              f"{np.median(np.sqrt(ms.P[m, 3, 3])):.3f} / {np.median(np.sqrt(ms.P[m, 4, 4])):.3f} | "
              f"{np.median(pos):.3f} |", flush=True)


if __name__ == "__main__":
    main()
