r"""The objective of a tuning: first the samples that hold their objectives, then a cost.

For the rows of one set of gains over the ``N`` samples (the sweep's rows,
:func:`scara_pin.app.sweep.run_batch`), with ``n_fail`` the samples that do not hold
their objectives (:func:`scara_pin.app.sweep.holds`: ran to the end, steady tracking and
force errors within their tolerances, contact kept):

.. math::

    c = \max_k \min(e_{\mathrm{track},k} / tol_\mathrm{track}, 10)
      + \max_k \min(e_{\mathrm{force},k} / tol_\mathrm{force}, 10)
      + \overline{\mathrm{mean}_j\, TV_j / TV_{\mathrm{ref},j}}, \qquad
    \mathrm{value} = n_\mathrm{fail} + c / (1 + c)

(the errors of the worst sample ``k``, so that gains that hold with a margin where the
uncertainty set is hardest win over gains at the edge of failing there; the variation's
mean over the samples; ``TV_j`` the control's total variation per second on joint
``j``, ``TV_ref,j`` the given gains' mean over the samples, so that each joint counts
alike whatever its units; a sample that did not run counts 10 for each error and for its
variation).  The value is minimised; as
``c / (1 + c) < 1``, one more sample held always wins over any cost, and among gains that
hold as many samples the lower cost wins: small steady errors, and no more switching than
needed (the largest switching gain does not win by default).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..sweep.report import holds

__all__ = ["ERROR_CAP", "Score", "reference_variation", "score_rows", "total_variation"]

#: The largest error ratio (error / tolerance) a sample adds to the cost.
ERROR_CAP = 10.0


@dataclass(frozen=True)
class Score:
    """How one set of gains did over the samples.

    Attributes
    ----------
    held : int
        Samples that hold their objectives.
    samples : int
        Samples run.
    cost : float
        The cost ``c`` (see the module's description).
    tracking : float
        The worst sample's ``e_track / tol_track`` (capped at :data:`ERROR_CAP`).
    force : float
        The worst sample's ``e_force / tol_force`` (capped; 0 without a force objective).
    variation : float
        Mean ``TV / TV_ref``.
    value : float
        ``(samples - held) + c / (1 + c)``: what the optimiser minimises.
    """

    held: int
    samples: int
    cost: float
    tracking: float
    force: float
    variation: float
    value: float

    @property
    def fraction(self) -> float:
        """The fraction of samples held."""
        return self.held / self.samples if self.samples else 0.0


def total_variation(row: Mapping[str, Any]) -> dict[str, float]:
    """The control's total variation per second on each joint, of one row.

    Parameters
    ----------
    row : mapping
        A sweep row.

    Returns
    -------
    dict of str to float
        Joint name to ``TV_j``; empty when the row has none (the sample did not run).
    """
    prefix = "control_total_variation_per_s."
    parts = {k[len(prefix):]: v for k, v in row.items() if k.startswith(prefix)}
    if not row.get("ok") or not all(isinstance(v, int | float) and math.isfinite(v)
                                    for v in parts.values()):
        return {}
    return {k: float(v) for k, v in parts.items()}


def reference_variation(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
    """Each joint's mean total variation per second over the rows that ran (the given
    gains' rows make the cost's reference).

    Parameters
    ----------
    rows : sequence of mapping

    Returns
    -------
    dict of str to float
        Joint name to the mean ``TV_j`` (joints whose mean is 0 are left out).
    """
    sums: dict[str, list[float]] = {}
    for r in rows:
        for k, v in total_variation(r).items():
            sums.setdefault(k, []).append(v)
    return {k: sum(v) / len(v) for k, v in sums.items() if sum(v) > 0}


def _ratio(row: Mapping[str, Any], which: str) -> float | None:
    """``worst / tolerance`` of one criterion, capped; None without that objective."""
    tol = row.get(f"objectives.{which}.tolerance")
    worst = row.get(f"objectives.{which}.worst")
    if not row.get("ok"):
        return ERROR_CAP
    if worst is None and row.get(f"objectives.{which}.holds") is True:
        return None  # no such objective in this scenario (no force law, say)
    if not (isinstance(tol, int | float) and tol > 0 and isinstance(worst, int | float)
            and math.isfinite(worst)):
        return ERROR_CAP
    return min(abs(worst) / tol, ERROR_CAP)


def score_rows(rows: Sequence[Mapping[str, Any]], tv_ref: Mapping[str, float]) -> Score:
    """Score the rows of one set of gains.

    Parameters
    ----------
    rows : sequence of mapping
        The sweep rows of the samples, run with these gains.
    tv_ref : mapping of str to float
        Each joint's reference total variation per second (> 0;
        :func:`reference_variation` of the given gains' rows).

    Returns
    -------
    Score
    """
    n = len(rows)
    held = sum(holds(r) for r in rows)

    def mean(values: list[float]) -> float:
        return sum(values) / len(values) if values else 0.0

    def variation(row: Mapping[str, Any]) -> float:
        tv = total_variation(row)
        ratios = [tv[j] / ref for j, ref in tv_ref.items() if j in tv and ref > 0]
        return mean(ratios) if tv and ratios else ERROR_CAP

    track = [x for r in rows if (x := _ratio(r, "tracking")) is not None]
    force = [x for r in rows if (x := _ratio(r, "force")) is not None]
    t, f = max(track, default=0.0), max(force, default=0.0)
    v = mean([variation(r) for r in rows])
    cost = t + f + v
    return Score(held, n, cost, t, f, v, (n - held) + cost / (1.0 + cost))
