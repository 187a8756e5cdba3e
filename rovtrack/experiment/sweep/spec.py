"""The sweep file and its plan: a base scenario, a grid of overrides, one validated point per run.

A sweep file (YAML)::

    base: ../spiral_random.yaml      # a scenario file, relative to THIS sweep file
    description: horizon against current
    fixed:                           # dotted-key overrides applied to every point
      sim.duration: 60
    grid:                            # every combination of these values is one run
      mpc.horizon: [10, 20, 30]
      current.kind: [none, constant]
      seed: [0, 1, 2, 3]             # or {range: [0, 50]} for 0..49

``base`` is resolved against the sweep file's folder, as ``extends:`` is in a scenario (an
absolute path is used as is). Overrides act like ``--set``: a dotted key sets one field, a
``.kind`` key switches a section to another kind (starting from that kind's defaults), and the
``.kind`` keys of a point are applied before its other keys. The values are YAML values (a
vector is a list). Every point's resolved scenario is validated before anything runs or is
written; invalid input raises :class:`~rovtrack.config.ConfigError`. Each point's key is
:func:`rovtrack.experiment.resume.run_key` of its resolved scenario and the code version.

A Monte Carlo run (``rovtrack run CONFIG --seeds A:B``) is the sweep over ``seed`` alone
(:func:`parse_seeds`, :func:`monte_carlo_plan`).
"""

from __future__ import annotations

import copy
import itertools
import json
import math
import re
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from rovtrack.config import ConfigError, Scenario, format_errors, load_scenario, load_yaml, set_dotted
from rovtrack.experiment.provenance import code_version
from rovtrack.experiment.resume import config_key, plugin_sources

_KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_MAX_PROBLEMS = 20


class SweepSpec(BaseModel):
    """The contents of a sweep file."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    base: str = Field(description="base scenario file, relative to the sweep file")
    description: str = Field(default="", description="free text")
    fixed: dict[str, Any] = Field(
        default_factory=dict, description="dotted-key overrides applied to every point"
    )
    grid: dict[str, list[Any]] = Field(
        description="dotted key -> list of values; every combination is one run"
    )

    @field_validator("grid", mode="before")
    @classmethod
    def _ranges(cls, v: Any) -> Any:
        """``{range: [start, stop(, step)]}`` -> the integers of ``range(start, stop, step)``."""
        if not isinstance(v, dict):
            return v
        out = dict(v)
        for k, vals in v.items():
            if isinstance(vals, dict) and list(vals) == ["range"]:
                args = vals["range"]
                if not (isinstance(args, list) and 2 <= len(args) <= 3
                        and all(isinstance(a, int) and not isinstance(a, bool) for a in args)):
                    raise ValueError(f"{k}: range takes [start, stop] or [start, stop, step] "
                                     "integers")
                out[k] = list(range(*args))
        return out

    @field_validator("fixed", "grid")
    @classmethod
    def _keys(cls, v: dict[str, Any]) -> dict[str, Any]:
        bad = [k for k in v if not _KEY_RE.match(k)]
        if bad:
            raise ValueError(f"not a dotted key: {', '.join(map(repr, bad))}")
        return v

    @field_validator("grid")
    @classmethod
    def _grid(cls, v: dict[str, list[Any]]) -> dict[str, list[Any]]:
        if not v:
            raise ValueError("the grid is empty: give at least one key with a list of values")
        empty = [k for k, vals in v.items() if not vals]
        if empty:
            raise ValueError(f"no values for {', '.join(map(repr, empty))}")
        keys = list(v)
        for a, b in itertools.permutations(keys, 2):
            if b.startswith(a + "."):
                raise ValueError(f"'{a}' and '{b}' overlap: sweep one or the other")
        return v


@dataclass(frozen=True)
class Point:
    """One run of a sweep: its grid values, resolved scenario, key and the scenario's YAML
    (``Scenario.to_yaml()``, made once: the key is its hash, the record stores it)."""

    params: dict[str, Any]
    scenario: Scenario
    key: str
    config: str

    @property
    def label(self) -> str:
        return _label(self.params)


def _label(params: dict[str, Any]) -> str:
    return ", ".join(f"{k}={json.dumps(v)}" for k, v in params.items())


@dataclass(frozen=True)
class SweepPlan:
    """A validated sweep: every point resolved, nothing run yet."""

    source: str
    spec: SweepSpec
    points: list[Point]
    code_version: str

    @property
    def params(self) -> list[str]:
        return list(self.spec.grid)


def _owner(path: str, keys: Iterable[str]) -> str | None:
    """The override key a validation problem at ``path`` comes from (``path`` may hold a
    union tag, as in ``current.constant.velocity`` for the key ``current.velocity``)."""
    parts = path.split(".")
    paths = {path} | {".".join(parts[:i] + parts[i + 1:]) for i in range(1, len(parts))}
    best = None
    for k in keys:
        for q in paths:
            if q == k or q.startswith(k + ".") or k.startswith(q + "."):
                if best is None or len(k) > len(best):
                    best = k
    return best


def plan(
    base: Scenario,
    grid: dict[str, list[Any]],
    fixed: dict[str, Any] | None = None,
    source: str = "sweep",
    code: str | None = None,
    spec: SweepSpec | None = None,
) -> SweepPlan:
    """Resolve and validate every point of ``grid`` over ``base`` (raises ConfigError)."""
    fixed = dict(fixed or {})
    code = code if code is not None else code_version()
    spec = spec or SweepSpec(base=base.name or "<scenario>", fixed=fixed, grid=grid)
    base_data = base.model_dump(mode="json")
    keys = list(grid)
    points: list[Point] = []
    problems: dict[str, list[str]] = {}
    n_total = math.prod(len(v) for v in grid.values())
    for combo in itertools.product(*grid.values()):
        params = dict(zip(keys, combo, strict=True))
        data = copy.deepcopy(base_data)
        overrides = list(fixed.items()) + list(params.items())
        overrides.sort(key=lambda kv: not kv[0].endswith(".kind"))  # stable: kinds first
        for k, v in overrides:
            set_dotted(data, k.split("."), v)
        label = _label(params)
        try:
            scenario = Scenario.model_validate(data)
        except ValidationError as exc:
            for msg in format_errors(exc):
                owner = _owner(msg.partition(":")[0], [*params, *fixed])
                where = f"grid key '{owner}'" if owner in params else (
                    f"fixed key '{owner}'" if owner else "the base scenario"
                )
                problems.setdefault(f"{msg} [{where}]", []).append(label)
            continue
        config = scenario.to_yaml()
        key = config_key(config, code, plugin_sources(scenario))
        points.append(Point(params, scenario, key, config))
    if problems:
        out = [
            f"{msg} ({len(labels)} of {n_total} grid points; e.g. at {labels[0]})"
            for msg, labels in itertools.islice(problems.items(), _MAX_PROBLEMS)
        ]
        if len(problems) > _MAX_PROBLEMS:
            out.append(f"... and {len(problems) - _MAX_PROBLEMS} more problems")
        raise ConfigError(source, out)
    return SweepPlan(source, spec, points, code)


def load_sweep(path: str | Path, code: str | None = None) -> SweepPlan:
    """Read a sweep file, resolve ``base`` against its folder and validate every point."""
    path = Path(path)
    src = str(path)
    data = load_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(src, ["<root>: the file must hold a mapping with base and grid"])
    try:
        data = json.loads(json.dumps(data))  # plain types only
    except (TypeError, ValueError) as exc:
        raise ConfigError(src, [f"<root>: {exc}"]) from None
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(src, _sweep_errors(exc)) from None
    base_path = Path(spec.base)
    if not base_path.is_absolute():
        base_path = path.parent / base_path
    if not base_path.is_file():
        raise ConfigError(src, [f"base: no scenario file {base_path} (paths are relative to the "
                                "sweep file)"])
    base = load_scenario(base_path)
    return plan(base, spec.grid, spec.fixed, src, code, spec)


def _sweep_errors(exc: ValidationError) -> list[str]:
    out = []
    for e in exc.errors():
        path = ".".join(str(p) for p in e["loc"]) or "<root>"
        if e["type"] == "extra_forbidden":
            allowed = ", ".join(SweepSpec.model_fields)
            out.append(f"{path}: unknown key; allowed: {allowed}")
        elif e["type"] == "missing":
            out.append(f"{path}: required field is missing")
        else:
            msg = e["msg"].removeprefix("Value error, ")
            out.append(f"{path}: {msg}")
    return out


def parse_seeds(text: str) -> list[int]:
    """``'0:50'`` -> seeds 0..49 (half open, like Python); ``'3'``; ``'1,4,9'``."""
    try:
        if ":" in text:
            a, b = text.split(":")
            seeds = list(range(int(a), int(b)))
        else:
            seeds = [int(s) for s in text.split(",")]
    except ValueError:
        raise ConfigError("--seeds", [f"'{text}': expected A:B, N or a,b,c"]) from None
    if not seeds or min(seeds) < 0:
        raise ConfigError("--seeds", [f"'{text}': expected at least one seed, all >= 0"])
    return seeds


def monte_carlo_plan(
    config: str | Path, seeds: list[int], overrides: list[str] | None = None,
    code: str | None = None,
) -> SweepPlan:
    """The sweep over ``seed`` of one scenario (with ``--set`` overrides)."""
    base = load_scenario(config, overrides or [])
    source = str(config)
    spec = SweepSpec(base=str(config), description="Monte Carlo over seeds", grid={"seed": seeds})
    return plan(base, {"seed": seeds}, None, source, code, spec)
