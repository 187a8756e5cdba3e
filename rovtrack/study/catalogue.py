"""The paper's study: which scenarios it has, how the runs of ``make reproduce`` are named."""

from __future__ import annotations

TRAJECTORIES = ("sine", "spiral")
CURRENTS = ("none", "constant", "random")
#: the twelve paper scenarios, noisy then clean per trajectory and current
PAPER_SCENARIOS = tuple(
    f"{traj}_{cur}{suffix}"
    for traj in TRAJECTORIES
    for cur in CURRENTS
    for suffix in ("", "_clean")
)
HONEST_SUFFIX = "_honest"
HONEST_OVERRIDES = (
    "mpc.noise_in_cost=false",
    "provenance.label=tuned",
    "provenance.changes=mpc.noise_in_cost=false (the realised measurement noise is not in the "
    "MPC cost; eqs 60-72 put it there, PAPER_NOTES 11)",
)
#: output-folder prefix of the tuned scenarios (the tuned files set ``name: tuned_<stem>`` too)
TUNED_PREFIX = "tuned_"
