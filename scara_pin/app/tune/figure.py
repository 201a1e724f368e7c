"""The tuning's figures: the optimisation's history, and where the best gains hold against
the given ones over each varied parameter."""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..sweep.plan import SweepPlan

__all__ = ["held_figure", "history_figure"]


def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    return buf.getvalue()


def history_figure(trials: Sequence[Any], given_fraction: float) -> bytes:
    """``history.png``: each complete trial's held fraction and cost, the best so far.

    Parameters
    ----------
    trials : sequence of optuna.trial.FrozenTrial
        The complete trials, by number.
    given_fraction : float
        The given gains' held fraction (a dashed line).

    Returns
    -------
    bytes
        PNG.
    """
    fig = Figure(figsize=(7.5, 5.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    num = np.array([t.number for t in trials], dtype=float)
    frac = np.array([t.user_attrs["held"] / t.user_attrs["samples"] for t in trials])
    cost = np.array([t.user_attrs["cost"] for t in trials])
    values = np.array([t.value for t in trials])
    best_frac = np.array([frac[np.argmin(values[:k + 1])] for k in range(len(values))])
    top.plot(num, 100 * frac, "o", ms=4, color="C0", label="trial")
    top.step(num, 100 * best_frac, where="post", color="C3", label="best so far")
    top.axhline(100 * given_fraction, ls="--", color="0.4", label="given gains")
    top.set_ylabel("samples held [%]")
    top.set_ylim(-3, 103)
    top.legend(fontsize=8, loc="lower right")
    top.set_title("optimisation history (minimised: samples failed, then cost)", fontsize=10)
    bottom.semilogy(num, cost, "o", ms=4, color="C0")
    best_cost = np.array([cost[np.argmin(values[:k + 1])] for k in range(len(values))])
    bottom.step(num, best_cost, where="post", color="C3")
    bottom.set_ylabel("cost")
    bottom.set_xlabel("trial")
    return _png(fig)


def held_figure(plan: SweepPlan, best: str, given: str, bins: int = 8) -> bytes:
    """``held.png``: the fraction of samples held against each varied parameter, binned,
    for the best trial's gains and the given ones.

    Parameters
    ----------
    plan : SweepPlan
        The samples (their varied values).
    best, given : str
        Each sample's verdict as ``"1"`` (held) or ``"0"``, in sample order.
    bins : int, optional
        Bins per parameter.

    Returns
    -------
    bytes
        PNG.
    """
    numeric = [d for d in plan.vary if all(
        isinstance(s["values"][d.key], int | float) and not isinstance(s["values"][d.key], bool)
        for s in plan.samples)]
    n = max(1, len(numeric))
    fig = Figure(figsize=(4.2 * n, 3.9), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, n))
    b = np.array([c == "1" for c in best], dtype=float)
    g = np.array([c == "1" for c in given], dtype=float)
    for ax, d in zip(axes, numeric, strict=False):
        x = np.array([s["values"][d.key] for s in plan.samples], dtype=float)
        edges = np.linspace(x.min(), x.max(), bins + 1) if x.max() > x.min() else \
            np.array([x.min() - 0.5, x.min() + 0.5])
        where = np.clip(np.digitize(x, edges[1:-1]), 0, len(edges) - 2)
        mid = 0.5 * (edges[:-1] + edges[1:])
        width = 0.4 * (edges[1] - edges[0])
        for vals, shift, label, color in ((g, -0.5, "given gains", "0.6"),
                                          (b, 0.5, "best trial", "C2")):
            frac = [100 * vals[where == k].mean() if np.any(where == k) else np.nan
                    for k in range(len(mid))]
            ax.bar(mid + shift * width, frac, width=width, color=color, label=label)
        ax.set_xlabel(d.key, fontsize=8)
        ax.set_ylabel("samples held [%]")
        ax.set_ylim(0, 105)
        ax.tick_params(labelsize=8)
    fig.legend(*axes[0].get_legend_handles_labels(), fontsize=8, ncols=2,
               loc="outside lower center")
    fig.suptitle("held fraction per varied parameter (same samples)", fontsize=10)
    return _png(fig)
