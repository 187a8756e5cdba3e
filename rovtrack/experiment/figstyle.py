"""What every figure of rovtrack shares (``rovtrack plot`` and the report's figures).

* colours: the Okabe-Ito palette (colour-blind safe), curves in :data:`CURVES` (solid: the
  truth, dashed: an estimate); the desired path in black; a divergence is marked by a
  vermillion x where the run ends and, in time plots, a dotted vertical line with a label
  inside the axes (:func:`mark_divergence`); limits (increment bounds, thresholds) are grey
  dash-dot lines (:data:`LIMIT`), and where the config sets none the legend says so;
* 3-D paths (:func:`setup_path_axes`): equal aspect (the box has the proportions of the data
  ranges), NED ``z`` drawn downward (the z axis inverted, labelled "z (down) [m]"); the
  frame holds the true paths and the references; an estimated path is clipped to the
  frame (:func:`clip_polyline`) and where it leaves the frame is marked, so a diverging
  estimate does not squash the plot;
* log scales: non-positive values are masked (:func:`positive`), not drawn as a plunge;
* font sizes >= 7 pt at the saved size (:data:`MIN_FONT_PT`).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
from cycler import cycler
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator
from matplotlib.transforms import Bbox

from rovtrack._types import Array

#: Okabe & Ito (2008), "Color universal design"
BLUE, ORANGE, GREEN, PURPLE = "#0072B2", "#E69F00", "#009E73", "#CC79A7"
SKY, VERMILLION, YELLOW, BLACK = "#56B4E9", "#D55E00", "#F0E442", "#000000"
#: colours of curves, in order (vermillion is kept for divergence marks, yellow, too light on
#: white, left out)
CURVES = (BLUE, ORANGE, GREEN, PURPLE, SKY, BLACK)
#: the 7 thrusters: horizontal 1-4 solid, vertical 5-7 dashed
THRUSTER_STYLE = tuple(
    [(c, "-") for c in (BLUE, ORANGE, GREEN, PURPLE)] + [(c, "--") for c in (SKY, BLACK, VERMILLION)]
)
DIVERGED = VERMILLION
#: style of a limit line (bound, threshold)
LIMIT: dict[str, Any] = {"color": "0.35", "ls": "-.", "lw": 1.0}
#: style of an estimate drawn beside the truth
ESTIMATE_LS = (0, (4, 2))
MIN_FONT_PT = 7.0

#: rcParams of every figure
RC: dict[str, Any] = {
    "font.size": 8, "axes.titlesize": 8, "axes.labelsize": 8, "legend.fontsize": 7,
    "xtick.labelsize": 7, "ytick.labelsize": 7, "figure.titlesize": 9,
    "lines.linewidth": 1.1, "axes.grid": True, "grid.alpha": 0.3,
    "axes.prop_cycle": cycler(color=list(CURVES)),
}

Z_LABEL = "z (down) [m]"


# --------------------------------------------------------------------------------------
# 3-D paths
# --------------------------------------------------------------------------------------
def path_frame(paths: Iterable[Array | None], margin: float = 0.04, min_share: float = 0.1
               ) -> tuple[Array, Array]:
    """``(lo, hi)`` (3,) of the finite points of ``paths`` (each ``(n, >=3)``), widened by
    ``margin`` of the largest range and to at least ``min_share`` of it on every axis (a
    flat path still gets a visible box)."""
    pts = [p[:, :3][np.all(np.isfinite(p[:, :3]), axis=1)] for p in paths if p is not None and len(p)]
    pts = [p for p in pts if len(p)]
    if not pts:
        return np.full(3, -1.0), np.full(3, 1.0)
    a = np.vstack(pts)
    lo, hi = a.min(axis=0), a.max(axis=0)
    span = float(np.max(hi - lo))
    if span <= 0:
        span = 1.0
    mid = (lo + hi) / 2
    half = np.maximum((hi - lo) / 2, min_share * span / 2) + margin * span
    return mid - half, mid + half


def setup_path_axes(ax: Any, lo: Array, hi: Array, zoom: float = 0.9) -> None:
    """Limits ``lo..hi``, the box in the proportions of the ranges (equal aspect), z down."""
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.invert_zaxis()  # NED: z positive down, drawn downward
    ax.set_box_aspect(tuple(float(v) for v in hi - lo), zoom=zoom)
    ranges = hi - lo
    for axis, rng in zip((ax.xaxis, ax.yaxis, ax.zaxis), ranges, strict=True):
        share = rng / ranges.max()  # a short axis gets fewer ticks: their labels do not collide
        axis.set_major_locator(MaxNLocator(nbins=4 if share > 0.6 else 3 if share > 0.3 else 2))


def label_path_axes(ax: Any, pad: float = 0.0) -> None:
    """Axis labels of a path axes (z says down), ``pad`` [pt] further out than the default."""
    ax.set_xlabel("x [m]", labelpad=pad + 4)
    ax.set_ylabel("y [m]", labelpad=pad + 1)
    ax.set_zlabel(Z_LABEL, labelpad=pad)
    ax.tick_params(pad=-2)


def clip_polyline(p: Array, lo: Array, hi: Array) -> tuple[Array, Array]:
    """The polyline ``p (n, 3)`` clipped to the box ``lo..hi`` (Liang-Barsky per segment):
    the points inside, the crossing points of the box, NaN rows where it is outside; and the
    points where it leaves the box (``(m, 3)``)."""
    p = np.asarray(p, dtype=float)[:, :3]
    out: list[Array] = []
    exits: list[Array] = []
    gap = np.full(3, np.nan)
    for a, b in zip(p[:-1], p[1:], strict=True):
        if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
            out.append(gap)
            continue
        t0, t1 = 0.0, 1.0
        d = b - a
        for k in range(3):
            if d[k] == 0.0:
                if a[k] < lo[k] or a[k] > hi[k]:
                    t0, t1 = 1.0, 0.0
                continue
            ta, tb = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
            t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        if t0 > t1:
            out.append(gap)
            continue
        if t0 > 0.0:
            out.append(gap)
        out += [a + t0 * d, a + t1 * d]
        if t1 < 1.0:
            exits.append(a + t1 * d)
            out.append(gap)
    if len(p) == 1 and np.all((p[0] >= lo) & (p[0] <= hi)):
        out.append(p[0])
    return (np.array(out) if out else np.empty((0, 3))), (np.array(exits) if exits else np.empty((0, 3)))


def plot_estimate_3d(ax: Any, x_hat: Array, lo: Array, hi: Array, color: str, label: str,
                     exit_label: str = "estimate leaves\nthe frame") -> bool:
    """Draw the estimated path ``x_hat`` dashed, clipped to the frame, its exits marked.
    Returns whether it leaves the frame."""
    pts, exits = clip_polyline(x_hat, lo, hi)
    if len(pts):
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=color, ls=ESTIMATE_LS, lw=0.9, label=label)
    if len(exits):
        ax.scatter(exits[:, 0], exits[:, 1], exits[:, 2], marker="^", s=22, facecolors="none",
                   edgecolors=color, linewidths=1.0, label=exit_label, depthshade=False)
    return bool(len(exits))


# --------------------------------------------------------------------------------------
# time plots
# --------------------------------------------------------------------------------------
def positive(a: Array) -> Array:
    """``a`` with non-positive and non-finite values masked (NaN): for log scales."""
    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a) & (a > 0), a, np.nan)


def data_end(t_last: float, diverged_time: float = math.nan) -> float:
    """The right x limit of a run's time plot: its last sample or its divergence, + 4 %."""
    end = max(t_last, diverged_time) if math.isfinite(diverged_time) else t_last
    return end * 1.04 if end > 0 else 1.0


def mark_divergence(ax: Any, t: float, planned: float | None = None, text: bool = True,
                    color: str = "k", label: str | None = None) -> None:
    """A dotted vertical line at ``t`` and, with ``text``, "diverged at t = ... s" (and the
    planned duration) inside the axes, beside the line on the side with more room, at the
    height (top, bottom or middle) where it covers the least of the data lines. Call it
    once the limits are set."""
    ax.axvline(t, color=color, ls=":", lw=1.2, label=label)
    if not text:
        return
    s = f"diverged at t = {t:g} s"
    if planned is not None and math.isfinite(planned) and planned > t:
        s += f"\n(of {planned:g} s planned)"
    lo, hi = ax.get_xlim()
    right_side = (t - lo) < 0.5 * (hi - lo)
    ann = ax.annotate(s, xy=(t, 0.97), xycoords=("data", "axes fraction"),
                      xytext=(4 if right_side else -4, 0), textcoords="offset points",
                      ha="left" if right_side else "right", va="top", fontsize=7,
                      bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.85})
    r = ax.figure.canvas.get_renderer()
    best: tuple[int, float, str] | None = None
    for y, va in ((0.97, "top"), (0.03, "bottom"), (0.5, "center")):
        ann.xy = (t, y)
        ann.set_va(va)
        bb = ann.get_window_extent(r)
        n = _points_under(ax, bb)
        leg = ax.get_legend()
        if leg is not None and bb.overlaps(leg.get_window_extent(r)):
            n += 10_000  # never over the legend
        if best is None or n < best[0]:
            best = (n, y, va)
    assert best is not None
    ann.xy = (t, best[1])
    ann.set_va(best[2])


def _points_under(ax: Any, bb: Any, n: int = 60) -> int:
    """How many of ``n`` samples (across ``bb``'s width) of each data line of ``ax`` lie
    inside the display box ``bb``."""
    inv = ax.transData.inverted()
    (x0, _), (x1, _) = inv.transform([(bb.x0, bb.y0), (bb.x1, bb.y1)])
    xs = np.linspace(min(x0, x1), max(x0, x1), n)
    count = 0
    for line in ax.get_lines():
        if line.get_transform() != ax.transData:
            continue
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        ok = np.isfinite(x) & np.isfinite(y)
        if ax.get_yscale() == "log":
            ok &= y > 0
        if ok.sum() < 2 or np.any(np.diff(x[ok]) < 0):
            continue
        xi = xs[(xs >= x[ok][0]) & (xs <= x[ok][-1])]
        if not xi.size:
            continue
        pts = ax.transData.transform(np.column_stack([xi, np.interp(xi, x[ok], y[ok])]))
        count += int(np.sum((pts[:, 1] >= bb.y0 - 3) & (pts[:, 1] <= bb.y1 + 3)))
    return count


def hline_limits(ax: Any, values: Sequence[float], label: str) -> bool:
    """Grey dash-dot lines at the finite ``values`` (one legend entry); False if none."""
    vals = sorted({float(v) for v in values if math.isfinite(v)})
    for i, v in enumerate(vals):
        ax.axhline(v, **LIMIT, label=label if i == 0 else None)
    return bool(vals)


def exit_handle() -> Line2D:
    """The legend entry of the exits of clipped estimates (drawn in their run's colour)."""
    return Line2D([], [], marker="^", mfc="none", mec="0.3", ls="none", ms=5,
                  label="estimate leaves the frame (triangle)")


def note_handle(label: str) -> Line2D:
    """An empty legend entry: a note in the legend (e.g. "no thrust limit in the config")."""
    return Line2D([], [], color="none", label=label)


def mark_exits(ax: Any, t: Array, y: Array, lo: float, hi: float, color: str) -> int:
    """Mark with a triangle at the axes edge where the series ``y(t)`` leaves ``lo..hi``
    (drawn clipped by the axes); returns how many times it does."""
    inside = np.isfinite(y) & (y >= lo) & (y <= hi)
    n = 0
    for i in np.flatnonzero(inside[:-1] & ~inside[1:]):
        if not np.isfinite(y[i + 1]):
            continue
        edge = hi if y[i + 1] > hi else lo
        s = (edge - y[i]) / (y[i + 1] - y[i])
        ax.plot([t[i] + s * (t[i + 1] - t[i])], [edge], marker="^" if edge == hi else "v", ms=5,
                mfc="none", mec=color, ls="none", clip_on=False)
        n += 1
    return n


def wrapped(text: str, width: int = 130) -> str:
    return "\n".join(textwrap.wrap(text, width))


def legend_below(fig: Any, axes: Iterable[Any], ncol: int = 4, extra: Sequence[Any] = (),
                 y: float = 0.0, title: str | None = None) -> Any:
    """One figure legend (unique labels over all panels, then ``extra`` handles) at the
    bottom, ``y`` (figure fraction) up; fewer than ``ncol`` columns if it would not fit the
    figure's width."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if not lab.startswith("_"):
                seen.setdefault(lab, h)
    for h in extra:
        seen.setdefault(h.get_label(), h)
    if not seen:
        return None
    r = fig.canvas.get_renderer()
    for n in range(min(ncol, len(seen)), 0, -1):
        leg = fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=n,
                         frameon=False, bbox_to_anchor=(0.5, y), fontsize=7, columnspacing=1.2,
                         title=title, title_fontsize=7)
        if n == 1 or leg.get_window_extent(r).width <= 0.98 * fig.bbox.width:
            return leg
        leg.remove()
    return None


def legend_on_top(ax: Any, ncol: int, title: str | None = None, rows: int | None = None) -> Any:
    """The axes' legend along its top, the y range extended so that it covers no data."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles and title is None:
        return None
    n_rows = rows if rows is not None else -(-len(handles) // ncol) + (title is not None)
    share = 0.085 * n_rows + 0.04  # of the new height, per legend row at 7 pt
    lo, hi = ax.get_ylim()
    if ax.get_yscale() == "log":
        a, b = math.log10(lo), math.log10(hi)
        ax.set_ylim(lo, 10 ** (b + (b - a) * share / (1 - share)))
    else:
        ax.set_ylim(lo, hi + (hi - lo) * share / (1 - share))
    return ax.legend(handles, labels, ncol=ncol, loc="upper center", title=title,
                     title_fontsize=7, fontsize=7, columnspacing=1.0, handlelength=1.8,
                     borderaxespad=0.2, framealpha=0.85)


def legend_in(ax_leg: Any, *axes: Any, ncol: int = 1, extra: Sequence[Any] = ()) -> Any:
    """The legend of ``axes`` (then the ``extra`` handles) in the (blank) axes ``ax_leg``."""
    ax_leg.set_axis_off()
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    for h in extra:
        seen.setdefault(h.get_label(), h)
    return ax_leg.legend(list(seen.values()), list(seen), loc="center left", fontsize=7, ncol=ncol,
                         frameon=False, borderaxespad=0.0)


def fit_3d(fig: Any, axes: Sequence[Any], zoom: float = 1.0, least: float = 0.5) -> float:
    """Shrink the boxes of the 3-D ``axes`` (keeping their aspect) from ``zoom`` on until the
    axis labels and ticks of each stay inside its own axes area and the figure; returns the
    zoom used."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    fb = fig.bbox
    z = zoom
    while True:
        if _unclash_labels(fig, axes):
            fig.canvas.draw()
        fits = True
        for ax in axes:
            parts = [a.get_tightbbox(r) for a in (ax.xaxis, ax.yaxis, ax.zaxis)]
            tb = Bbox.union([b for b in parts if b is not None and np.isfinite(b.bounds).all()])
            wb = ax.get_window_extent(r)
            lo_x, hi_x = max(wb.x0, fb.x0), min(wb.x1, fb.x1)
            lo_y, hi_y = max(wb.y0, fb.y0), min(wb.y1, fb.y1)
            if tb.x0 < lo_x - 1 or tb.x1 > hi_x + 1 or tb.y0 < lo_y - 1 or tb.y1 > hi_y + 1:
                fits = False
        if fits or z <= least:
            return z
        z = max(least, z - 0.05)
        for ax in axes:
            ax.set_box_aspect(tuple(ax._box_aspect), zoom=z)
        fig.canvas.draw()


def _unclash_labels(fig: Any, axes: Sequence[Any], step: float = 2.0, most: int = 6) -> bool:
    """Move the axis labels of the 3-D ``axes`` out (labelpad) while they overlap the axis'
    tick labels (as drawn last); returns whether any moved."""
    r = fig.canvas.get_renderer()
    moved = False
    for ax in axes:
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            for _ in range(most):
                lo, hi = sorted(axis.get_view_interval())
                locs = axis.get_majorticklocs()
                ticks = [t for t, v in zip(axis.get_major_ticks(len(locs)), locs, strict=True)
                         if lo <= v <= hi and t.label1.get_visible()]
                lb = axis.label.get_window_extent(r).padded(-2)
                if not any(lb.overlaps(t.label1.get_window_extent(r)) for t in ticks):
                    break
                axis.labelpad += step
                moved = True
                fig.canvas.draw()
    return moved
