"""``rovtrack schema``: a valid JSON Schema (draft-07) that accepts every shipped scenario file
and the resolved YAML of every scenario, and rejects what the loader rejects as written:
unknown keys, wrong types, enums, lengths and ranges."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest
import yaml
from typer.testing import CliRunner

from rovtrack.cli import app
from rovtrack.config import ConfigError, load_scenario, load_yaml, scenario_from_dict
from rovtrack.config.schema import DRAFT, scenario_schema, schema_json

jsonschema = pytest.importorskip(
    "jsonschema", reason="the schema tests need jsonschema (in the 'test' extra: pip install '.[test]')"
)

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SCENARIO_FILES = sorted(CONFIGS.glob("*.yaml")) + sorted((CONFIGS / "tuned").glob("*.yaml"))
runner = CliRunner()


@pytest.fixture(scope="module")
def validator() -> Any:
    schema = scenario_schema()
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


def test_schema_is_draft_07_json() -> None:
    text = schema_json()
    schema = json.loads(text, parse_constant=lambda c: pytest.fail(f"non-standard JSON {c}"))
    jsonschema.Draft7Validator.check_schema(schema)
    assert schema["$schema"] == DRAFT
    assert "$defs" not in text and '"required"' not in text and "discriminator" not in text
    # no keyword a draft-07 language server would not know
    for word in ("prefixItems", "unevaluatedProperties", "dependentRequired", "$dynamicRef"):
        assert word not in text
    assert schema["properties"]["extends"]["type"] == "string"
    assert schema["additionalProperties"] is False


def test_every_shipped_scenario_file_validates(validator: Any) -> None:
    assert len(SCENARIO_FILES) >= 25  # paper_base, 12 paper scenarios, 12 tuned
    for f in SCENARIO_FILES:
        errors = [f"{e.json_path}: {e.message}" for e in validator.iter_errors(load_yaml(f))]
        assert not errors, (f, errors)


@pytest.mark.parametrize("path", [f for f in SCENARIO_FILES if f.name != "paper_base.yaml"],
                         ids=lambda p: p.parent.name + "/" + p.stem)
def test_resolved_scenarios_validate(validator: Any, path: Path) -> None:
    """The YAML a run records (every default filled in) is valid too."""
    resolved = yaml.safe_load(load_scenario(path).to_yaml())
    errors = [f"{e.json_path}: {e.message}" for e in validator.iter_errors(resolved)]
    assert not errors


def _base() -> dict[str, Any]:
    return yaml.safe_load(load_scenario(CONFIGS / "spiral_random.yaml").to_yaml())


def _set(doc: dict[str, Any], dotted: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    node = doc
    *keys, last = dotted.split(".")
    for k in keys:
        node = node.setdefault(k, {})
    node[last] = value
    return doc


BAD = [
    ("unknown top-level key", "horizon", 10),
    ("unknown nested key", "mpc.horizn", 10),
    ("unknown key in a kind", "estimator.R", 1.0),
    ("wrong type", "sim.dt", "fast"),
    ("integer field given a float", "mpc.horizon", 2.5),
    ("out of range", "mpc.horizon", 0),
    ("negative seed", "seed", -1),
    ("enum", "plant.integrator", "rk5"),
    ("unknown kind", "current.kind", "tidal"),
    ("vector too short", "noise.F", [0.1, 0.2]),
    ("vector entry out of range", "estimator.R0", [1, 1, 1, 1, 1, -1]),
    ("broadcast number out of range", "estimator.R0", -1.0),
    ("extends not a string", "extends", 3),
    ("provenance label", "provenance.label", "mine"),
]


@pytest.mark.parametrize(("what", "field", "value"), BAD, ids=[b[0] for b in BAD])
def test_schema_rejects_what_the_loader_rejects(validator: Any, what: str, field: str, value: Any) -> None:
    assert not list(validator.iter_errors(_base()))
    scenario_from_dict(_base(), "test")  # valid before the change
    doc = _set(_base(), field, value)
    assert list(validator.iter_errors(doc)), what
    if field != "extends":  # (the loader reads extends before validating)
        with pytest.raises(ConfigError):
            scenario_from_dict(doc, "test")


def test_schema_accepts_partial_files_and_broadcasts(validator: Any) -> None:
    """A file that extends another may leave out required fields and a section's kind."""
    for doc in (
        {"extends": "paper_base.yaml", "sim": {"dt": 0.25}},
        {"estimator": {"R0": 0.0009, "theta0": 1.0e-3}},  # kind from the base; one number for six
        {"current": {"sigma": 0.1}},
        {"mpc": {"h_max": [300, 300, 300, 150, 150, 150], "h_min": None}},
        {},
    ):
        assert not list(validator.iter_errors(doc)), doc


def test_schema_command_stdout_and_out(tmp_path: Path) -> None:
    result = runner.invoke(app, ["schema"])
    assert result.exit_code == 0
    assert json.loads(result.stdout) == scenario_schema()
    out = tmp_path / "sub" / "scenario.schema.json"
    result = runner.invoke(app, ["schema", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert out.read_text() == schema_json() and f"wrote {out}" in result.stdout


def test_schema_command_bad_out_exits_2(tmp_path: Path) -> None:
    (tmp_path / "a_file").write_text("x")
    for out in (tmp_path, tmp_path / "a_file" / "s.json"):
        before = sorted(tmp_path.rglob("*"))
        result = runner.invoke(app, ["schema", "--out", str(out)])
        assert result.exit_code == 2
        assert result.stderr.startswith("error:") and len(result.stderr.strip().splitlines()) == 1
        assert sorted(tmp_path.rglob("*")) == before
