"""Reading a sweep's rows: the table's columns, whether a sample held, the text report.

The verdict of each sample is its summary's (``objectives``, computed once by
:func:`scara_pin.app.metrics.judge_objectives`); a row carries it flattened:
``objectives.holds``, ``objectives.failed`` (the criteria that failed), the tolerances
and the worst errors.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator, Mapping, Sequence
from typing import Any

from ..metrics import CRITERIA
from .plan import SweepPlan

__all__ = ["failed_criteria", "holds", "sweep_report", "table_columns"]

#: Samples named one by one in the report; the others are in table.csv.
_LISTED = 12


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


def holds(row: Mapping[str, Any]) -> bool:
    """Did the sample hold its objectives?  Its summary's verdict (``objectives.holds``).

    Parameters
    ----------
    row : mapping
        One row of the sweep (see :func:`scara_pin.app.sweep.run_sample`).

    Returns
    -------
    bool
        False for a row without a verdict.
    """
    return row.get("objectives.holds") is True


def failed_criteria(row: Mapping[str, Any]) -> list[str]:
    """The criteria a sample failed (``objectives.failed``), in the order of
    :data:`scara_pin.app.metrics.CRITERIA`.

    Parameters
    ----------
    row : mapping
        One row of the sweep.

    Returns
    -------
    list of str
        Empty when the sample held.
    """
    return list(row.get("objectives.failed") or ())


def _tolerance(rows: Sequence[Mapping[str, Any]], key: str, unit: str) -> str:
    values = sorted({r[key] for r in rows if isinstance(r.get(key), int | float)})
    if not values:
        return "?"
    if len(values) == 1:
        return f"{values[0]:g} {unit}"
    return f"{values[0]:g} to {values[-1]:g} {unit} (varied)"


def _right_counts(vals: Sequence[float], fails: Sequence[bool]
                  ) -> Iterator[tuple[float, int, int]]:
    """``(threshold, rows whose (v > threshold) == fails, rows whose (v <= threshold) ==
    fails)`` for each distinct value in increasing order: one pass over the rows sorted
    by value (the rows at or below a threshold are counted once, not again for each)."""
    n = len(vals)
    if any(math.isnan(v) for v in vals):  # no order to pass along: count each threshold
        for thr in sorted(set(vals)):
            yield (thr, sum((v > thr) == f for v, f in zip(vals, fails, strict=True)),
                   sum((v <= thr) == f for v, f in zip(vals, fails, strict=True)))
        return
    pairs = sorted(zip(vals, fails, strict=True), key=lambda p: p[0])
    total = sum(fails)
    i = below = 0  # rows at or below the threshold, and how many of them fail
    for thr in sorted(set(vals)):
        while i < n and pairs[i][0] <= thr:
            below += pairs[i][1]
            i += 1
        right = (total - below) + (i - below)  # failing above, holding at or below
        yield thr, right, n - right


def _best_split(plan: SweepPlan, rows: Sequence[Mapping[str, Any]],
                fails: Sequence[bool]) -> tuple[float, str, str, float] | None:
    """The one-parameter threshold that best tells the failing rows from the others:
    ``(share explained, key, side, threshold)``, fails when ``key side threshold`` (the
    first of the best, thresholds in increasing order, ``>`` before ``<=``)."""
    best = None
    n = len(rows)
    for d in plan.vary:
        vals = [r.get(f"vary.{d.key}") for r in rows]
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in vals):
            continue
        for thr, above, at_or_below in _right_counts(vals, fails):
            for side, count in ((">", above), ("<=", at_or_below)):
                acc = count / n
                if best is None or acc > best[0]:
                    best = (acc, d.key, side, thr)
    return best


def sweep_report(plan: SweepPlan, rows: list[dict[str, Any]]) -> str:
    """A short text report: the tolerances, the success rate, which criterion failed in
    which sample and, per criterion, the one-parameter split that best explains it.

    Parameters
    ----------
    plan : SweepPlan
        The sweep's plan (what varied).
    rows : list of dict
        The rows, in sample order.

    Returns
    -------
    str
    """
    n = len(rows)
    ok = [holds(r) for r in rows]
    ran = [r for r in rows if r.get("ok")]
    lines = [
        "objectives (t >= duration/2): steady tracking error <= "
        + _tolerance(ran, "objectives.tracking.tolerance", "rad or m")
        + ", steady force error <= " + _tolerance(ran, "objectives.force.tolerance", "N")
        + ", contact kept",
        f"objectives hold in {100 * sum(ok) / n:.0f} % of {n} samples",
    ]
    crashed = [r for r in rows if not r.get("ok")]
    if crashed:
        lines.append(f"{len(crashed)} samples failed to run, e.g. #{crashed[0]['index']}: "
                     f"{crashed[0]['error']}")
    failing = [r for r, o in zip(rows, ok, strict=True) if not o]
    if failing:
        counts = {c: sum(c in failed_criteria(r) for r in rows) for c in CRITERIA}
        lines.append("failed criteria: " + ", ".join(
            f"{c} in {k} sample{'s' * (k > 1)}" for c, k in counts.items() if k))
        listed = [f"#{r['index']} ({', '.join(failed_criteria(r)) or 'no verdict'})"
                  for r in failing[:_LISTED]]
        more = len(failing) - _LISTED
        lines.append("failing samples: " + ", ".join(listed) + (
            f" and {more} more (table.csv, column objectives.failed)" if more > 0 else ""))
        for c in CRITERIA:
            # a run that stopped early says nothing of its tracking, force or contact
            judged = rows if c == "ran to the end" else ran
            fails = [c in failed_criteria(r) for r in judged]
            if not any(fails):
                continue
            if all(fails):
                lines.append(f"{c} fails in every sample that ran" if judged is ran
                             else f"{c} fails in every sample")
                continue
            best = _best_split(plan, judged, fails)
            if best is not None:
                acc, key, side, thr = best
                lines.append(f"{c} fails when {key} {side} {thr:.4g} (this split explains "
                             f"{100 * acc:.0f} % of the {len(judged)} samples)")
    return "\n".join(lines)
