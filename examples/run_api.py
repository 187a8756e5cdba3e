"""The Python API: load a scenario, swap in a controller instance, simulate, compute metrics.

    python examples/run_api.py
"""

from __future__ import annotations

from pathlib import Path

import rovtrack
from rovtrack.sim import metrics

HERE = Path(__file__).resolve().parent


def main() -> None:
    import sys

    sys.path.insert(0, str(HERE))
    from pd_controller import ComputedTorquePD

    s = rovtrack.load_scenario(HERE.parent / "configs" / "spiral_random_clean.yaml",
                               overrides=["sim.duration=60", "estimator.kind=ideal"])
    rows = {}
    for name, ctrl in (("paper MPC (literal)", None), ("computed-torque PD", ComputedTorquePD(wn=0.3))):
        log = rovtrack.simulate(s, controller=ctrl)  # None: the scenario's own controller
        rows[name] = metrics.compute(log, t_start=30.0)
    for name, m in rows.items():
        print(f"{name:22s} err_mean (t >= 30 s) = {m['err_mean']:.4g} m, diverged = {bool(m['diverged'])}")


if __name__ == "__main__":
    main()
