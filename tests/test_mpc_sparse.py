"""The sparse (states as variables) formulation against the condensed one, and the structured
condensed build against the generic one: the same QP, so the same increments."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError

from rovtrack.config import load_scenario
from rovtrack.control.mpc.common import AUTO_SPARSE_HORIZON, QP_SOLVED, Formulation, MpcConfig
from rovtrack.control.mpc.condensed import CondensedMpc
from rovtrack.control.mpc.controller import make_mpc
from rovtrack.control.mpc.sparse import SparseMpc
from rovtrack.model.discrete import DiscreteModel
from rovtrack.sim.loop import run
from tests.linear_models import LinModel, random_model, real_model

BIG = [1e9] * 6
SPIRAL_CLEAN = Path(__file__).resolve().parents[1] / "configs" / "spiral_random_clean.yaml"


def _cfg(N, qy, qu, h_max=BIG, h_min=None, form=Formulation.condensed) -> MpcConfig:
    return MpcConfig(horizon=N, Q_y=list(qy), Q_u=list(qu), h_max=list(h_max),
                     h_min=None if h_min is None else list(h_min), formulation=form,
                     eps_abs=1e-11, eps_rel=1e-12, max_iter=500)


def _problem(rng: np.random.Generator, kind: str, N: int):
    if kind == "random":
        model = random_model(rng)
        x0 = rng.normal(size=12)
        d = rng.normal(size=6)
        tau_prev = rng.normal(size=6)
        y_ref = rng.normal(size=(N, 6))
        qy, qu = rng.uniform(0.5, 2.0, 6), rng.uniform(0.1, 1.0, 6)
    else:
        model, x0, d = real_model(rng)
        tau_prev = rng.normal(scale=200, size=6)
        y_ref = x0[:6] + rng.normal(scale=0.5, size=(N, 6))
        qy = np.array([1e4, 1e4, 1e4, 1e3, 1e3, 1e3])
        qu = np.array([1e-4, 1e-4, 1e-4, 1e-3, 1e-3, 1e-3])
    return model, x0, d, tau_prev, y_ref, qy, qu


def _both(cfg_kw: dict, model, x0, d, tau_prev, y_ref, offset=None):
    out = []
    for form in (Formulation.condensed, Formulation.sparse):
        mpc = make_mpc(_cfg(form=form, **cfg_kw))
        res = mpc.solve(model, x0, d, tau_prev, y_ref, offset)
        assert res.status == QP_SOLVED, form
        out.append(res)
    return out


@pytest.mark.parametrize("kind", ["random", "real"])
@pytest.mark.parametrize("N", [2, 5, 12])
def test_unconstrained_same_increments(kind: str, N: int, rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _problem(rng, kind, N)
    rc, rs = _both(dict(N=N, qy=qy, qu=qu), model, x0, d, tau_prev, y_ref)
    scale = np.abs(rc.H).max()
    assert scale > 1e-3
    np.testing.assert_allclose(rs.H, rc.H, rtol=1e-6, atol=1e-7 * scale)
    np.testing.assert_allclose(rs.h, rc.H[0], rtol=1e-6, atol=1e-7 * scale)


@pytest.mark.parametrize("kind", ["random", "real"])
def test_constrained_same_increments(kind: str, rng: np.random.Generator) -> None:
    N = 10
    model, x0, d, tau_prev, y_ref, qy, qu = _problem(rng, kind, N)
    free = CondensedMpc(_cfg(N, qy, qu)).solve(model, x0, d, tau_prev, y_ref).H
    hi = 0.3 * np.abs(free).max(axis=0)
    lo = -0.5 * hi
    rc, rs = _both(dict(N=N, qy=qy, qu=qu, h_max=hi, h_min=lo), model, x0, d, tau_prev, y_ref)
    scale = hi.max()
    active = np.isclose(rc.H, lo, atol=1e-6 * scale) | np.isclose(rc.H, hi, atol=1e-6 * scale)
    assert active.sum() >= 3 and (~active).sum() >= 3  # a genuinely constrained problem
    np.testing.assert_allclose(rs.H, rc.H, rtol=1e-6, atol=1e-6 * scale)
    assert np.all(rs.H >= lo) and np.all(rs.H <= hi)


def test_noise_offset_same_increments(rng: np.random.Generator) -> None:
    N = 8
    model, x0, d, tau_prev, y_ref, qy, qu = _problem(rng, "real", N)
    offset = np.array([0.4, 0.3, 0.3, 0.2, 0.4, 0.3]) * rng.normal(size=6)
    rc, rs = _both(dict(N=N, qy=qy, qu=qu), model, x0, d, tau_prev, y_ref, offset)
    np.testing.assert_allclose(rs.H, rc.H, rtol=1e-6, atol=1e-7 * np.abs(rc.H).max())


def test_sparse_solver_updated_in_place_equals_fresh(rng: np.random.Generator) -> None:
    """Set up once, updated with new A, b, c (same pattern) = a fresh solver each time."""
    N = 10
    cfg = _cfg(N, np.ones(6), np.full(6, 1e-3), h_max=[300, 300, 300, 150, 150, 150],
               form=Formulation.sparse)
    warm = SparseMpc(cfg)
    for _ in range(4):
        model, x0, d = real_model(rng)
        y_ref = x0[:6] + rng.normal(scale=2.0, size=(N, 6))
        tau_prev = rng.normal(scale=100, size=6)
        r_warm = warm.solve(model, x0, d, tau_prev, y_ref)
        r_cold = SparseMpc(cfg).solve(model, x0, d, tau_prev, y_ref)
        assert r_warm.status == r_cold.status == QP_SOLVED
        np.testing.assert_allclose(r_warm.H, r_cold.H, rtol=1e-7, atol=1e-6)


@pytest.mark.parametrize("restoring", [False, True])
@pytest.mark.parametrize("N", [1, 2, 10, 31])
def test_structured_build_equals_generic(restoring: bool, N: int, rng: np.random.Generator) -> None:
    """The 6x6-block build of a DiscreteModel = the generic build on the same matrices."""
    dm, x0, d = real_model(rng, restoring)
    lin = LinModel(dm.A.copy(), dm.B.copy(), dm.E.copy(), dm.e0.copy())
    qy, qu = rng.uniform(0.5, 2.0, 6), rng.uniform(0.1, 1.0, 6)
    tau_prev = rng.normal(scale=100, size=6)
    y_ref = x0[:6] + rng.normal(size=(N, 6))
    offset = rng.normal(scale=0.1, size=6)
    mpc = CondensedMpc(_cfg(N, qy, qu))
    P, q = mpc.build(dm, x0, d, tau_prev, y_ref, offset)
    assert P.flags.f_contiguous  # piqp's layout, no copy
    P_s, q_s = P.copy(), q.copy()
    Th_s = mpc.Theta.copy()
    P_g, q_g = mpc.build(lin, x0, d, tau_prev, y_ref, offset)
    np.testing.assert_allclose(mpc.Theta, Th_s, rtol=1e-12, atol=1e-15 * np.abs(Th_s).max())
    np.testing.assert_allclose(P_s, P_g, rtol=1e-12, atol=1e-14 * np.abs(P_g).max())
    np.testing.assert_allclose(q_s, q_g, rtol=1e-10, atol=1e-12 * np.abs(q_g).max())
    np.testing.assert_array_equal(P_s, P_s.T)  # exactly symmetric by construction


@pytest.mark.parametrize("N", [10, 30])
def test_closed_loop_same_increments(N: int) -> None:
    """A short closed loop of the spiral: both formulations give the same run."""
    logs = {}
    for form in ("condensed", "sparse"):
        s = load_scenario(SPIRAL_CLEAN, ["sim.duration=15", f"mpc.horizon={N}",
                                         f"mpc.formulation={form}"])
        logs[form] = run(s)
    a, b = logs["condensed"], logs["sparse"]
    assert not a.diverged and not b.diverged
    assert np.all(a.qp_status == QP_SOLVED) and np.all(b.qp_status == QP_SOLVED)
    np.testing.assert_allclose(b.h, a.h, rtol=1e-6, atol=1e-7 * np.abs(a.h).max())
    np.testing.assert_allclose(b.x, a.x, rtol=1e-8, atol=1e-9)


def test_auto_formulation_by_horizon() -> None:
    below = MpcConfig(horizon=AUTO_SPARSE_HORIZON - 1)
    at = MpcConfig(horizon=AUTO_SPARSE_HORIZON)
    assert below.formulation is Formulation.auto
    assert below.resolved_formulation() is Formulation.condensed
    assert at.resolved_formulation() is Formulation.sparse
    assert isinstance(make_mpc(below), CondensedMpc)
    assert isinstance(make_mpc(at), SparseMpc)
    forced = MpcConfig(horizon=200, formulation="condensed")
    assert isinstance(make_mpc(forced), CondensedMpc)
    assert isinstance(make_mpc(MpcConfig(horizon=3, formulation="sparse")), SparseMpc)
    with pytest.raises(ValidationError, match="formulation"):
        MpcConfig(formulation="qr")


@pytest.mark.parametrize("bounded", [False, True])
def test_decoupled_last_increment(bounded: bool, rng: np.random.Generator) -> None:
    """Structured model: K B = 0, so h_{N-1} never reaches the outputs; the reduced QP over
    h_0..h_{N-2} (and h_{N-1} = 0) is the full QP's optimum."""
    N = 10
    model, x0, d, tau_prev, y_ref, qy, qu = _problem(rng, "real", N)
    kw: dict = {}
    if bounded:
        free = CondensedMpc(_cfg(N, qy, qu)).solve(model, x0, d, tau_prev, y_ref).H
        kw = dict(h_max=0.3 * np.abs(free).max(axis=0), h_min=-0.15 * np.abs(free).max(axis=0))
    mpc = CondensedMpc(_cfg(N, qy, qu, **kw))
    P, q = mpc.build(model, x0, d, tau_prev, y_ref)
    np.testing.assert_array_equal(mpc.Theta[:, -6:], 0.0)  # the last block column
    full = mpc.solve_qp(P.copy(order="F"), q.copy(), last_decoupled=False)
    red = mpc.solve(model, x0, d, tau_prev, y_ref)
    assert full.status == red.status == QP_SOLVED
    np.testing.assert_array_equal(red.H[-1], 0.0)
    scale = np.abs(full.H).max()
    np.testing.assert_allclose(red.H, full.H, rtol=1e-7, atol=1e-8 * scale)


def test_horizon_one_structured_is_trivial(rng: np.random.Generator) -> None:
    model, x0, d, tau_prev, y_ref, qy, qu = _problem(rng, "real", 1)
    res = CondensedMpc(_cfg(1, qy, qu)).solve(model, x0, d, tau_prev, y_ref)
    assert res.status == QP_SOLVED and res.iterations == 0
    np.testing.assert_array_equal(res.H, np.zeros((1, 6)))


def test_sparse_pattern_follows_the_model_kind(rng: np.random.Generator) -> None:
    """The vehicle's model uses its block pattern, any other model the full blocks; one
    controller may see both (the pattern and the solver are then rebuilt)."""
    N = 6
    dm, x0, d, tau_prev, y_ref, qy, qu = _problem(rng, "real", N)
    lin = LinModel(dm.A.copy(), dm.B.copy(), dm.E.copy(), dm.e0.copy())
    mpc = SparseMpc(_cfg(N, qy, qu, form=Formulation.sparse))
    r_dm = mpc.solve(dm, x0, d, tau_prev, y_ref)
    nnz_structured = mpc.build(dm, x0, d, tau_prev, y_ref)[0].nnz
    r_lin = mpc.solve(lin, x0, d, tau_prev, y_ref)
    nnz_full = mpc.build(lin, x0, d, tau_prev, y_ref)[0].nnz
    assert nnz_structured < nnz_full
    assert r_dm.status == r_lin.status == QP_SOLVED
    np.testing.assert_allclose(r_lin.H, r_dm.H, rtol=1e-7, atol=1e-9 * np.abs(r_dm.H).max())


def test_sparse_cost_scaled_fallback_on_tuned_weights() -> None:
    """With the tuned weights (Q_y = 1e8 on attitudes) the unscaled multistage QP hits the
    iteration limit on some steps; the cost-scaled retry solves them, and every step's
    increments equal the condensed QP's on the same data."""
    from rovtrack.config import load_scenario
    from rovtrack.sim.loop import build, run

    cfg = Path(__file__).resolve().parents[1] / "configs" / "tuned" / "spiral_constant_clean.yaml"
    s = load_scenario(cfg, ["sim.duration=30", "mpc.horizon=30", "mpc.formulation=condensed"])
    log = run(s)
    loop = build(s)
    dm, N = DiscreteModel(loop.setup.vehicle, s.sim.dt), s.mpc.horizon
    condensed = make_mpc(s.mpc)
    sparse = make_mpc(s.mpc.model_copy(update={"formulation": Formulation.sparse}))
    retried = 0
    for k in range(log.n):
        dm.update(log.x_hat[k], log.d_hat[k])
        tau_prev = log.tau[k - 1] if k else np.zeros(6)
        args = (dm, log.x_hat[k], log.d_hat[k], tau_prev, loop.ref[k + 1 : k + 1 + N])
        rs, rc = sparse.solve(*args), condensed.solve(*args)
        assert rs.status == QP_SOLVED == rc.status, k
        retried += rs.iterations > s.mpc.max_iter
        scale = max(np.abs(rc.H).max(), 1e-9)
        # the applied increment closely, the rest of the plan to this badly scaled QP's
        # solver accuracy (both are interior-point solutions at eps 1e-8/1e-9)
        np.testing.assert_allclose(rs.h, rc.h, rtol=0, atol=2e-3 * scale)
        # (the last increment reaches no predicted pose: the condensed form fixes it at 0, the
        # sparse one leaves it to its small Q_u cost and the solver tolerance)
        np.testing.assert_allclose(rs.H[:-1], rc.H[:-1], rtol=0, atol=2e-2 * scale)
    assert retried > 0  # the fallback was exercised
