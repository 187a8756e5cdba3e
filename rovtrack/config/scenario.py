"""The scenario: one YAML file, validated into a frozen :class:`Scenario`.

Every section is a small pydantic model defined beside the component it configures
(``mpc.MpcConfig``, ``currents.CurrentConfig``, ...). Unknown keys, wrong types, wrong
lengths and out-of-range values raise :class:`ConfigError`, which names the file, the dotted
field path and what is allowed. A file may ``extends:`` another (a path relative to it);
mappings are merged recursively, the child winning.
"""

from __future__ import annotations

import copy
import enum
import re
import typing
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, Field, ValidationError, model_validator

from rovtrack._types import STRICT, StrictInt, Vec6
from rovtrack.config.registry import ControllerConfig, EstimatorConfig, MpcControllerConfig
from rovtrack.control.mpc.common import MpcConfig
from rovtrack.estimation.eskf import EskfConfig
from rovtrack.model.allocation import AllocationConfig
from rovtrack.model.currents import CurrentConfig, NoCurrent
from rovtrack.model.plant import Integrator
from rovtrack.model.sensors import NoiseConfig
from rovtrack.model.trajectories import TrajectoryConfig
from rovtrack.model.vehicle import DynamicsForm, RovParams

# libyaml's C dumper/loader when PyYAML was built with it: the same YAML, several times faster
_Dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
_BaseLoader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class _Loader(_BaseLoader):
    """Safe YAML loading that refuses a key given twice in one mapping (YAML itself keeps
    the last one silently)."""

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r}", key_node.start_mark
                )
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


class SimConfig(BaseModel):
    model_config = STRICT
    duration: float = Field(gt=0, description="simulated time [s]; n = round(duration / dt) steps")
    dt: float = Field(default=0.5, gt=0, description="control period T [s] (section 4: 0.5)")
    divergence_error: float = Field(
        default=1000.0, gt=0,
        description="position-error norm [m], of the vehicle from the reference or of the "
        "estimate from the vehicle, beyond which the run is declared diverged",
    )

    @property
    def n_steps(self) -> int:
        return max(1, int(round(self.duration / self.dt)))


class PlantConfig(BaseModel):
    model_config = STRICT
    integrator: Integrator = Field(default=Integrator.rk4, description="truth integrator: euler | rk4")
    substeps: StrictInt = Field(
        default=2, ge=1, le=1000, description="integrator sub-steps per control period"
    )
    dynamics: DynamicsForm = Field(
        default=DynamicsForm.paper,
        description="paper: M dnu/dt as in eq 5; fossen: M dnu_r/dt (adds M dnu_c/dt)",
    )
    restoring: bool = Field(
        default=False, description="include restoring moments with Table 1's z_b (eq 17 says R = 0)"
    )


class InitialConfig(BaseModel):
    model_config = STRICT
    eta: Vec6 = Field(description="initial pose [x, y, z (m), phi, theta, psi (rad)]")
    nu: Vec6 = Field(default=[0.0] * 6, description="initial velocity [u, v, w (m/s), p, q, r (rad/s)]")


class MetricsConfig(BaseModel):
    model_config = STRICT
    t_start: float = Field(
        default=0.0, ge=0, description="metrics window starts at this time [s] (PAPER_NOTES 18)"
    )


class Provenance(BaseModel):
    """Where the settings come from: ``paper`` (section 4's literal settings), ``tuned``
    (the paper's scenario with changed settings, ``changes`` says which), or ``custom``."""

    model_config = STRICT
    label: Literal["paper", "tuned", "custom"] = Field(
        default="custom", description="paper (literal section-4 settings) | tuned | custom"
    )
    changes: str = Field(default="", description="for tuned scenarios: what differs from the paper")

    @model_validator(mode="after")
    def _check(self) -> Provenance:
        if self.label == "tuned" and not self.changes.strip():
            raise ValueError("a tuned scenario must say in 'changes' what differs from the paper")
        return self


class Scenario(BaseModel):
    """A whole closed-loop experiment."""

    model_config = STRICT
    name: str = Field(default="", description="scenario name (defaults to the file stem)")
    description: str = Field(default="", description="free text")
    provenance: Provenance = Field(default_factory=Provenance)
    seed: StrictInt = Field(default=0, ge=0, description="seeds every random stream of the run")
    sim: SimConfig
    plant: PlantConfig = Field(default_factory=PlantConfig)
    vehicle: RovParams = Field(default_factory=RovParams)
    initial: InitialConfig
    trajectory: TrajectoryConfig
    current: CurrentConfig = Field(default_factory=NoCurrent)
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    controller: ControllerConfig = Field(default_factory=MpcControllerConfig)
    estimator: EstimatorConfig = Field(default_factory=EskfConfig)
    mpc: MpcConfig = Field(default_factory=MpcConfig)
    allocation: AllocationConfig = Field(default_factory=AllocationConfig)
    metrics: MetricsConfig = Field(default_factory=MetricsConfig)

    @model_validator(mode="after")
    def _check_window(self) -> Scenario:
        if self.metrics.t_start >= self.sim.n_steps * self.sim.dt:
            raise ValueError(
                f"metrics.t_start: {self.metrics.t_start:g} s is not before the end of the run "
                f"({self.sim.n_steps * self.sim.dt:g} s): the metrics window would be empty"
            )
        return self

    def to_yaml(self) -> str:
        """The resolved configuration (every default filled in) as YAML."""
        return yaml.dump(self.model_dump(mode="json"), Dumper=_Dumper, sort_keys=False)


class ConfigError(ValueError):
    """Invalid scenario input; ``str()`` lists ``source: field: message`` lines."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = problems
        super().__init__("\n".join(f"{source}: {p}" for p in problems))


def _allowed_keys(loc: tuple[Any, ...]) -> list[str] | None:
    """Field names of the model reached by ``loc`` (for 'unknown key' messages)."""
    model = _model_of(_resolve(loc)[1], None)
    fields = getattr(model, "model_fields", None)
    return sorted(fields) if fields else None


def _model_of(ann: Any, tag: str | None) -> Any:
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return ann
    for arg in typing.get_args(ann):
        if isinstance(arg, type) and issubclass(arg, BaseModel):
            if tag is None:
                return arg
            kind = arg.model_fields.get("kind")
            if kind is not None and kind.default == tag:
                return arg
        elif typing.get_args(arg):
            found = _model_of(arg, tag)
            if found is not None:
                return found
    return None


def _resolve(loc: tuple[Any, ...]) -> tuple[str, Any]:
    """Walk a pydantic error location through the Scenario model: the dotted field path
    without the union tags pydantic inserts (``current.constant.velocity`` ->
    ``current.velocity``) and the node reached (a model, a union of models, or None)."""
    parts: list[str] = []
    node: Any = Scenario
    for part in loc:
        if isinstance(part, str) and node is not None:
            is_model = isinstance(node, type) and issubclass(node, BaseModel)
            if not is_model:  # a tagged union: this part is the tag
                tagged = _model_of(node, part)
                if tagged is not None:
                    node = tagged
                    continue
            fields = getattr(node, "model_fields", None)
            if fields and part in fields:
                ann = fields[part].annotation
                variants = _variants(ann)
                node = variants[0] if len(variants) == 1 else (ann if variants else None)
            else:
                node = None
        parts.append(str(part))
    return ".".join(parts) or "<root>", node


def format_errors(err: ValidationError) -> list[str]:
    out = []
    for e in err.errors():
        loc = tuple(e["loc"])
        path = _resolve(loc)[0]
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            allowed = _allowed_keys(loc[:-1])
            msg = f"unknown key '{loc[-1]}'" + (f"; allowed: {', '.join(allowed)}" if allowed else "")
        elif e["type"] == "missing":
            msg = "required field is missing"
        elif e["type"] in ("union_tag_invalid", "union_tag_not_found"):
            # the field at fault is the discriminator itself, e.g. current.kind
            ctx = e.get("ctx", {})
            key = str(ctx.get("discriminator", "kind")).strip("'")
            path = f"{path}.{key}"
            if e["type"] == "union_tag_invalid":
                msg = f"unknown {key} {ctx.get('tag')!r}; allowed: {ctx.get('expected_tags')}"
            else:
                msg = "required field is missing"
        elif e["type"] in ("too_short", "too_long") and "input" in e:
            want = (e.get("ctx") or {}).get("min_length") or (e.get("ctx") or {}).get("max_length")
            msg = f"{msg} (got {e['input']!r}; give {want} numbers, or one number for all)"
        elif e["type"] == "value_error":
            msg = msg.removeprefix("Value error, ")
            field, sep, rest = msg.partition(": ")
            if sep and re.fullmatch(r"[A-Za-z_][\w]*(\.[A-Za-z_][\w]*)+", field):
                path, msg = field, rest  # a cross-field check names its field itself
        elif "input" in e:
            msg = f"{msg} (got {e['input']!r})"
        out.append(f"{path}: {msg}")
    return out


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """Recursive merge, ``over`` winning; a section that switches to another ``kind``
    replaces the base's section (it starts from that kind's defaults)."""
    out = copy.deepcopy(base)
    for k, v in over.items():
        old = out.get(k)
        if (
            isinstance(v, dict)
            and isinstance(old, dict)
            and v.get("kind", old.get("kind")) == old.get("kind")
        ):
            out[k] = _merge(old, v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def load_yaml(path: Path) -> Any:
    """The one YAML reader of every input file (scenarios, sweeps): safe loading, a key given
    twice in a mapping is an error; an unreadable file or invalid YAML is a :class:`ConfigError`
    naming the file."""
    src = str(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(src, [f"cannot read file: {exc.strerror or exc}"]) from None
    try:
        return yaml.load(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        raise ConfigError(src, [f"not valid YAML: {exc}"]) from None


def _read_yaml(
    path: Path, chain: tuple[Path, ...] = (), files: list[tuple[Path, dict[str, Any]]] | None = None
) -> dict[str, Any]:
    """The merged mapping of ``path`` and its ``extends`` chain; ``files`` collects each file's
    own mapping, the most derived first (to say which file an invalid field comes from)."""
    src = str(path)
    if path.resolve() in chain:
        raise ConfigError(src, ["extends: circular reference"])
    data = load_yaml(path)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(src, ["<root>: the file must hold a mapping of keys"])
    parent = data.pop("extends", None)
    if files is not None:
        files.append((path, data))
    if parent is None:
        return data
    if not isinstance(parent, str):
        raise ConfigError(src, ["extends: must be a path (string) relative to this file"])
    base = _read_yaml(path.parent / parent, (*chain, path.resolve()), files)
    return _merge(base, data)


def _defines(data: dict[str, Any], dotted: str) -> bool:
    node: Any = data
    for key in dotted.split("."):
        if not isinstance(node, dict) or key not in node:
            return False
        node = node[key]
    return True


def _attribute(
    problems: list[str], files: list[tuple[Path, dict[str, Any]]], overridden: set[str]
) -> list[str]:
    """Say where each invalid field was set: by ``--set``, or in which file of an ``extends``
    chain (the most derived file that defines its path, or that path's section)."""
    out = []
    for p in problems:
        path, sep, _ = p.partition(": ")
        where = None
        if sep:
            parts = [q for q in path.split(".") if not q.isdigit()]
            for n in range(len(parts), 0, -1):
                prefix = ".".join(parts[:n])
                if prefix in overridden:
                    where = "--set"
                    break
                if len(files) > 1:
                    where = next((str(f) for f, d in files if _defines(d, prefix)), None)
                    if where is not None:
                        break
        label = "set by --set" if where == "--set" else f"set in {where}"
        out.append(f"{p} [{label}]" if where is not None else p)
    return out


def parse_override(text: str) -> tuple[list[str], Any]:
    """``'mpc.horizon=20'`` -> ``(['mpc', 'horizon'], 20)``; the value is parsed as YAML."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ConfigError("--set", [f"'{text}': expected dotted.key=value"])
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError("--set", [f"{key}: value is not valid YAML: {exc}"]) from None
    # YAML 1.1 reads '1e4' as a string: float fields parse it, and the vector types
    # (rovtrack._types) broadcast it, as for the same text in a file
    return key.strip().split("."), value


def set_dotted(data: dict[str, Any], keys: list[str], value: Any) -> None:
    """Set ``data[k0][k1]...`` in place, creating sections; a new ``kind`` clears its section
    (a new kind starts from its own defaults)."""
    node = data
    for k in keys[:-1]:
        nxt = node.get(k)
        if not isinstance(nxt, dict):
            nxt = {}
            node[k] = nxt
        node = nxt
    if keys[-1] == "kind" and node.get("kind") != value:
        node.clear()
    node[keys[-1]] = copy.deepcopy(value)


def apply_overrides(data: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """``data`` with every ``dotted.key=value`` of ``overrides`` applied (a new dict)."""
    out = copy.deepcopy(data)
    for text in overrides:
        set_dotted(out, *parse_override(text))
    return out


def scenario_from_dict(
    data: dict[str, Any], source: str, default_name: str = "", base_dir: Path | None = None
) -> Scenario:
    """Validate a scenario mapping; ``base_dir`` is where relative paths in it (a plug-in's
    ``target``) are resolved: the scenario file's folder (default: the working directory)."""
    data = dict(data)
    if not data.get("name") and default_name:
        data["name"] = default_name
    # a tagged section given without ``kind`` (e.g. only ``--set estimator.theta0=...``)
    # is of the field's default kind
    for name, f in Scenario.model_fields.items():
        section = data.get(name)
        if isinstance(section, dict) and "kind" not in section and len(_variants(f.annotation)) > 1:
            default = f.get_default(call_default_factory=True)
            if isinstance(default, BaseModel):
                data[name] = {"kind": type(default).model_fields["kind"].default, **section}
    try:
        return Scenario.model_validate(data, context={"base_dir": base_dir or Path(".")})
    except ValidationError as exc:
        raise ConfigError(source, format_errors(exc)) from None


def load_scenario(path: str | Path, overrides: list[str] | None = None) -> Scenario:
    """Read, merge (``extends``), override (``--set``) and validate a scenario file."""
    path = Path(path)
    files: list[tuple[Path, dict[str, Any]]] = []
    data = _read_yaml(path, files=files)
    source = str(path)
    if overrides:
        data = apply_overrides(data, overrides)
        source += " (with --set " + ", ".join(overrides) + ")"
    try:
        return scenario_from_dict(data, source, path.stem, path.parent)
    except ConfigError as exc:
        overridden = {o.partition("=")[0].strip() for o in overrides or []}
        if len(files) < 2 and not overridden:
            raise
        raise ConfigError(exc.source, _attribute(exc.problems, files, overridden)) from None


def _variants(ann: Any) -> list[type[BaseModel]]:
    """The config models a field annotation holds: one model, a union of them, or none."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    return [a for a in typing.get_args(ann) if isinstance(a, type) and issubclass(a, BaseModel)]


def config_reference() -> str:
    """A Markdown table of every config field: dotted path, default, description (with units)."""
    rows = ["| field | default | description |", "|---|---|---|"]

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    def walk(model: type[BaseModel], prefix: str, note: str = "") -> None:
        for name, f in model.model_fields.items():
            path = f"{prefix}{name}"
            variants = _variants(f.annotation)
            if len(variants) > 1:
                for v in variants:
                    tag = v.model_fields["kind"].default
                    doc = (v.__doc__ or "").strip().split("\n\n")[0].replace("\n", " ")
                    rows.append(f"| `{path}.kind: {tag}` | | {cell(doc)} |")
                    walk(v, f"{path}.", note=f" (kind {tag})")
                continue
            if variants:
                walk(variants[0], f"{path}.")
                continue
            if name == "kind" and note:
                continue
            default = f.get_default(call_default_factory=True)
            if isinstance(default, enum.Enum):
                default = default.value
            dflt = "required" if f.is_required() else cell(f"`{default}`")
            rows.append(f"| `{path}`{note} | {dflt} | {cell(f.description or '')} |")

    walk(Scenario, "")
    return "\n".join(rows)

