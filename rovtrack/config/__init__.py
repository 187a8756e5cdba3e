"""The scenario: YAML files validated into a frozen :class:`Scenario`.

:mod:`.scenario` (the model), :mod:`.loader` (files, ``extends:``, ``--set``),
:mod:`.errors` (messages), :mod:`.registry` (component kinds), :mod:`.plugins`
(``kind: python``), :mod:`.reference` (the field table).
"""

from rovtrack.config.errors import ConfigError, format_errors
from rovtrack.config.loader import (
    apply_overrides,
    load_scenario,
    load_yaml,
    parse_override,
    scenario_from_dict,
    set_dotted,
)
from rovtrack.config.reference import config_reference
from rovtrack.config.scenario import Scenario

__all__ = [
    "ConfigError", "Scenario", "apply_overrides", "config_reference", "format_errors",
    "load_scenario", "load_yaml", "parse_override", "scenario_from_dict", "set_dotted",
]
