"""Monte Carlo of the improved noisy spirals with an estimator (docs/mhe.md): per seed the
tracking metrics (t >= 30 s), the estimator's own position error, the causal Cramer-Rao
bound with the known start along the run and its tracking floor (the one-step-ahead bound on
|p - p_d|, rovtrack.study.crb); one CSV row per run, then a summary.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/mhe_runs.py OUT.csv CONFIG [--set K=V ...]
        [--seeds 100:120 | a,b,c] [--no-crb]
"""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import numpy as np

import rovtrack
from rovtrack.experiment.sweep.spec import parse_seeds
from rovtrack.study.crb import crb_for_run


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("config", type=Path)
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--seeds", default="100:120")
    ap.add_argument("--no-crb", action="store_true")
    a = ap.parse_args()
    rows = []
    for seed in parse_seeds(a.seeds):
        s = rovtrack.load_scenario(a.config, overrides=[*a.overrides, f"seed={seed}"])
        log = rovtrack.simulate(s)
        m = rovtrack.metrics.compute(log, 30.0)
        row = {k: m[k] for k in ("seed", "err_mean", "err_max", "att_err_rms", "att_err_max", "qp_failures",
                                 "diverged", "attitude_lost", "step_time_median")}
        if a.no_crb or log.diverged:
            e = np.linalg.norm(log.x_hat[:, :3] - log.x[: log.n, :3], axis=1)[log.t >= 30.0 - 1e-9]
            row.update(est_err_mean=float(e.mean()) if e.size else math.nan, crb_mean_known=math.nan,
                       crb_mean_unknown=math.nan, track_floor_mean_known=math.nan)
        else:
            c = crb_for_run(log, s, 30.0)
            row.update(est_err_mean=c["est_err_mean"], crb_mean_known=c["crb_mean_known"],
                       crb_mean_unknown=c["crb_mean_unknown"],
                       track_floor_mean_known=c["track_floor_mean_known"])
        rows.append(row)
        print(row, flush=True)
    a.out.parent.mkdir(parents=True, exist_ok=True)
    with a.out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    ok = [r for r in rows if not r["diverged"] and not r["attitude_lost"]]
    em = np.array([r["err_mean"] for r in ok])
    crb = np.nanmean([r["crb_mean_known"] for r in ok])
    worst = max(ok, key=lambda r: r["err_mean"]) if ok else None
    print(f"{a.config} {a.overrides}: runs {len(rows)}, diverged {sum(bool(r['diverged']) for r in rows)}, "
          f"attitude lost {sum(bool(r['attitude_lost']) for r in rows)}; err_mean {em.mean():.3g}, worst "
          f"{worst['err_mean'] if worst else math.nan:.3g} (seed {worst['seed'] if worst else -1}); est_err "
          f"{np.mean([r['est_err_mean'] for r in ok]):.3g}, CRB known {crb:.4f}, "
          f"ratio {np.nanmean([r['est_err_mean'] / r['crb_mean_known'] for r in ok]):.2f}; tracking floor "
          f"{np.nanmean([r['track_floor_mean_known'] for r in ok]):.4f}, err_mean / floor "
          f"{np.nanmean([r['err_mean'] / r['track_floor_mean_known'] for r in ok]):.2f}; step median "
          f"{1e6 * np.median([r['step_time_median'] for r in rows]):.0f} us")


if __name__ == "__main__":
    main()
