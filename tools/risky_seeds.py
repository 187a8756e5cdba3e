"""The seeds of a random-current scenario whose drawn current has a large horizontal part: where
the noisy random spiral's failures are (docs/improved.md, "Large horizontal currents": a
horizontal relative flow of ~1 m/s makes the Munk roll/pitch mode of the literal plant unstable).
No simulation: each seed's current is the loop's own draw (:func:`sine_tolerance.drawn_current`),
so the selection depends on the seed's current alone, not on any controller's outcome, and
two settings compared on these seeds (``rovtrack compare A.yaml B.yaml --seeds <list>``,
docs/compare.md "Paired against the first config") are compared without the regression to
the mean of seeds picked for failing with one of them.

    PYTHONPATH=. python tools/risky_seeds.py CONFIG A:B [--min-horizontal 0.7] [--set K=V ...]

Prints the selected seeds as one comma-separated line (``--seeds`` of ``run`` and ``compare``)
on stdout; the count on stderr.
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


def risky(config: str, seeds: list[int], min_horizontal: float, overrides: list[str]) -> list[int]:
    """The seeds whose drawn current's horizontal magnitude ``hypot(v_x, v_y)`` is at least
    ``min_horizontal`` [m/s]."""
    s = rovtrack.load_scenario(config, overrides=overrides)
    out = []
    for seed in seeds:
        v = drawn_current(s, seed)
        if np.hypot(v[0], v[1]) >= min_horizontal:
            out.append(seed)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("config")
    ap.add_argument("seeds", help="A:B (A..B-1) or a,b,c")
    ap.add_argument("--min-horizontal", type=float, default=0.7,
                    help="least horizontal current [m/s] (default 0.7)")
    ap.add_argument("--set", dest="overrides", action="append", default=[])
    a = ap.parse_args()
    seeds = parse_seeds(a.seeds)
    out = risky(a.config, seeds, a.min_horizontal, a.overrides)
    print(",".join(map(str, out)))
    print(f"{len(out)} of {len(seeds)} seeds with a horizontal current >= {a.min_horizontal} m/s",
          file=sys.stderr)


if __name__ == "__main__":
    main()
