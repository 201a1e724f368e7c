"""Many runs of one scenario in one call, in this process, on threads.

:func:`rollout` runs ``N`` parameter sets of one scenario, each a sample as
``scara-pin sweep`` runs it (the same row, bit for bit), and returns the sweep table's
columns as arrays, the per-sample errors and, on request, the trajectories::

    from scara_pin.app.batch import rollout

    out = rollout("paper", {"plant.friction.q3": np.linspace(0.05, 0.2, 64),
                            "seed": np.arange(64)}, threads=2, trajectories=True)
    out.metrics["tracking_rmse.q3"]   # (64,)
    out.trajectories["q"]             # (64, rows, nq)
    out.errors                        # None where the sample ran

The compiled closed loop releases the GIL (``numba.njit(nogil=True)``), so the threads run
the simulations in parallel; the set-up of a sample (a few milliseconds of Python) does
not.  Each thread builds the scenario, the URDF and the models once and applies each
sample's numbers to them (:class:`scara_pin.app.sweep.cache.SampleRunner`).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.errors import ResourceError, ScaraPinError, ScenarioError

__all__ = ["TRAJECTORY_NAMES", "BatchResult", "rollout"]

#: The arrays :func:`rollout` can return per sample (the run's recorded rows).
TRAJECTORY_NAMES = ("t", "q", "v", "tau", "contact_force", "friction", "disturbance")


@dataclass
class BatchResult:
    """What :func:`rollout` returns: one entry per parameter set, in their order.

    Attributes
    ----------
    metrics : dict of str to numpy.ndarray
        The sweep table's columns (``index``, ``seed``, ``vary.<key>``, ``ok``, ``error``,
        ``tracking_rmse.q1``, ``objectives.holds``, ...), each of shape ``(N,)``: float64
        for numbers (NaN where a sample has none, e.g. it failed), bool for flags (False
        where a sample has none), object for text and lists.
    errors : list of str or None
        Why each sample failed (its run or its parameters), None where it ran to the end.
    trajectories : dict of str to numpy.ndarray or None
        With ``trajectories=``: ``t`` of shape ``(N, rows)``, ``q`` ``(N, rows, nq)``,
        ``v``, ``tau``, ``friction``, ``disturbance`` ``(N, rows, nv)``,
        ``contact_force`` ``(N, rows, n_contacts)``; NaN for a sample that failed.
    params : list of dict
        The parameter set of each sample, as given.
    """

    metrics: dict[str, np.ndarray]
    errors: list[str | None]
    trajectories: dict[str, np.ndarray] | None = None
    params: list[dict[str, Any]] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.errors)

    @property
    def ok(self) -> np.ndarray:
        """Which samples ran to the end (shape ``(N,)``, bool)."""
        return np.array([e is None for e in self.errors], dtype=bool)


def _plain(value: Any, key: str, k: int) -> Any:
    """A parameter value as the ``--set`` language takes it (numpy scalars as Python's)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, bool | int | float | str):
        return value
    raise ScenarioError(f"rollout: params[{key!r}][{k}] is {value!r}; expected a number, a "
                        "bool or a string")


def _parameter_sets(params: Mapping[str, Any] | Sequence[Mapping[str, Any]]
                    ) -> list[dict[str, Any]]:
    """``N`` dicts ``{key: value}`` from a mapping of ``(N,)`` arrays or a sequence of dicts."""
    if isinstance(params, Mapping):
        columns = {}
        for key, values in params.items():
            arr = np.asarray(values, dtype=object if isinstance(values, list | tuple) and any(
                isinstance(v, str) for v in values) else None)
            if arr.ndim != 1:
                raise ScenarioError(f"rollout: params[{key!r}] has shape {arr.shape}; expected "
                                    "one value per sample, shape (N,)")
            columns[str(key)] = arr
        sizes = {key: len(arr) for key, arr in columns.items()}
        if len(set(sizes.values())) > 1:
            raise ScenarioError(f"rollout: the params have different lengths {sizes}; expected "
                                "one value per sample for every key (N each)")
        n = next(iter(sizes.values()), 0)
        return [{key: _plain(arr[k], key, k) for key, arr in columns.items()}
                for k in range(n)]
    if isinstance(params, str | bytes) or not isinstance(params, Sequence):
        raise ScenarioError(f"rollout: params is a {type(params).__name__}; expected a mapping "
                            "of key -> (N,) values or a sequence of N {key: value} dicts")
    out = []
    for k, p in enumerate(params):
        if not isinstance(p, Mapping):
            raise ScenarioError(f"rollout: params[{k}] is a {type(p).__name__}; expected a "
                                "{key: value} dict")
        out.append({str(key): _plain(v, str(key), k) for key, v in p.items()})
    return out


def _column(values: list[Any]) -> np.ndarray:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return np.array([bool(v) for v in values], dtype=bool)
    if present and all(isinstance(v, int | float) and not isinstance(v, bool)
                       for v in present):
        return np.array([math.nan if v is None else float(v) for v in values])
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


def _trajectory_names(trajectories: bool | Sequence[str]) -> tuple[str, ...]:
    if trajectories is True:
        return TRAJECTORY_NAMES
    if trajectories is False or trajectories is None:
        return ()
    names = tuple(trajectories)
    bad = [n for n in names if n not in TRAJECTORY_NAMES]
    if bad:
        raise ScenarioError(f"rollout: trajectories {bad} unknown; expected some of "
                            f"{list(TRAJECTORY_NAMES)}")
    return names


def rollout(
    scenario: str | os.PathLike[str],
    params: Mapping[str, Any] | Sequence[Mapping[str, Any]],
    *,
    threads: int | None = 1,
    trajectories: bool | Sequence[str] = False,
    sets: Sequence[str] = (),
    memory_limit: float | None = None,
) -> BatchResult:
    """Run ``N`` parameter sets of one scenario in this process, on ``threads`` threads.

    Each parameter set is applied to the scenario (with ``sets`` first) as ``--set``
    assignments, and the sample runs as a sweep's sample: its metrics are the row
    ``scara-pin sweep`` writes for the same values, bit for bit, whatever the number of
    threads and the order the samples run in.

    Parameters
    ----------
    scenario : str or path
        A scenario file or a packaged scenario's name (``"paper"``).
    params : mapping of str to array_like, or sequence of mapping
        What varies: dotted scenario keys (those of ``--set`` and ``--vary``:
        ``plant.friction.q3``, ``controller.laws.0.beta``,
        ``plant.disturbance.q1.amplitude``, ``initial.q.0``, ``seed``, URDF parameters
        ``plant.overrides.link3.mass``, ...) to one value per sample (shape ``(N,)``), or
        ``N`` dicts ``{key: value}``.  Values are numbers, bools or strings.
    threads : int, optional
        Threads running samples at once (default 1; None: the CPUs of this process).
    trajectories : bool or sequence of str, optional
        Also return the recorded arrays (True: all of :data:`TRAJECTORY_NAMES`, or the
        names wanted).  Every sample must then keep the same rows (``duration``, ``dt``
        and ``record_every`` equal).
    sets : sequence of str, optional
        Fixed ``--set`` assignments applied to every sample first.
    memory_limit : float, optional
        Bytes the samples running at once may hold (default: half the available
        memory), shared by the threads; with ``trajectories``, the kept arrays too.

    Returns
    -------
    BatchResult
        ``metrics`` (the sweep table's columns, ``(N,)`` each), ``errors`` (None where a
        sample ran), ``trajectories`` on request.

    Raises
    ------
    ScenarioError
        The scenario cannot be read, ``params`` is not one value per sample for each key
        (named), ``threads`` below 1, an unknown trajectory name, or trajectories asked
        for samples that keep different rows.
    ResourceError
        The trajectories asked for would not fit within ``memory_limit``.

    Notes
    -----
    A sample whose parameters are invalid, whose model is refused or whose run diverges
    is recorded in ``errors`` (and its metrics are NaN, its ``ok`` False); the other
    samples run as if it were not there.
    """
    from scara_pin.app.runner import estimate_run
    from scara_pin.app.scenario import load_scenario
    from scara_pin.app.sweep.cache import SampleRunner
    from scara_pin.app.sweep.report import table_columns
    from scara_pin.app.sweep.run import _row
    from scara_pin.simulate import default_memory_limit, result_bytes

    n_threads = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                 else os.cpu_count() or 1) if threads is None else threads
    if isinstance(n_threads, bool) or not isinstance(n_threads, int) or n_threads < 1:
        raise ScenarioError(f"rollout: threads={threads!r}; expected a whole number >= 1")
    names = _trajectory_names(trajectories)
    sets_ = [*sets]
    _, path = load_scenario(os.fspath(scenario) if isinstance(scenario, Path) else scenario,
                            sets_)  # the scenario itself must be valid: raised here
    samples = _parameter_sets(params)
    n = len(samples)
    plan = [{"index": k, "seed": p.get("seed", None), "values": {
        key: v for key, v in p.items() if key != "seed"}} for k, p in enumerate(samples)]
    base_seed = load_scenario(path, sets_)[0].seed
    for s in plan:
        s["seed"] = base_seed if s["seed"] is None else s["seed"]
    total = default_memory_limit() if memory_limit is None else float(memory_limit)
    per_sample = total / min(n_threads, max(n, 1))

    rows: list[dict[str, Any] | None] = [None] * n
    results: list[Any] = [None] * n
    shape: dict[str, Any] = {}
    main_runner = SampleRunner(str(path), sets_)

    if names:  # every sample keeps the same rows: known before anything runs
        for s in plan:
            try:
                sc, _ = main_runner.scenario(s["seed"], s["values"])
            except ScaraPinError:
                continue  # its own error, when it runs
            steps = max(1, round(sc.duration / sc.dt))
            every = sc.record_every
            count = steps // every + 1 + (1 if steps % every else 0)
            shape.setdefault("rows", (count, s["index"]))
            if shape["rows"][0] != count:
                first, k0 = shape["rows"]
                raise ScenarioError(
                    f"rollout: trajectories need every sample to keep the same rows; sample "
                    f"{k0} keeps {first:,}, sample {s['index']} {count:,} (duration, dt or "
                    "record_every differ)")

    def run(runner: SampleRunner, s: dict[str, Any]) -> None:
        kept: dict[str, Any] = {}

        def simulate() -> tuple[Any, dict, Any]:
            out = runner.simulate(s["seed"], s["values"], per_sample)
            kept["result"], kept["built"] = out[0], out[2]
            return out

        try:
            rows[s["index"]] = _row(s, simulate)
        except Exception as exc:  # a fault of this sample only: the others go on
            rows[s["index"]] = {"index": s["index"], "seed": s["seed"],
                                **{f"vary.{k}": v for k, v in s["values"].items()},
                                "ok": False, "error": f"{type(exc).__name__}: {exc}"}
        if names and "result" in kept:
            results[s["index"]] = kept["result"]
            if "sizes" not in shape:
                result = kept["result"]
                shape["sizes"] = {name: np.asarray(getattr(result, name)).shape[1:]
                                  for name in names}
                built = kept["built"]
                one = result_bytes(len(result), built.plant_model.nq, built.plant_model.nv,
                                   built.plant.n_contacts, {})
                if one * n > total:
                    raise ResourceError(
                        f"rollout: the trajectories of {n:,} samples would hold "
                        f"{one * n / 1e9:.3g} GB, over the limit of {total / 1e9:.3g} GB; ask "
                        "for fewer (trajectories=['q']), keep fewer rows (sets=["
                        "'record_every=10']) or run fewer samples at a time",
                        needed=one * n, limit=total, steps=estimate_run(built).steps)

    if n:
        with contextlib.suppress(ScaraPinError):  # the sample's own error, when it runs
            # the loop and the plant's straight-line dynamics built once, before the runs
            main_runner.build_loop(plan[0]["seed"], plan[0]["values"], load=True)
        run(main_runner, plan[0])  # loads the compiled loop once, before the threads
    rest = plan[1:]
    if n_threads == 1 or len(rest) <= 1:
        for s in rest:
            run(main_runner, s)
    else:
        chunks = [rest[i::n_threads] for i in range(n_threads)]

        def work(chunk: list[dict[str, Any]], first: bool) -> None:
            runner = main_runner if first else SampleRunner(str(path), sets_)
            for s in chunk:
                run(runner, s)

        with cf.ThreadPoolExecutor(n_threads, thread_name_prefix="rollout") as pool:
            for fut in [pool.submit(work, c, i == 0) for i, c in enumerate(chunks) if c]:
                fut.result()

    done = [r if r is not None else {} for r in rows]
    metrics = {col: _column([r.get(col) for r in done]) for col in table_columns(done)}
    errors = [None if r.get("ok") else str(r.get("error") or "did not run") for r in done]
    traj = None
    if names:
        count = shape["rows"][0] if "rows" in shape else 0
        sizes = shape.get("sizes", {name: (0,) for name in names})
        traj = {}
        for name in names:
            arr = np.full((n, count, *sizes[name]), np.nan)
            for k, result in enumerate(results):
                if result is not None and errors[k] is None:
                    arr[k] = getattr(result, name)
            traj[name] = arr
    return BatchResult(metrics, errors, traj, samples)
