"""``waypoints``: a smooth path through given points, timed within a speed and an acceleration
limit, with optional stops.

Path. The points are split into *sections* at every interior point with ``hold > 0`` (the
vehicle stops there). Each section is a natural cubic spline through its points in the
chord-length parameter ``u`` (``scipy.interpolate.CubicSpline``, ``bc_type="natural"``; two
points give a straight leg), sampled densely (every ``h <= 0.1 m`` of chord, at least 8
samples per leg; every waypoint is a sample) and reparametrised by arc length ``s`` as a
cubic Hermite curve through the samples with their unit tangents
(``scipy.interpolate.CubicHermiteSpline``): ``|dp/ds| = 1`` at every sample, and the curve
passes through every waypoint.

Timing. Along each section the speed ``v(s)`` is the fastest profile that starts and ends
at rest with (1) ``v <= speed``, (2) the normal acceleration ``v^2 kappa(s) <= c_n
accel_max`` and (3) the tangential acceleration ``|dv/dt| <= c_t accel_max``
(a forward and a backward pass over the samples; ``c_n = c_t = 0.7`` so that
``sqrt(c_n^2 + c_t^2) < 1``); between samples the tangential acceleration is constant, so
``s(t)`` is piecewise quadratic (:class:`~.common.SpeedProfile`). The whole acceleration
``d2p/dt2 = p''(s) v^2 + p'(s) dv/dt`` is then checked on three instants of every piece, and
the budgets (and the speed, for ``|dp/dt| <= speed``) shrink by the excess and the profile is
rebuilt until it holds. The result: position and velocity continuous, acceleration bounded
by ``accel_max`` and piecewise continuous (it jumps where the tangential acceleration
switches).

Holds: at a point with ``hold = T > 0`` the vehicle rests for ``T`` seconds (``hold`` of
the first point delays the start; of the last point, nothing: the last point is held for
ever). Before ``t = 0`` the first point is held.

Yaw. ``constant``: ``psi``. ``along_path``: ``psi(s) = atan2(dy/ds, dx/ds)`` on the samples
whose horizontal tangent is at least ``MIN_HORIZONTAL`` of the unit tangent, unwrapped,
interpolated by a PCHIP in ``s`` (monotone between samples, no overshoot): across a
(near-)vertical stretch the heading turns monotonically from the heading before it to the
heading after it, spread over the stretch's length; before the first horizontal motion of
a section the heading of that motion is held (a mission that starts with a vertical leg
starts turned to its first horizontal leg); a section without horizontal motion holds the
previous heading (``psi`` of the config for the first). During a hold the heading
turns from the arrival to the departure heading by a quintic blend over the hold (zero rate
and acceleration at both ends); rates ``psi'(s) ds/dt`` and accelerations
``psi''(s) (ds/dt)^2 + psi'(s) d2s/dt2`` are the exact derivatives of this heading.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Annotated, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, Field, field_validator, model_validator
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PchipInterpolator

from rovtrack._types import STRICT, Array, Vec3
from rovtrack.model.trajectories.common import (
    MIN_HORIZONTAL,
    SpeedProfile,
    YawMode,
    eta_rows,
    limited_speeds,
    nearest_turn,
    quintic_blend,
)

#: densest sampling of the path [m] (of chord), fewest samples per leg, most per section
SAMPLE_STEP, MIN_SAMPLES, MAX_SAMPLES = 0.1, 8, 40_000
#: shares of accel_max for the normal and the tangential acceleration
C_NORMAL = C_TANGENTIAL = 0.7
#: two consecutive points closer than this are one point [m]
MIN_DISTANCE = 1e-6

_NonNeg = Annotated[float, Field(ge=0)]


@dataclass(frozen=True)
class Section:
    """One stop-to-stop piece: the arc-length path, its speed profile and its heading."""

    path: CubicHermiteSpline  # s -> p (3)
    profile: SpeedProfile
    heading: PchipInterpolator  # s -> psi
    knots: NDArray[np.intp]  # sample index of each of its waypoints

    def evaluate(self, tau: Array) -> tuple[Array, ...]:
        """``(p, dp/dt, d2p/dt2, psi, dpsi/dt, d2psi/dt2)`` at the times ``tau`` from its start."""
        s, sd, sdd = self.profile.evaluate(tau)
        p, dp, ddp = self.path(s), self.path(s, 1), self.path(s, 2)
        h, dh, ddh = self.heading(s), self.heading(s, 1), self.heading(s, 2)
        return (p, dp * sd[:, None], ddp * (sd**2)[:, None] + dp * sdd[:, None],
                h, dh * sd, ddh * sd**2 + dh * sdd)


def _samples(u: Array) -> tuple[Array, NDArray[np.intp]]:
    """The parameter samples of a section with knots ``u`` and each knot's sample index."""
    step = max(SAMPLE_STEP, u[-1] / MAX_SAMPLES)
    parts, knots, n = [], [0], 0
    for a, b in zip(u[:-1], u[1:], strict=True):
        k = max(MIN_SAMPLES, int(np.ceil((b - a) / step)))
        parts.append(np.linspace(a, b, k + 1)[:-1])
        n += k
        knots.append(n)
    return np.concatenate([*parts, u[-1:]]), np.array(knots, dtype=np.intp)


def _headings(s: Array, tangent: Array, held: float) -> PchipInterpolator:
    """``psi(s)``: ``atan2`` of the horizontal tangent on the samples that have one (at least
    ``MIN_HORIZONTAL`` of the unit tangent), unwrapped, starting within pi of ``held``; a PCHIP
    through them, so that across a stretch without a heading (a vertical leg) it turns
    monotonically from the heading before to the heading after, and before the first (after
    the last) such sample it is held. No sample with a heading: ``held`` throughout."""
    ok = np.hypot(tangent[:, 0], tangent[:, 1]) >= MIN_HORIZONTAL
    if not ok.any():
        return PchipInterpolator(s[[0, -1]], [held, held])
    idx = np.flatnonzero(ok)
    psi = np.unwrap(np.arctan2(tangent[idx, 1], tangent[idx, 0]))
    psi += nearest_turn(psi[0], held) - psi[0]
    if idx[0] > 0:  # held from the section's start
        idx, psi = np.r_[0, idx], np.r_[psi[0], psi]
    if idx[-1] < len(s) - 1:  # held to its end
        idx, psi = np.r_[idx, len(s) - 1], np.r_[psi, psi[-1]]
    return PchipInterpolator(s[idx], psi)


def _section(points: Array, speed: float, accel: float, held: float, first: int = 0) -> Section:
    """The section through ``points`` (k, 3; the first is waypoint ``first``), at rest at both
    ends, the heading from ``held``."""
    u = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    spline = CubicSpline(u, points, bc_type="natural")
    g, knots = _samples(u)
    d, dd = spline(g, 1), spline(g, 2)
    # arc length: 3-point Gauss-Legendre on every sample interval
    x, w = np.polynomial.legendre.leggauss(3)
    mid, half = (g[1:] + g[:-1]) / 2, (g[1:] - g[:-1]) / 2
    speed_u = np.linalg.norm(spline(mid[:, None] + half[:, None] * x, 1), axis=2)
    s = np.concatenate([[0.0], np.cumsum(half * (speed_u @ w))])
    sigma = np.linalg.norm(d, axis=1)
    if sigma.min() <= 1e-9:  # a cusp: the path doubles back on itself
        at = first + int(np.argmin(np.abs(knots - np.argmin(sigma))))
        raise ValueError(f"trajectory.points: the path doubles back at point {at} (the spline through "
                         f"the points has no direction there): give point {at} a hold > 0 (a stop)")
    tangent = d / sigma[:, None]
    kappa = np.linalg.norm(np.cross(d, dd), axis=1) / sigma**3
    p = spline(g)
    p[knots] = points  # exact
    path = CubicHermiteSpline(s, p, tangent)
    heading = _headings(s, tangent, held)
    c_n, c_t, v_top = C_NORMAL, C_TANGENTIAL, speed
    for _ in range(8):
        v_max = np.minimum(v_top, np.sqrt(c_n * accel / np.maximum(kappa, 1e-12)))
        profile = SpeedProfile(s, limited_speeds(s, v_max, c_t * accel))
        sec = Section(path, profile, heading, knots)
        dt = np.diff(profile.t0)
        tau = np.concatenate([profile.t0[:-1] + f * dt for f in (0.0, 0.5, 0.999)])
        _, vel, acc, *_ = sec.evaluate(tau)
        a_peak, v_peak = np.linalg.norm(acc, axis=1).max(), np.linalg.norm(vel, axis=1).max()
        if a_peak <= accel and v_peak <= speed:
            return sec
        if a_peak > accel:
            c_n, c_t = c_n * 0.98 * accel / a_peak, c_t * 0.98 * accel / a_peak
        if v_peak > speed:
            v_top *= 0.999 * speed / v_peak
    raise ValueError("trajectory.points: no speed profile within speed and accel_max was found")


class WaypointsTrajectory(BaseModel):
    """A smooth path through ``points`` at up to ``speed``, within ``accel_max``, with stops."""

    model_config = STRICT
    kind: Literal["waypoints"] = "waypoints"
    points: list[Vec3] = Field(
        min_length=2, description="waypoints [[x, y, z], ...] [m], at least 2, consecutive ones distinct"
    )
    speed: float = Field(default=0.5, gt=0, description="cruise speed, the largest |dp/dt| [m/s]")
    accel_max: float = Field(default=0.05, gt=0, description="largest |d2p/dt2| [m/s^2]")
    hold: list[_NonNeg] | None = Field(
        default=None, description="rest at each point [s] (one per point; default: no stops)"
    )
    yaw: YawMode = Field(
        default=YawMode.along_path,
        description="along_path: the horizontal path direction, held on vertical legs and turned "
        "during holds | constant: psi",
    )
    psi: float = Field(
        default=0.0, description="heading [rad]: for yaw constant, or held before the first horizontal motion"
    )

    @field_validator("points")
    @classmethod
    def _distinct(cls, points: list[list[float]]) -> list[list[float]]:
        gaps = np.linalg.norm(np.diff(np.asarray(points, dtype=float), axis=0), axis=1)
        same = [i for i, g in enumerate(gaps) if g < MIN_DISTANCE]
        if same:
            pairs = ", ".join(f"{i} and {i + 1}" for i in same)
            raise ValueError(
                f"consecutive points must be distinct (> {MIN_DISTANCE:g} m apart): points {pairs} coincide"
            )
        return points

    @model_validator(mode="after")
    def _check(self) -> WaypointsTrajectory:
        if self.hold is not None and len(self.hold) != len(self.points):
            raise ValueError(
                f"trajectory.hold: {len(self.hold)} entries for {len(self.points)} points: give one per point"
            )
        _ = self.plan  # build it now: a failure is a config error
        return self

    @cached_property
    def plan(self) -> tuple[list[Section], Array]:
        """The sections and the start time of each [s]."""
        pts = np.asarray(self.points, dtype=np.float64)
        hold = np.zeros(len(pts)) if self.hold is None else np.asarray(self.hold, dtype=np.float64)
        cuts = [0, *[i for i in range(1, len(pts) - 1) if hold[i] > 0], len(pts) - 1]
        sections: list[Section] = []
        starts = [hold[0]]
        held = self.psi
        for a, b in zip(cuts[:-1], cuts[1:], strict=True):
            sec = _section(pts[a : b + 1], self.speed, self.accel_max, held, a)
            sections.append(sec)
            held = float(sec.heading(sec.profile.s_end))
            starts.append(starts[-1] + sec.profile.duration + hold[b])
        return sections, np.array(starts)

    def schedule(self) -> tuple[Array, Array]:
        """``(arrival, departure)`` time of each point [s] (equal where it does not stop)."""
        sections, starts = self.plan
        arrive = [0.0]
        depart = [float(starts[0])]
        for k, sec in enumerate(sections):
            t_knots = starts[k] + sec.profile.t0[sec.knots]
            arrive += list(t_knots[1:])
            depart += list(t_knots[1:-1]) + [float(starts[k + 1])]
        return np.array(arrive), np.array(depart)

    @property
    def duration(self) -> float:
        """Arrival time at the last point [s]."""
        return float(self.schedule()[0][-1])

    def _eval(self, t: np.ndarray) -> tuple[Array, ...]:
        t = np.asarray(t, dtype=np.float64)
        sections, starts = self.plan
        n = len(t)
        p, dp, ddp = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        h, dh, ddh = np.empty(n), np.empty(n), np.empty(n)
        k_of = np.clip(np.searchsorted(starts[:-1], t, side="right") - 1, 0, len(sections) - 1)
        for k, sec in enumerate(sections):
            m = k_of == k
            if not m.any():
                continue
            tau = t[m] - starts[k]
            p[m], dp[m], ddp[m], h[m], dh[m], ddh[m] = sec.evaluate(tau)
            end = sec.profile.duration
            if k + 1 < len(sections) and starts[k + 1] > starts[k] + end:  # the turn during a hold
                nxt = sections[k + 1]
                h_end, h_next = float(sec.heading(sec.profile.s_end)), float(nxt.heading(0.0))
                b, db, ddb = quintic_blend(tau - end, starts[k + 1] - starts[k] - end)
                h[m] += (h_next - h_end) * b
                dh[m] += (h_next - h_end) * db
                ddh[m] += (h_next - h_end) * ddb
        if self.yaw is YawMode.constant:
            h[:], dh[:], ddh[:] = self.psi, 0.0, 0.0
        return p, dp, ddp, h, dh, ddh

    def pose(self, t: np.ndarray) -> Array:
        p, _, _, h, _, _ = self._eval(t)
        return eta_rows(p, h)

    def velocity(self, t: np.ndarray) -> Array:
        """``d eta / dt`` [m/s, rad/s], ``(len(t), 6)``."""
        _, dp, _, _, dh, _ = self._eval(t)
        return eta_rows(dp, dh)

    def acceleration(self, t: np.ndarray) -> Array:
        """``d^2 eta / dt^2`` [m/s^2, rad/s^2], ``(len(t), 6)``."""
        _, _, ddp, _, _, ddh = self._eval(t)
        return eta_rows(ddp, ddh)
