"""The terminal table of a run's metrics (:func:`summary_table`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from scara_pin.errors import ScaraPinError

__all__ = ["summary_table"]

_MAX_ROWS = 18


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        return "n/a" if math.isnan(value) else f"{float(value):.4g}"
    return str(value)


def _flat(value: Any) -> list[Any] | None:
    """A metric as a flat list of scalars, or None if it is not one (dict, nested text)."""
    if isinstance(value, Mapping):
        return None
    if isinstance(value, str | bool | int | float | np.generic) or value is None:
        return [value.item() if isinstance(value, np.generic) else value]
    try:
        arr = np.asarray(value, dtype=object).ravel()
    except (TypeError, ValueError):  # not array-like: not a metric
        return None
    items = [x.item() if isinstance(x, np.generic) else x for x in arr]
    if not all(x is None or isinstance(x, bool | int | float) for x in items):
        return None
    return items


def summary_table(summary: Mapping[str, Any]) -> str:
    """Format run metrics as a short fixed-width table for the terminal.

    One row per metric.  A metric with one value per joint (a sequence as long as
    ``summary["joint_names"]``) fills one column per joint; any other metric (a scalar, a
    per-contact value, a string) is written in the first value column.  Dicts are skipped.
    NaN and None show as ``n/a``.  More than 18 metrics are cut, with a last line saying
    how many were left out.

    Parameters
    ----------
    summary : mapping of str to Any
        Metrics such as ``tracking_rmse``, ``steady_max_abs_error``, ``reaching_time``,
        ``final_force``, ``control_total_variation_per_s``; per-joint arrays are ordered
        as ``summary["joint_names"]``.

    Returns
    -------
    str
        The table, lines separated by ``\\n``, no trailing newline.

    Raises
    ------
    ScaraPinError
        If ``summary`` is not a mapping.
    """
    if not isinstance(summary, Mapping):
        raise ScaraPinError(
            f"summary is a {type(summary).__name__}; expected a dict of metric name -> value"
        )
    joints = [str(x) for x in summary.get("joint_names", ()) or ()]
    rows: list[tuple[str, list[str], bool]] = []
    for key, value in summary.items():
        if key == "joint_names":
            continue
        items = _flat(value)
        if items is None:
            continue
        per_joint = len(joints) > 1 and len(items) == len(joints)  # else: one column
        if per_joint or len(items) == 1:
            cells = [_fmt(x) for x in items]
        else:
            cells = [", ".join(_fmt(x) for x in items) or "(empty)"]
        rows.append((str(key), cells, per_joint))
    cut = max(0, len(rows) - _MAX_ROWS)
    rows = rows[:_MAX_ROWS]

    name_w = max([len("metric"), *(len(k) for k, _, _ in rows)])
    col_w = max([10, *(len(j) for j in joints),
                 *(len(c) for _, cells, pj in rows if pj for c in cells)])
    header = "metric".ljust(name_w) + "  " + "  ".join(j.rjust(col_w) for j in joints)
    if not joints:
        header = "metric".ljust(name_w) + "  " + "value".rjust(col_w)
    lines = [header.rstrip(), "-" * len(header.rstrip())]
    for key, cells, per_joint in rows:
        if per_joint:
            body = "  ".join(c.rjust(col_w) for c in cells)
        else:
            body = cells[0].rjust(col_w)
        lines.append(f"{key.ljust(name_w)}  {body}".rstrip())
    if cut:
        lines.append(f"... {cut} more metric(s) not shown")
    if not rows:
        lines.append("(no metrics)")
    return "\n".join(lines)
