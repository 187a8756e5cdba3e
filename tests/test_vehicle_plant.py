"""Vehicle model (eqs 5-17) and truth plant against independent references.

References: Fossen's textbook Coriolis forms (C_RB from M_RB with r_g = 0, C_A from M_A,
summed), the paper's printed entries of eqs 8-15, eq 17, and closed-form solutions of the
linear surge ODE.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rovtrack.model.plant import Integrator, Plant
from rovtrack.model.vehicle import DynamicsForm, RovModel, RovParams


def _S(a: np.ndarray) -> np.ndarray:
    """Skew matrix with S(a) b = a x b, built from np.cross (independent of Smtrx)."""
    return np.column_stack([np.cross(a, e) for e in np.eye(3)])


def _c_rb_fossen(m: float, I_b: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Fossen (2011) Thm 3.2, Lagrangian parametrisation with r_g = 0."""
    nu1, nu2 = nu[:3], nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -m * _S(nu1)
    C[3:, :3] = -m * _S(nu1)
    C[3:, 3:] = -_S(I_b @ nu2)
    return C


def _c_a_fossen(M_A: np.ndarray, nu_r: np.ndarray) -> np.ndarray:
    """Fossen (2011) eq 6.43: added-mass Coriolis from the blocks of M_A."""
    A11, A12, A21, A22 = M_A[:3, :3], M_A[:3, 3:], M_A[3:, :3], M_A[3:, 3:]
    n1, n2 = nu_r[:3], nu_r[3:]
    a1, a2 = A11 @ n1 + A12 @ n2, A21 @ n1 + A22 @ n2
    C = np.zeros((6, 6))
    C[:3, 3:] = -_S(a1)
    C[3:, :3] = -_S(a1)
    C[3:, 3:] = -_S(a2)
    return C


def _c_paper(p: RovParams, nr: np.ndarray) -> np.ndarray:
    """The entries printed in eqs 8-15 (C_A3 read as equal to C_A2, C_A4 as eq 15)."""
    u, v, w, pp, q, r = nr
    m = p.m
    crb2 = np.array([[0, m * w, -m * v], [-m * w, 0, m * u], [m * v, -m * u, 0]])
    crb4 = np.array(
        [[0, p.Iz * r, -p.Iy * q], [-p.Iz * r, 0, p.Ix * pp], [p.Iy * q, -p.Ix * pp, 0]]
    )
    ca2 = np.array(
        [
            [0, -p.Z_wdot * w, p.Y_vdot * v],
            [p.Z_wdot * w, 0, -p.X_udot * u],
            [-p.Y_vdot * v, p.X_udot * u, 0],
        ]
    )
    ca4 = np.array(
        [
            [0, -p.N_rdot * r, p.M_qdot * q],
            [p.N_rdot * r, 0, -p.K_pdot * pp],
            [-p.M_qdot * q, p.K_pdot * pp, 0],
        ]
    )
    C = np.zeros((6, 6))
    C[:3, 3:] = crb2 + ca2
    C[3:, :3] = crb2 + ca2
    C[3:, 3:] = crb4 + ca4
    return C


@pytest.fixture
def model() -> RovModel:
    return RovModel(RovParams())


# --- Coriolis ---------------------------------------------------------------------------
def test_coriolis_equals_fossen_textbook_sum(model: RovModel, rng: np.random.Generator) -> None:
    p = model.params
    M_RB_ref = np.diag([p.m, p.m, p.m, p.Ix, p.Iy, p.Iz])
    M_A_ref = -np.diag([p.X_udot, p.Y_vdot, p.Z_wdot, p.K_pdot, p.M_qdot, p.N_rdot])
    for _ in range(50):
        nu = rng.normal(scale=[1, 1, 1, 0.3, 0.3, 0.3])
        ref = _c_rb_fossen(p.m, M_RB_ref[3:, 3:], nu) + _c_a_fossen(M_A_ref, nu)
        C = model.coriolis(nu)
        np.testing.assert_allclose(C @ nu, ref @ nu, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(C, ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(C, _c_paper(p, nu), rtol=1e-12, atol=1e-9)


def test_coriolis_is_skew_and_does_no_work(model: RovModel, rng: np.random.Generator) -> None:
    for _ in range(50):
        nu = rng.normal(scale=[2, 2, 2, 0.5, 0.5, 0.5])
        C = model.coriolis(nu)
        scale = np.abs(C).max() * np.abs(nu).max() ** 2
        assert abs(nu @ C @ nu) <= 1e-13 * scale
        np.testing.assert_allclose(C, -C.T, atol=1e-9)


def test_mass_matrix_table1(model: RovModel) -> None:
    np.testing.assert_allclose(
        np.diag(model.M),
        [4187.5 + 3179, 4187.5 + 4546, 4187.5 + 7282, 2038 + 4516, 3587 + 6035, 3587 + 3614],
    )


def test_damping_linear_plus_quadratic(model: RovModel) -> None:
    nu_r = np.array([0.5, -0.2, 0.1, -0.3, 0.05, 0.2])
    lin = np.array([1347, 2401, 4451, 5013, 4527, 5684.0])
    quad = np.array([1924, 2381, 517, 1513, 2178, 2033.0])
    np.testing.assert_allclose(model.damping(nu_r), np.diag(lin + quad * np.abs(nu_r)))


# --- scalar fast path vs matrix reference -------------------------------------------------
@pytest.mark.parametrize("form", list(DynamicsForm))
@pytest.mark.parametrize("restoring", [False, True])
def test_nu_dot_fast_equals_matrix(
    form: DynamicsForm, restoring: bool, rng: np.random.Generator
) -> None:
    model = RovModel(RovParams(), restoring=restoring)
    for _ in range(50):
        eta = rng.uniform(-1, 1, 6) * [10, 10, 10, 0.8, 0.8, 3]
        nu = rng.normal(scale=[1, 1, 1, 0.2, 0.2, 0.2])
        tau = rng.normal(scale=2000, size=6)
        v_c = np.r_[rng.normal(scale=0.3, size=3), 0, 0, 0]
        fast = np.array(model.nu_dot(eta, nu, tau, v_c, form))
        ref = model.nu_dot_matrix(eta, nu, tau, v_c, form)
        np.testing.assert_allclose(fast, ref, rtol=1e-11, atol=1e-13)


def test_fossen_form_adds_M_nu_c_dot(model: RovModel) -> None:
    # independent: M (nu_dot_fossen - nu_dot_paper) = M nu_c_dot, nu_c_dot = -omega x nu_c
    eta = np.array([0, 0, 0, 0.1, -0.2, 0.7])
    nu = np.array([0.3, 0.1, -0.2, 0.05, -0.1, 0.2])
    v_c = np.array([-0.3, 0.3, 0.3, 0, 0, 0])
    tau = np.zeros(6)
    diff = model.nu_dot_matrix(eta, nu, tau, v_c, DynamicsForm.fossen) - model.nu_dot_matrix(
        eta, nu, tau, v_c, DynamicsForm.paper
    )
    nu_c = model.nu_c_body(eta, v_c)[:3]
    np.testing.assert_allclose(diff[:3], -np.cross(nu[3:], nu_c), atol=1e-14)
    np.testing.assert_allclose(diff[3:], 0, atol=1e-14)


# --- restoring (eq 17) -----------------------------------------------------------------
def test_restoring_zero_by_default(rng: np.random.Generator) -> None:
    model = RovModel(RovParams())
    for _ in range(10):
        assert np.all(model.restoring(rng.normal(size=6)) == 0)


def test_restoring_matches_eq17_with_zb(rng: np.random.Generator) -> None:
    p = RovParams()
    assert p.z_b == -0.39 and p.x_b == 0 and p.y_b == 0
    model = RovModel(p, restoring=True)
    B = p.m * p.g  # W = B
    xb, yb, zb = 0.0, 0.0, -0.39
    for _ in range(20):
        eta = rng.uniform(-1, 1, 6)
        phi, th = eta[3], eta[4]
        ref = np.array(
            [
                0.0,  # (W - B) sin(theta)
                0.0,
                0.0,
                yb * B * np.cos(th) * np.cos(phi) - zb * B * np.cos(th) * np.sin(phi),
                -zb * B * np.sin(th) - xb * B * np.cos(th) * np.cos(phi),
                xb * B * np.cos(th) * np.sin(phi) + yb * B * np.sin(th),
            ]
        )
        np.testing.assert_allclose(model.restoring(eta), ref, rtol=1e-13, atol=1e-9)


def test_restoring_general_cb_matches_fossen_vector_form(rng: np.random.Generator) -> None:
    # g(eta) moment = -r_b x f_B with f_B = R^T [0, 0, -B] (W = B, CG at origin)
    p = RovParams(x_b=0.1, y_b=-0.05, z_b=-0.39)
    model = RovModel(p, restoring=True)
    from rovtrack.model.kinematics import Rzyx

    B = p.m * p.g
    r_b = np.array([p.x_b, p.y_b, p.z_b])
    for _ in range(20):
        eta = rng.uniform(-1, 1, 6)
        f_B = Rzyx(*eta[3:]).T @ np.array([0, 0, -B])
        ref = -np.cross(r_b, f_B)
        np.testing.assert_allclose(model.restoring(eta)[3:], ref, rtol=1e-12, atol=1e-8)


def test_restoring_rights_a_rolled_vehicle() -> None:
    # buoyancy above the CG (z_b < 0, z down) gives a righting roll moment: phi_dot_dot < 0
    model = RovModel(RovParams(), restoring=True)
    eta = np.array([0, 0, 0, 0.2, 0, 0])
    acc = model.nu_dot(eta, np.zeros(6), np.zeros(6), np.zeros(6), DynamicsForm.paper)
    assert acc[3] < 0


# --- plant: free deceleration under linear damping only -----------------------------------
_LIN_ONLY = dict(X_uu=0.0, Y_vv=0.0, Z_ww=0.0, K_pp=0.0, M_qq=0.0, N_rr=0.0)


def _surge_exact(t: float, u0: float, p: RovParams) -> tuple[float, float]:
    tc = (p.m - p.X_udot) / p.X_u
    return u0 * math.exp(-t / tc), u0 * tc * (1.0 - math.exp(-t / tc))


def _surge_errors(integrator: Integrator, substeps: int, dt: float = 2.0, n: int = 5):
    p = RovParams(**_LIN_ONLY)
    plant = Plant(RovModel(p), dt, integrator, substeps)
    u0 = 1.5
    x = np.zeros(12)
    x[6] = u0
    zero = np.zeros(6)
    for _ in range(n):
        x = plant.step(x, zero, zero)
    u_ex, x_ex = _surge_exact(n * dt, u0, p)
    return x, abs(x[6] - u_ex), abs(x[0] - x_ex)


def test_free_deceleration_matches_exponential() -> None:
    x, eu, ex = _surge_errors(Integrator.rk4, 20, dt=0.5, n=40)
    assert eu < 1e-10 and ex < 1e-9
    # nothing but surge moves
    np.testing.assert_array_equal(x[[1, 2, 3, 4, 5, 7, 8, 9, 10, 11]], 0.0)


def test_rk4_converges_at_fourth_order() -> None:
    errs = [_surge_errors(Integrator.rk4, s) for s in (2, 4, 8, 16)]
    for (_, eu1, ex1), (_, eu2, ex2) in zip(errs[:-1], errs[1:], strict=True):
        assert 14.5 < eu1 / eu2 < 18.5
        assert 14.5 < ex1 / ex2 < 18.5


def test_euler_converges_at_first_order() -> None:
    errs = [_surge_errors(Integrator.euler, s) for s in (4, 8, 16, 32)]
    for (_, eu1, ex1), (_, eu2, ex2) in zip(errs[:-1], errs[1:], strict=True):
        assert 1.8 < eu1 / eu2 < 2.2
        assert 1.8 < ex1 / ex2 < 2.2


def test_euler_single_step_is_the_paper_scheme() -> None:
    # x(k+1) = x + T f(x): u1 = u0 (1 - T X_u / (m - X_udot)), x1 = T u0
    p = RovParams(**_LIN_ONLY)
    plant = Plant(RovModel(p), 0.5, Integrator.euler, 1)
    x = np.zeros(12)
    x[6] = 1.0
    x1 = plant.step(x, np.zeros(6), np.zeros(6))
    assert x1[6] == pytest.approx(1.0 - 0.5 * p.X_u / (p.m - p.X_udot), rel=1e-14)
    assert x1[0] == pytest.approx(0.5, rel=1e-14)


def test_plant_step_does_not_mutate_input() -> None:
    plant = Plant(RovModel(RovParams()), 0.5)
    x = np.zeros(12)
    x[6] = 1.0
    x_copy = x.copy()
    x1 = plant.step(x, np.ones(6), np.zeros(6))
    np.testing.assert_array_equal(x, x_copy)
    assert not np.array_equal(x1, x)


def test_plant_zero_order_hold_constant_force() -> None:
    # linear surge with constant thrust: u -> tau / X_u exponentially (closed form)
    p = RovParams(**_LIN_ONLY)
    plant = Plant(RovModel(p), 0.5, Integrator.rk4, 10)
    tau = np.array([500.0, 0, 0, 0, 0, 0])
    x = np.zeros(12)
    for _ in range(20):
        x = plant.step(x, tau, np.zeros(6))
    tc = (p.m - p.X_udot) / p.X_u
    u_inf = tau[0] / p.X_u
    assert x[6] == pytest.approx(u_inf * (1 - math.exp(-10.0 / tc)), rel=1e-9)


# --- plant: constant current drift ----------------------------------------------------------
@pytest.mark.parametrize("form", list(DynamicsForm))
def test_constant_current_drifts_vehicle(form: DynamicsForm) -> None:
    from rovtrack.model.kinematics import Rzyx

    model = RovModel(RovParams())
    dt = 0.5
    plant = Plant(model, dt, Integrator.rk4, 2, form)
    v_c = np.array([-0.3, 0.3, 0.3, 0, 0, 0])
    x = np.zeros(12)
    x[5] = 0.6  # a non-zero heading, so the body-frame current is not v_c itself
    zero = np.zeros(6)
    n = 600
    pos = []
    for _ in range(n):
        x = plant.step(x, zero, v_c)
        pos.append(x[:3].copy())
    R = Rzyx(*x[3:6])
    np.testing.assert_allclose(x[6:9], R.T @ v_c[:3], atol=1e-5)
    np.testing.assert_allclose(x[9:], 0.0, atol=1e-6)
    vel = (pos[-1] - pos[-101]) / (100 * dt)
    np.testing.assert_allclose(vel, v_c[:3], atol=1e-5)


def test_plant_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError):
        Plant(RovModel(RovParams()), 0.0)
    with pytest.raises(ValueError):
        Plant(RovModel(RovParams()), 0.5, substeps=0)
