"""Invalid input: :class:`ConfigError` and the messages made from pydantic's errors (the
file, the dotted field path without union tags, what is allowed)."""

from __future__ import annotations

import re
import typing
from typing import Any

from pydantic import BaseModel, ValidationError

from rovtrack.config.scenario import Scenario


class ConfigError(ValueError):
    """Invalid scenario input; ``str()`` lists ``source: field: message`` lines."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = problems
        super().__init__("\n".join(f"{source}: {p}" for p in problems))


def config_variants(ann: Any) -> list[type[BaseModel]]:
    """The config models a field annotation holds: one model, a union of them, or none."""
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    return [a for a in typing.get_args(ann) if isinstance(a, type) and issubclass(a, BaseModel)]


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
                variants = config_variants(ann)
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
