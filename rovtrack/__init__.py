"""rovtrack: reproducible trajectory-tracking experiments for ROVs.

Implements Long, Qin, Bian, Hu, *Trajectory tracking control of ROVs considering
external disturbances and measurement noises using ESKF-based MPC* (Ocean Engineering),
with every garbled or missing point of the paper resolved explicitly (see docs/paper.md),
as one entry of a harness into which any controller and estimator plug (docs/DEVELOPING.md).

The Python API::

    import rovtrack
    s = rovtrack.load_scenario("configs/spiral_random.yaml", overrides=["mpc.horizon=20"])
    log = rovtrack.simulate(s, controller=MyController())   # instances replace the config's
    row = rovtrack.metrics.compute(log, s.metrics.t_start)
"""

from rovtrack._version import __version__
from rovtrack.config import ConfigError, Scenario, load_scenario
from rovtrack.control.base import Command, Controller
from rovtrack.estimation.base import Estimate, Estimator
from rovtrack.model.setup import Dims, Oracle, Setup
from rovtrack.sim import metrics
from rovtrack.sim.log import SimLog, read_h5
from rovtrack.sim.loop import simulate

__all__ = [
    "Command", "ConfigError", "Controller", "Dims", "Estimate", "Estimator", "Oracle", "Scenario",
    "Setup", "SimLog", "__version__", "load_scenario", "metrics", "read_h5", "simulate",
]
