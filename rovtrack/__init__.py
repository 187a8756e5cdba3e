"""rovtrack: reproducible ESKF-based MPC trajectory tracking for ROVs.

Implements Long, Qin, Bian, Hu, *Trajectory tracking control of ROVs considering
external disturbances and measurement noises using ESKF-based MPC* (Ocean Engineering),
with every garbled or missing point of the paper resolved explicitly (see docs/paper.md).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rovtrack")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
