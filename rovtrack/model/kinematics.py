"""Fossen's ZYX Euler-angle kinematics, eqs 1-4 of the paper with its typos fixed.

The paper prints ``a21 = cos(phi) sin(psi)`` (a typo for ``cos(theta) sin(psi)``) and omits
``b33 = cos(phi)/cos(theta)``; both are taken from Fossen's ``Rzyx`` and ``Tzyx``
(PAPER_NOTES 1). ``eta = [x, y, z, phi, theta, psi]``, ``nu = [u, v, w, p, q, r]``.
All functions are pure; angles in radians.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: |cos(theta)| below this is treated as the pitch singularity of T(eta).
COS_THETA_MIN = 1e-6


class KinematicSingularityError(ArithmeticError):
    """Raised when the pitch angle reaches the +-90 deg singularity of ``Tzyx``."""


def Smtrx(a: Array) -> Array:
    """Skew-symmetric matrix with ``Smtrx(a) @ b == cross(a, b)`` (Fossen ``Smtrx``)."""
    return np.array(
        [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]], dtype=np.float64
    )


def Rzyx(phi: float, theta: float, psi: float) -> Array:
    """Body-to-inertial rotation ``R = Rz(psi) Ry(theta) Rx(phi)`` (eq 3, G_1)."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    return np.array(
        [
            [cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
            [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
            [-sth, cth * sphi, cth * cphi],
        ],
        dtype=np.float64,
    )


def Tzyx(phi: float, theta: float) -> Array:
    """Euler-angle rate matrix ``eta_2_dot = T nu_2`` (eq 4, G_2, with b33 restored)."""
    cth = np.cos(theta)
    if abs(cth) < COS_THETA_MIN:
        raise KinematicSingularityError(f"pitch theta = {theta!r} rad is at the +-90 deg singularity")
    cphi, sphi = np.cos(phi), np.sin(phi)
    tth = np.sin(theta) / cth
    return np.array(
        [[1.0, sphi * tth, cphi * tth], [0.0, cphi, -sphi], [0.0, sphi / cth, cphi / cth]],
        dtype=np.float64,
    )


def Tzyx_inv(phi: float, theta: float) -> Array:
    """Inverse of :func:`Tzyx` (``nu_2 = T^-1 eta_2_dot``); defined at every attitude."""
    cphi, sphi = np.cos(phi), np.sin(phi)
    cth, sth = np.cos(theta), np.sin(theta)
    return np.array(
        [[1.0, 0.0, -sth], [0.0, cphi, cth * sphi], [0.0, -sphi, cth * cphi]], dtype=np.float64
    )


def J(eta: Array) -> Array:
    """6-DOF transformation ``eta_dot = J(eta) nu`` (eqs 1-2: G = blkdiag(G_1, G_2))."""
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(eta[3], eta[4], eta[5])
    out[3:, 3:] = Tzyx(eta[3], eta[4])
    return out


def J_inv(eta: Array) -> Array:
    """Inverse of :func:`J`: ``blkdiag(R^T, T^-1)`` (used in eq 16, ``d_c = G^-1 d_cg``)."""
    out = np.zeros((6, 6))
    out[:3, :3] = Rzyx(eta[3], eta[4], eta[5]).T
    out[3:, 3:] = Tzyx_inv(eta[3], eta[4])
    return out


def current_to_body(eta: Array, d_cg: Array) -> Array:
    """Eq 16: body-frame current ``d_c = G^-1 d_cg`` from the inertial-frame current ``d_cg``."""
    return J_inv(eta) @ d_cg


def wrap_angle(a: Array) -> Array:
    """Wrap angles to ``[-pi, pi)``."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def eta_dot(eta: Array, nu: Array) -> tuple[float, float, float, float, float, float]:
    """``J(eta) @ nu`` written out in scalars (the plant's hot path; equals :func:`J`)."""

    phi, th, psi = float(eta[3]), float(eta[4]), float(eta[5])
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(th), math.sin(th)
    if abs(cth) < COS_THETA_MIN:
        raise KinematicSingularityError(f"pitch theta = {th!r} rad is at the +-90 deg singularity")
    cpsi, spsi = math.cos(psi), math.sin(psi)
    u, v, w, p, q, r = (float(nu[i]) for i in range(6))
    xd = cpsi * cth * u + (-spsi * cphi + cpsi * sth * sphi) * v + (spsi * sphi + cpsi * cphi * sth) * w
    yd = spsi * cth * u + (cpsi * cphi + sphi * sth * spsi) * v + (-cpsi * sphi + sth * spsi * cphi) * w
    zd = -sth * u + cth * sphi * v + cth * cphi * w
    phid = p + (sphi * q + cphi * r) * sth / cth
    thd = cphi * q - sphi * r
    psid = (sphi * q + cphi * r) / cth
    return (xd, yd, zd, phid, thd, psid)
