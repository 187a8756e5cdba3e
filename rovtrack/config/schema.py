"""The JSON Schema of a scenario file, for editors (``rovtrack schema``).

Generated from :class:`~rovtrack.config.scenario.Scenario` (pydantic), then adapted to what a
scenario *file* is, as opposed to a resolved scenario:

* ``extends`` (a base file, :mod:`.loader`) is an allowed top-level string;
* no ``required`` lists: a file that ``extends:`` another may leave out any field, even
  ``sim.duration`` or a section's ``kind`` (merged from its base). The schema therefore checks
  what is written (unknown keys, types, enums, lengths, ranges), not that a scenario is
  complete: ``rovtrack validate FILE`` does that;
* the component sections (``controller``, ``estimator``, ``current``, ``trajectory``) are
  ``anyOf`` their kinds, not ``oneOf``: a section without ``kind`` may fit several;
* a vector field accepts one number too (broadcast to every entry, as the loader does);
* JSON Schema draft-07 (the draft that YAML language servers support fully): ``definitions``,
  and a ``$ref`` with siblings (a description, a default) wrapped in ``allOf``.

What the schema cannot say, the loader still checks: values that must be finite (``.inf`` is
a number to JSON Schema), a tuned scenario's ``provenance.changes``, ``metrics.t_start``
before the end of the run, ``kind: python`` targets.
"""

from __future__ import annotations

import json
from typing import Any

from pydantic.json_schema import GenerateJsonSchema, JsonSchemaValue
from pydantic_core import core_schema

from rovtrack._types import _broadcast
from rovtrack.config.scenario import Scenario

DRAFT = "http://json-schema.org/draft-07/schema#"
_BROADCAST_CODE = _broadcast(1).func.__code__  # every broadcasting validator shares this code


class _ScenarioSchema(GenerateJsonSchema):
    """pydantic's generator, with the broadcasting vectors as ``number | array``."""

    def function_before_schema(self, schema: core_schema.BeforeValidatorFunctionSchema) -> JsonSchemaValue:
        fn = schema["function"]["function"]
        if getattr(fn, "__code__", None) is not _BROADCAST_CODE:
            return super().function_before_schema(schema)
        inner = self.generate_inner(schema["schema"])
        # one number for every entry: it must be a valid entry itself
        return {"anyOf": [dict(inner["items"]), inner]} if "items" in inner else inner


def _adapt(node: Any) -> Any:
    """Drop ``required`` and ``discriminator``, the unions' ``oneOf`` -> ``anyOf``, ``$ref``
    siblings into ``allOf``, ``$defs`` -> ``definitions``, a vector's lengths into its array
    form, recursively."""
    if isinstance(node, list):
        return [_adapt(v) for v in node]
    if not isinstance(node, dict):
        return node
    out: dict[str, Any] = {}
    for k, v in node.items():
        if (k == "required" and isinstance(v, list)) or k == "discriminator":  # OpenAPI's, not JSON Schema's
            continue
        if k == "oneOf" and "discriminator" in node:
            k = "anyOf"
        if k == "$ref" and isinstance(v, str):
            v = v.replace("#/$defs/", "#/definitions/")
        if k in ("properties", "$defs"):  # name -> schema: the names are not keywords
            out["definitions" if k == "$defs" else k] = {name: _adapt(p) for name, p in v.items()}
        else:
            out[k] = _adapt(v)
    if "$ref" in out and len(out) > 1:
        out = {"allOf": [{"$ref": out.pop("$ref")}], **out}
    arrays = [b for b in out.get("anyOf", []) if isinstance(b, dict) and b.get("type") == "array"]
    if len(arrays) == 1:  # a broadcasting vector's lengths belong to its array form
        arrays[0].update({k: out.pop(k) for k in ("minItems", "maxItems") if k in out})
    return out


def scenario_schema() -> dict[str, Any]:
    """The JSON Schema (draft-07) of a scenario YAML file."""
    raw = Scenario.model_json_schema(schema_generator=_ScenarioSchema)
    s = _adapt(raw)
    s["properties"] = {
        "extends": {
            "type": "string",
            "description": "a base scenario file (path relative to this file); mappings are merged "
            "recursively, this file winning",
        },
        **s["properties"],
    }
    return {
        "$schema": DRAFT,
        "title": "rovtrack scenario",
        "description": "A rovtrack scenario file (configs/*.yaml). Fields may be left out (a file "
        "that extends another inherits them); `rovtrack validate FILE` checks the whole scenario.",
        **{k: v for k, v in s.items() if k not in ("title", "description")},
    }


def schema_json() -> str:
    """:func:`scenario_schema` as JSON text (standard JSON: no NaN, no Infinity)."""
    return json.dumps(scenario_schema(), indent=2, allow_nan=False) + "\n"
