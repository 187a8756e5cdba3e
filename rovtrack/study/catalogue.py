"""The paper's study: which scenarios it has, how the runs of ``make reproduce`` are named, and
the paper's own numbers, figures and equations the report sets our runs beside."""

from __future__ import annotations

from dataclasses import dataclass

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

# --------------------------------------------------------------------------------------
# the Monte Carlo of `make reproduce` (results/mc/<group>/<stem>/): the side-by-side table of
# the report's section "Improved controller"
# --------------------------------------------------------------------------------------
#: the seeds every Monte Carlo group runs (not used for tuning: the tuning used 0-19)
MC_SEEDS = tuple(range(100, 120))
#: where the Monte Carlo sweeps go, under the results folder
MC_FOLDER = "mc"
#: start of the window of the Monte Carlo metrics (``metrics.t_start`` of every run) [s];
#: the whole-run numbers are there too (``err_mean_all``, ``rms_axis_mean_all``)
MC_T_START = 30.0
#: the part of a scenario file's stem that names its case: ``<trajectory>_<current>``, then
#: ``_clean`` for the noise-free case; any other part of the stem is a variant
#: (``sine_none_clean_trackable`` -> variant ``trackable``)
CASE_PATTERN = r"(?P<trajectory>sine|spiral)_(?P<current>none|constant|random)(?P<clean>_clean)?"


@dataclass(frozen=True)
class Group:
    """One row group of the Monte Carlo: scenario files, the row's label, the seeds.

    ``name`` names the output folders, ``label`` the table's rows.
    ``folder`` is relative to the configs folder; ``stems`` lists the files (``None``: every
    ``folder/pattern``, globbed when the plan is made, so new files are picked up). Each file
    runs over ``seeds`` into ``results/mc/<name>/<stem>/`` with ``overrides`` (then
    ``metrics.t_start``). ``single_seed``: also run each file once at that seed into
    ``results/<name>_<stem>/`` (the report draws Figs 4-13 for the group from those).
    ``requires``: a package the group needs; absent, the group is skipped (rows "skipped (do-mpc
    not installed)", :func:`rovtrack.study.montecarlo.missing_row`).
    """

    name: str
    label: str
    folder: str
    description: str
    pattern: str = "*.yaml"
    stems: tuple[str, ...] | None = None
    overrides: tuple[str, ...] = ()
    seeds: tuple[int, ...] = MC_SEEDS
    oracle: bool = False
    single_seed: int | None = None
    #: an optional package the group's controller needs (``do_mpc``): without it the group has
    #: no files to run and its rows say "skipped (do-mpc not installed)"
    requires: str | None = None


#: the dompc group's files: every peers file but the noisy sines (see the group)
DOMPC_STEMS = tuple(f"dompc_{s}" for s in PAPER_SCENARIOS if s.startswith("spiral") or s.endswith("_clean"))

#: the rows of the side-by-side tables, in order (after the paper's own number). A new group
#: (e.g. the peers of configs/peers/) is one entry here.
MC_GROUPS: tuple[Group, ...] = (
    Group("literal", "literal", ".", "the paper's MPC + ESKF, literal settings (noisy: n(k) in the MPC cost)",
          stems=PAPER_SCENARIOS),
    Group("honest", "honest", ".", "literal, without n(k) in the MPC cost (mpc.noise_in_cost=false)",
          stems=tuple(s for s in PAPER_SCENARIOS if not s.endswith("_clean")),
          overrides=HONEST_OVERRIDES),
    Group("tuned", "tuned", "tuned", "the paper's MPC + ESKF, tuned (configs/tuned/, docs/tuned.md)"),
    Group("improved", "improved", "improved",
          "ltv_mpc + ekf (clean) or mhe (noisy) (configs/improved/, docs/improved.md)",
          single_seed=MC_SEEDS[0]),
    Group("oracle", "ideal estimator", "improved/oracle",
          "ltv_mpc with the ideal estimator (configs/improved/oracle/): an oracle, not a result",
          oracle=True),
    Group("pid", "pid", "peers", "computed-torque PID with the improved files' estimators and bounds "
          "(configs/peers/pid_*, docs/peers.md)", pattern="pid_*.yaml"),
    # 9 of the 12 files, the 20 reporting seeds (docs/peers.md "Cost of the dompc Monte Carlo"):
    # not the noisy sines, which every controller fails on the literal plant and where dompc
    # costs ~3.5 min a seed (IPOPT fails most steps, seed 100 diverged); the 180 runs add ~42 min
    # to `make reproduce` on 2 cores, only where do-mpc is installed (a fresh clone's is not)
    Group("dompc", "dompc", "peers", "do-mpc's NMPC (IPOPT, the plant's RK4 step, ltv_mpc's cost and "
          "bounds; configs/peers/dompc_*, docs/peers.md): the clean files and the noisy spirals "
          "(a step costs ~100x ltv_mpc's); skipped where do-mpc is not installed (pip install -e '.[dompc]')",
          stems=DOMPC_STEMS, requires="do_mpc"),
)

# --------------------------------------------------------------------------------------
# the world examples of `make reproduce` (configs/examples/: missions, thrusters, faults,
# vehicles; report section "Missions, thrusters, faults and vehicles")
# --------------------------------------------------------------------------------------
#: every ``configs/examples/*.yaml``, globbed when the plan is made, once each at its own seed
#: into ``results/examples_<stem>/`` (``seeds`` unused: no Monte Carlo)
EXAMPLES = Group("examples", "examples", "examples",
                 "the world examples (configs/examples/: missions, thrusters, faults, vehicles)", seeds=())
#: the run each example is drawn and compared beside (results folder names): the thruster loss
#: known to the controller beside the unknown one, the model mismatch beside the improved clean
#: spiral it extends (``improved_spiral_none_clean``, a single run of the improved group)
EXAMPLE_BASES = {
    "thruster_loss_known": f"{EXAMPLES.name}_thruster_loss",
    "model_mismatch": "improved_spiral_none_clean",
}
