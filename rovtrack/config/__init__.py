"""The scenario: YAML files validated into a frozen :class:`Scenario` (see :mod:`.scenario`)."""

from rovtrack.config.scenario import (
    ConfigError,
    Scenario,
    apply_overrides,
    config_reference,
    format_errors,
    load_scenario,
    load_yaml,
    parse_override,
    scenario_from_dict,
    set_dotted,
)

__all__ = [
    "ConfigError", "Scenario", "apply_overrides", "config_reference", "format_errors",
    "load_scenario", "load_yaml", "parse_override", "scenario_from_dict", "set_dotted",
]
