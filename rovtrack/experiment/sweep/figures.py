"""The figure of a sweep, ``err_mean.png``: the main metric against the swept parameters.

A line with its 95 % CI for one parameter, a heat-map of the mean for two, one line per
combination of the others beyond; for a Monte Carlo run (``seed`` alone) the per-seed values
with their mean and its CI. The mean and the CI are those of :mod:`.tables`: of the runs that
neither diverged nor lost their attitude; in the Monte Carlo figure those runs are drawn
apart (their own markers, not in the mean), on a log axis when the values span more than
two decades.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rovtrack.experiment.sweep.tables import MAIN_METRIC, failure


def _positions(values: list[Any]) -> tuple[np.ndarray, list[str] | None]:
    """Numeric x positions, or 0..n-1 with tick labels for categorical values."""
    try:
        return np.asarray(values, dtype=float), None
    except (TypeError, ValueError):
        return np.arange(len(values), dtype=float), [str(v) for v in values]


def plot_metric(
    table: pd.DataFrame, summary: pd.DataFrame, params: list[str], path: Path,
    metric: str = MAIN_METRIC,
) -> Path:
    """The main metric against the swept parameters (matplotlib Agg, no pyplot state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    axes_params = [p for p in params if p != "seed" and table[p].nunique(dropna=False) > 1]
    s = summary[summary["metric"] == metric]
    fig = Figure(figsize=(6.4, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if not axes_params:  # Monte Carlo: per-seed values, mean and its CI
        y = pd.to_numeric(table[metric], errors="coerce").to_numpy(dtype=float)
        x = table["seed"].to_numpy(dtype=float)
        why = failure(table).to_numpy()
        for what, style, name in (("", "o", "runs"),
                                  ("diverged", "rx", "diverged (not in the mean)"),
                                  ("attitude lost", "m^", "attitude lost (not in the mean)")):
            sel = why == what
            if sel.any():
                ax.plot(x[sel], y[sel], style, label=name)
        pos = y[np.isfinite(y)]
        if len(pos) and pos.min() > 0 and pos.max() > 100 * pos.min():
            ax.set_yscale("log")
        if len(s):
            r = s.iloc[0]
            ax.axhline(r["mean"], color="C1", label=f"mean {r['mean']:.4g}")
            if np.isfinite(r["ci95_low"]):
                ax.axhspan(r["ci95_low"], r["ci95_high"], color="C1", alpha=0.2, label="95 % CI")
        ax.set_xlabel("seed")
        ax.legend()
    elif len(axes_params) == 2:  # heat-map of the mean
        pa, pb = axes_params
        grid = s.pivot_table(index=pa, columns=pb, values="mean", sort=False, dropna=False)
        im = ax.imshow(grid.to_numpy(dtype=float), aspect="auto", origin="lower", cmap="viridis")
        ax.set_yticks(range(len(grid.index)), [str(v) for v in grid.index])
        ax.set_xticks(range(len(grid.columns)), [str(v) for v in grid.columns])
        values = grid.to_numpy(dtype=float)
        mid = np.nanmean(values) if np.isfinite(values).any() else 0.0
        for (i, j), v in np.ndenumerate(values):
            ax.text(j, i, f"{v:.3g}", ha="center", va="center", fontsize=8,
                    color="k" if v > mid else "w")
        ax.set_ylabel(pa)
        ax.set_xlabel(pb)
        fig.colorbar(im, ax=ax, label=f"{metric} (mean over seeds)")
    else:  # one line per combination of the other parameters, with the 95 % CI
        px, others = axes_params[0], axes_params[1:]
        lines = s.groupby(others, sort=False, dropna=False) if others else [((), s)]
        for gkey, df in lines:
            x, labels = _positions(list(df[px]))
            yerr = np.vstack([df["mean"] - df["ci95_low"], df["ci95_high"] - df["mean"]])
            gvals = gkey if isinstance(gkey, tuple) else (gkey,)
            label = ", ".join(f"{k}={v}" for k, v in zip(others, gvals, strict=True)) or None
            ax.errorbar(x, df["mean"], yerr=np.nan_to_num(yerr), marker="o", capsize=3,
                        label=label)
            if labels is not None:
                ax.set_xticks(x, labels)
        ax.set_xlabel(px)
        if others:
            ax.legend(fontsize=8)
    if len(axes_params) != 2:
        ax.set_ylabel(f"{metric} [m]")
    ax.set_title(f"{metric} [m]: mean over seeds" + ("" if len(axes_params) == 2 else ", 95 % CI")
                 + " (diverged, attitude lost: left out)", fontsize=10)
    fig.savefig(path, dpi=110)
    return path
