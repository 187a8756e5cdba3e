"""Golden metrics of two short paper scenarios: the reference ``test_golden.py`` checks.

Regenerate (after an *intended* change of the simulation results, and say why in the
commit message)::

    make golden          # or: .venv/bin/python tests/golden/regenerate.py

which rewrites ``tests/golden/golden_metrics.json``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
GOLDEN = Path(__file__).resolve().parent / "golden_metrics.json"

#: (case name, config file relative to the repository, overrides)
CASES: tuple[tuple[str, str, tuple[str, ...]], ...] = (
    ("spiral_random_clean_20s", "configs/spiral_random_clean.yaml", ("sim.duration=20",)),
    # the literal noisy run diverges at about 8-9 s, its last QPs at the iteration limit, so
    # its divergence time moves with round-off: the golden window stops before that (3 s);
    # test_golden checks the divergence itself qualitatively
    ("spiral_random_3s", "configs/spiral_random.yaml", ("sim.duration=3",)),
    # tuned scenarios exercise the controller where it acts: active bounds (piqp), the EKF
    # form of the estimator with noise. 20 s: a solver-tolerance perturbation changes these
    # metrics by ~2e-9 relative at 20 s but by ~1e-4 at 30 s (the loop amplifies it)
    ("tuned_spiral_constant_clean_20s", "configs/tuned/spiral_constant_clean.yaml",
     ("sim.duration=20",)),
    ("tuned_spiral_constant_20s", "configs/tuned/spiral_constant.yaml", ("sim.duration=20",)),
)
#: compared with RTOL / ATOL
FLOAT_METRICS = (
    "err_mean", "err_rms", "err_max", "rms_x", "rms_y", "rms_z", "rms_axis_mean", "err_final",
    "att_err_rms", "att_err_max", "tau_rms", "h_max_abs", "thrust_peak", "diverged_time",
)
#: compared exactly
INT_METRICS = ("diverged", "n_steps", "n_steps_planned")
RTOL = 1e-6
ATOL = 1e-9  # m, rad, N: far below anything physical, far above round-off of equal code


def compute(name: str) -> dict[str, Any]:
    """Metrics of one case (the run itself, no files)."""
    from rovtrack.config import load_scenario
    from rovtrack.sim import metrics
    from rovtrack.sim.loop import run

    _, config, overrides = next(c for c in CASES if c[0] == name)
    scenario = load_scenario(ROOT / config, list(overrides))
    row = metrics.compute(run(scenario), scenario.metrics.t_start)
    out: dict[str, Any] = {k: float(row[k]) for k in FLOAT_METRICS}
    out.update({k: int(row[k]) for k in INT_METRICS})
    return out


def main() -> int:
    from rovtrack import __version__
    from rovtrack.experiment.provenance import git_commit

    data = {
        "regenerate": "make golden  (or .venv/bin/python tests/golden/regenerate.py)",
        "rtol": RTOL,
        "atol": ATOL,
        "rovtrack": __version__,
        "git_commit": git_commit(),
        "cases": {
            name: {"config": config, "overrides": list(ov), "metrics": compute(name)}
            for name, config, ov in CASES
        },
    }
    GOLDEN.write_text(json.dumps(data, indent=2, allow_nan=True) + "\n")
    print(f"wrote {GOLDEN}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
