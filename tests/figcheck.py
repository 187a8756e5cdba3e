"""Checks of a drawn matplotlib figure and of a saved PNG (used by the figure tests).

:func:`problems` renders the figure and lists what a reader would see as broken:

* text (titles, labels, legends, notes, tick labels) outside the figure (clipped), or a
  note placed in an axes (``ax.texts``) running out of that axes into the next panel;
* text smaller than :data:`rovtrack.experiment.figstyle.MIN_FONT_PT`;
* an axes with no finite data inside its limits (empty), or, for a time plot, data covering
  less than ``min_cover`` of its x range (a 5 s run on a 200 s axis);
* a 3-D axes that is not equal-aspect (box aspect != the ranges of its limits) or whose z
  axis (NED, positive down) is not inverted.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.collections import Collection
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text
from mpl_toolkits.mplot3d import Axes3D
from PIL import Image

from rovtrack.experiment.figstyle import MIN_FONT_PT

TOL = 1.5  # px


def _inside(bb: Any, box: Any, tol: float = TOL) -> bool:
    return bool(bb.x0 >= box.x0 - tol and bb.y0 >= box.y0 - tol and bb.x1 <= box.x1 + tol
                and bb.y1 <= box.y1 + tol)


def axis_on(ax: Any) -> bool:
    """Are the axes drawn (3-D axes keep their 2-D axison off and use ``_axis3don``)?"""
    return bool(ax._axis3don if isinstance(ax, Axes3D) else ax.axison)


def _texts(fig: Any) -> list[tuple[str, Text, Any]]:
    """(where, text, axes it must stay inside or None) of every text drawn."""
    out: list[tuple[str, Text, Any]] = []
    legends = list(fig.legends)
    for t in fig.texts:
        out.append(("figure text", t, None))
    if fig._suptitle is not None:
        out.append(("suptitle", fig._suptitle, None))
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        for t in (ax.title, ax._left_title, ax._right_title):
            out.append(("title", t, None))
        axes_3d = isinstance(ax, Axes3D)
        axis_list = [ax.xaxis, ax.yaxis] + ([ax.zaxis] if axes_3d else [])
        if axis_on(ax):
            for axis in axis_list:
                out.append(("axis label", axis.label, None))
                out.append(("offset text", axis.get_offset_text(), None))
                if axes_3d:  # placed by the last draw: those in view (no update, it moves them)
                    lo, hi = sorted(axis.get_view_interval())
                    locs = axis.get_majorticklocs()
                    ticks = [t for t, v in zip(axis.get_major_ticks(len(locs)), locs, strict=True)
                             if lo <= v <= hi]
                else:
                    ticks = axis._update_ticks()  # the ticks drawn, in view
                for tick in ticks:
                    for lab in (tick.label1, tick.label2):
                        out.append(("tick label", lab, None))
        for t in ax.texts:
            out.append(("axes text", t, None if axes_3d else ax))
        if ax.get_legend() is not None:
            legends.append(ax.get_legend())
    for leg in legends:
        assert isinstance(leg, Legend)
        for t in [*leg.get_texts(), leg.get_title()]:
            out.append(("legend", t, None))
    seen: set[int] = set()
    uniq = []
    for w, t, a in out:
        if id(t) not in seen and t.get_visible() and t.get_text().strip():
            seen.add(id(t))
            uniq.append((w, t, a))
    return uniq


def _outline(t: Text, r: Any) -> np.ndarray:
    """The corners (4, 2) [px] of the text's box: rotated with it (the window extent of a
    rotated text is the larger axis-aligned box around it)."""
    bb = t.get_window_extent(r)
    rot = t.get_rotation() % 180
    if rot in (0.0, 90.0):
        return np.array([[bb.x0, bb.y0], [bb.x1, bb.y0], [bb.x1, bb.y1], [bb.x0, bb.y1]])
    t.set_rotation(0)
    flat = t.get_window_extent(r)
    t.set_rotation(rot)
    w, h = flat.width / 2, flat.height / 2
    c, s = np.cos(np.radians(rot)), np.sin(np.radians(rot))
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]])
    return corners @ np.array([[c, s], [-s, c]]) + [(bb.x0 + bb.x1) / 2, (bb.y0 + bb.y1) / 2]


def _overlap(p: np.ndarray, q: np.ndarray) -> float:
    """How deep two convex polygons overlap [px] (0: apart), by separating axes."""
    depth = np.inf
    for poly in (p, q):
        for k in range(len(poly)):
            edge = poly[(k + 1) % len(poly)] - poly[k]
            n = np.array([-edge[1], edge[0]])
            norm = np.hypot(*n)
            if norm == 0:
                continue
            n = n / norm
            a, b = p @ n, q @ n
            depth = min(depth, min(a.max(), b.max()) - max(a.min(), b.min()))
            if depth <= 0:
                return 0.0
    return float(depth)


def _has_data(ax: Any, min_cover: float | None) -> str | None:
    """None if ``ax`` shows finite data inside its limits, else what is wrong."""
    axes_3d = isinstance(ax, Axes3D)
    lims = [sorted(ax.get_xlim()), sorted(ax.get_ylim())]
    if axes_3d:
        lims.append(sorted(ax.get_zlim()))
    xs_in_view: list[np.ndarray] = []
    found = False
    for line in ax.get_lines():
        if not line.get_visible():
            continue
        if axes_3d:
            if not hasattr(line, "get_data_3d"):
                continue
            pts = np.column_stack(line.get_data_3d()).astype(float)
        else:
            if line.get_transform() != ax.transData:  # axhline/axvline: not data
                continue
            pts = np.column_stack(line.get_data()).astype(float)
        ok = np.all(np.isfinite(pts), axis=1)
        for k, (lo, hi) in enumerate(lims):
            ok &= (pts[:, k] >= lo) & (pts[:, k] <= hi)
        if ok.any():
            found = True
            xs_in_view.append(pts[ok, 0])
    for coll in ax.collections:
        if isinstance(coll, Collection) and coll.get_visible():
            offs = np.asarray(coll.get_offsets(), dtype=float)
            if axes_3d and hasattr(coll, "_offsets3d"):
                offs = np.column_stack([np.asarray(v, dtype=float) for v in coll._offsets3d])
            if offs.size and np.isfinite(offs).all(axis=1).any():
                found = True
    if not found:
        return "no finite data inside the limits"
    if min_cover is not None and not axes_3d and xs_in_view:
        x = np.concatenate(xs_in_view)
        lo, hi = lims[0]
        cover = (x.max() - x.min()) / (hi - lo) if hi > lo else 1.0
        if cover < min_cover:
            return f"data cover {cover:.0%} of the x range"
    return None


def problems(fig: Any, min_cover: float | None = 0.7, panel_axes: list[Any] | None = None) -> list[str]:
    """Everything wrong with ``fig`` as drawn (empty list: fine). ``panel_axes``: the axes
    that must hold data (default: every visible axes with its axis on); ``min_cover`` the
    least share of a time plot's x range its data must span (None: not checked)."""
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    box = fig.bbox
    out = []
    for where, t, ax in _texts(fig):
        bb = t.get_window_extent(r)
        label = f"{where} {t.get_text()[:40]!r}"
        if not _inside(bb, box):
            out.append(f"{label} outside the figure ({bb.x0:.0f}..{bb.x1:.0f} x {bb.y0:.0f}..{bb.y1:.0f} "
                       f"of {box.x1:.0f} x {box.y1:.0f})")
        if ax is not None and not _inside(bb, ax.get_window_extent(r)):
            out.append(f"{label} runs out of its axes")
        if t.get_fontsize() < MIN_FONT_PT - 1e-9:
            out.append(f"{label} is {t.get_fontsize():g} pt")
    shapes = [(t, _outline(t, r)) for w, t, _a in _texts(fig) if w != "legend"]
    for i, (a, pa) in enumerate(shapes):  # no two texts (labels, titles, ticks, notes) overlap
        for b, pb in shapes[i + 1:]:
            depth = _overlap(pa, pb)
            if depth > 2 * TOL:
                out.append(f"texts {a.get_text()[:30]!r} and {b.get_text()[:30]!r} overlap "
                           f"({depth:.0f} px)")
    tight = fig.get_tightbbox(r)
    dpi = fig.dpi
    if not (tight.x0 * dpi >= -TOL and tight.y0 * dpi >= -TOL and tight.x1 * dpi <= box.x1 + TOL
            and tight.y1 * dpi <= box.y1 + TOL):
        out.append(f"drawn content {tight} exceeds the figure ({box.x1 / dpi:.2f} x {box.y1 / dpi:.2f} in)")
    for leg, own in [(lg, None) for lg in fig.legends] + [
            (a.get_legend(), a) for a in fig.axes if a.get_legend() is not None]:
        lb = leg.get_window_extent(r)
        for j, b in enumerate(fig.axes):
            if b is own or not b.get_visible() or not axis_on(b):
                continue
            wb = b.get_window_extent(r)
            w = min(lb.x1, wb.x1) - max(lb.x0, wb.x0)
            h = min(lb.y1, wb.y1) - max(lb.y0, wb.y0)
            if w > 2 * TOL and h > 2 * TOL:
                out.append(f"a legend covers {w:.0f} x {h:.0f} px of axes {j} ({b.get_title()[:30]!r})")
    axes = panel_axes if panel_axes is not None else [a for a in fig.axes if a.get_visible() and axis_on(a)]
    drawn = [a for a in fig.axes if a.get_visible() and axis_on(a)]
    for i, a in enumerate(drawn):  # labels and ticks of one panel not into another
        tb = a.get_tightbbox(r)
        for j, b in enumerate(drawn):
            if i == j:
                continue
            wb = b.get_window_extent(r)
            w = min(tb.x1, wb.x1) - max(tb.x0, wb.x0)
            h = min(tb.y1, wb.y1) - max(tb.y0, wb.y0)
            if w > 2 * TOL and h > 2 * TOL:
                out.append(f"axes {i} ({a.get_title()[:30]!r}) runs {w:.0f} x {h:.0f} px into axes {j} "
                           f"({b.get_title()[:30]!r})")
    for i, ax in enumerate(axes):
        what = _has_data(ax, min_cover)
        if what is not None:
            out.append(f"axes {i} ({ax.get_title()!r}): {what}")
        if isinstance(ax, Axes3D):
            out += [f"axes {i}: {p}" for p in axes_3d_problems(ax)]
    return out


def axes_3d_problems(ax: Any, rel: float = 1e-6) -> list[str]:
    """An equal-aspect 3-D axes with z (NED, down) drawn downward?"""
    out = []
    lims = [ax.get_xlim(), ax.get_ylim(), ax.get_zlim()]
    ranges = np.array([abs(b - a) for a, b in lims])
    aspect = np.asarray(ax._box_aspect, dtype=float)
    if not np.allclose(aspect / aspect.max(), ranges / ranges.max(), rtol=rel, atol=rel):
        out.append(f"box aspect {aspect} is not the ranges {ranges}")
    if not ax.zaxis_inverted():
        out.append("z axis not inverted (NED z down must be drawn downward)")
    if "down" not in ax.get_zlabel():
        out.append(f"z label {ax.get_zlabel()!r} does not say down")
    return out


def labels(ax: Any) -> list[str]:
    """The legend labels of the artists of ``ax``."""
    return [lab for lab in ax.get_legend_handles_labels()[1]]


def line_values(ax: Any) -> list[float]:
    """The y values of the horizontal lines (axhline) of a 2-D axes."""
    out = []
    for line in ax.get_lines():
        if isinstance(line, Line2D) and line.get_transform() != ax.transData:
            y = np.asarray(line.get_ydata(), dtype=float)
            if y.size == 2 and y[0] == y[1]:
                out.append(float(y[0]))
    return out


def png_is_drawn(png: Path, min_size: tuple[int, int] = (1000, 400)) -> None:
    """The saved PNG is readable, large enough and not blank (lines and text)."""
    with Image.open(png) as im:
        w, h = im.size
        a = np.asarray(im.convert("RGB"), dtype=np.int64)
    assert w >= min_size[0] and h >= min_size[1], (png.name, im.size)
    colours = np.unique((a[..., 0] << 16) | (a[..., 1] << 8) | a[..., 2])
    assert len(colours) > 20, png.name
    assert np.mean(a.sum(axis=2) < 600) > 0.005, png.name  # share of non-white pixels
