"""Metrics from every step whatever ``record_every`` keeps.

``record_every = k`` keeps every k-th plant step in the result, so that a long run fits in
memory.  The summary's metrics (first contact, peak force, reaching time, errors, the
control's total variation) must not depend on it: a contact that lasts less than k steps
would be missed, a peak between two kept rows lost.  So a run is simulated recording
every step whenever that record fits within the memory limit, its metrics computed from
it, and the result then keeps every k-th row (:func:`keep_every`): the rows are exactly
those a run with ``record_every = k`` records.  When even the full record would not fit,
the run records every k-th step and the summary says that its metrics come from those
rows (a warning, and ``summary["metrics_from"]``).
"""

from __future__ import annotations

import numpy as np

from scara_pin.results import SimResult

__all__ = ["keep_every", "kept_rows"]


def kept_rows(n_rows: int, every: int) -> np.ndarray:
    """The rows a run with ``record_every = every`` keeps out of ``n_rows`` steps' rows.

    Every ``every``-th row from the first, and the last.

    Parameters
    ----------
    n_rows : int
        Rows of the full record (steps + 1).
    every : int
        ``record_every``.

    Returns
    -------
    numpy.ndarray of int
    """
    rows = np.arange(0, n_rows, every)
    if n_rows and rows[-1] != n_rows - 1:
        rows = np.append(rows, n_rows - 1)
    return rows


def keep_every(result: SimResult, every: int) -> SimResult:
    """A full record reduced to the rows ``record_every = every`` keeps.

    Parameters
    ----------
    result : SimResult
        Recorded at every step.
    every : int
        ``record_every``.

    Returns
    -------
    SimResult
        The same run with those rows only (``result`` itself when ``every == 1``).
    """
    if every == 1:
        return result
    rows = kept_rows(len(result), every)
    return SimResult(
        t=result.t[rows], q=result.q[rows], v=result.v[rows], tau=result.tau[rows],
        contact_force=result.contact_force[rows], friction=result.friction[rows],
        disturbance=result.disturbance[rows],
        logs={name: arr[rows] for name, arr in result.logs.items()},
        joint_names=result.joint_names, success=result.success, message=result.message,
        metadata=result.metadata)
