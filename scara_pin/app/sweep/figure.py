"""The sweep's figure: histograms of the metrics, and holds/fails against each varied key."""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from scara_pin.errors import ScaraPinError
from scara_pin.viz import metric_title
from scara_pin.viz.figure_style import new_figure, png_bytes

from ..build import build
from ..scenario import load_scenario
from .plan import SweepPlan
from .report import holds, table_columns

__all__ = ["DPI", "draw_sweep_figure", "sweep_figure"]

#: Resolution of ``sweep.png`` [dots per inch].
DPI = 90


def sweep_figure(plan: SweepPlan, rows: list[dict[str, Any]]) -> bytes:
    """The figure ``sweep.png``, as PNG bytes (:func:`draw_sweep_figure`, at :data:`DPI`).

    Parameters
    ----------
    plan : SweepPlan
        The sweep's plan (what varied).
    rows : list of dict
        The rows, in sample order.

    Returns
    -------
    bytes
    """
    return png_bytes(draw_sweep_figure(plan, rows), DPI)


def draw_sweep_figure(plan: SweepPlan, rows: list[dict[str, Any]]) -> Figure:
    """The sweep's figure: a histogram of each tracking and force metric (first row) and
    whether the objectives hold against each varied key (second row).

    Laid out as the run's figures are (:class:`scara_pin.viz.figure_layout.PanelLayout`,
    when it is drawn).

    Parameters
    ----------
    plan : SweepPlan
        The sweep's plan (what varied).
    rows : list of dict
        The rows, in sample order.

    Returns
    -------
    matplotlib.figure.Figure
    """
    metrics = [k for k in table_columns(rows) if k.startswith(("steady_max_abs_error.",
                                                          "final_force"))][:6]
    kinds = _joint_kinds(plan)
    nv = len(plan.vary)
    ncols = max(len(metrics), nv, 1)
    # the run figures' layout (panels on one grid, spaced by what their labels need, in
    # the one draw; then their PNG encoding): 1000 rows drawn in 1.2 s against 1.8 s with
    # tight_layout's extra draw, savefig's second draw and its encoding
    fig = new_figure((3.2 * ncols, 6), DPI)
    ok = np.array([holds(r) for r in rows])
    for i, m in enumerate(metrics):
        ax = fig.add_subplot(2, ncols, i + 1)
        vals = np.array([r.get(m, np.nan) for r in rows], dtype=float)
        vals = vals[np.isfinite(vals)]
        if vals.size:
            ax.hist(vals, bins=min(30, max(5, vals.size // 2)), color="tab:blue")
        ax.set_title(_wrapped(metric_title(m, kinds)), fontsize=9)
        ax.set_ylabel("samples", fontsize=8)
        _readable(ax)
    for j, d in enumerate(plan.vary):
        ax = fig.add_subplot(2, ncols, ncols + j + 1)
        x = np.array([r.get(f"vary.{d.key}") for r in rows], dtype=object)
        try:
            xf = x.astype(float)
            ax.scatter(xf, ok.astype(float) + np.linspace(-0.03, 0.03, len(xf)), s=10,
                       c=np.where(ok, "tab:green", "tab:red"))
        except (TypeError, ValueError):
            labels = sorted({str(v) for v in x})
            xi = [labels.index(str(v)) for v in x]
            ax.scatter(xi, ok.astype(float), s=10, c=np.where(ok, "tab:green", "tab:red"))
            ax.set_xticks(range(len(labels)), labels, fontsize=7)
        ax.set_yticks([0, 1], ["fails", "holds"])
        ax.set_ylim(-0.3, 1.3)
        ax.set_title(_wrapped(f"objectives against {d.key}"), fontsize=9)
        ax.set_xlabel(_wrapped(metric_title(f"vary.{d.key}", kinds)), fontsize=8)
        _readable(ax, y=False)
    return fig


def _joint_kinds(plan: SweepPlan) -> dict[str, str] | None:
    """The joint kinds of the sweep's robot (units of the titles); None if not known."""
    try:
        scenario, path = load_scenario(plan.scenario_path, plan.sets)
        return build(scenario, path.parent).plant_model.joint_kinds
    except ScaraPinError:
        return None


def _wrapped(text: str, width: int = 34) -> str:
    words, lines, line = text.split(" "), [], ""
    for word in words:
        if line and len(line) + 1 + len(word) > width:
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}" if line else word
    return "\n".join([*lines, line])


def _readable(ax: Any, *, y: bool = True) -> None:
    """At most five ticks per axis, in a size that can be read."""
    ax.xaxis.set_major_locator(MaxNLocator(5))
    if y:
        ax.yaxis.set_major_locator(MaxNLocator(5, integer=True))
    ax.tick_params(labelsize=8)
    ax.ticklabel_format(axis="x", style="sci", scilimits=(-3, 4), useOffset=False)
