"""Figures of one run (``rovtrack plot``): what a researcher looks at after ``rovtrack run``.

One page, ``run.png`` and ``run.pdf`` beside the log: the path (desired vs actual, 3D), the
position error (norm and per axis, log scale), the attitude (true, estimated, desired), the
current (true body-frame vs the ESKF's estimate), the generalised force and the 7 thruster
forces. A diverged run is drawn up to its end and marked.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rovtrack.sim.log import SimLog, atomic_write  # noqa: E402

AXIS_NAMES = ("x", "y", "z")
ANGLE_NAMES = ("phi", "theta", "psi")


def plot_run(log: SimLog, out_dir: str | Path, stem: str = "run") -> list[Path]:
    """Draw ``log`` into ``out_dir/<stem>.png`` and ``.pdf`` (atomic writes)."""
    out_dir = Path(out_dir)
    t_x = log.dt * np.arange(len(log.x))
    t = log.t
    finite = np.isfinite(log.x).all(axis=1)
    x, ref = log.x[finite], log.ref[finite]
    tx = t_x[finite]
    with plt.rc_context({"font.size": 8, "axes.grid": True, "grid.alpha": 0.3,
                         "legend.fontsize": 7, "savefig.dpi": 150}):
        fig = plt.figure(figsize=(10, 10))
        gs = fig.add_gridspec(3, 2)
        ax3 = fig.add_subplot(gs[0, 0], projection="3d")
        ax3.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k-", lw=1.0, label="desired")
        ax3.plot(x[:, 0], x[:, 1], x[:, 2], "C0-", lw=1.0, label="actual")
        ax3.set_xlabel("x [m]")
        ax3.set_ylabel("y [m]")
        ax3.set_zlabel("z [m] (down)")
        ax3.invert_zaxis()
        ax3.legend(loc="upper left")
        ax3.set_title("path")

        ax = fig.add_subplot(gs[0, 1])
        e = ref[:, :3] - x[:, :3]
        ax.semilogy(tx, np.linalg.norm(e, axis=1) + 1e-12, "k-", label="|e|")
        for i, n in enumerate(AXIS_NAMES):
            ax.semilogy(tx, np.abs(e[:, i]) + 1e-12, lw=0.7, label=f"|e_{n}|")
        if len(e):
            ax.set_ylim(bottom=max(1e-4 * float(np.max(np.linalg.norm(e, axis=1))), 1e-12))
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("position error [m]")
        ax.set_title("position error p_d - p")
        ax.legend(ncol=4)

        ax = fig.add_subplot(gs[1, 0])
        for i, n in enumerate(ANGLE_NAMES):
            ax.plot(tx, np.degrees(x[:, 3 + i]), f"C{i}-", lw=0.9, label=f"{n} true")
            ax.plot(t, np.degrees(log.x_hat[:, 3 + i]), f"C{i}:", lw=0.7, label=f"{n} estimate")
            ax.plot(tx, np.degrees(ref[:, 3 + i]), f"C{i}--", lw=0.6, label=f"{n} desired")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("attitude [deg]")
        ax.set_title("attitude")
        ax.legend(ncol=3)

        ax = fig.add_subplot(gs[1, 1])
        for i, n in enumerate(("u", "v", "w")):
            ax.plot(t, log.current_body[:, i], f"C{i}-", lw=0.9, label=f"{n}_c true")
            ax.plot(t, log.d_hat[:, i], f"C{i}:", lw=0.8, label=f"{n}_c estimate")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("body-frame current [m/s]")
        ax.set_title("current: true vs estimate (d_hat, eq 27)")
        ax.legend(ncol=3)

        ax = fig.add_subplot(gs[2, 0])
        for i, n in enumerate(("X", "Y", "Z", "K", "M", "N")):
            ax.plot(t, log.tau[:, i], lw=0.8, label=n + (" [N]" if i < 3 else " [N m]"))
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("tau [N, N m]")
        ax.set_title("generalised force tau (eq 74)")
        ax.legend(ncol=3)

        ax = fig.add_subplot(gs[2, 1])
        for i in range(log.thrust.shape[1]):
            ax.plot(t, log.thrust[:, i], lw=0.8, label=f"F_{i + 1}")
        ax.set_xlabel("time t [s]")
        ax.set_ylabel("thruster force [N]")
        ax.set_title("thruster forces F_p (eq 75)")
        ax.legend(ncol=4)

        title = f"{log.name or 'run'} (seed {log.seed})"
        if log.diverged:
            title += f": DIVERGED at t = {log.diverged_time:g} s ({log.diverged_reason})"
            for a in fig.axes[1:]:
                a.axvline(log.diverged_time, color="r", ls=":", lw=1.0)
        fig.suptitle(title)
        fig.tight_layout()
        paths = []
        for ext in ("png", "pdf"):
            path = out_dir / f"{stem}.{ext}"
            with atomic_write(path) as tmp:
                fig.savefig(tmp, format=ext)
            paths.append(path)
        plt.close(fig)
    return paths
