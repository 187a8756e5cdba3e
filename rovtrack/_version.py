"""The installed package version (one place, imported by the package and its modules)."""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rovtrack")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"
