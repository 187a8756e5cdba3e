"""Which states make an estimator's NEES large (docs/mhe.md, "Adaptation on the NIS"): per
seed, the NEES of sub-blocks of the logged estimate's covariance (position, attitude, pose,
body velocity, angular rates, all 12), median and mean over the steps from ``--t-start`` on,
and the median condition number of the 12x12 block.

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python tools/nees_blocks.py CONFIG 44,62
        [--set K=V ...] [--t-start 30]

The loop's own ``estimator_info/nees`` is the "all" column; the blocks come from the same
``(x, x_hat, P)`` triples, recorded by wrapping :func:`rovtrack.sim.loop.nees` for the run.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import rovtrack
import rovtrack.sim.loop as loop
from rovtrack._types import Array
from rovtrack.experiment.sweep.spec import parse_seeds

BLOCKS = {"pos": slice(0, 3), "att": slice(3, 6), "pose": slice(0, 6), "nu": slice(6, 12),
          "rates": slice(9, 12), "all": slice(0, 12)}


def _run(config: Path, overrides: list[str], seed: int) -> tuple[list[tuple[Array, Array]], Array]:
    """Simulate one seed; the ``(error, P 12x12)`` of every step the loop computed a NEES for."""
    rec: list[tuple[Array, Array]] = []
    nees = loop.nees

    def recording(x: Array, x_hat: Array, P: Array) -> float:
        e = x - x_hat
        e[3:6] = loop.wrap_angle(e[3:6])
        rec.append((e.copy(), np.array(P[:12, :12])))
        return nees(x, x_hat, P)

    loop.nees = recording
    try:
        log = rovtrack.simulate(rovtrack.load_scenario(config, overrides=[*overrides, f"seed={seed}"]))
    finally:
        loop.nees = nees
    return rec, log.t[: len(rec)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("config", type=Path)
    ap.add_argument("seeds", help="A:B (A..B-1) or a,b,c")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--t-start", type=float, default=30.0)
    a = ap.parse_args()
    for seed in parse_seeds(a.seeds):
        rec, t = _run(a.config, a.overrides, seed)
        keep = [r for r, tk in zip(rec, t, strict=True) if tk >= a.t_start - 1e-9]
        cells = []
        for name, i in BLOCKS.items():
            v = np.array([e[i] @ np.linalg.solve(P[i, i], e[i]) for e, P in keep])
            cells.append(f"{name} ({i.stop - i.start}) {np.median(v):.3g} / {v.mean():.3g}")
        cond = np.median([np.linalg.cond(P) for _, P in keep])
        print(f"seed {seed}: NEES median / mean: " + ", ".join(cells) + f"; cond(P) {cond:.2g}", flush=True)


if __name__ == "__main__":
    main()
