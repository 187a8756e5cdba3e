"""Kinematics (eqs 1-4) against independently built rotations and identities."""

from __future__ import annotations

import numpy as np
import pytest

from rovtrack.model.kinematics import (
    J,
    J_inv,
    KinematicSingularityError,
    Rzyx,
    Smtrx,
    Tzyx,
    Tzyx_inv,
    current_to_body,
    eta_dot,
    wrap_angle,
)


def _Rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _Ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _Rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _random_eta(rng: np.random.Generator) -> np.ndarray:
    eta = rng.uniform(-10, 10, 6)
    eta[3] = rng.uniform(-np.pi, np.pi)
    eta[4] = rng.uniform(-1.4, 1.4)  # away from the pitch singularity
    eta[5] = rng.uniform(-np.pi, np.pi)
    return eta


def test_rzyx_is_product_of_elementary_rotations(rng: np.random.Generator) -> None:
    for _ in range(50):
        phi, th, psi = _random_eta(rng)[3:]
        np.testing.assert_allclose(Rzyx(phi, th, psi), _Rz(psi) @ _Ry(th) @ _Rx(phi), atol=1e-14)


def test_rzyx_fixes_paper_typo_a21() -> None:
    # the paper prints a21 = cos(phi) sin(psi); Fossen's (correct) entry is cos(theta) sin(psi)
    phi, th, psi = 0.7, 0.2, 0.4
    R = Rzyx(phi, th, psi)
    assert R[1, 0] == pytest.approx(np.cos(th) * np.sin(psi), abs=1e-15)
    assert abs(R[1, 0] - np.cos(phi) * np.sin(psi)) > 1e-2


def test_J_linear_block_is_a_rotation(rng: np.random.Generator) -> None:
    for _ in range(50):
        R = J(_random_eta(rng))[:3, :3]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-13)
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-13)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-13)


def test_J_block_structure(rng: np.random.Generator) -> None:
    eta = _random_eta(rng)
    Jm = J(eta)
    assert np.all(Jm[:3, 3:] == 0) and np.all(Jm[3:, :3] == 0)


def test_J_times_J_inv_is_identity(rng: np.random.Generator) -> None:
    for _ in range(50):
        eta = _random_eta(rng)
        np.testing.assert_allclose(J(eta) @ J_inv(eta), np.eye(6), atol=1e-12)
        np.testing.assert_allclose(J_inv(eta) @ J(eta), np.eye(6), atol=1e-12)
        np.testing.assert_allclose(J_inv(eta), np.linalg.inv(J(eta)), atol=1e-10)


def test_tzyx_against_euler_rate_definition(rng: np.random.Generator) -> None:
    # omega_body = e1 phi_dot + Rx^T e2 theta_dot + Rx^T Ry^T e3 psi_dot (ZYX Euler angles)
    e1, e2, e3 = np.eye(3)
    for _ in range(30):
        phi, th = _random_eta(rng)[3:5]
        Tinv = np.column_stack([e1, _Rx(phi).T @ e2, _Rx(phi).T @ _Ry(th).T @ e3])
        np.testing.assert_allclose(Tzyx_inv(phi, th), Tinv, atol=1e-14)
        np.testing.assert_allclose(Tzyx(phi, th) @ Tinv, np.eye(3), atol=1e-12)
        # b33 = cos(phi)/cos(theta), missing in the paper
        assert Tzyx(phi, th)[2, 2] == pytest.approx(np.cos(phi) / np.cos(th), rel=1e-13)


def test_eta_dot_equals_J_nu(rng: np.random.Generator) -> None:
    for _ in range(100):
        eta, nu = _random_eta(rng), rng.normal(size=6)
        np.testing.assert_allclose(np.array(eta_dot(eta, nu)), J(eta) @ nu, rtol=1e-13, atol=1e-13)


def test_rotation_rate_numerically(rng: np.random.Generator) -> None:
    # Rdot = R S(omega): finite difference of Rzyx along eta_dot = T omega
    phi, th, psi = 0.3, -0.5, 1.1
    omega = np.array([0.2, -0.1, 0.4])
    rates = Tzyx(phi, th) @ omega
    eps = 1e-6
    Rp = Rzyx(*(np.array([phi, th, psi]) + eps * rates))
    Rm = Rzyx(*(np.array([phi, th, psi]) - eps * rates))
    np.testing.assert_allclose((Rp - Rm) / (2 * eps), Rzyx(phi, th, psi) @ Smtrx(omega), atol=1e-8)


@pytest.mark.parametrize("theta", [np.pi / 2, -np.pi / 2, np.pi / 2 + 1e-9])
def test_tzyx_singularity_raises(theta: float) -> None:
    with pytest.raises(KinematicSingularityError):
        Tzyx(0.1, theta)
    with pytest.raises(KinematicSingularityError):
        J(np.array([0, 0, 0, 0.1, theta, 0.2]))
    with pytest.raises(KinematicSingularityError):
        eta_dot(np.array([0, 0, 0, 0.1, theta, 0.2]), np.ones(6))


def test_smtrx_is_cross_product(rng: np.random.Generator) -> None:
    a, b = rng.normal(size=3), rng.normal(size=3)
    np.testing.assert_allclose(Smtrx(a) @ b, np.cross(a, b), atol=1e-15)
    np.testing.assert_allclose(Smtrx(a), -Smtrx(a).T)


def test_current_to_body(rng: np.random.Generator) -> None:
    eta = _random_eta(rng)
    d_cg = np.r_[rng.normal(size=3), 0, 0, 0]
    d_c = current_to_body(eta, d_cg)
    R = _Rz(eta[5]) @ _Ry(eta[4]) @ _Rx(eta[3])
    np.testing.assert_allclose(d_c[:3], R.T @ d_cg[:3], atol=1e-14)
    np.testing.assert_allclose(d_c[3:], 0, atol=1e-15)


def test_wrap_angle() -> None:
    a = np.array([0.0, np.pi, -np.pi, 3 * np.pi / 2, -3 * np.pi / 2, 7.0])
    w = wrap_angle(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    np.testing.assert_allclose(np.cos(w), np.cos(a), atol=1e-14)
    np.testing.assert_allclose(np.sin(w), np.sin(a), atol=1e-14)
