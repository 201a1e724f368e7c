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

import importlib
from typing import Any

#: Each public name and the module that defines it: imported on first use, so that a
#: worker process, which needs :mod:`.run` only, does not import the figure's matplotlib.
_WHERE = {
    "default_out": ".command", "sweep_main": ".command",
    "sweep_figure": ".figure", "write_outputs": ".outputs",
    "MAX_GRID_POINTS": ".plan", "MAX_SAMPLES": ".plan", "Distribution": ".plan",
    "SweepPlan": ".plan", "check_plan_size": ".plan", "check_sweep_memory": ".plan",
    "parse_vary": ".plan", "plan_sweep": ".plan", "toml_value": ".plan",
    "failed_criteria": ".report", "holds": ".report", "sweep_report": ".report",
    "table_columns": ".report",
    "run_sample": ".run", "run_sweep": ".run",
}


def __getattr__(name: str) -> Any:
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(where, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_WHERE})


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
