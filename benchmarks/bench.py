"""rovtrack speed benchmarks: ``make bench`` (or ``python benchmarks/bench.py``).

Everything is measured in this one process run, on this machine, and printed as one table
with ratios (see benchmarks/README.md for what each row measures). Numbers never go into
tests: tests check correctness, this script checks speed.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import datetime as dt
import json
import math
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_info, threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rovtrack import __version__  # noqa: E402
from rovtrack.config import Scenario, load_scenario  # noqa: E402
from rovtrack.control.base import Command  # noqa: E402
from rovtrack.control.mpc.common import AUTO_SPARSE_HORIZON, Formulation  # noqa: E402
from rovtrack.control.mpc.condensed import CondensedMpc  # noqa: E402
from rovtrack.control.mpc.sparse import SparseMpc  # noqa: E402
from rovtrack.model.discrete import DiscreteModel  # noqa: E402
from rovtrack.model.setup import Oracle, Setup, wants_oracle  # noqa: E402
from rovtrack.sim.loop import ClosedLoop, build, run  # noqa: E402

SPIRAL = ROOT / "configs" / "spiral_random_clean.yaml"

# targets of issue 4
T_STEP_MEDIAN, T_STEP_P95 = 250e-6, 400e-6
T_RUN = 0.25
T_N100 = 5e-3
DOMPC_RATIO = 30.0
# target of issue 11: the Monte Carlo runs on 2 workers vs 1 process
T_SCALE_2 = 1.6


# --------------------------------------------------------------------------- helpers
def us(t: float) -> str:
    return f"{t * 1e6:,.0f} us"


def ms(t: float) -> str:
    return f"{t * 1e3:,.2f} ms"


def p95(v: list[float]) -> float:
    return float(np.percentile(v, 95))


@dataclass
class Row:
    section: str
    item: str
    value: str
    ratio: str = ""
    note: str = ""


@dataclass
class Report:
    rows: list[Row] = field(default_factory=list)

    def add(self, *a: str) -> None:
        self.rows.append(Row(*a))
        r = self.rows[-1]
        print(f"  {r.item:<46} {r.value:>14}  {r.ratio:<26} {r.note}", flush=True)

    def markdown(self) -> str:
        out = ["| benchmark | measured | ratio | note |", "|---|---|---|---|"]
        section = ""
        for r in self.rows:
            name = r.item if r.section == section else f"**{r.section}**: {r.item}"
            section = r.section
            out.append(f"| {name} | {r.value} | {r.ratio} | {r.note} |")
        return "\n".join(out)


def check(ok: bool) -> str:
    return "meets target" if ok else "MISSES target"


def scenario(*sets: str) -> Scenario:
    return load_scenario(SPIRAL, list(sets))


# --------------------------------------------------------------------------- 1. control step
def _start(loop: ClosedLoop) -> tuple[Oracle, Setup]:
    """What ``run_loop`` does before step 0: the oracle, the setups, ``controller.reset``;
    returns the oracle and the estimator's setup (its ``reset`` is step 0)."""
    oracle = Oracle(loop.setup.dims)
    truth = dataclasses.replace(loop.setup, oracle=oracle)
    loop.controller.reset(truth if wants_oracle(loop.controller) else loop.setup)
    return oracle, truth if wants_oracle(loop.estimator) else loop.setup


def _interface_run(s: Scenario, parts: dict[str, list[float]]) -> np.ndarray:
    """One closed-loop run with the loop's own calls, ``estimator.make_step`` +
    ``controller.make_step`` + ``allocator.allocate``, timed (the plant, the oracle and the
    measurement untimed; step 0, the estimator's ``reset``, not counted). Returns tau (n, 6)."""
    pc = time.perf_counter
    loop = build(s)
    oracle, e_setup = _start(loop)
    est, ctrl, alloc = loop.estimator, loop.controller, loop.allocator
    n, dt, preview = s.sim.n_steps, s.sim.dt, ctrl.preview
    x, tau_prev = loop.setup.x0.copy(), np.zeros(loop.setup.dims.n_tau)
    taus = np.empty((n, loop.setup.dims.n_tau))
    for k in range(n):
        oracle.x[...] = x
        oracle.current_body[...] = loop.model.nu_c_body(x[:6], loop.current[k])
        np.multiply(loop.sensor.F, loop.noise[k], out=oracle.noise)
        y = loop.sensor.measure(x, loop.noise[k])
        t0 = pc()
        e = est.reset(e_setup, y) if k == 0 else est.make_step(k * dt, y, tau_prev)
        t1 = pc()
        out = ctrl.make_step(k * dt, e, loop.ref[k + 1 : k + 1 + preview], tau_prev)
        t2 = pc()
        cmd = out if isinstance(out, Command) else Command(np.asarray(out, dtype=np.float64))
        F_p = alloc.allocate(cmd.tau)
        t3 = pc()
        if k > 0:
            parts["total"].append(t3 - t0)
            parts["eskf"].append(t1 - t0)
            parts["mpc"].append(t2 - t1)
            parts["alloc"].append(t3 - t2)
            parts["total_no_alloc"].append(t2 - t0)
            # qp_iterations == 0: the unconstrained minimiser was feasible, piqp not called
            called = cmd.info.get("qp_iterations", 0) > 0
            parts["piqp"].append(cmd.info.get("qp_time", 0.0) if called else 0.0)
            parts["piqp_calls"].append(float(called))
        taus[k] = tau_prev = cmd.tau
        x = loop.plant.step(x, alloc.generalised_force(F_p), loop.current[k])
    return taus


def _parts_run(s: Scenario, parts: dict[str, list[float]]) -> np.ndarray:
    """The same run with the two components' insides called one by one (the paper's ESKF
    and MPC: ``EskfEstimator._model`` / ``.filter``, ``IncrementMpc._model`` / ``._qp``), a
    timer around each part. Returns tau (n, 6), to check it is the run of the interface."""
    pc = time.perf_counter
    loop = build(s)
    oracle, e_setup = _start(loop)
    est, ctrl, alloc = loop.estimator, loop.controller, loop.allocator
    n, preview = s.sim.n_steps, ctrl.preview
    x, tau_prev = loop.setup.x0.copy(), np.zeros(loop.setup.dims.n_tau)
    taus = np.empty((n, loop.setup.dims.n_tau))
    truth = ctrl._truth  # the bench breaks the step down
    for k in range(n):
        np.multiply(loop.sensor.F, loop.noise[k], out=oracle.noise)
        y = loop.sensor.measure(x, loop.noise[k])
        if k == 0:
            est.reset(e_setup, y)
        f, em = est.filter, est._model
        t0 = pc()
        if k > 0:  # EskfEstimator.make_step
            em.update(f.x_hat, f.d_hat)  # eqs 24-26 at z(k-1|k-2)
            t1 = pc()
            f.update(est._y, tau_prev, em)  # eqs 29-32
            est._y[...] = y
        else:
            t1 = t0
        t2 = pc()
        xh, dh = f.x_hat, f.d_hat
        ctrl._model.update(xh, dh)  # IncrementMpc.make_step
        t3 = pc()
        qp = ctrl._qp.build_qp(ctrl._model, xh, dh, tau_prev, loop.ref[k + 1 : k + 1 + preview],
                               None if truth is None else truth.noise)
        t4 = pc()
        res = ctrl._qp.solve_qp(*qp)
        t5 = pc()
        if k > 0:
            for name, a, b in (("eskf_model", t0, t1), ("eskf_filter", t1, t2), ("model", t2, t3),
                               ("build", t3, t4), ("solve", t4, t5), ("eskf_parts", t0, t2),
                               ("mpc_parts", t2, t5)):
                parts[name].append(b - a)
        taus[k] = tau_prev = tau_prev + res.h  # eq 74
        F_p = alloc.allocate(tau_prev)
        x = loop.plant.step(x, alloc.generalised_force(F_p), loop.current[k])
    return taus


PARTS = ("total", "eskf", "mpc", "alloc", "total_no_alloc", "piqp", "piqp_calls",
         "eskf_model", "eskf_filter", "model", "build", "solve", "eskf_parts", "mpc_parts")


def control_step(s: Scenario, repeats: int) -> dict[str, list[float]]:
    """Per-part wall times of the control step over ``repeats`` pairs of closed-loop runs of
    ``s`` (steps 1 .. n-1): ``total``, ``eskf``, ``mpc``, ``alloc`` from the real interface
    calls (as ``sim.loop._step`` makes them), ``eskf_model``, ``eskf_filter``, ``model``,
    ``build``, ``solve`` from a second run calling the components' insides (the same
    trajectory, checked)."""
    if s.controller.kind != "mpc" or s.estimator.kind != "eskf":
        raise ValueError("the control-step benchmark breaks down the paper's MPC and ESKF only")
    parts: dict[str, list[float]] = {k: [] for k in PARTS}
    for _ in range(repeats):
        a, b = _interface_run(s, parts), _parts_run(s, parts)
        if not np.array_equal(a, b):
            raise RuntimeError("the step broken into parts no longer gives the interface's tau: "
                               "update benchmarks/bench.py to the components' insides")
    return parts


def bench_control_step(rep: Report, repeats: int) -> dict[str, float]:
    print(f"\n[1] control step, N = 10, spiral_random_clean (399 steps x {repeats} runs)")
    out: dict[str, float] = {}
    variants = (
        ("control step N=10 (1 BLAS thread)", ()),
        ("control step N=10, piqp at every step (mpc.unconstrained_first=false)",
         ("mpc.unconstrained_first=false",)),
        ("control step N=10, Q_u = 1e-6 I (bounds active on many steps)", ("mpc.Q_u=1e-6",)),
    )
    labels = {
        "eskf": "estimator.make_step (ESKF incl. its model)",
        "eskf_model": "  ESKF's model A, B, E (eqs 24-26)",
        "eskf_filter": "  ESKF update (eqs 29-32)",
        "mpc": "controller.make_step (MPC)",
        "model": "  MPC's model A, B, E (eqs 24-26)",
        "build": "  QP build (P, q)",
        "solve": "  QP solve (Cholesky check, piqp, result)",
        "alloc": "allocator.allocate (eq 75)",
    }
    for i, (sec, extra) in enumerate(variants):
        s = scenario("mpc.horizon=10", "mpc.formulation=condensed", *extra)
        with threadpool_limits(1):
            control_step(s, 1)  # warm-up
        parts: dict[str, list[float]] = {}
        parts_mt: dict[str, list[float]] = {}
        for _ in range(repeats):  # interleaved, so that machine load hits both alike
            with threadpool_limits(1):
                for k, v in control_step(s, 1).items():
                    parts.setdefault(k, []).extend(v)
            if i == 0:
                for k, v in control_step(s, 1).items():  # default BLAS threads
                    parts_mt.setdefault(k, []).extend(v)
        tot = parts["total"]
        med, q95 = statistics.median(tot), p95(tot)
        target = i == 0  # the targets apply to the default configuration
        rep.add(sec, "total: median", us(med), f"target 250 us: {med / T_STEP_MEDIAN:.2f}x",
                check(med <= T_STEP_MEDIAN) if target else "")
        rep.add(sec, "total: p95", us(q95), f"target 400 us: {q95 / T_STEP_P95:.2f}x",
                check(q95 <= T_STEP_P95) if target else "")
        for k, label in labels.items():
            m = statistics.median(parts[k])
            rep.add(sec, f"{label}: median / p95", f"{us(m)} / {us(p95(parts[k]))}",
                    f"{m / med:.0%} of the step")
        calls = parts["piqp_calls"]
        n_piqp = int(sum(calls))
        piqp_t = [t for t, c in zip(parts["piqp"], calls, strict=True) if c]
        note = (f"median {us(statistics.median(piqp_t))} per piqp call" if piqp_t else
                "every step's unconstrained minimiser was inside the bounds")
        rep.add(sec, "steps solved by piqp (bounds active)", f"{n_piqp} / {len(calls)}", "", note)
        share = sum(parts["piqp"]) / sum(tot)
        rep.add(sec, "share of the step spent in piqp", f"{share:.0%}", "", "sum over all steps")
        if i == 0:
            mt = statistics.median(parts_mt["total"])
            nthreads = max((i.get("num_threads", 1) for i in threadpool_info()), default=1)
            rep.add("control step N=10, default BLAS threads", f"total: median ({nthreads} threads)",
                    us(mt), f"{mt / med:.2f}x the 1-thread step", "slow-down with default threads")
            out = {"median": med, "p95": q95}
    return out


# --------------------------------------------------------------------------- 1b. before / after
#: the last commit before the component interfaces (the loop of simulate.py, shared model)
BASELINE = "3e14873"

#: a worker process measuring the control step with one bench.py (argv[1]) and the rovtrack
#: on its PYTHONPATH: one closed-loop measurement per line read, one JSON line written
_WORKER = r"""
import importlib.util, json, sys
from threadpoolctl import threadpool_limits
spec = importlib.util.spec_from_file_location("bench_under_test", sys.argv[1])
m = importlib.util.module_from_spec(spec)
sys.modules[spec.name] = m
spec.loader.exec_module(m)
import rovtrack
s = m.scenario("mpc.horizon=10", "mpc.formulation=condensed")
with threadpool_limits(1):
    m.control_step(s, 1)  # warm-up
print("READY " + json.dumps(rovtrack.__file__), flush=True)
for line in sys.stdin:
    with threadpool_limits(1):
        parts = m.control_step(s, 1)
    print("RESULT " + json.dumps(parts), flush=True)
"""


class _Worker:
    def __init__(self, root: Path) -> None:
        env = dict(os.environ, PYTHONPATH=str(root), OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _WORKER, str(root / "benchmarks" / "bench.py")], cwd=root, env=env,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )
        self.module = json.loads(self._read("READY "))

    def _read(self, tag: str) -> str:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if line.startswith(tag):
                return line[len(tag):]
        raise RuntimeError(f"the worker ended (exit code {self.proc.wait()})")

    def measure(self) -> dict[str, list[float]]:
        assert self.proc.stdin is not None
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()
        parts: dict[str, list[float]] = json.loads(self._read("RESULT "))
        return parts

    def close(self) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


def _git(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True, check=False)


def resolve_baseline(arg: str | None) -> tuple[str | None, str]:
    """The commit to compare with (full hash) or None, and why it is skipped."""
    commit = BASELINE if arg is None else arg
    if commit.lower() in ("", "none", "off"):
        return None, "--baseline none"
    try:
        r = _git("rev-parse", "--verify", "--quiet", f"{commit}^{{commit}}")
    except OSError as exc:
        return None, f"git not available ({exc})"
    if r.returncode != 0:
        return None, f"commit {commit} not found ({ROOT} is not a git checkout holding it)"
    return r.stdout.strip(), ""


def bench_before_after(rep: Report, baseline: str | None, rounds: int) -> None:
    sec = "control step, before vs after the component interfaces"
    commit, why = resolve_baseline(baseline)
    print(f"\n[1b] {sec}: N = 10, 1 BLAS thread, {rounds} rounds")
    if commit is None:
        rep.add(sec, "old commit vs this tree", "skipped", "", why)
        return
    short = commit[:7]
    tmp = Path(tempfile.mkdtemp(prefix=f"rovtrack-baseline-{short}-"))
    workers: list[_Worker] = []
    try:
        r = _git("worktree", "add", "--detach", str(tmp), commit)
        if r.returncode != 0:
            rep.add(sec, "old commit vs this tree", "skipped", "",
                    f"git worktree add failed: {r.stderr.strip()}")
            return
        try:
            old = _Worker(tmp)
            workers.append(old)
            new = _Worker(ROOT)
            workers.append(new)
            for w, where in ((old, tmp), (new, ROOT)):
                if not Path(w.module).resolve().is_relative_to(where.resolve()):
                    raise RuntimeError(f"a worker imported {w.module}, not the rovtrack of {where}")
            old_p: dict[str, list[float]] = {}
            new_p: dict[str, list[float]] = {}
            ratios = []
            for i in range(rounds):  # interleaved, in the order old new new old old new ...
                first, second = (old, new) if i % 2 == 0 else (new, old)
                a, b = first.measure(), second.measure()
                o, n = (a, b) if first is old else (b, a)
                ratios.append(statistics.median(n["total"]) / statistics.median(o["total"]))
                for d, p in ((old_p, o), (new_p, n)):
                    for k, v in p.items():
                        d.setdefault(k, []).extend(v)
        except Exception as exc:  # the old commit's bench cannot run: say so, go on
            rep.add(sec, "old commit vs this tree", "skipped", "",
                    f"baseline {short} failed: {type(exc).__name__}: {exc}")
            return
    finally:
        for w in workers:
            w.close()
        if _git("worktree", "remove", "--force", str(tmp)).returncode != 0 and tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
            _git("worktree", "prune")  # forget the removed folder

    def med(p: dict[str, list[float]], k: str) -> float:
        return statistics.median(p[k]) if p.get(k) else math.nan

    mo, mn, mna = med(old_p, "total"), med(new_p, "total"), med(new_p, "total_no_alloc")

    def verdict(r: float) -> str:
        return "within 10 %" if r <= 1.10 else "MISSES (more than 10 % slower)"

    spread = (f"median of the {rounds} per-round ratios {statistics.median(ratios):.2f} "
              f"({min(ratios):.2f} .. {max(ratios):.2f})")
    rep.add(sec, f"old ({short}): total (ESKF + model + QP build + solve): median", us(mo), "",
            f"that commit's bench.py control_step, {len(old_p['total'])} steps")
    rep.add(sec, "new: total (estimator + controller + allocator calls): median", us(mn),
            f"new/old = {mn / mo:.3f}", f"{verdict(mn / mo)}; {spread}")
    rep.add(sec, "new: estimator + controller calls (no allocation): median", us(mna),
            f"new/old = {mna / mo:.3f}", f"{verdict(mna / mo)}; the old total had no allocation")
    # the interfaces' own cost: the medians of the call and of the sum of its parts (two runs
    # on the same states, the parts summed step by step)
    est_over = med(new_p, "eskf") - med(new_p, "eskf_parts")
    mpc_over = med(new_p, "mpc") - med(new_p, "mpc_parts")
    rows: tuple[tuple[str, float, float, str], ...] = (
        ("ESKF update (eqs 29-32)", med(old_p, "eskf"), med(new_p, "eskf_filter"),
         "old: incl. the truth's nu_c_body for the ideal estimator"),
        ("ESKF's own model (eqs 24-26)", 0.0, med(new_p, "eskf_model"), "old: shared with the MPC"),
        ("estimator.make_step minus model, filter", 0.0, est_over, "the call, the Estimate"),
        ("MPC's model A, B, E (eqs 24-26)", med(old_p, "model"), med(new_p, "model"), ""),
        ("QP build (P, q)", med(old_p, "build"), med(new_p, "build"), ""),
        ("QP solve", med(old_p, "solve"), med(new_p, "solve"), ""),
        ("controller.make_step minus model, build, solve", 0.0, mpc_over,
         "the call, tau = tau_prev + h (old: untimed), the Command"),
        ("allocator.allocate (eq 75)", 0.0, med(new_p, "alloc"), "old: not in the total"),
    )
    for label, vo, vn, note in rows:
        rep.add(sec, f"{label}: old / new", f"{us(vo)} / {us(vn)}", f"new - old = {(vn - vo) * 1e6:+,.1f} us",
                "medians" + (f"; {note}" if note else ""))


# --------------------------------------------------------------------------- 2. whole run
def bench_whole_run(rep: Report, repeats: int) -> None:
    print("\n[2] whole 400-step spiral run (simulate.run, RK4 plant, 2 sub-steps)")
    s = scenario()
    with threadpool_limits(1):
        run(s)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            log = run(s)
            times.append(time.perf_counter() - t0)
        n = len(log.t)
        plant = []
        loop = build(s)
        for k in range(n):
            t0 = time.perf_counter()
            loop.plant.step(log.x[k], log.tau[k], loop.current[k])
            plant.append(time.perf_counter() - t0)
    med = statistics.median(times)
    sec = "whole run"
    rep.add(sec, f"spiral_random_clean, {n} steps: median of {repeats}", f"{med:.3f} s",
            f"target 0.25 s: {med / T_RUN:.2f}x", check(med <= T_RUN))
    rep.add(sec, "  per step (everything)", us(med / n))
    pm = statistics.median(plant)
    rep.add(sec, "  plant step (RK4, 2 sub-steps = 8 RHS)", us(pm), f"{pm * n / med:.0%} of the run")


# --------------------------------------------------------------------------- 3. horizons
def mpc_step_times(form: Formulation, N: int, steps: int) -> tuple[list[float], list[float], Any]:
    # piqp at every step in both formulations (the unconstrained-first shortcut exists for the
    # condensed form only): the comparison of the two QP formulations themselves
    s = scenario(f"mpc.horizon={N}", f"mpc.formulation={form.value}", "sim.duration=%g" % (steps * 0.5),
                 "mpc.unconstrained_first=false")
    log = run(s)
    loop = build(s)
    dm = DiscreteModel(loop.setup.vehicle, s.sim.dt)  # the MPC's own model
    mpc = CondensedMpc(s.mpc) if form is Formulation.condensed else SparseMpc(s.mpc)
    wall, piqp_t, H = [], [], []
    for k in range(len(log.t)):
        dm.update(log.x_hat[k], log.d_hat[k])
        tau_prev = log.tau[k - 1] if k else np.zeros(6)
        t0 = time.perf_counter()
        res = mpc.solve(dm, log.x_hat[k], log.d_hat[k], tau_prev, loop.ref[k + 1 : k + 1 + N])
        wall.append(time.perf_counter() - t0)
        piqp_t.append(res.solve_time)
        H.append(res.H)
    return wall, piqp_t, np.array(H)


def bench_horizons(rep: Report, steps: int) -> dict[int, dict[str, float]]:
    print(f"\n[3] horizon scaling: MPC step (build + solve) on {steps} closed-loop states")
    out: dict[int, dict[str, float]] = {}
    sec = "horizon scaling (MPC build + solve, piqp at every step)"
    with threadpool_limits(1):
        for N in (10, 20, 30, 100):
            res = {}
            for form in (Formulation.condensed, Formulation.sparse):
                n_steps = steps if not (form is Formulation.condensed and N >= 100) else max(10, steps // 4)
                wall, pq, H = mpc_step_times(form, N, n_steps)
                res[form] = (statistics.median(wall), statistics.median(pq), H)
            (tc, qc, Hc), (ts, qs, Hs) = res[Formulation.condensed], res[Formulation.sparse]
            n = min(len(Hc), len(Hs))
            dH = float(np.abs(Hc[:n] - Hs[:n]).max() / max(np.abs(Hc[:n]).max(), 1e-300))
            out[N] = {"condensed": tc, "sparse": ts}
            auto = "sparse" if N >= AUTO_SPARSE_HORIZON else "condensed"
            note = f"auto picks {auto}; max abs(dH) / max abs(H) = {dH:.0e}"
            if N == 100:
                note += f"; sparse {check(ts <= T_N100)} (5 ms)"
            rep.add(sec, f"N = {N}: condensed / sparse (median)", f"{ms(tc)} / {ms(ts)}",
                    f"condensed/sparse = {tc / ts:.2f}x", note)
            rep.add(sec, f"N = {N}:   of which piqp", f"{ms(qc)} / {ms(qs)}")
    return out


# --------------------------------------------------------------------------- 4. do-mpc
from rovtrack.control.dompc import quiet  # noqa: E402  (silences do-mpc / IPOPT, Python and C level)


def bench_dompc(rep: Report, steps: int) -> None:
    for q_u, what in ((1.0, "paper weights Q_u = I"), (1e-6, "Q_u = 1e-6 I: bounds active")):
        bench_dompc_one(rep, steps, q_u, what)


def bench_dompc_one(rep: Report, steps: int, q_u: float, what: str) -> None:
    print(f"\n[4] do-mpc side by side ({what}): the same increment MPC, {steps} closed-loop steps")
    sec = f"do-mpc side by side (N = 10, {what})"
    try:
        with quiet():
            import casadi as ca
            import do_mpc
    except Exception as exc:  # not installed (the optional `bench` extra) or broken
        rep.add(sec, "do-mpc", "skipped", "", f"cannot import do-mpc/casadi: {exc}")
        return
    s = scenario("mpc.horizon=10", "mpc.formulation=condensed", f"mpc.Q_u={q_u}")
    N, T = s.mpc.horizon, s.sim.dt
    loop = build(s)
    dm = DiscreteModel(loop.setup.vehicle, s.sim.dt)  # the MPC's own model
    x0 = np.concatenate([np.asarray(s.initial.eta), np.asarray(s.initial.nu)])
    d0 = np.array([0.1, -0.1, 0.05, 0, 0, 0])
    dm.update(x0 + np.r_[np.zeros(6), 0.2, 0.1, 0.0, 0, 0, 0.01], d0)  # one operating point
    A, B, c = dm.A.copy(), dm.B.copy(), dm.affine(d0)
    qy, qu = np.asarray(s.mpc.Q_y), np.asarray(s.mpc.Q_u)
    lo, hi = s.mpc.bounds()
    try:
        with quiet():
            model = do_mpc.model.Model("discrete")
            xs = model.set_variable("_x", "x", (12, 1))
            tp = model.set_variable("_x", "tau_prev", (6, 1))
            h = model.set_variable("_u", "h", (6, 1))
            model.set_variable("_tvp", "r", (6, 1))
            Ad, Bd, cd = ca.DM(A), ca.DM(B), ca.DM(c)
            model.set_rhs("x", Ad @ xs + Bd @ (tp + h) + cd)
            model.set_rhs("tau_prev", tp + h)
            model.setup()
            ctrl = do_mpc.controller.MPC(model)
            ctrl.settings.n_horizon = N
            ctrl.settings.t_step = T
            ctrl.settings.store_full_solution = False
            ctrl.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes",
                                         "print_time": 0}
            # the cost on the predicted pose K x(k+i+1) of eq 69, as a stage cost of (x_i, h_i)
            xm, tm, hm, rm = model.x["x"], model.x["tau_prev"], model.u["h"], model.tvp["r"]
            e = (Ad @ xm + Bd @ (tm + hm) + cd)[:6] - rm
            lterm = ca.sum1(ca.DM(qy) * e**2) + ca.sum1(ca.DM(qu) * hm**2)
            ctrl.set_objective(mterm=ca.DM(0.0), lterm=lterm)
            ctrl.bounds["lower", "_u", "h"] = lo
            ctrl.bounds["upper", "_u", "h"] = hi
            tvp = ctrl.get_tvp_template()
            step = {"k": 0}

            def tvp_fun(t_now: float) -> Any:
                k = step["k"]
                for i in range(N + 1):
                    tvp["_tvp", i, "r"] = loop.ref[min(k + 1 + i, len(loop.ref) - 1)]
                return tvp

            ctrl.set_tvp_fun(tvp_fun)
            ctrl.setup()
    except Exception as exc:
        rep.add(sec, "do-mpc", "skipped", "", f"do-mpc setup failed: {type(exc).__name__}: {exc}")
        return
    # two closed loops on the frozen linear model (each timed in its own warm loop):
    # do-mpc first, then rovtrack; the increments are then compared step by step
    Solve = Callable[[int, np.ndarray, np.ndarray], np.ndarray]

    def closed_loop(solve: Solve) -> tuple[list[float], np.ndarray]:
        xa, tau_prev, times, hs = x0.copy(), np.zeros(6), [], []
        for k in range(steps):
            t0 = time.perf_counter()
            hk = solve(k, xa, tau_prev)
            times.append(time.perf_counter() - t0)
            hs.append(hk)
            tau_prev = tau_prev + hk
            xa = A @ xa + B @ tau_prev + c  # the frozen linear model is the plant here
        return times, np.array(hs)

    def do_step(k: int, xa: np.ndarray, tau_prev: np.ndarray) -> np.ndarray:
        step["k"] = k
        z = np.r_[xa, tau_prev][:, None]
        if k == 0:
            ctrl.x0 = z
            ctrl.set_initial_guess()
        return np.asarray(ctrl.make_step(z)).ravel()

    ours = CondensedMpc(s.mpc)
    its: list[int] = []

    def our_step(k: int, xa: np.ndarray, tau_prev: np.ndarray) -> np.ndarray:
        res = ours.solve(dm, xa, d0, tau_prev, loop.ref[k + 1 : k + 1 + N])
        its.append(res.iterations)
        return res.h

    with threadpool_limits(1):
        with quiet():
            t_do, h_do = closed_loop(do_step)
        t_us, h_us = closed_loop(our_step)
    dh = [float(np.abs(h_do[k] - h_us[k]).max() / max(np.abs(h_us[k]).max(), 1e-9))
          for k in range(steps)]
    md, mu = statistics.median(t_do[1:]), statistics.median(t_us[1:])
    ratio = md / mu
    rep.add(sec, "do-mpc make_step (IPOPT via CasADi): median", ms(md), "",
            f"do-mpc {do_mpc.__version__}, casadi {ca.__version__}")
    rep.add(sec, "rovtrack CondensedMpc.solve: median", us(mu), f"{ratio:,.0f}x faster",
            f"target >= 30x: {check(ratio >= DOMPC_RATIO)}; piqp iterations {statistics.median(its):.0f}")
    rep.add(sec, "agreement of h(k): max relative difference", f"{max(dh):.1e}", "",
            f"same QP; max abs(h) = {np.abs(h_us).max():.3g}, IPOPT tol 1e-8; "
            f"{int(np.sum(np.isclose(np.abs(h_us), hi)))} bounds active")


# --------------------------------------------------------------------------- 5. throughput
def _spin(n: int = 3_000_000) -> int:
    """Pure-Python CPU work (no memory traffic, no library): the machine's own scaling."""
    acc = 0
    for i in range(n):
        acc += i * i
    return acc


def _ceiling(workers: int) -> float:
    """The speed-up ``workers`` processes get over one on the same CPU-bound work now: what
    the cores give (other load, shared hardware threads), not rovtrack."""
    import multiprocessing

    t0 = time.perf_counter()
    for _ in range(workers):
        _spin()
    one = time.perf_counter() - t0
    ps = [multiprocessing.get_context("fork").Process(target=_spin) for _ in range(workers)]
    t0 = time.perf_counter()
    for p in ps:
        p.start()
    for p in ps:
        p.join()
    return one / (time.perf_counter() - t0)


def bench_throughput(rep: Report, n_runs: int, workers: int, rounds: int) -> None:
    """The same ``n_runs`` points of a Monte Carlo over seeds, one process vs ``workers``,
    ``rounds`` times interleaved (in the order 1 N s, s N 1, 1 N s, ...: machine load hits
    all alike); rates are medians over the rounds, ratios medians of the per-round ratios."""
    from rovtrack.experiment.executors import ExecutorKind, open_executor, start_method
    from rovtrack.experiment.sweep import engine
    from rovtrack.experiment.sweep.spec import monte_carlo_plan
    from rovtrack.experiment.sweep.worker import PointTask, run_point

    print(f"\n[5] throughput: {n_runs} Monte Carlo runs (400 steps each), 1 process vs {workers} "
          f"workers, {rounds} rounds")
    sec = "throughput (Monte Carlo over seeds, 400-step spiral)"
    pc = time.perf_counter
    plan = monte_carlo_plan(SPIRAL, list(range(n_runs)))
    tasks = [PointTask(p.key, p.scenario) for p in plan.points]
    n_error = 0

    def serial() -> dict[str, float]:
        with threadpool_limits(1):
            t0 = pc()
            for t in tasks:
                run_point(t)
            return {"serial": pc() - t0}

    def sweep() -> dict[str, float]:
        nonlocal n_error
        done: list[float] = []
        with tempfile.TemporaryDirectory() as tmp:
            t0 = pc()
            result = engine.run_sweep(plan, tmp, ExecutorKind.local, workers=workers,
                                      on_point=lambda rec: done.append(pc()))
            whole = pc() - t0
        n_error += result.n_error
        return {"runs": done[-1] - t0, "whole": whole}

    def spawned() -> dict[str, float]:
        t0 = pc()
        with open_executor(ExecutorKind.local, workers, initializer=engine._INIT,
                           method="spawn") as pool:
            for _ in pool.imap_unordered(run_point, tasks):
                pass
        return {"spawn": pc() - t0}

    walls: list[dict[str, float]] = []
    ceilings = []
    for r in range(rounds):
        w: dict[str, float] = {}
        for f in (serial, sweep, spawned) if r % 2 == 0 else (spawned, sweep, serial):
            w |= f()
        walls.append(w)
        ceilings.append(_ceiling(workers))

    def rate(k: str) -> float:
        return n_runs / statistics.median(w[k] for w in walls) * 60

    def ratio(k: str) -> tuple[float, str]:
        rs = [w["serial"] / w[k] for w in walls]
        span = f" (rounds: {min(rs):.2f}-{max(rs):.2f}x)" if len(rs) > 1 else ""
        return statistics.median(rs), span

    med = statistics.median(w["serial"] for w in walls)
    rep.add(sec, f"1 process: the {n_runs} runs one after another", f"{rate('serial'):,.0f} runs/min",
            "", f"rovtrack.experiment.sweep.worker.run_point in this process, 1 BLAS thread; "
            f"median {med:.2f} s of {rounds} rounds")
    x, span = ratio("runs")
    target = (f"target >= {T_SCALE_2:g}x: {check(x >= T_SCALE_2)}; "
              if workers == 2 and n_runs >= 40 else "")  # the target's setting
    bad = f"; {n_error} points raised" if n_error else ""
    pairs = ", ".join(f"{w['serial'] / w['runs']:.2f}/{c:.2f}" for w, c in zip(walls, ceilings, strict=True))
    rep.add(sec, f"{workers} workers: the same runs (pool start-up, records)",
            f"{rate('runs'):,.0f} runs/min", f"{x:.2f}x one process{span}",
            f"{target}run_sweep, local executor, {start_method()} start; to the last record{bad}; "
            f"per round, speed-up / the machine's ceiling (last row): {pairs}")
    x, span = ratio("whole")
    rep.add(sec, f"{workers} workers: the whole sweep (+ tables, err_mean.png)",
            f"{rate('whole'):,.0f} runs/min", f"{x:.2f}x one process{span}",
            "run_sweep as `rovtrack run --seeds` calls it")
    x, span = ratio("spawn")
    rep.add(sec, f"{workers} spawned workers: the same runs (start-up)", f"{rate('spawn'):,.0f} runs/min",
            f"{x:.2f}x one process{span}", "the local executor with spawn instead of fork, no records")
    span = f" (rounds: {min(ceilings):.2f}-{max(ceilings):.2f}x)" if rounds > 1 else ""
    rep.add(sec, f"the machine: {workers} processes vs 1 on a pure-Python loop",
            f"{statistics.median(ceilings):.2f}x", span.strip(" ()"),
            "the cores' own scaling at the time (other load), after each round: the ceiling")


# --------------------------------------------------------------------------- main
# --------------------------------------------------------------------------- 7. ltv_mpc + ekf
IMPROVED = ROOT / "configs" / "improved" / "spiral_random_clean.yaml"
#: target of issue 8 for the improved control step (moonshot 250 us)
T_LTV_MEDIAN, T_LTV_MOONSHOT = 500e-6, 250e-6


def bench_ltv(rep: Report, repeats: int, rollouts: int) -> None:
    """The improved loop's control step (``ltv_mpc`` + ``ekf`` at N = 10, the loop's own
    ``step_time``: sensor + estimator + controller + allocation) beside the paper's MPC + ESKF
    step, and the exact model's 10-step rollout compiled with -O2 and with ``CFLAGS``."""
    from rovtrack.model.exact import CFLAGS, CFLAGS_O2, ExactModel
    from rovtrack.model.vehicle import RovModel

    print(f"\n[7] ltv_mpc + ekf control step, N = 10, {IMPROVED.name} ({repeats} runs)")
    s_ltv = load_scenario(IMPROVED, ["controller.horizon=10"])
    s_mpc = scenario("mpc.horizon=10", "mpc.formulation=condensed")
    with threadpool_limits(1):
        run(s_ltv), run(s_mpc)  # warm-up (compiles the exact model once if not cached)
        times: dict[str, list[float]] = {"ltv": [], "mpc": []}
        for _ in range(repeats):  # interleaved, so that machine load hits both alike
            times["ltv"] += list(run(s_ltv).step_time[1:])
            times["mpc"] += list(run(s_mpc).step_time[1:])
    sec = "ltv_mpc + ekf control step at N = 10 (1 BLAS thread, loop step_time)"
    med = statistics.median(times["ltv"])
    paper = statistics.median(times["mpc"])
    rep.add(sec, "ltv_mpc + ekf: median", us(med), f"target 500 us: {med / T_LTV_MEDIAN:.2f}x",
            check(med <= T_LTV_MEDIAN) + (", moonshot 250 us met" if med <= T_LTV_MOONSHOT else
                                          ", moonshot 250 us missed"))
    rep.add(sec, "ltv_mpc + ekf: p95", us(p95(times["ltv"])), "", "the starts: SQP passes, piqp")
    rep.add(sec, "paper mpc + eskf (spiral_random_clean): median", us(paper),
            f"ltv / paper: {med / paper:.2f}x", "the same loop, the paper's controller and estimator")
    model = RovModel(s_ltv.vehicle, restoring=s_ltv.plant.restoring)
    rng = np.random.default_rng(0)
    x0 = np.r_[rng.normal(size=6) * 0.1, rng.normal(size=6) * 0.1]
    taus, v_c = rng.normal(size=(10, 6)) * 100.0, np.array([0.1, 0.2, 0.05])
    res: dict[tuple[str, ...], list[float]] = {}
    outs: dict[tuple[str, ...], Any] = {}
    for flags in (CFLAGS_O2, CFLAGS):
        em = ExactModel(model, s_ltv.sim.dt, s_ltv.plant.integrator, s_ltv.plant.substeps,
                        s_ltv.plant.dynamics, cflags=flags)
        outs[flags] = [a.copy() for a in em.rollout(x0, taus, v_c)]
        res[flags] = []
    for _ in range(rollouts):  # interleaved
        for flags in (CFLAGS_O2, CFLAGS):
            em = ExactModel(model, s_ltv.sim.dt, s_ltv.plant.integrator, s_ltv.plant.substeps,
                            s_ltv.plant.dynamics, cflags=flags)
            for _ in range(200):
                t0 = time.perf_counter()
                em.rollout(x0, taus, v_c)
                res[flags].append(time.perf_counter() - t0)
    same = all(np.array_equal(a, b) for a, b in zip(outs[CFLAGS_O2], outs[CFLAGS], strict=True))
    o2, o3 = statistics.median(res[CFLAGS_O2]), statistics.median(res[CFLAGS])
    sec = "ExactModel.rollout, 10 RK4 steps with Jacobians (model/exact.py)"
    rep.add(sec, f"compiled {' '.join(CFLAGS_O2)} (before): median", us(o2), "", "")
    rep.add(sec, f"compiled {' '.join(CFLAGS)} (now): median", us(o3), f"{o3 / o2:.2f}x before",
            "results bitwise equal to -O2" if same else "RESULTS DIFFER from -O2")



#: issue 9: the improved controller against do-mpc's NMPC on the same scenario, estimator, bounds
PEERS = ROOT / "configs" / "peers"


def bench_peers(rep: Report, duration: float) -> None:
    """Same tracking accuracy, time per step: ``ltv_mpc`` and ``dompc`` (configs/peers/, the
    improved files with do-mpc's NMPC as controller) on the clean spirals and sines for
    ``duration`` s each, in one run: the loop's median ``step_time`` (estimator + controller +
    allocation) and ``err_mean`` after half the run."""
    import importlib.util

    from rovtrack.sim import metrics

    sec = f"same accuracy, time per step: ltv_mpc vs dompc ({duration:g} s runs, 1 BLAS thread)"
    if importlib.util.find_spec("do_mpc") is None:
        rep.add(sec, "dompc", "skipped", "", "do-mpc is not installed (pip install -e '.[dompc]')")
        return
    print(f"\n[8] ltv_mpc vs dompc, clean spiral and sine, {duration:g} s each")
    for stem in ("spiral_none_clean", "spiral_random_clean", "sine_none_clean", "sine_random_clean"):
        over = [f"sim.duration={duration}", f"metrics.t_start={duration / 2}"]
        res = {}
        with threadpool_limits(1):
            for kind, path, extra in (
                ("ltv_mpc", IMPROVED.parent / f"{stem}.yaml", []),
                ("dompc", PEERS / f"dompc_{stem}.yaml", []),
                # do-mpc's orthogonal collocation on the continuous model (docs/peers.md)
                ("dompc_colloc", PEERS / f"dompc_{stem}.yaml", ["controller.model=collocation"]),
            ):
                log = run(load_scenario(path, [*over, *extra]))
                m = metrics.compute(log, duration / 2)
                res[kind] = (float(np.median(log.step_time[1:])), float(m["err_mean"]))
        (tl, el), (td, ed), (tc, ec) = res["ltv_mpc"], res["dompc"], res["dompc_colloc"]
        rep.add(sec, f"{stem}: ltv_mpc / dompc step median", f"{ms(tl)} / {ms(td)}",
                f"dompc / ltv_mpc: {td / tl:,.0f}x (target >= 50x)",
                f"err_mean (t >= {duration / 2:g} s): {el:.2e} / {ed:.2e} m (dompc / ltv_mpc {ed / el:.2f})")
        rep.add(sec, f"{stem}: dompc collocation (radau, deg 3) step median", ms(tc),
                f"collocation / ltv_mpc: {tc / tl:,.0f}x; / dompc rk4: {tc / td:.2f}",
                f"err_mean: {ec:.2e} m (collocation / ltv_mpc {ec / el:.2f})")


def machine() -> list[str]:
    cpu = platform.processor() or platform.machine()
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    from importlib.metadata import PackageNotFoundError, version

    vers = []
    for pkg in ("numpy", "scipy", "piqp", "do-mpc", "casadi"):
        try:
            vers.append(f"{pkg} {version(pkg)}")
        except PackageNotFoundError:
            vers.append(f"{pkg} (not installed)")
    blas = ", ".join(sorted({f"{i.get('internal_api')} {i.get('version')}" for i in threadpool_info()}))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return [
        f"date: {dt.datetime.now().astimezone().strftime('%Y-%m-%d %H:%M %Z')}",
        f"machine: {cpu}, {os.cpu_count()} logical CPUs, {platform.system()} {platform.release()}",
        f"load average at start: {load:.2f} (a shared machine: numbers are noisy, medians)",
        f"python {platform.python_version()}, rovtrack {__version__}, " + ", ".join(vers),
        f"BLAS: {blas}",
    ]


#: the row groups, in the order they run (``--only``)
GROUPS = ("step", "baseline", "run", "horizon", "dompc", "throughput", "ltv", "peers")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--quick", action="store_true", help="fewer repeats (a smoke run)")
    ap.add_argument("--markdown", type=Path, help="also write the table (markdown) here")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--baseline", metavar="COMMIT", default=None,
                    help=f"compare the control step with this commit's, side by side (default "
                         f"{BASELINE} when this is a git checkout holding it; 'none': skip)")
    ap.add_argument("--only", metavar="GROUPS", default=",".join(GROUPS),
                    help=f"run only these row groups, comma-separated (default: all of "
                         f"{', '.join(GROUPS)})")
    args = ap.parse_args(argv)
    q = args.quick
    only = set(args.only.split(","))
    if not only <= set(GROUPS):
        ap.error(f"--only: unknown group(s) {', '.join(sorted(only - set(GROUPS)))}; "
                 f"groups: {', '.join(GROUPS)}")
    header = machine()
    print("rovtrack benchmarks\n" + "\n".join("  " + h for h in header))
    rep = Report()
    if "step" in only:
        bench_control_step(rep, repeats=2 if q else 5)
    if "baseline" in only:
        bench_before_after(rep, args.baseline, rounds=4 if q else 20)
    if "run" in only:
        bench_whole_run(rep, repeats=3 if q else 7)
    if "horizon" in only:
        bench_horizons(rep, steps=20 if q else 60)
    if "dompc" in only:
        bench_dompc(rep, steps=10 if q else 40)
    if "throughput" in only:
        bench_throughput(rep, n_runs=4 if q else 40, workers=args.workers, rounds=1 if q else 3)
    if "ltv" in only:
        bench_ltv(rep, repeats=1 if q else 3, rollouts=2 if q else 10)
    if "peers" in only:
        bench_peers(rep, duration=10.0 if q else 60.0)
    md = "\n".join(["- " + h for h in header]) + "\n\n" + rep.markdown() + "\n"
    print("\n" + md)
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(md)
        print(f"table written to {args.markdown}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
