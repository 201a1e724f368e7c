"""The joints of a task-space run at a glance: each joint's position and control input.

A run whose laws act in task space (a frame's force and path: ``logs["x"]``,
``logs["x_des"]``) has no desired joint trajectory and no joint sliding variable, so the
five-panel joint figure would be three empty panels out of five.  Such a run gets this
figure instead (besides its force and path figures): one row per joint, (a) its position
and (b) its control input, a compared run overlaid.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from scara_pin.results import SimResult

from .figure_data import UNITS, FigureRun, figure_runs
from .figure_style import (
    TRANSIENT_FRACTION,
    curve_label,
    figure_title,
    finish,
    new_figure,
    panel_title,
    run_styles,
    steady_range,
    variation_per_s,
)

__all__ = ["JOINTS_KEY", "joints_figure"]

#: Key of the joints figure in the ``names`` mapping of :func:`scara_pin.viz.write_figures`.
JOINTS_KEY = "joints"


def draw_joints_figure(runs: list[FigureRun], dpi: int) -> Figure:
    """One row per joint of the first run: (a) position, (b) control input."""
    main = runs[0]
    names = main.joint_names
    overlay = len(runs) > 1
    fig = new_figure((9.0, 1.0 + 1.75 * len(names)), dpi)
    axes = fig.subplots(len(names), 2, sharex=True, squeeze=False)
    t0 = min(float(r.t[0]) for r in runs)
    t1 = max(float(r.t[-1]) for r in runs)
    t_cut = t0 + TRANSIENT_FRACTION * (t1 - t0)
    for row, name in enumerate(names):
        ax_q, ax_u = axes[row]
        pos_unit, _, tau_unit = UNITS[main.kinds[name]]
        cols = [run.column(name) for run in runs]
        present = [(run, j) for run, j in zip(runs, cols, strict=True) if j is not None]
        styles = run_styles([variation_per_s(run.t, run.tau[:, j]) for run, j in present])
        for (run, j), style in zip(present, styles, strict=True):
            ax_q.plot(run.t, run.q[:, j], color=run.color,
                      label=curve_label(name, run, overlay), **style)
            ax_u.plot(run.t, run.tau[:, j], color=run.color,
                      label=curve_label(f"τ {name}", run, overlay), **style)
        steady_range(ax_u, [(run.t, run.tau[:, j]) for run, j in present], t_cut, tau_unit)
        ax_q.set_ylabel(f"{name}\n[{pos_unit}]", fontsize=8)
        ax_u.set_ylabel(f"τ [{tau_unit}]", fontsize=8)
        if row == 0:
            panel_title(ax_q, "(a) joint position")
            panel_title(ax_u, "(b) control input")
        for ax in (ax_q, ax_u):  # values as they are, not as an offset and small steps
            ax.ticklabel_format(axis="y", useOffset=False)
            finish(ax)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
        if t1 > t0:
            ax.set_xlim(t0, t1)
    figure_title(fig, "Joints (the laws act in task space: see the force and path figures)",
                 runs, None)
    return fig


def joints_figure(result: SimResult, *, compare: SimResult | None = None,
                  dpi: int = 100) -> Figure:
    """The joints figure of a task-space run, as :func:`scara_pin.viz.write_figures`
    draws it: one row per joint, (a) its position and (b) its control input.

    Parameters
    ----------
    result : SimResult
        The run.
    compare : SimResult, optional
        A second run, overlaid.
    dpi : int, optional
        Resolution of the figure.

    Returns
    -------
    matplotlib.figure.Figure
        Its first row's axes carry the titles ``"(a) joint position"`` and
        ``"(b) control input"``.

    Raises
    ------
    ScaraPinError
        As :func:`scara_pin.viz.write_figures`.
    """
    return draw_joints_figure(figure_runs(result, compare, dpi), dpi)
