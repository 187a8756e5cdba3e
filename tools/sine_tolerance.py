"""How much white attitude noise the loop tolerates on the sine (docs/improved.md, "Noisy
scenarios"): the controller of CONFIG fed the true state plus N(0, s^2) on the three angles
(:class:`rovtrack.estimation.perturbed.PerturbedTruth`, an oracle), 20 seeds per s; white, or
with ``--tau-c`` a Gauss-Markov error of that correlation time [s].

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=. python tools/sine_tolerance.py configs/improved/sine_none.yaml \
        --sigmas 0,0.005,0.01,0.02,0.05 --seeds 100:120 --workers 2 [--set plant.restoring=true]

Prints one Markdown row per s: runs that lost the attitude, diverged, and err_mean (t >= 30 s)
over the others (mean, worst).
"""

from __future__ import annotations

import argparse
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np


class FilterError:
    """An oracle: the truth plus ``scale`` times an error drawn from the best filter's posterior
    covariance ``P_k`` along the reference with the run's drawn current (:func:`drawn_current`,
    :func:`rovtrack.study.sine_mode.mode_series`; the filter knows that current), all 12
    states, correlated as the filter's are), Gauss-Markov in time with correlation ``tau_c`` [s]."""

    oracle = True

    def __init__(self, P: Any, scale: float, seed: int, tau_c: float) -> None:
        n = len(P)
        self.L = np.linalg.cholesky(P + 1e-14 * np.eye(12)[None])
        self.scale, self.seed, self.tau_c, self.n = scale, seed, tau_c, n

    def reset(self, setup: Any, y0: Any) -> Any:
        self._truth = setup.oracle
        self._rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0xF1E]))
        self._a = float(np.exp(-setup.dt / self.tau_c)) if self.tau_c > 0 else 0.0
        self._k = 0
        self._w = self._rng.standard_normal(12)
        return self._estimate()

    def make_step(self, t: float, y: Any, tau_prev: Any) -> Any:
        a = self._a
        self._w = a * self._w + np.sqrt(1 - a * a) * self._rng.standard_normal(12)
        self._k += 1
        return self._estimate()

    def _estimate(self) -> Any:
        from rovtrack.estimation.base import Estimate

        L = self.L[min(self._k, self.n - 1)]
        x = np.array(self._truth.x) + self.scale * (L @ self._w)
        return Estimate(x, np.array(self._truth.current_body))


def drawn_current(s: Any, seed: int | None = None) -> Any:
    """The inertial current (3) [m/s] the loop draws for this scenario and seed (``s.seed``
    unless given) at t = 0 (the stream of :func:`rovtrack.sim.loop.random_streams`): zero without a
    current, the seed's draw for ``random``."""
    from rovtrack.sim.loop import random_streams

    current_rng, _ = random_streams(s.seed if seed is None else seed)
    return s.current.series(1, s.sim.dt, current_rng)[0, :3]


def one_run(config: str, overrides: list[str], sigma: float, seed: int, tau_c: float,
            filter_cov: bool = False) -> dict[str, Any]:
    import rovtrack
    from rovtrack.estimation.perturbed import PerturbedTruth
    from rovtrack.study.sine_mode import mode_series

    s = rovtrack.load_scenario(config, overrides=[*overrides, f"seed={seed}"])
    est: Any = PerturbedTruth(sigma, seed=s.seed, tau_c=tau_c)
    if filter_cov:  # sigma: the scale of the best filter's error, along the reference with this run's current
        est = FilterError(mode_series(s, drawn_current(s)).P, sigma, s.seed, tau_c)
    log = rovtrack.simulate(s, estimator=est)
    m = rovtrack.metrics.compute(log, t_start=30.0)
    return {"sigma": sigma, "seed": seed, **{k: m[k] for k in ("err_mean", "diverged", "attitude_lost")}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config")
    ap.add_argument("--sigmas", default="0,0.005,0.01,0.02,0.05")
    ap.add_argument("--seeds", default="100:120", help="A:B (A..B-1) or a,b,c")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--tau-c", type=float, default=0.0, help="correlation time of the noise [s] (0: white)")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    ap.add_argument("--filter-cov", action="store_true",
                    help="error on every state from the best filter's covariance times s (the --sigmas)")
    a = ap.parse_args()
    from rovtrack.experiment.sweep.spec import parse_seeds

    seeds = parse_seeds(a.seeds)
    sigmas = [float(v) for v in a.sigmas.split(",")]
    jobs = [(a.config, a.overrides, sg, sd, a.tau_c, a.filter_cov) for sg in sigmas for sd in seeds]
    with ProcessPoolExecutor(a.workers) as ex:
        rows = list(ex.map(one_run, *zip(*jobs, strict=True)))
    print(f"{a.config} {' '.join(a.overrides)}, seeds {a.seeds}, tau_c {a.tau_c} s, "
          f"filter_cov {a.filter_cov}")
    print("| attitude noise s [rad] | attitude lost | diverged | err_mean mean [m] | worst [m] |")
    print("|---|---|---|---|---|")
    for sg in sigmas:
        r = [x for x in rows if x["sigma"] == sg]
        ok = [x["err_mean"] for x in r if not x["diverged"] and not x["attitude_lost"]]
        lost = sum(x["attitude_lost"] and not x["diverged"] for x in r)
        div = sum(x["diverged"] for x in r)
        mean = f"{np.mean(ok):.3g}" if ok else "-"
        worst = f"{max(ok):.3g}" if ok else "-"
        print(f"| {sg:g} | {lost} of {len(r)} | {div} | {mean} | {worst} |")


if __name__ == "__main__":
    main()
