"""Reading a sweep's rows: the table's columns, whether a sample held, the text report."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from .plan import SweepPlan

__all__ = ["holds", "sweep_report", "table_columns"]


def table_columns(rows: Iterable[Mapping[str, Any]]) -> list[str]:
    """The table's columns: every key of the rows, in order of first appearance.

    Parameters
    ----------
    rows : iterable of mapping
        The sweep's rows.

    Returns
    -------
    list of str
    """
    cols: list[str] = []
    for row in rows:
        for k in row:
            if k not in cols:
                cols.append(k)
    return cols


def holds(row: Mapping[str, Any], tolerance: float = 1e-2) -> bool:
    """Did the sample keep its objectives?  Ran to the end, tracking error within
    ``tolerance`` (rad or m) and, with a force law, the final force within 2 %.

    Parameters
    ----------
    row : mapping
        One row of the sweep (see :func:`scara_pin.app.sweep.run_sample`).
    tolerance : float, optional
        Largest steady tracking error that still holds (rad or m).

    Returns
    -------
    bool
    """
    if not row.get("ok"):
        return False
    errs = [v for k, v in row.items() if k.startswith("steady_max_abs_error.")]
    if errs and max(errs) > tolerance:
        return False
    mf = row.get("steady_max_force_error")
    fd = row.get("final_force")
    return not (mf is not None and fd and mf > 0.02 * max(abs(fd), 1e-9) and mf > 0.1)


def sweep_report(plan: SweepPlan, rows: list[dict[str, Any]]) -> str:
    """A short text report: success rate and, for failures, the best one-parameter split.

    Parameters
    ----------
    plan : SweepPlan
    rows : list of dict

    Returns
    -------
    str
    """
    ok = [holds(r) for r in rows]
    n = len(rows)
    lines = [f"tracking holds in {100 * sum(ok) / n:.0f} % of {n} samples"]
    crashed = [r for r in rows if not r.get("ok")]
    if crashed:
        lines.append(f"{len(crashed)} samples failed to run, e.g. #{crashed[0]['index']}: "
                     f"{crashed[0]['error']}")
    if 0 < sum(ok) < n:
        best = None
        for d in plan.vary:
            vals = [r.get(f"vary.{d.key}") for r in rows]
            if not all(isinstance(v, int | float) for v in vals):
                continue
            for thr in sorted(set(vals)):
                for side in (">", "<="):
                    pred = [(v > thr) if side == ">" else (v <= thr) for v in vals]
                    acc = sum(p == (not o) for p, o in zip(pred, ok, strict=True)) / n
                    if best is None or acc > best[0]:
                        best = (acc, d.key, side, thr)
        if best is not None:
            acc, key, side, thr = best
            lines.append(f"fails when {key} {side} {thr:.4g} (this split explains "
                         f"{100 * acc:.0f} % of the outcomes)")
    return "\n".join(lines)
