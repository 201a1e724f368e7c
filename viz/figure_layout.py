"""The layout of the run's figures: panels on one grid, spaced by what surrounds them.

Matplotlib's constrained layout finds the room each panel's decorations need (tick
labels, axis labels, titles, the figure's title) by asking every axis for its tight
bounding box, twice, before the figure is drawn: each time it updates every tick of every
axis (the locator, the formatter, each tick's label and lines).  On the five figures of
the paper's run that is a quarter of their CPU time, and the largest part of a later
``scara-pin paper``.

:class:`PanelLayout` lays out the figures this package draws, all of them panels on one
:class:`~matplotlib.gridspec.GridSpec` (insets inside their panel), from the same
measures without the ticks: the labels an axis will draw are its locator's values
through its formatter (what the draw shows), measured by the renderer (whose text
measures the draw then reuses); the titles and axis labels are measured as they are.
Two passes, as constrained layout's, because an axis's ticks depend on its length.  The
room of each side of a panel is::

    left    tick length + pad + widest tick label + label pad + the y label
    bottom  tick length + pad + tallest tick label + label pad + the x label
    top     the title (and its pad), the y axis's offset text; else half a tick label
    right   how far the last x tick label reaches past the panel

and between two rows (columns) the room of the one's bottom (right) and the next one's
top (left), each with a pad of :data:`PAD` points, as constrained layout's defaults.  A
figure that is not panels on one grid (a colorbar, axes placed by hand) is laid out by
constrained layout itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.layout_engine import ConstrainedLayoutEngine, LayoutEngine
from matplotlib.text import Text
from matplotlib.transforms import Bbox

__all__ = ["PAD", "PanelLayout"]

#: Space between a panel's decorations and the next panel, or the figure's edge [points]:
#: constrained layout's ``w_pad`` and ``h_pad``.
PAD = 3.0


class _Measure:
    """Text extents [pixels] in the style of a given text, by one reusable Text."""

    def __init__(self, fig: Figure, renderer: Any) -> None:
        self._text = Text()
        self._text.set_figure(fig)
        self._renderer = renderer

    def size(self, template: Text, s: str) -> tuple[float, float]:
        t = self._text
        t.update_from(template)
        t.set_rotation(0.0)
        t.set_text(s)
        return self.box(t)

    def box(self, text: Text) -> tuple[float, float]:
        """The extent of ``text`` itself (rotated as it is drawn)."""
        box = text.get_window_extent(self._renderer)
        return float(box.width), float(box.height)


def _visible_text(t: Text | None) -> bool:
    return t is not None and t.get_visible() and bool(t.get_text())


def _tick_labels(axis: Any, measure: _Measure) -> list[tuple[float, float, float]]:
    """The labels ``axis`` will draw on its first side: (place along the axis as a
    fraction of it, width, height), from its locators and formatters, as a draw makes
    them (its ``_update_ticks``: the formatter sees every location, then only those in
    the view are drawn)."""
    ticks = axis.get_major_ticks(1)
    if not ticks or not ticks[0].label1.get_visible():
        return []
    template = ticks[0].label1
    lo, hi = axis.get_view_interval()
    tr = axis.get_transform()
    a, b = (float(x) for x in tr.transform([lo, hi]))
    span = b - a
    if span == 0.0:
        return []
    out = []
    for locs, formatter in ((axis.get_majorticklocs(), axis.major.formatter),
                            (axis.get_minorticklocs(), axis.minor.formatter)):
        locs = np.asarray(locs, dtype=float)
        if locs.size == 0:
            continue
        labels = formatter.format_ticks(locs)
        with np.errstate(all="ignore"):
            places = tr.transform(locs)
        for place, label in zip(places, labels, strict=False):
            if not label or not np.isfinite(place):
                continue
            frac = (place - a) / span
            if -1e-10 <= frac <= 1.0 + 1e-10:
                w, h = measure.size(template, label)
                out.append((frac, w, h))
    return out


class _Sides:
    """The room [pixels] a panel's decorations need on each side."""

    def __init__(self) -> None:
        self.left = self.right = self.top = self.bottom = 0.0


def _band(axis: Any, measure: _Measure, px: float,
          across: int) -> tuple[list[tuple[float, float, float]], float]:
    """An axis's tick labels (:func:`_tick_labels`) and the depth [pixels] of its band
    out of the panel: tick, pad, the labels' largest extent across the axis (``across``:
    1 their widths, 2 their heights), label pad and the axis label."""
    tick = axis.get_major_ticks(1)[0]
    depth = tick.get_tick_padding() * px if tick.tick1line.get_visible() else 0.0
    labels = _tick_labels(axis, measure)
    if labels:
        depth += tick.get_pad() * px + max(label[across] for label in labels)
    if _visible_text(axis.label):
        depth += axis.labelpad * px + measure.box(axis.label)[across - 1]
    return labels, depth


def _sides(ax: Axes, measure: _Measure, px: float) -> _Sides:
    """What ``ax`` needs around it at its current position (``px``: pixels a point)."""
    s = _Sides()
    box = ax.get_position(original=False).transformed(ax.get_figure().transFigure)
    width, height = max(box.width, 1.0), max(box.height, 1.0)
    x_axis, y_axis = ax.xaxis, ax.yaxis
    # the y axis on the left (its labels' widths), the x axis at the bottom (heights)
    y_labels, s.left = _band(y_axis, measure, px, 1)
    x_labels, band = _band(x_axis, measure, px, 2)
    # overhangs of the y labels past the panel's ends
    over_top = max((h / 2.0 - (1.0 - f) * height for f, _, h in y_labels), default=0.0)
    over_bottom = max((h / 2.0 - f * height for f, _, h in y_labels), default=0.0)
    offset = x_axis.major.formatter.get_offset() if x_labels else ""
    if offset:  # below the tick labels, at the right
        band += measure.size(x_axis.offsetText, offset)[1]
    s.bottom = max(band, over_bottom)
    s.right = max((w / 2.0 - (1.0 - f) * width for f, w, _ in x_labels), default=0.0)
    s.left = max(s.left, max((w / 2.0 - f * width for f, w, _ in x_labels), default=0.0))
    # the title and the y axis's offset text, above
    top = 0.0
    offset = y_axis.major.formatter.get_offset() if y_labels else ""
    if offset:  # drawn 3 points above the panel's top, at the left (matplotlib's axis)
        top = 3.0 * px + measure.size(y_axis.offsetText, offset)[1]
    titles = [t for t in (ax.title, ax._left_title, ax._right_title) if _visible_text(t)]
    if titles:
        # a title sits its pad above the panel; above the offset text if there is one
        # (at the same place it would cover it: "1e-6" under "(d) sliding surface")
        if top > 0.0:
            for t in titles:
                t.set_y(1.0 + top / height)
        top += max(measure.size(t, t.get_text())[1] for t in titles)
        top += ax.titleOffsetTrans.get_matrix()[1, 2]  # the pad [pixels]
    s.top = max(top, over_top)
    return s


def _measured_sides(ax: Axes) -> bool:
    """Whether ``ax`` has its decorations where :func:`_sides` measures them: tick
    labels and axis labels on the left and at the bottom only."""
    x_tick, y_tick = ax.xaxis.get_major_ticks(1)[0], ax.yaxis.get_major_ticks(1)[0]
    return (not x_tick.label2.get_visible() and not y_tick.label2.get_visible()
            and ax.xaxis.get_label_position() == "bottom"
            and ax.yaxis.get_label_position() == "left")


class PanelLayout(LayoutEngine):
    """Lay out panels on one grid by the room their decorations need (module docstring).

    Use it as a figure's layout engine: ``Figure(layout=PanelLayout())``; it runs as the
    figure is drawn.  A figure that is not panels on one grid is laid out by
    :class:`~matplotlib.layout_engine.ConstrainedLayoutEngine`.
    """

    _adjust_compatible = False
    _colorbar_gridspec = False

    def set(self, **kwargs: Any) -> None:
        """Refuse any parameter: the layout has none (its pads are :data:`PAD`).

        Parameters
        ----------
        **kwargs
            None accepted.

        Raises
        ------
        TypeError
            Any parameter.
        """
        if kwargs:
            raise TypeError(f"PanelLayout has no parameters; got {sorted(kwargs)}")

    def execute(self, fig: Figure) -> None:
        """Place the panels of ``fig`` (called by its draw).

        Parameters
        ----------
        fig : matplotlib.figure.Figure
        """
        panels = [ax for ax in fig.axes if ax.get_visible()]
        specs = [ax.get_subplotspec() for ax in panels]
        grids = {id(s.get_gridspec()) for s in specs if s is not None}
        if (not panels or None in specs or len(grids) != 1 or fig.subfigs or fig.legends
                or any(t is not fig._suptitle for t in fig.texts)
                or not all(_measured_sides(ax) for ax in panels)):
            ConstrainedLayoutEngine().execute(fig)
            return
        renderer = fig.canvas.get_renderer()
        measure = _Measure(fig, renderer)
        for _ in range(2):  # the ticks depend on the panels' sizes
            sides = [_sides(ax, measure, fig.dpi / 72.0) for ax in panels]
            self._place(fig, panels, specs, sides, measure)

    def _place(self, fig: Figure, panels: list[Axes], specs: list[Any],
               sides: list[_Sides], measure: _Measure) -> None:
        grid = specs[0].get_gridspec()
        nrows, ncols = grid.get_geometry()
        W, H = fig.bbox.width, fig.bbox.height
        pad = PAD * fig.dpi / 72.0
        top_gap = np.zeros(nrows)  # room above row r, below row r, left of column c, ...
        bottom_gap = np.zeros(nrows)
        left_gap = np.zeros(ncols)
        right_gap = np.zeros(ncols)
        for spec, s in zip(specs, sides, strict=True):
            r0, r1 = spec.rowspan.start, spec.rowspan.stop - 1
            c0, c1 = spec.colspan.start, spec.colspan.stop - 1
            top_gap[r0] = max(top_gap[r0], s.top)
            bottom_gap[r1] = max(bottom_gap[r1], s.bottom)
            left_gap[c0] = max(left_gap[c0], s.left)
            right_gap[c1] = max(right_gap[c1], s.right)
        title = fig._suptitle
        head = 0.0
        if _visible_text(title):
            if getattr(title, "_autopos", False):  # placed by the layout, as constrained's
                title.set_y(1.0 - pad / H)
            head = ((1.0 - float(title.get_position()[1])) * H  # its top, then its lines
                    + measure.size(title, title.get_text())[1])
        # rows, from the top: the figure's edge, its title, then each row's room
        row_top, row_bottom = _tracks(H, head, top_gap, bottom_gap, pad,
                                      grid.get_height_ratios())
        col_left, col_right = _tracks(W, 0.0, left_gap, right_gap, pad,
                                      grid.get_width_ratios())
        for ax, spec in zip(panels, specs, strict=True):
            x0 = col_left[spec.colspan.start]
            x1 = col_right[spec.colspan.stop - 1]
            y0 = row_top[spec.rowspan.start]
            y1 = row_bottom[spec.rowspan.stop - 1]
            box = Bbox.from_extents(x0 / W, 1.0 - y1 / H, x1 / W, 1.0 - y0 / H)
            ax.set_position(box)
            ax.set_in_layout(True)  # set_position takes a panel out of any layout
            ax.apply_aspect()  # an equal aspect's limits: the ticks of the next pass


def _tracks(size: float, head: float, before: np.ndarray, after: np.ndarray, pad: float,
            ratios: Any) -> tuple[np.ndarray, np.ndarray]:
    """Where each row (column) starts and ends [pixels from the top (left)]: ``head``,
    then for each one its room before, itself, its room after, with a pad at both ends
    of each room; the tracks share what is left in proportion to ``ratios``."""
    n = before.shape[0]
    weights = np.ones(n) if ratios is None else np.asarray(ratios, dtype=float)
    rooms = before + after + 2.0 * pad
    free = max(size - head - float(rooms.sum()), 1.0 * n)
    lengths = free * weights / weights.sum()
    starts = np.empty(n)
    ends = np.empty(n)
    at = head
    for i in range(n):
        at += pad + before[i]
        starts[i] = at
        at += lengths[i]
        ends[i] = at
        at += after[i] + pad
    return starts, ends
