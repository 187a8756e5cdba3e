"""The paper's study: which scenarios it has, how the runs of ``make reproduce`` are named, and
the paper's own numbers, figures and equations the report sets our runs beside."""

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
CURRENT_LABEL = {"none": "no current", "constant": "constant current", "random": "random current"}
#: section 4's constant current (inertial frame) [m/s]: the feasibility check's fallback when
#: no ``<trajectory>_constant_clean`` log gives the current as run
PAPER_CONSTANT_CURRENT = (-0.3, 0.3, 0.3)
#: the paper's equation of each reference (section 4)
TRAJECTORY_EQ = {"sine": 79, "spiral": 80}
#: the time in which the paper says the initial offset is removed ("in about 5 seconds",
#: PAPER_NOTES 19) [s]
PAPER_TRANSIENT = 5.0

#: the paper's reported numbers (PAPER_NOTES "The paper's reported numbers"): (average, RMS) [m]
#: by (trajectory, current, with measurement noise)
PAPER: dict[tuple[str, str, bool], tuple[float, float]] = {
    ("sine", "none", False): (0.0031, 0.0019),
    ("sine", "constant", False): (0.0032, 0.0021),
    ("sine", "random", False): (0.0033, 0.0018),
    ("sine", "none", True): (0.0871, 0.0550),
    ("sine", "constant", True): (0.1009, 0.0657),
    ("sine", "random", True): (0.1014, 0.0588),
    ("spiral", "none", False): (0.00030, 0.00035),
    ("spiral", "constant", False): (0.00032, 0.00029),
    ("spiral", "random", False): (0.00035, 0.00034),
    ("spiral", "none", True): (0.1001, 0.0731),
    ("spiral", "constant", True): (0.1076, 0.0730),
    ("spiral", "random", True): (0.1143, 0.0654),
}

#: the paper's Figures 4-13: (number, what is drawn, trajectory, with measurement noise, caption);
#: what is drawn: "trajectories", "errors" or "thrust"
PAPER_FIGURES: tuple[tuple[int, str, str, bool, str], ...] = (
    (4, "trajectories", "sine", False, "ROV trajectories for the 3D sine curve, without measurement noise"),
    (5, "trajectories", "sine", True, "ROV trajectories for the 3D sine curve, with measurement noise"),
    (6, "errors", "sine", False, "Position tracking errors, 3D sine curve, without measurement noise"),
    (7, "errors", "sine", True, "Position tracking errors, 3D sine curve, with measurement noise"),
    (8, "thrust", "sine", False, "Desired forces of the 7 thrusters, 3D sine curve (without noise)"),
    (9, "trajectories", "spiral", False,
     "ROV trajectories for the 3D spiral curve, without measurement noise"),
    (10, "trajectories", "spiral", True, "ROV trajectories for the 3D spiral curve, with measurement noise"),
    (11, "errors", "spiral", False, "Position tracking errors, 3D spiral curve, without measurement noise"),
    (12, "errors", "spiral", True, "Position tracking errors, 3D spiral curve, with measurement noise"),
    (13, "thrust", "spiral", True,
     "Desired forces of the 7 thrusters, 3D spiral curve, with measurement noise"),
)
