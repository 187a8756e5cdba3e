"""The sentences of report.md, generated from the runs the report has loaded.

Every measured number in the prose (errors, divergence times, what the estimator does,
feasibility ratios) is computed from the runs' logs, metrics and the feasibility check, and
every setting it quotes (bounds, weights, noise, durations, seeds) is read from the
configuration stored in the runs' ``log.h5``; the paper's own numbers come from
:mod:`rovtrack.study.catalogue`. A statement that holds only for some results (a run
diverged, a reference is infeasible, the estimate drifts away) is written only when the data
shows it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rovtrack._types import Array
from rovtrack.config import Scenario
from rovtrack.model.vehicle import RovModel
from rovtrack.sim.metrics import ATTITUDE_LOST_RAD
from rovtrack.study import feasibility
from rovtrack.study.catalogue import CURRENT_LABEL, PAPER_TRANSIENT, TRAJECTORIES, TRAJECTORY_EQ
from rovtrack.study.figures import ESKF_RUNS, FIGURES
from rovtrack.study.loading import TUNED_WINDOW, Run, estimate_errors, expected_tuned_runs
from rovtrack.study.tables import Case, fmt, markdown_table, reference_scenario

#: ours / paper above which the summary explains why the literal settings miss the paper
FAR_FROM_PAPER = 10.0
#: position estimation error [m] from which the ESKF paragraph counts the estimate as off
ESTIMATE_OFF = 1.0


# --------------------------------------------------------------------------------------
# numbers in prose
# --------------------------------------------------------------------------------------
def _num(x: float) -> str:
    """A setting or a quantity derived from one, two significant digits: 300, 0.04, 9e-4, 2.4e4."""
    x = float(f"{x:.2g}")
    if x == 0 or 1e-3 <= abs(x) < 1e4:
        return f"{x:g}"
    mant, exp = f"{x:.1e}".split("e")
    return f"{mant.rstrip('0').rstrip('.')}e{int(exp)}"


def _spread(
    values: Iterable[float], show: str | Callable[[float], str] = ".3g", unit: str = "", sep: str = " – ",
) -> str:
    """``lo – hi`` of the smallest and the largest of ``values`` (one value if they print alike);
    ``show`` is a format spec or a function."""
    v = [float(x) for x in values if math.isfinite(x)] or [math.nan]
    f: Callable[[float], str] = show if callable(show) else (lambda x: format(x, show))
    a, b = f(min(v)), f(max(v))
    return f"{a}{unit}" if a == b else f"{a}{sep}{b}{unit}"


def _range(values: Iterable[float], show: Callable[[float], str] = _num) -> str:
    """``lo-hi`` of settings (``9e-4``, ``0.04-0.16``)."""
    return _spread(values, show, sep="-")


def _vec(v: Iterable[float]) -> str:
    return "[" + ", ".join(f"{x:g}" for x in v) + "]"


def _scenarios(runs: dict[str, Run], trajectory: str | None = None) -> list[tuple[str, Scenario]]:
    """(run name, stored configuration) of the runs (of ``trajectory``) that have one."""
    return [(n, r.scenario) for n, r in runs.items() if r.scenario is not None
            and (trajectory is None or n.removeprefix("tuned_").startswith(trajectory + "_"))]


def heading(trajectory: str, runs: dict[str, Run]) -> str:
    """``spiral (eq 80, 0 <= t < 200 s)``: the paper's equation, the runs' duration."""
    durations = [s.sim.duration for _, s in _scenarios(runs, trajectory)]
    when = f", 0 <= t < {_spread(durations, 'g')} s" if durations else ""
    return f"{trajectory} (eq {TRAJECTORY_EQ[trajectory]}{when})"


def _initial_offset(s: Scenario) -> Array:
    """``|p(0) - p_d(0)|`` per axis x, y, z [m]."""
    return np.abs(np.asarray(s.initial.eta[:3]) - s.trajectory.pose(np.zeros(1))[0, :3])


def _least_transient(s: Scenario, offset: float) -> tuple[float, float, float, str]:
    """A lower bound on the time [s] to move ``offset`` metres along one axis from rest: the
    force grows by at most ``h_max`` per step (at most ``h_max (k + 1)`` in step k), the
    lightest translational mass, no drag and no stopping. Returns (time, h, mass, axis)."""
    masses = np.diag(RovModel(s.vehicle).M)[:3]
    i = int(np.argmin(masses))
    h = float(np.max(s.mpc.bounds()[1][:3]))
    m, dt = float(masses[i]), s.sim.dt
    if offset <= 0 or not math.isfinite(h):
        return 0.0, h, m, ("surge", "sway", "heave")[i]
    # x(t) <= h/m (t^3 / (6 dt) + t^2 / 2): the smallest positive root of x(t) = offset
    roots = np.roots([h / (6 * m * dt), h / (2 * m), 0.0, -offset])
    t = min(r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0)
    return t, h, m, ("surge", "sway", "heave")[i]


def _noise_variances(s: Scenario) -> Array:
    """The measurement noise variances ``F_i^2`` of the noisy outputs."""
    F = np.asarray(s.noise.F)
    return F[F > 0] ** 2


def _eskf(runs: dict[str, Run], noisy: bool) -> Scenario | None:
    """The stored configuration of a (noisy) run estimated by the ESKF."""
    return next((s for n, s in _scenarios(runs) if s.estimator.kind == "eskf"
                 and (not noisy or (not n.endswith("_clean") and len(_noise_variances(s))))), None)


# --------------------------------------------------------------------------------------
# the paper section of report.md
# --------------------------------------------------------------------------------------
def summary_lines(tables: dict[str, pd.DataFrame]) -> list[str]:
    lines = []
    for traj, df in tables.items():
        ok = df[df.status == "ok"]
        if ok.empty:
            continue
        clean = ok[ok.noise == "without"]
        noisy = ok[ok.noise == "with"]
        if not clean.empty:
            lines.append(
                f"- **{traj}, without noise**: err_mean "
                f"{_spread((clean.err_mean_m.min(), clean.err_mean_m.max()), unit=' m')} against the "
                f"paper's {_spread((clean.paper_average_m.min(), clean.paper_average_m.max()), 'g', ' m')}"
                f" (ours / paper: {_spread((clean.ratio_mean.min(), clean.ratio_mean.max()))}); "
                f"{int(clean.diverged.sum())} of {len(clean)} runs diverged."
            )
        if not noisy.empty:
            div = noisy[noisy.diverged]
            when = sorted({f"{v:g}" for v in div.diverged_time_s})
            lines.append(
                f"- **{traj}, with noise**: {len(div)} of {len(noisy)} runs diverged"
                + (f" (at t = {', '.join(when)} s)" if when else "")
                + "; err_mean over what exists "
                f"{_spread((noisy.err_mean_m.min(), noisy.err_mean_m.max()), unit=' m')} against the "
                f"paper's {_spread((noisy.paper_average_m.min(), noisy.paper_average_m.max()), 'g', ' m')}."
            )
    return lines


def why(runs: dict[str, Run], tables: dict[str, pd.DataFrame], cases: list[Case]) -> str:
    """What shapes the literal runs' numbers (PAPER_NOTES 6-8, 12, 19, 20), as these runs show."""
    ok = pd.concat(tables.values())
    ok = ok[ok.status == "ok"]
    far = bool((ok.ratio_mean > FAR_FROM_PAPER).any())
    parts: list[str] = []
    s = next((sc for _, sc in _scenarios(runs)), None)
    clean = ok[ok.noise == "without"]
    if s is not None:
        qy, qu = np.asarray(s.mpc.Q_y), np.asarray(s.mpc.Q_u)
        if np.array_equal(qy, qu):
            same = "I" if np.all(qy == 1) else f"diag{_vec(qy)}"
            text = f"with `Q_y = Q_u = {same}` a 1 m error costs as much as a 1 N increment"
        else:
            text = f"with `Q_y = {_vec(qy)}`, `Q_u = {_vec(qu)}`"
        if not clean.empty:
            moves = ", so the controller barely moves and" if clean.ratio_mean.min() > FAR_FROM_PAPER else ";"
            start = {n: float(np.linalg.norm(_initial_offset(sc))) for n, sc in _scenarios(runs)}
            grows = all(start.get(str(n), math.inf) < e  # beyond the initial offset
                        for n, e in zip(clean.scenario, clean.err_max_m, strict=True))
            text += (f"{moves} the error norm of the runs without noise {'grows to' if grows else 'reaches'} "
                     f"{_spread((clean.err_max_m.min(), clean.err_max_m.max()), unit=' m')}")
        parts.append(text + " (note 12)")
    if cases:
        by_traj: dict[str, list[bool]] = {}
        for traj, _label, _c, fr in cases:
            by_traj.setdefault(traj, []).append(fr.feasible)
        bound = "within `|h| <= h_max`"
        infeasible = [
            f"the {traj} is not trackable {'at all ' if not any(f) else ''}{bound}"
            + ("" if not any(f) else f" in {f.count(False)} of {len(f)} current cases")
            for traj, f in by_traj.items() if not all(f)
        ]
        parts.append(" and ".join(infeasible) if infeasible else f"every reference is trackable {bound}")
        parts[-1] += " (feasibility check below, note 20)"
    slow: dict[tuple[str, str, str, str, str, str], list[str]] = {}  # trajectories by sentence
    for traj in TRAJECTORIES:
        sc = next((x for _, x in _scenarios(runs, traj)), None)
        if sc is None:
            continue
        d = float(np.max(_initial_offset(sc)))  # the largest offset along one axis
        t_min, h, m, axis = _least_transient(sc, d)
        if t_min > PAPER_TRANSIENT:
            key = (f"{d:.2g}", f"{h:g}", f"{round(m, -2):,.0f}", axis, f"{sc.sim.dt:g}", f"{t_min:.2g}")
            slow.setdefault(key, []).append(traj)
    for (d_, h_, m_, axis, dt_, t_), trajs in slow.items():
        which = "" if len(slow) == 1 else f" ({', '.join(trajs)})"
        parts.append(
            f"a {d_} m initial offset{which} cannot be removed in {PAPER_TRANSIENT:g} s with {h_} N "
            f"per step against about {m_} kg of {axis} mass (no force growing by at most {h_} N "
            f"per {dt_} s step from rest covers it in less than {t_} s, note 19)"
        )
    lead = ("Why the literal settings do not give the paper's numbers (PAPER_NOTES): " if far
            else "What the literal settings imply (PAPER_NOTES): ")
    out = lead + "; ".join(parts) + "." if parts else ""
    noisy = ok[ok.noise == "with"]
    n_div = int(noisy.diverged.sum())
    if n_div:
        which = "The noisy runs end" if n_div == len(noisy) else f"{n_div} of {len(noisy)} noisy runs end"
        out += f" {which} where the run is declared diverged; the logged reason is below"
        e = _eskf(runs, noisy=True)
        if e is not None and e.estimator.kind == "eskf":
            est = e.estimator
            F, R0 = np.asarray(e.noise.F), np.asarray(est.R0)
            ratio = F[F > 0] ** 2 / R0[F > 0]
            below = f"`R0` is {_range(ratio, lambda v: f'{v:.0f}')}x below" if ratio.min() > 1 else (
                f"`R0` is {_range(1 / ratio)}x")
            out += (f" (PAPER_NOTES 6-8 discuss the ESKF's weights: `theta0 = {_num(est.theta0)}` "
                    f"inflates the disturbance process noise {_num((1 + est.theta0) / est.theta0)}-fold, "
                    f"{below} the simulated noise variance)")
        out += "."
    return out.strip()


def divergence_lines(runs: dict[str, Run]) -> list[str]:
    reasons: dict[str, list[str]] = {}
    for n, r in runs.items():
        if r.diverged:
            why = r.log.diverged_reason if r.log is not None else "reason not logged"
            reasons.setdefault(why, []).append(n)
    return [
        f"- {len(ns)} run(s) ended with *{why}*: " + ", ".join(f"`{n}`" for n in ns) + "."
        for why, ns in reasons.items()
    ]


def honest_lines(tables: dict[str, pd.DataFrame]) -> list[str]:
    out = []
    for traj, df in tables.items():
        lit = df[(df.noise == "with") & (df.variant == "literal") & (df.status == "ok")]
        hon = df[(df.noise == "with") & (df.variant == "honest") & (df.status == "ok")]
        pairs = lit.merge(hon, on="current", suffixes=("_lit", "_hon"))
        if pairs.empty:
            continue
        rel = (pairs.err_mean_m_hon / pairs.err_mean_m_lit - 1) * 100
        rel_rms = (pairs.rms_axis_mean_m_hon / pairs.rms_axis_mean_m_lit - 1) * 100
        t_lit = pairs.diverged_time_s_lit.fillna(-1.0)
        t_hon = pairs.diverged_time_s_hon.fillna(-1.0)
        differ = pairs[(pairs.diverged_lit != pairs.diverged_hon) | (t_lit != t_hon)]
        if differ.empty:
            div = "every run diverges (or not) at the same time."
        else:
            div = "divergence differs: " + ", ".join(
                f"{CURRENT_LABEL.get(str(r.current), str(r.current))} at t = "
                f"{fmt(r.diverged_time_s_lit)} s with the term, "
                f"{fmt(r.diverged_time_s_hon)} s without" for r in differ.itertuples()
            ) + "."
        out.append(
            f"- {traj}: without the oracle noise term in the MPC cost (`*_honest`), err_mean "
            f"changes by {rel.min():+.1f}% to {rel.max():+.1f}% and rms_axis_mean by "
            f"{rel_rms.min():+.1f}% to {rel_rms.max():+.1f}%; " + div
        )
    return out


def window_text(runs: dict[str, Run], tables: dict[str, pd.DataFrame]) -> str:
    """The "Window" point of "What is compared", with the runs' window and divergence times."""
    ok = pd.concat(tables.values())
    ok = ok[ok.status == "ok"]
    starts = sorted({float(v) for v in ok.window_start_s if math.isfinite(v)})
    here = ""
    if starts == [0.0]:
        here = " (0 s here: the whole run, including the initial transient)"
    elif starts:
        here = f" ({_spread(starts, 'g')} s here)"
    div = ok[ok.diverged].diverged_time_s
    before = ""
    if len(div):
        before = f" (here the first {_spread(div, 'g')} s"
        transients = [_least_transient(s, float(np.max(_initial_offset(s))))[0] for _, s in _scenarios(runs)]
        if transients and div.max() < min(transients):  # before any controller can remove the offset
            before += ": mostly the initial transient"
        before += ")"
    return (
        f"- Window: `t >= metrics.t_start`{here} up to the last state; the paper's window is "
        "unclear (note 18). For a diverged run the metrics are over the states before the "
        f"divergence only{before}, so they are not comparable with a full run's: read them "
        "with the divergence time. Ratio = ours / paper.\n"
    )


def eskf_text(runs: dict[str, Run]) -> str:
    """What the literal ESKF does in the runs of its figure, measured from their logs."""
    drawn = [r for n in ESKF_RUNS if (r := runs.get(n)) is not None and r.log is not None and r.log.n]
    e = _eskf({r.name: r for r in drawn}, noisy=True)
    if not drawn or e is None or e.estimator.kind != "eskf":
        return ""
    est = e.estimator
    q = np.diag(est.process_covariance())[12:15]
    peaks, t_peaks, d_max, zero, t_off, e_last, t_last = [], [], 0.0, False, [], [], []
    for r in drawn:
        assert r.log is not None
        t, d_est, d_true, e_pos = estimate_errors(r.log)
        if np.isfinite(d_est).any():
            k = int(np.nanargmax(d_est))
            peaks.append(d_est[k])
            t_peaks.append(t[k])
        d_max = max(d_max, float(np.max(d_true)))
        zero |= bool(np.all(d_true == 0))
        ok = np.flatnonzero(np.isfinite(e_pos))
        if ok.size:
            e_last.append(e_pos[ok[-1]])
            t_last.append(t[ok[-1]])
        below = np.flatnonzero(~(e_pos > ESTIMATE_OFF))  # NaN counts as not off
        if below.size and below[-1] + 1 < len(e_pos):
            t_off.append(t[below[-1] + 1])
    all_div = all(r.diverged for r in drawn)
    text = (
        f"What the literal ESKF does{' before the end' if all_div else ''} (noisy spiral, honest "
        f"controller): with `R0 = {_range(est.R0)}` against noise variances of "
        f"{_range(_noise_variances(e))} and a process variance of {_range(q)} per step on the "
        "current, the current estimate (left) "
    )
    text += (f"peaks at {_spread(peaks, '.2g', ' m/s')} (t = {_spread(t_peaks, 'g')} s) while" if peaks
             else "is never finite;")
    text += (f" the true current is at most {d_max:.2g} m/s"
             + (" (zero, not drawn on the log scale, without current)" if zero else ""))
    if e_last:
        text += "; `A(k)` is built from the estimate, and the position estimate (right) "
        if len(t_off) == len(drawn):
            text += (f"drifts away from the vehicle: more than {ESTIMATE_OFF:g} m off from t = "
                     f"{_spread(t_off, 'g')} s on, {_spread(e_last, _num, ' m')} off at t = "
                     f"{_spread(t_last, 'g')} s")
        else:
            text += f"ends {_spread(e_last, _num, ' m')} off the vehicle (t = {_spread(t_last, 'g')} s)"
    if any(r.diverged for r in drawn):
        text += "; the run is declared diverged once it is more than `sim.divergence_error` off"
    return text + " (PAPER_NOTES 8).\n"


def feasibility_intro(runs: dict[str, Run], cases: list[Case], configs: Path | None) -> str:
    s = reference_scenario(runs, cases[0][0], configs)
    # the paper's references (sine, spiral) hold a constant attitude; another kind says its own
    attitude = getattr(s.trajectory, "attitude", None) if s is not None else [0.0, 0.0, 0.0]
    att = ("the reference's own attitude" if attitude is None
           else "zero attitude" if not any(attitude) else f"attitude {_vec(attitude)}")
    restoring = "R = 0" if s is None or not s.restoring_on else "with the restoring forces g(eta)"
    dt = _spread([fr.t[1] - fr.t[0] for *_, fr in cases if len(fr.t) > 1], "g")
    return (
        f"Inverse dynamics along each reference (`{feasibility.__name__.replace('.', '/')}.py`): "
        "the force `tau_d = M nu_d_dot + C(nu_r) nu_r + D(nu_r) nu_r` "
        f"({att}, {restoring}, Table 1) a vehicle exactly on the reference needs, its largest "
        f"change per {dt} s step against the increment bound `h_max` (change / bound > 1: no "
        "controller within the bounds can follow the reference on that axis), and how many steps "
        "it takes to build `tau_d(0)` from rest.\n"
    )


def choices(runs: dict[str, Run], paper_md: str) -> str:
    """The interpretation choices behind these runs, with their values as run."""
    s = next((r.scenario for r in runs.values() if r.scenario is not None), None)
    noisy = next((r.scenario for n, r in runs.items()
                  if r.scenario is not None and not n.endswith("_clean")), None)
    rnd = next((r.scenario for n, r in runs.items()
                if r.scenario is not None and "_random" in n), None)

    def val(sc: Scenario | None, path: str) -> str:
        if sc is None:
            return "(no run)"
        node: Any = sc
        for part in path.split("."):
            node = getattr(node, part, None)
        if isinstance(node, list | tuple):
            return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in node) + "]"
        return str(getattr(node, "value", node))

    thrust = [f for f in FIGURES if f.kind == "thrust"]
    rows = [
        ["Table 2's RMS below its average: which definitions are compared", "(report)",
         "err_mean vs 'average', rms_axis_mean vs 'RMS'; err_rms shown", "18"],
        ["Metrics window ('after 5 minutes' / 'in about 5 seconds')", "metrics.t_start",
         val(s, "metrics.t_start") + " s", "18"],
        ["Realised noise n(k) in the MPC cost (eqs 60-72)", "mpc.noise_in_cost",
         f"{val(noisy, 'mpc.noise_in_cost')} in the literal noisy runs, False in *_honest", "11"],
        ["Literal weights Q_y, Q_u", "mpc.Q_y, mpc.Q_u",
         f"{val(s, 'mpc.Q_y')}, {val(s, 'mpc.Q_u')}", "12"],
        ["Increment bounds only (no absolute thrust limit)", "mpc.h_max",
         val(s, "mpc.h_max"), "13, 19, 20"],
        ["F(k) printed with 7 entries", "noise.F", val(noisy, "noise.F"), "15"],
        ["Random current drawn once per run or every step", "current.resample",
         val(rnd, "current.resample"), "16"],
        ["Truth plant integrator (controller model: Euler, eq 21)",
         "plant.integrator, plant.substeps",
         f"{val(s, 'plant.integrator')}, {val(s, 'plant.substeps')}", "4"],
        ["M dV/dt (paper) or M dV_r/dt (Fossen)", "plant.dynamics", val(s, "plant.dynamics"), "2"],
        ["Restoring forces (eq 17 says R = 0; Table 1 has z_b)", "plant.restoring",
         val(s, "plant.restoring"), "3"],
        ["Desired attitude never given", "trajectory.attitude", val(s, "trajectory.attitude"), "10"],
        ["ESKF weights R0, theta0, q_k", "estimator.R0, estimator.theta0, estimator.q_k",
         f"{val(s, 'estimator.R0')}, {val(s, 'estimator.theta0')}, {val(s, 'estimator.q_k')}",
         "6-8"],
        ["Initial estimate (not given)", "estimator.x0", val(s, "estimator.x0"), "7"],
        [", ".join(f"Fig {f.number} ({f.trajectory} thrust) from the runs {'with' if f.noisy else 'without'}"
                   " noise" for f in thrust), "(report)", "as the captions say", "–"],
    ]
    table = markdown_table(["choice", "config field", "value in these runs", "PAPER_NOTES"], rows)
    return (
        f"Every choice, why it was taken and how to change it: [docs/paper.md]({paper_md}), "
        "reproduced in full below. The ones that shape these numbers, with the values the runs "
        "used (read from the resolved configuration stored in each `log.h5`):\n\n" + table
        + "\n\n" + _all_decisions()
    )


def _all_decisions() -> str:
    """Every decision of docs/paper.md (its sections from "Model" on, headings demoted)."""
    path = Path(__file__).resolve().parents[2] / "docs" / "paper.md"
    try:
        text = path.read_text()
    except OSError:
        return "(docs/paper.md is not beside this installation: see the source repository)"
    start = text.find("\n## ")
    body = text[start + 1:] if start >= 0 else text
    body = "\n".join("###" + line[2:] if line.startswith("## ") else line for line in body.splitlines())
    return "### Every decision, from docs/paper.md\n\n" + body.strip()




def tuned_intro(
    tuned: dict[str, Run], runs: dict[str, Run], dfs: dict[str, pd.DataFrame], tuned_doc: str,
) -> list[str]:
    """The two paragraphs opening the tuned section: what the tuned runs are, how they are read."""
    n_div = sum(r.diverged for r in tuned.values())
    scen = _scenarios(tuned)
    seeds = sorted({s.seed for _, s in scen})
    seed = f"; seed {', '.join(map(str, seeds))} only" if len(seeds) == 1 else (
        f"; seeds {', '.join(map(str, seeds))}" if seeds else "")
    in_cost = [n for n, s in scen if s.mpc.noise_in_cost]
    cost = ("no tuned run puts the realised noise in the MPC cost (`mpc.noise_in_cost: false`)"
            if not in_cost else f"{', '.join(f'`{n}`' for n in in_cost)} put the realised noise in "
            "the MPC cost (`mpc.noise_in_cost: true`)")
    what = (
        "**These runs do not use the paper's settings.** `configs/tuned/<stem>.yaml` "
        "(`provenance.label: tuned`, run as `tuned_<stem>`) extend the literal scenario and "
        "change the MPC weights and horizon, the ESKF's noise model and linearisation and, for "
        "the sine, the increment bounds (each scenario's `provenance.changes` is listed under "
        "its table; the reasons and a three-seed study are in "
        f"[docs/tuned.md]({tuned_doc})). Plant, vehicle, references, initial states, currents "
        f"and measurement noise are the paper's, and {cost}. They show what the method gives "
        f"once tuned, not what the paper's settings give{seed}.\n"
    )
    offsets = {}
    for traj in ("spiral", "sine"):
        sc = next((s for _, s in [*_scenarios(tuned, traj), *_scenarios(runs, traj)]), None)
        if sc is not None:
            offsets[traj] = float(np.linalg.norm(_initial_offset(sc)))
    offset = (", including the " + " and the ".join(f"{t}'s {d:.2g} m" for t, d in offsets.items())
              + " initial offset") if offsets else ""
    ok = pd.concat(dfs.values())
    ok = ok[(ok.status == "ok") & ~ok.diverged & ~ok.attitude_lost & np.isfinite(ok.att_err_max_30_rad)]
    others = f" (the other runs stay at or below {ok.att_err_max_30_rad.max():.2g} rad)" if len(ok) else ""
    how = (
        f"{len(tuned)} of {len(expected_tuned_runs())} tuned runs found, {n_div} diverged. "
        "Metrics from each `log.h5` with `rovtrack.sim.metrics.compute(log, t_start)`: over the "
        f"whole run (t ≥ 0, the window of the paper tables above{offset}) and after the "
        f"transient (t ≥ {TUNED_WINDOW:g} s). *literal err_mean* "
        "is the paper-settings run of the same scenario (noisy: with n(k) in the MPC cost), "
        "over its own window, up to its divergence. *attitude lost*: not flagged as "
        f"diverged but the attitude error exceeds {ATTITUDE_LOST_RAD:g} rad at some instant "
        f"of t ≥ {TUNED_WINDOW:g} s (the metric `attitude_lost`){others}: the vehicle tumbles. "
        "Metres unless stated.\n"
    )
    return [what, how]
