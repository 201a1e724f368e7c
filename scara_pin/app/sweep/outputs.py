"""Writing a sweep's outputs: ``table.csv``, ``report.txt`` and ``sweep.png``."""

from __future__ import annotations

import contextlib
import csv
import io
from pathlib import Path
from typing import TYPE_CHECKING, Any

from scara_pin.io import atomic_write_bytes, atomic_write_text

from .plan import SweepPlan
from .report import sweep_report, table_columns

if TYPE_CHECKING:
    from ..figure_processes import FigureProcess

__all__ = ["write_outputs"]


def write_outputs(plan: SweepPlan, rows: list[dict[str, Any]], out: Path, *,
                  painter: FigureProcess | None = None) -> None:
    """Write the table, the text report and the figure of a sweep into ``out``.

    In ``table.csv`` a list (the failed criteria, ``objectives.failed``) is written as
    its items joined by ``"; "``, empty when none.  The figure is drawn by ``painter``
    (a process that imported matplotlib while the sweep ran) while the table and the
    report are written, or here.

    Parameters
    ----------
    plan : SweepPlan
        The sweep's plan.
    rows : list of dict
        The rows, in sample order.
    out : path
        The sweep folder.
    painter : FigureProcess, optional
        A process started with ``"scara_pin.app.sweep.figure"``
        (:func:`scara_pin.app.figure_processes.start_figure_process`); it ends here.
        Where it fails, the figure is drawn in this process (whose error, if it fails
        again, is the one raised).
    """
    if painter is not None:
        painter.send("sweep_figure", plan, rows)  # drawn there from now on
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
    png = None
    if painter is not None:
        with contextlib.suppress(RuntimeError):
            png = painter.answer()
    if png is None:
        from .figure import sweep_figure  # matplotlib: imported only where drawn

        png = sweep_figure(plan, rows)
    atomic_write_bytes(out / "sweep.png", png)
