"""How every figure is drawn: the Agg figure and its PNG, the styles of one or two runs,
the panels' titles, notes and legends, the y-range that leaves out the reaching transient
(:func:`steady_range`) and the logarithmic error panels (:func:`log_panel`).
"""

from __future__ import annotations

import io
import os
import threading
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure

from .captions import run_caption
from .figure_data import FigureRun
from .figure_layout import PanelLayout

__all__ = ["TRANSIENT_FRACTION"]

#: Fraction of the run, from its start, that the y-range of the s and tau panels ignores.
TRANSIENT_FRACTION = 0.1


# the desired curve under the runs' curves (a run that tracks it exactly stays visible on
# top), dashed so that both can be seen where they coincide
DESIRED_STYLE = {"color": "black", "linestyle": (0, (4, 3)), "linewidth": 1.0, "alpha": 0.8,
                 "zorder": 1.5}


# drawing style of a run: alone / on top (the smoother run) / underneath (the rougher one)
ALONE = {"linewidth": 1.3, "alpha": 1.0, "zorder": 3}


ON_TOP = {"linewidth": 1.3, "alpha": 1.0, "zorder": 3}


UNDERNEATH = {"linewidth": 1.0, "alpha": 0.55, "zorder": 2}


NOTE_STYLE = {"fontsize": 7, "color": "0.25", "style": "italic"}


# Long chattering signals can overflow Agg's path rasteriser; chunking avoids it.
_RC = {"agg.path.chunksize": 20_000}


class _Canvas(FigureCanvasAgg):
    """The Agg canvas of our figures: inside :func:`png_bytes`, a renderer shared.

    Matplotlib keeps what it measured of a text (its extent: the layout engine asks for
    every tick label several times) and what it parsed of a math text (the log panels'
    ``10^k`` labels, 10-30 ms each) *per renderer*, and an Agg canvas makes a renderer for
    its figure.  Inside :func:`png_bytes` the figures of one size and resolution drawn by
    one thread share one renderer (:func:`_shared_renderer`), so that those measures
    serve every figure after the first: the same pixels (the renderer is cleared before
    each figure, and a measure or a parse is a function of its text, font and
    resolution).  Everywhere else (a figure a user draws or saves) it is the plain Agg
    canvas.
    """

    shared: RendererAgg | None = None

    def get_renderer(self) -> RendererAgg:
        if self.shared is not None:
            self.renderer = self.shared
            return self.shared
        return super().get_renderer()


# the shared renderers, per (thread, width, height, dpi); the last few kept; a new one
# takes the math-text parser of those kept (its cache is per parser), so all share one
_RENDERERS: OrderedDict[tuple, RendererAgg] = OrderedDict()
_RENDERERS_KEPT = 4
_RENDERERS_LOCK = threading.Lock()


def _forget_renderers() -> None:
    """In a forked child: none of the parent's renderers.

    Their math-text parser holds the fonts it parsed with, and a font reads its file
    through a file description a fork shares: two processes reading glyphs through it
    move each other's offset (corrupt glyphs, or FreeType's "invalid outline").
    matplotlib forgets its own fonts in a child for that reason
    (``font_manager._get_font``); the renderers kept here must be forgotten too.
    """
    global _RENDERERS_LOCK
    _RENDERERS.clear()
    _RENDERERS_LOCK = threading.Lock()  # in case another thread held it at the fork


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_renderers)


def _shared_renderer(canvas: FigureCanvasAgg) -> RendererAgg:
    w, h = canvas.get_width_height(physical=True)
    key = (threading.get_ident(), w, h, canvas.figure.dpi)
    with _RENDERERS_LOCK:
        renderer = _RENDERERS.pop(key, None)
        if renderer is None:
            renderer = RendererAgg(w, h, canvas.figure.dpi)
            for kept in _RENDERERS.values():
                renderer.mathtext_parser = kept.mathtext_parser
                break
        _RENDERERS[key] = renderer
        while len(_RENDERERS) > _RENDERERS_KEPT:
            _RENDERERS.popitem(last=False)
    return renderer


def new_figure(figsize: tuple[float, float], dpi: int) -> Figure:
    # each row gets the room its own labels need (the narrow side-by-side panels, the
    # suptitle's caption line), measured without updating every tick twice
    fig = Figure(figsize=figsize, dpi=dpi, layout=PanelLayout())
    _Canvas(fig)
    return fig


def png_bytes(fig: Figure, dpi: int) -> bytes:
    # One draw, the layout inside it: the canvas's own draw, not savefig, which draws
    # the figure twice (once without rendering, for the layout engine, then for the
    # file): 13 % less of a figure's time; the same pixels but for a few anti-aliased ones
    # (3 of a zoom inset's connector line on the paper's force figure).
    if fig.dpi != dpi:
        fig.set_dpi(dpi)
    canvas = fig.canvas
    with matplotlib.rc_context(_RC):
        if not isinstance(canvas, _Canvas):  # a figure not made by new_figure
            buf = io.BytesIO()
            canvas.print_png(buf)
            return buf.getvalue()
        own = canvas.__dict__.get("renderer")  # a renderer of an earlier draw, if any
        canvas.shared = _shared_renderer(canvas)
        try:
            canvas.draw()
            return _encode_png(np.asarray(canvas.buffer_rgba()), fig.dpi)
        finally:
            # the shared renderer is the next figure's: this canvas has its own again
            canvas.shared = None
            if own is None:
                canvas.__dict__.pop("renderer", None)
            else:
                canvas.renderer = own


def _encode_png(rgba: np.ndarray, dpi: float) -> bytes:
    """A drawn canvas's pixels as PNG: without the alpha channel when every pixel is
    opaque (the figures' white background), at zlib's fastest level.

    The same pixels and text fields (``Software``, the resolution) as matplotlib's
    ``print_png``; measured on the paper's joint figure (700 x 1100): 29 ms and 111 kB
    against its 59 ms and 113 kB (RGBA at PIL's default level 6).
    """
    from PIL import Image, PngImagePlugin

    opaque = bool(np.all(rgba[..., 3] == 255))
    image = Image.fromarray(np.ascontiguousarray(rgba[..., :3]) if opaque else rgba,
                            "RGB" if opaque else "RGBA")
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, "
                  "https://matplotlib.org/")
    buf = io.BytesIO()
    image.save(buf, format="png", compress_level=1, pnginfo=info, dpi=(dpi, dpi))
    return buf.getvalue()


def note(ax: Axes, text: str) -> None:
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            color="0.4", fontsize=10, style="italic")
    ax.set_yticks([])


def finish(ax: Axes, *, zero_line: bool = False) -> None:
    ax.grid(True, linewidth=0.5, alpha=0.6)
    if zero_line:
        ax.axhline(0.0, color="0.5", linewidth=0.6, zorder=0)
    if len(ax.get_lines()) - int(zero_line) > 1:
        ax.legend(loc="best", fontsize=8, framealpha=0.85)


def zero_panel(ax: Axes, ylabel: str, title: str, has_data: bool, missing: str) -> None:
    """Label a panel whose quantity should go to zero, or say why it is empty."""
    ax.set_ylabel(ylabel)
    ax.set_title(title, loc="left", fontsize=9, y=1.0)
    if not has_data:
        note(ax, missing)
    finish(ax, zero_line=has_data)


def curve_label(quantity: str, run: FigureRun, overlay: bool) -> str:
    return f"{quantity} ({run.label})" if overlay else quantity


def variation_per_s(t: np.ndarray, y: np.ndarray) -> float:
    """Total variation of ``y`` per second (NaN samples ignored)."""
    span = float(t[-1] - t[0]) if t.shape[0] > 1 else 0.0
    tv = float(np.nansum(np.abs(np.diff(y))))
    return tv / span if span > 0.0 else tv


def run_styles(variations: Sequence[float]) -> list[dict[str, Any]]:
    """Drawing styles of the runs: the one that varies more underneath, translucent."""
    if len(variations) == 1:
        return [ALONE]
    rough = 0 if variations[0] > variations[1] else 1  # ties: the compared run underneath
    return [UNDERNEATH if i == rough else ON_TOP for i in range(len(variations))]


def panel_title(ax: Axes, text: str) -> None:
    ax.set_title(text, loc="left", fontsize=9, y=1.0)


def steady_range(
    ax: Axes, series: Sequence[tuple[np.ndarray, np.ndarray]], t_cut: float, unit: str
) -> None:
    """Range ``ax`` on the samples at ``t >= t_cut``; shade and note a clipped transient.

    The range is that of the samples after ``t_cut``, padded by 8 % (and a quarter more
    above, for the note); nothing changes (the axes autoscale) when the earlier samples
    fit in the padded range too.
    """
    steady = [y[(t >= t_cut) & np.isfinite(y)] for t, y in series]
    every = [y[np.isfinite(y)] for _, y in series]
    if not any(a.size for a in steady):
        return
    after, full = np.concatenate(steady), np.concatenate(every)
    lo, hi = float(after.min()), float(after.max())
    span = hi - lo
    if span <= 1e-12 * max(1.0, abs(lo), abs(hi)):  # flat after the transient
        span = max(abs(hi), abs(lo), 1e-12)
    lo, hi = lo - 0.08 * span, hi + 0.08 * span
    f_lo, f_hi = float(full.min()), float(full.max())
    if f_lo >= lo and f_hi <= hi:
        return
    top = hi + 0.25 * (hi - lo)  # room for the note above the curve
    t_start = min(float(t[0]) for t, _ in series)
    ax.axvspan(t_start, t_cut, color="0.9", zorder=0, linewidth=0)
    ax.set_ylim(lo, top)
    ax.text(0.98, 0.95, f"t < {t_cut:.3g} s clipped ({clipped_sides(f_lo, f_hi, lo, top, unit)})",
            transform=ax.transAxes, ha="right", va="top", zorder=10,
            bbox={"facecolor": "white", "edgecolor": "0.75", "alpha": 0.85, "pad": 1.5},
            **NOTE_STYLE)


def clipped_sides(f_lo: float, f_hi: float, lo: float, hi: float, unit: str) -> str:
    """Where a clipped curve leaves a panel ranged ``[lo, hi]``: through the top (up to
    its maximum ``f_hi``), the bottom (down to its minimum ``f_lo``), or both."""
    sides = []
    if f_hi > hi:
        sides.append(f"above: up to {f_hi:.3g} {unit}")
    if f_lo < lo:
        sides.append(f"below: down to {f_lo:.3g} {unit}")
    return "; ".join(sides)


def log_panel(
    ax: Axes, curves: Sequence[tuple[np.ndarray, np.ndarray, FigureRun, dict[str, Any], str]],
    t_cut: float, ylabel: str, title: str, missing: str,
) -> None:
    """``|y|`` of each curve on a logarithmic axis (zeros left out), or a note."""
    ax.set_ylabel(ylabel)
    panel_title(ax, title)
    floors = []
    for t, y, run, style, label in curves:
        mag = np.abs(y)
        mag = np.where(mag > 0.0, mag, np.nan)
        if not np.any(np.isfinite(mag)):
            continue
        ax.plot(t, mag, color=run.color, label=label, **style)
        later = mag[(t >= t_cut) & np.isfinite(mag)]
        if later.size:
            floors.append(float(np.quantile(later, 0.01)) / 2.0)
    if not ax.get_lines():
        note(ax, missing)
        finish(ax)
        return
    ax.set_yscale("log")
    if floors:  # zero crossings dive to any depth: keep the bottom near the steady level
        ax.set_ylim(bottom=min(floors))
    finish(ax)


def hide_x_labels(*axes: Axes) -> None:
    for ax in axes:
        ax.tick_params(labelbottom=False)


def figure_title(
    fig: Figure, title: str, runs: Sequence[FigureRun], joints: Sequence[str] | None
) -> None:
    if not runs[0].success:
        title += " (run stopped early)"
    caption = run_caption(*(r.metadata for r in runs), joints=joints)
    if caption:
        title += "\n" + caption
    fig.suptitle(title, fontsize=11)
