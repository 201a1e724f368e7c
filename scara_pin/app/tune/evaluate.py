"""Running the samples of a tuning with one set of gains, on local processes or Dask.

Every trial runs the same samples (one :class:`scara_pin.app.sweep.SweepPlan`: the same
draws, seeds and values for every trial), with the trial's gains added to each sample's
values as ``--set`` assignments; the rows are the sweep's
(:func:`scara_pin.app.sweep.run_batch`).  The worker processes live as long as the tuning,
so each builds the scenario's models and loads the compiled loop once, not per trial.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing as mp
import os
from collections.abc import Callable, Mapping
from typing import Any

from scara_pin.errors import ScaraPinError
from scara_pin.simulate import default_memory_limit

from ..sweep.plan import SweepPlan
from ..sweep.run import build_sweep_loop, forks, local_pool, run_batch, worker_started

__all__ = ["Evaluator"]

class Evaluator:
    """The samples of a plan, run with given gains on a pool that lives across trials.

    Use it as a context manager; leaving it stops the local workers (at once when an
    exception, Ctrl-C or SIGTERM, leaves it).

    Parameters
    ----------
    plan : SweepPlan
        The samples (the uncertainty set's draws).
    workers : int, optional
        Local worker processes (default: all cores).
    scheduler : str, optional
        Address of a Dask distributed scheduler, instead of local processes.
    memory_limit : float, optional
        Bytes the samples running at once may hold (local workers; default: half the
        available memory).
    notify : callable, optional
        Told in one line when the compiled loop is compiled (once, by this process,
        before local workers run samples: :func:`~scara_pin.app.sweep.run.build_sweep_loop`).
    """

    def __init__(self, plan: SweepPlan, *, workers: int | None = None,
                 scheduler: str | None = None, memory_limit: float | None = None,
                 notify: Callable[[str], None] | None = None) -> None:
        self.plan = plan
        self.notify = notify
        self.scheduler = scheduler
        n = (os.cpu_count() or 1) if workers is None else workers
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ScaraPinError(f"--workers {workers!r}: expected at least 1")
        self.workers = n
        total = default_memory_limit() if memory_limit is None else float(memory_limit)
        self.per_sample = None if scheduler else total / min(n, len(plan.samples))
        self._executor: Any = None
        self._client: Any = None
        self._before: set[Any] = set()

    def __enter__(self) -> Evaluator:
        if self.scheduler:
            try:
                from distributed import Client  # optional: the dask extra
            except ImportError:
                raise ScaraPinError(
                    "--scheduler needs Dask: pip install 'scara-pin[dask]'") from None
            try:
                self._client = Client(self.scheduler, timeout=10)
            except (OSError, TimeoutError) as exc:
                raise ScaraPinError(
                    f"cannot reach the Dask scheduler at {self.scheduler}: {exc}") from None
            self._executor = self._client.get_executor()
        else:
            self._before = set(mp.active_children())
            fork = forks()
            if fork:  # the loop built and loaded, the runner made: the workers inherit them
                build_sweep_loop(self.plan, self.plan.samples, self.notify, load=True)
            self._executor = local_pool(self.workers, fork)
            if not fork:  # spawned: they start (and import) while the loop is built
                for _ in range(self.workers):
                    self._executor.submit(worker_started)
                build_sweep_loop(self.plan, self.plan.samples, self.notify)
        return self

    def __exit__(self, kind: Any, exc: Any, tb: Any) -> None:
        executor, self._executor = self._executor, None
        if executor is None:
            return
        if self._client is not None:
            executor.shutdown(wait=kind is None)
            self._client.close()
            return
        if kind is None:
            executor.shutdown(wait=True)
            return
        executor.shutdown(wait=False, cancel_futures=True)  # interrupted: stop at once
        mine = [p for p in mp.active_children() if p not in self._before]
        for p in mine:
            p.terminate()
        for p in mine:
            p.join(timeout=5)
            if p.is_alive():
                p.kill()
                p.join(timeout=5)

    def samples(self, gains: Mapping[str, Any]) -> list[dict[str, Any]]:
        """The plan's samples with ``gains`` added to each one's values.

        Parameters
        ----------
        gains : mapping
            Dotted scenario key to value.

        Returns
        -------
        list of dict
        """
        return [{**s, "values": {**s["values"], **gains}} for s in self.plan.samples]

    def rows(self, gains: Mapping[str, Any]) -> list[dict[str, Any]]:
        """Run every sample with ``gains``; the rows in sample order.

        Parameters
        ----------
        gains : mapping
            Dotted scenario key to value (the trial's gains; empty: the scenario's own).

        Returns
        -------
        list of dict
            The sweep's rows (a sample that fails is a row with ``ok`` False).

        Raises
        ------
        ScaraPinError
            A worker process died.
        """
        if self._executor is None:
            raise ScaraPinError("Evaluator.rows: use the evaluator in a 'with' block")
        todo = self.samples(gains)
        size = max(1, min(16, len(todo) // (2 * self.workers)))
        chunks = [todo[i:i + size] for i in range(0, len(todo), size)]
        futures = [self._executor.submit(run_batch, self.plan.scenario_path, self.plan.sets,
                                         chunk, self.per_sample) for chunk in chunks]
        try:
            return [row for fut in futures for row in fut.result()]
        except cf.BrokenExecutor:
            raise ScaraPinError("a worker process of the tuning died (killed, or out of "
                                "memory?); run the same command again to resume") from None
