"""The five-panel figure of one joint (the paper's Figures 3–6): tracking, error, ``|e|`` on
a logarithmic axis, sliding variable and control input (:func:`joint_figure`)."""

from __future__ import annotations

import math

from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from scara_pin.errors import ScaraPinError
from scara_pin.results import SimResult

from .figure_data import UNITS, FigureRun, figure_runs, has_values
from .figure_skeletons import builder, take
from .figure_style import (
    ALONE,
    DESIRED_STYLE,
    TRANSIENT_FRACTION,
    curve_label,
    figure_title,
    finish,
    hide_x_labels,
    log_panel,
    new_figure,
    note,
    panel_title,
    run_styles,
    steady_range,
    variation_per_s,
    zero_panel,
)

__all__ = ["joint_figure"]

_JOINT_FIGSIZE = (7.0, 11.0)


@builder("joint")
def joint_panels(n_runs: int, dpi: int) -> tuple[Figure, Axes, Axes, Axes, list[Axes],
                                                 list[Axes]]:
    """The empty panels of a joint figure of ``n_runs`` runs: the figure, the tracking,
    error and ``|e|`` panels, and one sliding-variable and one control panel a run."""
    fig = new_figure(_JOINT_FIGSIZE, dpi)
    grid = fig.add_gridspec(5, n_runs)
    ax_q = fig.add_subplot(grid[0, :])
    ax_e = fig.add_subplot(grid[1, :], sharex=ax_q)
    ax_log = fig.add_subplot(grid[2, :], sharex=ax_q)
    # one column per run: (d) and (e) share their time axis by column only, so that the
    # narrow panels can have fewer ticks
    s_axes = [fig.add_subplot(grid[3, i]) for i in range(n_runs)]
    u_axes = [fig.add_subplot(grid[4, i], sharex=s_axes[i]) for i in range(n_runs)]
    hide_x_labels(ax_q, ax_e, ax_log, *s_axes)
    if n_runs > 1:
        ax_log.set_xlabel("t [s]")
        ax_log.tick_params(labelbottom=True)
        for ax in u_axes:
            ax.xaxis.set_major_locator(MaxNLocator(nbins=5))
    return fig, ax_q, ax_e, ax_log, s_axes, u_axes


def draw_joint_figure(name: str, runs: list[FigureRun], dpi: int) -> Figure:
    """The five-panel figure of joint ``name`` (Figures 3–6 of the paper, and |e|)."""
    main = runs[0]
    kind = main.kinds[name]
    pos_unit, s_unit, tau_unit = UNITS[kind]
    overlay = len(runs) > 1
    fig, ax_q, ax_e, ax_log, s_axes, u_axes = take("joint", len(runs), dpi)

    t0 = min(float(r.t[0]) for r in runs)
    t1 = max(float(r.t[-1]) for r in runs)
    t_cut = t0 + TRANSIENT_FRACTION * (t1 - t0)
    cols = [run.column(name) for run in runs]
    styles = run_styles([
        -math.inf if j is None else variation_per_s(run.t, run.tau[:, j])
        for run, j in zip(runs, cols, strict=True)
    ])

    any_error = False
    errors = []
    for run, j, style in zip(runs, cols, styles, strict=True):
        if j is None:
            continue
        ax_q.plot(run.t, run.q[:, j], color=run.color,
                  label=curve_label(name, run, overlay), **style)
        if has_values(run.q_des, j):
            e = run.q[:, j] - run.q_des[:, j]
            ax_e.plot(run.t, e, color=run.color, label=curve_label("e", run, overlay),
                      **style)
            errors.append((run.t, e, run, style, curve_label("|e|", run, overlay)))
            any_error = True

    # The desired trajectory: the main run's, or the overlaid run's if the main has none.
    for run, j in zip(runs, cols, strict=True):
        if j is not None and has_values(run.q_des, j):
            ax_q.plot(run.t, run.q_des[:, j], label=f"{name} desired", **DESIRED_STYLE)
            break

    ax_q.set_ylabel(f"{name} [{pos_unit}]")
    panel_title(ax_q, "(a) tracking")
    finish(ax_q)
    zero_panel(ax_e, f"e [{pos_unit}]", "(b) position error e = q − q_des", any_error,
                "no desired trajectory")
    log_panel(ax_log, errors, t_cut, f"|e| [{pos_unit}]", "(c) |e|, logarithmic",
               "no desired trajectory")

    for i, (run, j) in enumerate(zip(runs, cols, strict=True)):
        which = f", {run.label}" if overlay else ""
        ax_s, ax_u = s_axes[i], u_axes[i]
        has_s = j is not None and has_values(run.s, j)
        if has_s:
            ax_s.plot(run.t, run.s[:, j], color=run.color, **ALONE)
            steady_range(ax_s, [(run.t, run.s[:, j])], t_cut, s_unit)
        zero_panel(ax_s, f"s [{s_unit}]" if i == 0 else "", f"(d) sliding surface{which}",
                    has_s, "no sliding variable" if j is not None else f"no joint {name}")
        if j is not None:
            ax_u.plot(run.t, run.tau[:, j], color=run.color, **ALONE)
            steady_range(ax_u, [(run.t, run.tau[:, j])], t_cut, tau_unit)
        else:
            note(ax_u, f"no joint {name}")
        ax_u.set_ylabel(f"τ [{tau_unit}]" if i == 0 else "")
        panel_title(ax_u, f"(e) control input{which}")
        ax_u.set_xlabel("t [s]")
        finish(ax_u)

    if t1 > t0:
        for ax in (ax_q, *s_axes):
            ax.set_xlim(t0, t1)
    word = "Rotational" if kind == "revolute" else "Translational"
    figure_title(fig, f"{word} joint {name}", runs, [name])
    return fig


def joint_figure(
    result: SimResult, joint: str, *, compare: SimResult | None = None, dpi: int = 100
) -> Figure:
    """The five-panel figure of one joint, as :func:`write_figures` draws it.

    Parameters
    ----------
    result : SimResult
        The run (see :func:`write_figures`).
    joint : str
        One of ``result.joint_names``.
    compare : SimResult, optional
        A second run, compared as in :func:`write_figures`.
    dpi : int, optional
        Resolution of the figure.

    Returns
    -------
    matplotlib.figure.Figure
        Drawn by the Agg canvas (no pyplot state); its axes carry the panel titles
        ``"(a) tracking"`` ... ``"(e) control input"``.

    Raises
    ------
    ScaraPinError
        As :func:`write_figures`, and if ``joint`` is not a joint of ``result``.
    """
    runs = figure_runs(result, compare, dpi)
    if joint not in runs[0].joint_names:
        raise ScaraPinError(
            f"joint {joint!r} is not a joint of the result; joints are "
            f"{list(runs[0].joint_names)}"
        )
    return draw_joint_figure(joint, runs, dpi)
