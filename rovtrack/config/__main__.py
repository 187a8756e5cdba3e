"""``python -m rovtrack.config`` prints the config reference (README's table)."""

from rovtrack.config.scenario import config_reference

print(config_reference())
