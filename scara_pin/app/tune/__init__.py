"""Robust gain tuning: gains that hold over a Monte Carlo uncertainty set.

* :mod:`.space`: what is searched (``--tune KEY=DIST``, :func:`parse_tune`);
* :mod:`.objective`: the score of one set of gains over the samples (held first, then a
  cost; :func:`score_rows`);
* :mod:`.evaluate`: the samples run with a trial's gains on local processes or Dask;
* :mod:`.study`: the Optuna study in SQLite, resumable (:func:`tune`);
* :mod:`.outputs`, :mod:`.figure`, :mod:`.tomlout`: the files;
* :mod:`.suggest`: the analytic first guess (:func:`suggest_gains`);
* :mod:`.command`: ``scara-pin tune`` and ``scara-pin suggest-gains``.

Optuna is imported only when a tuning runs (the ``tune`` extra).
"""

from __future__ import annotations

from .objective import Score, score_rows
from .space import TuneParam, parse_tune
from .study import TuneSummary, tune
from .suggest import Suggestion, suggest_gains

__all__ = ["Score", "Suggestion", "TuneParam", "TuneSummary", "parse_tune", "score_rows",
           "suggest_gains", "tune"]
