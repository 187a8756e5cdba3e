"""``python -m rovtrack.config`` prints the config reference (README's table)."""

from rovtrack.config.reference import config_reference

print(config_reference())
