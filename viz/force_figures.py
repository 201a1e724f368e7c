"""The force figure (the paper's Figure 7): each contact's force against the desired force,
and the force error on a logarithmic axis (:func:`force_figure`)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from scara_pin.errors import ScaraPinError
from scara_pin.results import SimResult

from .figure_data import FigureRun, contact_names, figure_runs, frame_contacts, has_values
from .figure_skeletons import builder, take
from .figure_style import (
    DESIRED_STYLE,
    TRANSIENT_FRACTION,
    curve_label,
    figure_title,
    finish,
    log_panel,
    new_figure,
    panel_title,
    run_styles,
    variation_per_s,
)

__all__ = ["force_figure"]

#: Where the zoom on the steady force sits in the force panel (axes coordinates).
ZOOM_BOUNDS = (0.40, 0.22, 0.57, 0.42)


def steady_zoom(ax: Axes, runs: list[FigureRun], styles: list[dict], c: int,
                t_from: float) -> Axes | None:
    """An inset of the force panel ``ax`` on ``t >= t_from`` (the steady window of the
    metrics), ranged on the forces there: after settling, the force sits on the desired
    force and two compared runs coincide at the panel's scale; zoomed, each curve shows.
    None (no inset) when the steady part already fills a tenth of the panel's range."""
    steady = [run.contact_force[run.t >= t_from, c] for run in runs]
    steady = [y[np.isfinite(y)] for y in steady]
    if not any(y.size for y in steady):
        return None
    values = np.concatenate(steady)
    lo, hi = float(values.min()), float(values.max())
    y0, y1 = ax.get_ylim()
    if hi - lo >= 0.1 * (y1 - y0):
        return None
    span = max(hi - lo, 1e-6 * max(1.0, abs(hi)))
    inset = ax.inset_axes(ZOOM_BOUNDS)
    for run, style in zip(runs, styles, strict=True):
        keep = run.t >= t_from
        inset.plot(run.t[keep], run.contact_force[keep, c], color=run.color, **style)
        if has_values(run.f_des, c):
            inset.plot(run.t[keep], run.f_des[keep, c], **DESIRED_STYLE)
    inset.set_ylim(lo - 0.15 * span, hi + 0.15 * span)
    inset.set_xlim(t_from, float(max(run.t[-1] for run in runs)))
    inset.tick_params(labelsize=7)
    inset.grid(True, linewidth=0.4, alpha=0.5)
    inset.set_title(f"t ≥ {t_from:.3g} s, zoomed", fontsize=7, loc="left", pad=2, y=1.0)
    ax.indicate_inset_zoom(inset, edgecolor="0.5", alpha=0.6)
    return inset


#: Minor ticks made ahead on a force error panel's logarithmic axis (eight a decade: the
#: paper's force error spans about seven).
FORCE_MINOR_TICKS = 60


@builder("force", minor=lambda made: [(ax.yaxis, FORCE_MINOR_TICKS) for ax in made[1][1::2]])
def force_panels(nc: int, dpi: int) -> tuple[Figure, np.ndarray]:
    """The empty panels of a force figure of ``nc`` contacts: the figure and its
    ``2 nc`` panels (each contact's force, then its error), one time axis."""
    fig = new_figure((7.0, 1.2 + 4.6 * nc), dpi)
    return fig, fig.subplots(2 * nc, 1, sharex=True, squeeze=False)[:, 0]


def draw_force_figure(runs: list[FigureRun], dpi: int) -> Figure:
    """Contact force against the desired force (Figure 7 of the paper) and its error on a
    logarithmic axis, two panels a contact."""
    main = runs[0]
    nc = main.contact_force.shape[1]
    labels = contact_names(main.metadata, nc)
    frame_contact = frame_contacts(main.metadata, nc)
    overlay = len(runs) > 1
    fig, axes = take("force", nc, dpi)
    t0, t1 = float(main.t[0]), float(main.t[-1])
    t_cut = t0 + TRANSIENT_FRACTION * (t1 - t0)
    for c in range(nc):
        ax, ax_log = axes[2 * c], axes[2 * c + 1]
        present = [run for run in runs if c < run.contact_force.shape[1]]
        styles = run_styles([variation_per_s(r.t, r.contact_force[:, c]) for r in present])
        errors = []
        quantity = "normal force" if frame_contact[c] else "contact force"
        for run, style in zip(present, styles, strict=True):
            ax.plot(run.t, run.contact_force[:, c], color=run.color,
                    label=curve_label(quantity, run, overlay), **style)
            if has_values(run.f_des, c):
                errors.append((run.t, run.contact_force[:, c] - run.f_des[:, c], run, style,
                               curve_label("|f − f_des|", run, overlay)))
        for run in present:
            if has_values(run.f_des, c):
                ax.plot(run.t, run.f_des[:, c], label="desired force", **DESIRED_STYLE)
                break
        where = f", {labels[c]}" if nc > 1 or frame_contact[c] else ""
        ax.set_ylabel("f [N]")
        panel_title(ax, f"({chr(ord('a') + 2 * c)}) {quantity}{where}")
        finish(ax)
        if ax.get_legend() is not None:
            ax.get_legend().set_loc("upper right")
        steady_zoom(ax, present, styles, c, t0 + 0.5 * (t1 - t0))
        log_panel(ax_log, errors, t_cut, "|f − f_des| [N]",
                   f"({chr(ord('a') + 2 * c + 1)}) force error, logarithmic{where}",
                   "no desired force")
    axes[-1].set_xlabel("t [s]")
    if t1 > t0:
        axes[-1].set_xlim(t0, t1)
    joints = [str(c["joint"]) for c in main.metadata.contacts
              if isinstance(c, Mapping) and "joint" in c]
    if nc == 1 and frame_contact[0]:
        title = f"Normal force of the {labels[0]}"
    else:
        title = "Contact force of the end effector" if nc == 1 else "Contact forces"
    # the caption tells the laws of the contact joints; a frame contact's law acts on all
    figure_title(fig, title, runs, None if any(frame_contact) else joints or None)
    return fig


def force_figure(
    result: SimResult, *, compare: SimResult | None = None, dpi: int = 100
) -> Figure:
    """The force figure (contact force and its error, per contact), as :func:`write_figures`.

    Parameters
    ----------
    result : SimResult
        A run with at least one contact (a column of ``contact_force``).
    compare : SimResult, optional
        A second run, overlaid.
    dpi : int, optional
        Resolution of the figure.

    Returns
    -------
    matplotlib.figure.Figure

    Raises
    ------
    ScaraPinError
        As :func:`write_figures`, and if the result has no contact.
    """
    runs = figure_runs(result, compare, dpi)
    if runs[0].contact_force.shape[1] == 0:
        raise ScaraPinError(
            "the result has no contact (contact_force has 0 columns); it has no force figure"
        )
    return draw_force_figure(runs, dpi)
