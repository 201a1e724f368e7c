"""Monte Carlo robustness sweeps over a scenario, on local processes or a Dask cluster.

Every sample is a whole scenario run reduced to its summary metrics.  The modules, one
job each:

* :mod:`.plan`: what varies (:func:`parse_vary`) and every sample, drawn up front
  (:func:`plan_sweep`), so the table is the same whatever executes it;
* :mod:`.run`: one sample in a worker (:func:`run_sample`) and the sweep on a process
  pool or Dask, resumable (:func:`run_sweep`);
* :mod:`.report`: the table's columns, whether a sample held (its summary's verdict,
  ``objectives``), the text report;
* :mod:`.figure`: the figure; :mod:`.outputs`: writing the files;
* :mod:`.command`: ``scara-pin sweep`` (:func:`sweep_main`), its default folder
  (:func:`default_out`, found again by the same command).
"""

from __future__ import annotations

from .command import default_out, sweep_main
from .figure import sweep_figure
from .outputs import write_outputs
from .plan import (
    MAX_GRID_POINTS,
    MAX_SAMPLES,
    Distribution,
    SweepPlan,
    check_plan_size,
    check_sweep_memory,
    parse_vary,
    plan_sweep,
    toml_value,
)
from .report import failed_criteria, holds, sweep_report, table_columns
from .run import run_sample, run_sweep

__all__ = [
    "MAX_GRID_POINTS",
    "MAX_SAMPLES",
    "Distribution",
    "SweepPlan",
    "check_plan_size",
    "check_sweep_memory",
    "default_out",
    "failed_criteria",
    "holds",
    "parse_vary",
    "plan_sweep",
    "run_sample",
    "run_sweep",
    "sweep_figure",
    "sweep_main",
    "sweep_report",
    "table_columns",
    "toml_value",
    "write_outputs",
]
