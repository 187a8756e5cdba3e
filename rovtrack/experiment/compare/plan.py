"""What ``rovtrack compare`` runs: every config over the same seeds, each run validated first.

A :class:`ComparePlan` holds one :class:`Entry` per config (its label, the folder
``DIR/<label>/`` and the validated points of :func:`rovtrack.experiment.sweep.spec.plan`
over ``seed``: the same resolution and keys as a Monte Carlo sweep) and the metrics to table.
Nothing is run or written here; every invalid input raises
:class:`~rovtrack.config.ConfigError` naming the file (or the option) and the field.

**Labels.** A config's label is its scenario's ``name`` (after ``--set``; the file's stem if
empty), made safe for a folder name (characters other than letters, digits, ``_ . -`` become
``_``). Where two configs share a label (``configs/improved/spiral_random.yaml`` and
``configs/tuned/spiral_random.yaml`` have distinct names; ``--set name=x`` gives them one),
each of those becomes ``<parent folder>_<stem>``; a config given twice is an error.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from rovtrack.config import ConfigError, load_scenario
from rovtrack.experiment.provenance import code_version
from rovtrack.experiment.sweep.spec import Point, parse_seeds, plan
from rovtrack.sim import metrics

#: the metrics tabled by default: tracking (mean, RMS, max of |p_d - p|) and estimation
DEFAULT_METRICS = ("err_mean", "err_rms", "err_max", "est_err_mean")
#: the metrics that may be tabled: every per-run number of :mod:`rovtrack.sim.metrics` that
#: the summary of :func:`rovtrack.experiment.sweep.tables.summarise` covers
METRICS = tuple(c for c in metrics.COLUMNS if c not in (
    "name", "seed", "t_start", "n_steps_planned", "diverged", "diverged_time", "attitude_lost",
    "interrupted"))
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]")


@dataclass(frozen=True)
class Entry:
    """One config of the comparison: its file, label (= folder name) and validated runs."""

    path: Path
    label: str
    points: list[Point]

    @property
    def noisy(self) -> bool:
        """Whether the scenario measures with noise (any ``noise.F`` entry > 0)."""
        return any(float(f) > 0 for f in self.points[0].scenario.noise.F)


@dataclass(frozen=True)
class ComparePlan:
    entries: list[Entry]
    seeds: list[int]
    metrics: tuple[str, ...]
    code_version: str
    #: a run also fails in the paired table (:mod:`.paired`) when its first metric exceeds this
    fail_above: float | None = None

    @property
    def n_runs(self) -> int:
        return sum(len(e.points) for e in self.entries)


def run_dir(out_dir: Path, entry: Entry, seed: int) -> Path:
    """Where the run of ``entry`` with ``seed`` writes: ``DIR/<label>/seed_<seed>/``."""
    return out_dir / entry.label / f"seed_{seed}"


def parse_compare_seeds(text: str) -> list[int]:
    """``A:B`` (half open, like Python: A..B-1, as ``run --seeds``), ``N`` or ``a,b,c``;
    ConfigError naming ``--seeds`` for anything else, an empty range or a repeated seed."""
    seeds = parse_seeds(text)
    if len(set(seeds)) < len(seeds):
        raise ConfigError("--seeds", [f"'{text}': a seed is repeated"])
    return seeds


def check_metrics(names: Sequence[str]) -> tuple[str, ...]:
    """The ``--metric`` names, checked against :data:`METRICS` (ConfigError naming
    ``--metric``)."""
    bad = [m for m in names if m not in METRICS]
    if bad:
        raise ConfigError("--metric", [f"{', '.join(map(repr, bad))}: not a metric; allowed: "
                                       f"{', '.join(METRICS)}"])
    return tuple(dict.fromkeys(names))


def _labels(paths: list[Path], names: list[str]) -> list[str]:
    safe = [_UNSAFE.sub("_", n or p.stem) for p, n in zip(paths, names, strict=True)]
    out = list(safe)
    for i, lab in enumerate(safe):
        if safe.count(lab) > 1:
            out[i] = _UNSAFE.sub("_", f"{paths[i].resolve().parent.name}_{paths[i].stem}")
    for i, lab in enumerate(out):
        j = out.index(lab)
        if j != i:
            raise ConfigError(str(paths[i]), [
                f"<root>: the same label '{lab}' as {paths[j]} (a config given twice?): give "
                "each config its own name"])
    return out


def build_plan(
    configs: Sequence[str | Path], seeds: list[int], overrides: Sequence[str] = (),
    t_start: float | None = None, metric_names: Sequence[str] = DEFAULT_METRICS,
    code: str | None = None, fail_above: float | None = None,
) -> ComparePlan:
    """Load and validate every config with ``overrides`` (``--set``) and, if given,
    ``metrics.t_start = t_start``, for every seed; raises ConfigError (the first config with
    a problem: its file and fields; ``--fail-above`` if not finite)."""
    if not configs:
        raise ConfigError("CONFIG", ["give at least one scenario file"])
    if fail_above is not None and not math.isfinite(fail_above):
        raise ConfigError("--fail-above", [f"{fail_above!r}: must be a finite number"])
    names = check_metrics(metric_names)
    code = code if code is not None else code_version()
    sets = [*overrides, *([] if t_start is None else [f"metrics.t_start={t_start!r}"])]
    paths = [Path(c) for c in configs]
    bases = [load_scenario(p, sets) for p in paths]  # --t-start is --set metrics.t_start
    labels = _labels(paths, [b.name for b in bases])
    entries = []
    for p, label, base in zip(paths, labels, bases, strict=True):
        sp = plan(base, {"seed": seeds}, None, str(p), code)
        entries.append(Entry(p, label, sp.points))
    return ComparePlan(entries, seeds, names, code, fail_above)
