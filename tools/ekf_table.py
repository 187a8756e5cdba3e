"""The measured tables of docs/ekf.md: the EKF's position estimation error beside the run's
Cramer-Rao bound, the bounds themselves, and the EKF's NEES/NIS consistency, from the runs of
tools/ekf_runs.sh.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tools/ekf_table.py [results/ekf] > /tmp/ekf.md

Every number is over t >= 30 s. Per run: the estimation error |p_hat - p| (mean, RMS), the
tracking error (``err_mean`` of rovtrack.sim.metrics) and the bound of rovtrack.study.crb
along that run's own true trajectory. Cells give the mean over the seeds and, in parentheses,
their range. "attitude lost": runs that did not diverge but whose attitude error RMS after
30 s exceeds 1 rad (the controller lost the vehicle; as in tools/tuned_table.py). Rows "tuned
eskf": the tuned scenario's own estimator (the paper's ESKF with docs/tuned.md's settings,
predictor form), for context.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from rovtrack.sim.metrics import compute
from rovtrack.study.consistency import consistency
from rovtrack.study.crb import crb_for_run, crb_series
from rovtrack.study.loading import load_run

T0 = 30.0
STEMS = ("spiral_none", "spiral_constant", "spiral_random")
VARIANTS = (("", "ekf, initial"), ("_meas", "ekf, measurement"), ("_eskf", "tuned eskf"))


def cell(v: list[float], digits: int = 3) -> str:
    a = np.asarray(v, dtype=float)
    return f"{a.mean():.{digits}f} ({a.min():.{digits}f}-{a.max():.{digits}f})"


def table(head: list[str], rows: list[list[str]]) -> None:
    print("| " + " | ".join(head) + " |")
    print("|" + "---|" * len(head))
    for row in rows:
        print("| " + " | ".join(row) + " |")
    print()


def main(root: Path) -> None:
    err_rows, bound_rows, cons_rows = [], [], []
    for stem in STEMS:
        for suffix, label in VARIANTS:
            folder = root / f"{stem}{suffix}"
            runs = [load_run(d, d.name) for d in sorted(folder.glob("s*")) if (d / "log.h5").is_file()]
            runs = [r for r in runs if r.log is not None and r.scenario is not None]
            if not runs:
                continue
            col: dict[str, list[float]] = {}
            logs, n_div, n_att = [], 0, 0
            for r in runs:
                log, sc = r.log, r.scenario
                assert log is not None and sc is not None
                logs.append(log)
                m = compute(log, T0)
                n_div += int(log.diverged)
                n_att += int(not log.diverged and m["att_err_rms"] > 1.0)
                c = crb_for_run(log, sc, T0)
                c.update({f"{k}_cknown": v for k, v in crb_for_run(log, sc, T0, current="known").items()})
                own = crb_series(log, sc, prior="known", P0=np.full(12, 1e-4))
                c["crb_mean_own"] = float(own["mean"][log.t >= T0].mean())
                c["err_mean"] = float(m["err_mean"])
                c["ratio_known"] = c["est_err_mean"] / c["crb_mean_known"]
                c["ratio_unknown"] = c["est_err_mean"] / c["crb_mean_unknown"]
                for k, v in c.items():
                    col.setdefault(k, []).append(v)
            err_rows.append([stem, label, f"{len(runs)} ({n_div}, {n_att})", cell(col["est_err_mean"]),
                             cell(col["est_err_rms"]), cell(col["ratio_known"], 2),
                             cell(col["ratio_unknown"], 2), cell(col["err_mean"])])
            if suffix == "":  # the bounds along the ekf runs' trajectories
                bound_rows.append([stem, *(cell(col[k]) for k in (
                    "crb_mean_unknown", "crb_rms_unknown", "crb_mean_known", "crb_rms_known",
                    "crb_mean_own", "crb_mean_unknown_cknown", "crb_mean_known_cknown"))])
            cs = consistency(logs, T0)
            if not cs["nees_n"]:  # the ESKF gives no P: no NEES, no NIS
                continue
            cons_rows.append([
                stem, label,
                f"{cs['nees_mean']:.2f} ({cs['nees_lo']:.2f}-{cs['nees_hi']:.2f})",
                f"{cs['nees_median']:.2f} ({cs['nees_median_chi2']:.2f})",
                f"{cs['nees_in_bounds']:.0%}",
                f"{cs['nis_mean']:.3f} ({cs['nis_lo']:.3f}-{cs['nis_hi']:.3f})",
                f"{cs['nis_median']:.2f} ({cs['nis_median_chi2']:.2f})",
                f"{cs['nis_in_bounds']:.0%}",
            ])
    table(["scenario", "estimator", "runs (diverged, attitude lost)", "est. err mean [m]",
           "est. err RMS [m]", "mean / CRB mean, known x0", "mean / CRB mean, unknown x0",
           "tracking err_mean [m]"], err_rows)
    table(["scenario", "CRB mean, unknown x0", "CRB RMS, unknown x0", "CRB mean, known x0",
           "CRB RMS, known x0", "CRB mean, EKF's P0", "CRB mean, unknown x0, current known",
           "CRB mean, known x0, current known"], bound_rows)
    table(["scenario", "estimator", "NEES mean (95 % bounds)", "NEES median (chi2(12))",
           "NEES steps in bounds", "NIS mean (95 % bounds)", "NIS median (chi2(6))",
           "NIS steps in bounds"], cons_rows)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results/ekf"))
