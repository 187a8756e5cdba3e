"""The plant's own discretisation, for controllers and estimators: one step of the truth's
integrator (RK4 or Euler with the plant's sub-steps) and its exact Jacobians.

``step(x, tau, v_c) -> (x+, A, B, E)`` with ``A = dx+/dx`` (12x12), ``B = dx+/dtau`` (12x6)
and ``E = dx+/dv_c`` (12x3), ``v_c`` the inertial-frame current velocity (eq 16's ``d_cg``,
held over the step as the plant holds it). ``x+`` is what :class:`~rovtrack.model.plant.Plant`
integrates, to round-off: the same scalar right-hand side (eqs 1-5 with Fossen's ``m2c``,
linear plus quadratic damping, optional restoring vector, paper or Fossen form), the same
stages. The Jacobians come from CasADi's algorithmic differentiation of those stages (not
finite differences).

Speed: the expression is generated as C once (vehicle parameters, sub-step length and the
Fossen-form switch are inputs, so one library serves every vehicle), compiled with the
system's C compiler and cached in ``$ROVTRACK_CACHE`` (default ``~/.cache/rovtrack``); a
process loads it in milliseconds. Without a compiler the same function runs in CasADi's
virtual machine, about 3x slower (a :class:`RuntimeWarning` says so).
:meth:`ExactModel.rollout` evaluates N steps in one call (``mapaccum``): the nominal
trajectory of a real-time-iteration MPC and every stage's Jacobians. The cache key is the
source of the expression (:func:`_rhs`, :func:`_step_functions`), the integrator and
CasADi's version, the compiler flags (:data:`CFLAGS`) and, for ``-march=native``, the CPU's
feature flags: a change of any of them builds a new library.
"""

from __future__ import annotations

import functools
import hashlib
import inspect
import os
import platform
import shutil
import subprocess
import tempfile
import warnings
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from rovtrack._types import Array
from rovtrack.model.plant import Integrator
from rovtrack.model.vehicle import DynamicsForm, RovModel

#: flags of the compiled step: -O3 for this machine (128 -> ~90 us a 10-step rollout against
#: -O2, benchmarks/bench.py group ltv), with floating-point contraction off so that no fused
#: multiply-add changes a result: the library computes what the -O2 build and the plant do
CFLAGS = ("-O3", "-march=native", "-ffp-contract=off")
#: the flags before (the benchmark's comparison)
CFLAGS_O2 = ("-O2",)

#: parameter vector: M diag (6), D_lin (6), D_quad (6), restoring arms B r_b - W r_g (3),
#: fossen (1), h (1), restoring W - B (1). The vehicle is an input of the compiled library (one
#: library serves every vehicle: a component's model and the truth's differ only in ``p``).
N_PARAMS = 24


def parameters(model: RovModel, dt: float, substeps: int, form: DynamicsForm) -> Array:
    """The parameter vector of :func:`_rhs` for ``model`` (restoring off: arms and W - B 0)."""
    rb = model._rb if model.restoring_on else (0.0, 0.0, 0.0)
    wb = model._wb if model.restoring_on else 0.0
    return np.array(
        [*model._md, *model._dl, *model._dq, *rb, float(form is DynamicsForm.fossen), dt / substeps, wb]
    )


def _rhs(x: Any, tau: Any, vc: Any, p: Any) -> Any:
    """``[J(eta) nu; nu_dot]``: :meth:`RovModel.nu_dot` and :func:`kinematics.eta_dot` term by
    term (the same operations in the same order), on CasADi symbols."""
    md, dl, dq, rb, fossen = p[0:6], p[6:12], p[12:18], p[18:21], p[21]
    phi, th, psi = x[3], x[4], x[5]
    cphi, sphi, cth, sth = ca.cos(phi), ca.sin(phi), ca.cos(th), ca.sin(th)
    cpsi, spsi = ca.cos(psi), ca.sin(psi)
    u, v, w, pr, q, r = (x[6 + i] for i in range(6))
    # eta_dot = J(eta) nu (eqs 1-4)
    tth = sth / cth
    xd = (cpsi * cth) * u + (-spsi * cphi + cpsi * sth * sphi) * v + (spsi * sphi + cpsi * cphi * sth) * w
    yd = (spsi * cth) * u + (cpsi * cphi + sphi * sth * spsi) * v + (-cpsi * sphi + sth * spsi * cphi) * w
    zd = (-sth) * u + (cth * sphi) * v + (cth * cphi) * w
    phid = pr + sphi * tth * q + cphi * tth * r
    thd = cphi * q - sphi * r
    psid = sphi / cth * q + cphi / cth * r
    # nu_c = R^T v_c (eq 16)
    vx, vy, vz = vc[0], vc[1], vc[2]
    uc = cpsi * cth * vx + spsi * cth * vy - sth * vz
    vcb = (-spsi * cphi + cpsi * sth * sphi) * vx + (cpsi * cphi + sphi * sth * spsi) * vy + cth * sphi * vz
    wc = (spsi * sphi + cpsi * cphi * sth) * vx + (-cpsi * sphi + sth * spsi * cphi) * vy + cth * cphi * vz
    ur, vr, wr = u - uc, v - vcb, w - wc
    a1, a2, a3 = md[0] * ur, md[1] * vr, md[2] * wr
    b1, b2, b3 = md[3] * pr, md[4] * q, md[5] * r
    c = (
        -(a2 * r - a3 * q), -(a3 * pr - a1 * r), -(a1 * q - a2 * pr),
        -(a2 * wr - a3 * vr) - (b2 * r - b3 * q),
        -(a3 * ur - a1 * wr) - (b3 * pr - b1 * r),
        -(a1 * vr - a2 * ur) - (b1 * q - b2 * pr),
    )
    nur = (ur, vr, wr, pr, q, r)
    f = [tau[i] - c[i] - (dl[i] + dq[i] * ca.fabs(nur[i])) * nur[i] for i in range(6)]
    xb, yb, zb, wb = rb[0], rb[1], rb[2], p[23]
    f[0] -= wb * sth
    f[1] -= -wb * cth * sphi
    f[2] -= -wb * cth * cphi
    f[3] -= yb * cth * cphi - zb * cth * sphi
    f[4] -= -zb * sth - xb * cth * cphi
    f[5] -= xb * cth * sphi + yb * sth
    f[0] += fossen * (md[0] * -(q * wc - r * vcb))
    f[1] += fossen * (md[1] * -(r * uc - pr * wc))
    f[2] += fossen * (md[2] * -(pr * vcb - q * uc))
    return ca.vertcat(xd, yd, zd, phid, thd, psid, *(f[i] / md[i] for i in range(6)))


def _step_functions(integrator: Integrator, substeps: int) -> tuple[ca.Function, ca.Function]:
    """``rov_step (x, tau, vc, p) -> (x+, A, B, E)`` and ``rov_step_xu`` without ``E`` (the
    rollout's: the controller holds the current, ~18 % fewer operations)."""
    x, tau, vc = ca.SX.sym("x", 12), ca.SX.sym("tau", 6), ca.SX.sym("vc", 3)
    p = ca.SX.sym("p", N_PARAMS)
    h = p[22]
    xs = x
    for _ in range(substeps):
        k1 = _rhs(xs, tau, vc, p)
        if integrator is Integrator.euler:
            xs = xs + h * k1
            continue
        k2 = _rhs(xs + k1 * (0.5 * h), tau, vc, p)
        k3 = _rhs(xs + k2 * (0.5 * h), tau, vc, p)
        k4 = _rhs(xs + k3 * h, tau, vc, p)
        xs = xs + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    jac = [ca.densify(ca.jacobian(xs, v)) for v in (x, tau, vc)]
    return (ca.Function("rov_step", [x, tau, vc, p], [xs, *jac], {"cse": True}),
            ca.Function("rov_step_xu", [x, tau, vc, p], [xs, *jac[:2]], {"cse": True}))


@functools.cache
def _cpu() -> str:
    """What ``-march=native`` compiles for: the CPU's feature flags (Linux), else the machine
    type; in the cache key, so a cache shared between machines never loads another CPU's code."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = next((ln for ln in f if ln.startswith(("flags", "Features"))), "")
    except OSError:
        flags = ""
    return hashlib.sha256(f"{platform.machine()}|{flags}".encode()).hexdigest()[:12]


@functools.cache
def rhs_function() -> ca.Function:
    """``(x, tau, v_c, p) -> x_dot = [J(eta) nu; nu_dot]`` (:func:`_rhs`, eqs 1-5): the plant's
    continuous right-hand side as a CasADi SX function, for a solver that discretises it
    itself (do-mpc's collocation, :mod:`rovtrack.control.dompc`); ``p`` from :func:`parameters`."""
    x, tau, vc = ca.SX.sym("x", 12), ca.SX.sym("tau", 6), ca.SX.sym("vc", 3)
    p = ca.SX.sym("p", N_PARAMS)
    return ca.Function("rov_rhs", [x, tau, vc, p], [_rhs(x, tau, vc, p)])


@functools.cache
def next_state_function(integrator: Integrator, substeps: int) -> ca.Function:
    """``(x, tau, v_c, p) -> x+``: the step of :func:`step_functions` without its Jacobians,
    as a CasADi SX function, for NLP solvers that differentiate it themselves (do-mpc,
    :mod:`rovtrack.control.dompc`); ``p`` from :func:`parameters`."""
    x, tau, vc = ca.SX.sym("x", 12), ca.SX.sym("tau", 6), ca.SX.sym("vc", 3)
    p = ca.SX.sym("p", N_PARAMS)
    x_next = _step_functions(integrator, substeps)[0](x, tau, vc, p)[0]
    return ca.Function("rov_next", [x, tau, vc, p], [x_next])


def _cache_dir() -> Path:
    return Path(os.environ.get("ROVTRACK_CACHE") or Path.home() / ".cache" / "rovtrack")


def _build(fns: tuple[ca.Function, ...], lib: Path, cflags: tuple[str, ...] = CFLAGS) -> None:
    """Generate C for ``fns`` (one library) and compile it into ``lib`` (atomically: parallel first uses
    each build, one rename wins)."""
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise OSError("no C compiler (cc, gcc or $CC)")
    lib.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=lib.parent) as tmp:
        gen = ca.CodeGenerator("rov_step.c", {"with_header": False})
        for fn in fns:
            gen.add(fn)
        gen.generate(tmp + os.sep)
        out = Path(tmp) / lib.name
        subprocess.run([cc, *cflags, "-shared", "-fPIC", str(Path(tmp) / "rov_step.c"), "-o", str(out)],
                       check=True, capture_output=True, timeout=900)
        os.replace(out, lib)


@functools.cache
def step_functions(
    integrator: Integrator, substeps: int, cflags: tuple[str, ...] = CFLAGS,
) -> tuple[ca.Function, ca.Function]:
    """:func:`_step_functions` of ``integrator`` with ``substeps`` sub-steps: the cached
    compiled library (built with ``cflags`` on the first use), else CasADi's virtual machine."""
    source = inspect.getsource(_rhs) + inspect.getsource(_step_functions)
    flags = " ".join(cflags) + (f" cpu={_cpu()}" if "-march=native" in cflags else "")
    key = hashlib.sha256(
        f"{integrator.value}|{substeps}|{ca.CasadiMeta.version()}|{flags}|{source}".encode()
    ).hexdigest()[:16]
    lib = _cache_dir() / f"rov_step_{key}.so"
    fns = None
    try:
        if not lib.is_file():
            fns = _step_functions(integrator, substeps)
            _build(fns, lib, cflags)
        return ca.external("rov_step", str(lib)), ca.external("rov_step_xu", str(lib))
    except (OSError, subprocess.SubprocessError, RuntimeError) as exc:
        warnings.warn(f"rovtrack.model.exact: not compiled ({exc}); using CasADi's virtual "
                      "machine (slower)", RuntimeWarning, stacklevel=2)
        return _step_functions(integrator, substeps) if fns is None else fns


@functools.cache
def _mapped(fn: ca.Function, name: str, N: int) -> ca.Function:
    """``fn`` mapped over ``N`` stages, its first output fed back as its first input (CasADi
    ``mapaccum``): built once per process and ``N`` (0.3-1 ms each), shared by every model."""
    return fn.mapaccum(name, N, [0], [0])


def _fortran(rows: int, cols: int) -> Array:
    """A zero ``(rows, cols)`` matrix in column-major order over one contiguous 1-D buffer
    (CasADi reads and writes the non-zeros column by column; its buffer binding wants a
    contiguous 1-D memoryview, which ``a.reshape(-1, order="A")`` gives without a copy)."""
    return np.zeros(rows * cols).reshape((rows, cols), order="F")


class ExactModel:
    """The plant's step for ``model`` (a controller's or estimator's own vehicle model).

    The results are preallocated buffers, overwritten by the next call of the same method:
    copy what you keep. No allocation per call besides CasADi's own.
    """

    def __init__(
        self, model: RovModel, dt: float, integrator: Integrator = Integrator.rk4,
        substeps: int = 2, form: DynamicsForm = DynamicsForm.paper,
        cflags: tuple[str, ...] = CFLAGS,
    ) -> None:
        self.model = model
        self.dt = dt
        self.p = parameters(model, dt, substeps, form)
        self._f, self._f_xu = step_functions(Integrator(integrator), int(substeps), tuple(cflags))
        # step(): argument and result buffers bound once (column-major, as CasADi's)
        self._x, self._tau, self._vc = np.zeros(12), np.zeros(6), np.zeros(3)
        self._xn = np.zeros(12)
        self._A, self._B, self._E = _fortran(12, 12), _fortran(12, 6), _fortran(12, 3)
        self._eval = self._bind(self._f, (self._x, self._tau, self._vc, self.p),
                                (self._xn, self._A, self._B, self._E))
        self._rollouts: dict[int, tuple[Any, tuple[Array, ...], tuple[Array, ...]]] = {}
        self._trajectories: dict[int, tuple[Any, tuple[Array, ...], tuple[Array, ...]]] = {}

    @staticmethod
    def _bind(fn: ca.Function, args: tuple[Array, ...], res: tuple[Array, ...]) -> Any:
        """Bind the arrays' memory (flat, column-major: see :func:`_fortran`) to ``fn``."""
        buf, evaluate = fn.buffer()
        for i, a in enumerate(args):
            buf.set_arg(i, memoryview(a.reshape(-1, order="A")))  # type: ignore[arg-type, call-arg]
        for i, a in enumerate(res):
            buf.set_res(i, memoryview(a.reshape(-1, order="A")))  # type: ignore[arg-type, call-arg]
        return buf, evaluate

    def step(self, x: Array, tau: Array, v_c: Array) -> tuple[Array, Array, Array, Array]:
        """``(x+ (12), A (12x12), B (12x6), E (12x3))`` of one control period."""
        self._x[:] = x
        self._tau[:] = tau
        self._vc[:] = v_c[:3]
        self._eval[1]()
        return self._xn, self._A, self._B, self._E

    def _mapped_eval(self, with_E: bool, x0: Array, taus: Array, v_cs: Array) -> tuple[Array, ...]:
        """Evaluate ``N = len(taus)`` mapped steps (``step`` with ``E`` or ``step_xu``
        without) from ``x0`` with ``v_cs (3, N)`` (or ``(3, 1)``: held); returns the result
        buffers ``(X (12, N), A (12, 12N), B (12, 6N)[, E (12, 3N)])``, column-major, bound
        once per ``N``."""
        N = len(taus)
        cache = self._trajectories if with_E else self._rollouts
        entry = cache.get(N)
        if entry is None:
            fn = _mapped(self._f, "rov_trajectory", N) if with_E else _mapped(self._f_xu, "rov_rollout", N)
            p = _fortran(N_PARAMS, N)
            p[...] = self.p[:, None]
            args: tuple[Array, ...] = (np.zeros(12), _fortran(6, N), _fortran(3, N), p)
            res: tuple[Array, ...] = (_fortran(12, N), _fortran(12, 12 * N), _fortran(12, 6 * N),
                                      *((_fortran(12, 3 * N),) if with_E else ()))
            entry = cache[N] = (self._bind(fn, args, res), args, res)
        (_, evaluate), args, res = entry
        args[0][:] = x0
        args[1][:] = taus.T
        args[2][:] = v_cs
        evaluate()
        return res

    @staticmethod
    def _stages(J: Array, N: int, cols: int) -> Array:
        """``(N, 12, cols)`` view of a ``12 x cols N`` column-major Jacobian buffer: column
        block j is stage j's."""
        return J.T.reshape(N, cols, 12).transpose(0, 2, 1)

    def rollout(self, x0: Array, taus: Array, v_c: Array) -> tuple[Array, Array, Array]:
        """``N`` steps from ``x0`` under ``taus (N, 6)`` with the current ``v_c`` held:
        states ``X (N, 12)`` at t_1..t_N and the stage Jacobians ``A (N, 12, 12)``,
        ``B (N, 12, 6)`` at the states t_0..t_{N-1} (views of the buffers)."""
        N = len(taus)
        X, A, B = self._mapped_eval(False, x0, taus, np.asarray(v_c[:3])[:, None])
        return X.T, self._stages(A, N, 12), self._stages(B, N, 6)

    def trajectory(self, x0: Array, taus: Array, v_cs: Array) -> tuple[Array, Array, Array]:
        """``N`` steps from ``x0`` under ``taus (N, 6)`` with the current ``v_cs (N, 3)`` of
        each step: states ``X (N, 12)`` at t_1..t_N and the stage Jacobians ``A (N, 12,
        12)`` and ``E = dx+/dv_c (N, 12, 3)`` at t_0..t_{N-1} (views of the buffers). Stage j
        is :meth:`step` at ``(x_j, taus[j], v_cs[j])`` to the bit (the same compiled
        function, mapped)."""
        N = len(taus)
        X, A, _, E = self._mapped_eval(True, x0, taus, v_cs.T)
        return X.T, self._stages(A, N, 12), self._stages(E, N, 3)
