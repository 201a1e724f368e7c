"""Writing a sweep's outputs: ``table.csv``, ``report.txt`` and ``sweep.png``."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from scara_pin.io import atomic_write_bytes, atomic_write_text

from .figure import sweep_figure
from .plan import SweepPlan
from .report import sweep_report, table_columns

__all__ = ["write_outputs"]


def write_outputs(plan: SweepPlan, rows: list[dict[str, Any]], out: Path) -> None:
    """Write the table, the text report and the figure of a sweep into ``out``.

    In ``table.csv`` a list (the failed criteria, ``objectives.failed``) is written as
    its items joined by ``"; "``, empty when none.

    Parameters
    ----------
    plan : SweepPlan
        The sweep's plan.
    rows : list of dict
        The rows, in sample order.
    out : path
        The sweep folder.
    """
    cols = table_columns(rows)
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    writer.writeheader()
    for row in rows:  # a list (objectives.failed) as "force; contact"
        writer.writerow({k: "; ".join(map(str, v)) if isinstance(v := row.get(k, ""), list)
                         else v for k in cols})
    atomic_write_text(out / "table.csv", buf.getvalue())
    report = sweep_report(plan, rows)
    atomic_write_text(out / "report.txt", report + "\n")
    atomic_write_bytes(out / "sweep.png", sweep_figure(plan, rows))
