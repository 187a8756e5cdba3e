"""SimLog, the record of one closed-loop run, and its HDF5 schema (``log.h5``).

Time-major datasets, ``n`` control steps (fewer if the run diverged)::

    t              (n,)      time t_k of step k [s]
    x              (n+1, 12) true state [x,y,z,phi,theta,psi,u,v,w,p,q,r] at t_0..t_n
    x_hat          (n, 12)   state estimate the controller used at step k
    d_hat          (n, 6)    body-frame current estimate used at step k (eq 27) [m/s]
    y              (n, 6)    measurement y(k) = K x(k) + F n(k) (eq 22)
    tau            (n, 6)    generalised force held over [t_k, t_k+1) [N, N m]
    h              (n, 6)    increment h*_1(k) (eq 74) [N, N m]
    thrust         (n, 7)    per-thruster force F_p (eq 75) [N]
    current        (n, 6)    true inertial-frame current over step k [m/s]
    current_body   (n, 6)    true body-frame current at t_k (eq 16) [m/s]
    ref            (n+1, 6)  desired pose at t_0..t_n [m, rad]
    qp_status      (n,)      0 solved, 1 iteration limit, 2 failed (fallback h = 0)
    qp_iterations  (n,)      piqp iterations (0: the unconstrained minimiser was inside the bounds)
    qp_time        (n,)      QP solve wall time: Cholesky check, then piqp update + solve [s]
    step_time      (n,)      controller wall time per step: model + QP + allocation + ESKF [s]

Root attributes: ``config`` (resolved YAML), ``seed``, ``version``, ``versions`` (JSON),
``git_commit``, ``schema_version``, ``name``, ``n_steps_planned``, ``dt``, ``diverged``,
``diverged_time`` (NaN if not), ``diverged_reason``.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field, fields
from pathlib import Path

import h5py
import numpy as np

from rovtrack._types import Array

SCHEMA_VERSION = 1

_DATASETS = (
    "t", "x", "x_hat", "d_hat", "y", "tau", "h", "thrust", "current", "current_body", "ref",
    "qp_status", "qp_iterations", "qp_time", "step_time",
)


@dataclass
class SimLog:
    """Arrays of one run (see the module docstring for shapes and units) and its provenance."""

    t: Array
    x: Array
    x_hat: Array
    d_hat: Array
    y: Array
    tau: Array
    h: Array
    thrust: Array
    current: Array
    current_body: Array
    ref: Array
    qp_status: np.ndarray
    qp_iterations: np.ndarray
    qp_time: Array
    step_time: Array
    config: str = ""
    name: str = ""
    seed: int = 0
    dt: float = 0.0
    n_steps_planned: int = 0
    diverged: bool = False
    diverged_time: float = float("nan")
    diverged_reason: str = ""
    version: str = ""
    versions: dict[str, str] = field(default_factory=dict)
    git_commit: str = ""

    @property
    def n(self) -> int:
        return len(self.t)

    @classmethod
    def allocate(cls, n: int) -> SimLog:
        """Preallocated arrays for ``n`` steps (NaN-filled floats)."""
        def nan(*shape: int) -> Array:
            return np.full(shape, np.nan)

        return cls(
            t=nan(n), x=nan(n + 1, 12), x_hat=nan(n, 12), d_hat=nan(n, 6), y=nan(n, 6),
            tau=nan(n, 6), h=nan(n, 6), thrust=nan(n, 7), current=nan(n, 6),
            current_body=nan(n, 6), ref=nan(n + 1, 6), qp_status=np.zeros(n, dtype=np.int8),
            qp_iterations=np.zeros(n, dtype=np.int32), qp_time=nan(n), step_time=nan(n),
        )

    def truncate(self, n: int) -> None:
        """Keep the first ``n`` steps (and ``n + 1`` states)."""
        for name in _DATASETS:
            a = getattr(self, name)
            setattr(self, name, a[: n + 1] if name in ("x", "ref") else a[:n])


@functools.cache
def _umask() -> int:
    """The process umask (read once: ``os.umask`` can only be read by setting it)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_write(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``
    (``os.replace``, atomic on one file system), on any error it is removed, so ``path`` is
    either the old file or the whole new one, never a partial write."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a normal file honours the umask
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_h5(log: SimLog, path: str | Path) -> Path:
    """Write ``log`` to ``path`` atomically (temporary file, then rename)."""
    path = Path(path)
    attrs = {
        "schema_version": SCHEMA_VERSION, "config": log.config, "name": log.name,
        "seed": log.seed, "dt": log.dt, "n_steps_planned": log.n_steps_planned,
        "diverged": log.diverged, "diverged_time": log.diverged_time,
        "diverged_reason": log.diverged_reason, "version": log.version,
        "versions": json.dumps(log.versions), "git_commit": log.git_commit,
    }
    with atomic_write(path) as tmp, h5py.File(tmp, "w") as f:
        for name in _DATASETS:
            f.create_dataset(name, data=getattr(log, name))
        f.attrs.update(attrs)
    return path


def read_h5(path: str | Path) -> SimLog:
    """Read a ``log.h5`` written by :func:`write_h5`."""
    with h5py.File(path, "r") as f:
        arrays = {name: f[name][()] for name in _DATASETS}
        a = f.attrs
        scalars = dict(
            config=str(a["config"]), name=str(a["name"]), seed=int(a["seed"]), dt=float(a["dt"]),
            n_steps_planned=int(a["n_steps_planned"]), diverged=bool(a["diverged"]),
            diverged_time=float(a["diverged_time"]), diverged_reason=str(a["diverged_reason"]),
            version=str(a["version"]), versions=json.loads(str(a["versions"])),
            git_commit=str(a["git_commit"]),
        )
    known = {f.name for f in fields(SimLog)}
    return SimLog(**{k: v for k, v in {**arrays, **scalars}.items() if k in known})
