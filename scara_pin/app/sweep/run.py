"""Running a sweep: one sample in a worker, and the samples on a process pool or Dask.

Only scenario data and summaries cross process boundaries.  Finished samples are appended
to ``samples.jsonl`` as they arrive: an interrupted sweep keeps them, and running the same
plan again into the same folder resumes it (a corrupt line is reported and its sample run
again).  An interrupted sweep stops its local worker processes; a worker whose sweep
process has died (killed) exits by itself.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from scara_pin.errors import ScaraPinError
from scara_pin.io import atomic_write_text
from scara_pin.simulate import default_memory_limit

from ..figure_processes import start_figure_process
from ..metrics import objectives_not_run
from ..runner import json_default, simulate_scenario
from ..scenario import load_scenario
from .cache import SampleRunner
from .folder import check_sweep_folder, remove_if_unused, sweep_lock
from .plan import SweepPlan, check_sweep_memory, toml_value

__all__ = ["build_sweep_loop", "forks", "local_pool", "run_batch", "run_sample", "run_sweep",
           "sample_runner", "worker_started"]

#: How often a worker checks that its sweep process is still alive [s].
_PARENT_POLL = 0.5


def _nested(prefix: str, value: Mapping[str, Any], out: dict[str, Any]) -> None:
    """``{"a": {"b": 1}}`` as ``out["prefix.a.b"] = 1`` (lists kept whole)."""
    for key, val in value.items():
        if isinstance(val, Mapping):
            _nested(f"{prefix}.{key}", val, out)
        else:
            out[f"{prefix}.{key}"] = val


def _flatten(summary: Mapping[str, Any]) -> dict[str, Any]:
    names = summary.get("joint_names", [])
    tracked = summary.get("tracked_joints", [])
    out: dict[str, Any] = {}
    for key, val in summary.items():
        if key in ("versions", "sliding_conditions", "files", "joint_names", "tracked_joints",
                   "message", "compare", "model_mismatch", "scenario", "wall_time_s"):
            continue
        if key == "objectives":  # the verdict: objectives.holds, objectives.failed, ...
            _nested(key, val, out)
        elif isinstance(val, list):
            labels = tracked if len(val) == len(tracked) and key in (
                "tracking_rmse", "steady_max_abs_error") else names
            if len(val) != len(labels):
                labels = [str(i) for i in range(len(val))]
            for lab, x in zip(labels, val, strict=True):
                out[f"{key}.{lab}"] = x
        else:
            out[key] = val
    cond = summary.get("sliding_conditions", {}).get("checks", [])
    for c in cond:
        out[f"holds.{c['name']}"] = c["holds"]
    return out


def _row(sample: Mapping[str, Any], simulate: Callable[[], tuple[Any, dict, Any]]) -> dict:
    """A sample's row from ``simulate()`` (a ScaraPinError is the row's error)."""
    row: dict[str, Any] = {"index": sample["index"], "seed": sample["seed"]}
    row.update({f"vary.{k}": v for k, v in sample["values"].items()})
    try:
        _, summary, _ = simulate()
    except ScaraPinError as exc:
        row.update(ok=False, error=str(exc).replace("\n", " "))
        _nested("objectives", objectives_not_run(), row)
        return row
    row.update(ok=bool(summary["success"]), error="" if summary["success"] else summary["message"])
    row.update(_flatten(summary))

    return _plain(row)


_JSON_SCALARS = (str, int, float, bool)


def _plain(value: Any) -> Any:
    """``value`` in JSON's types, as ``json.loads(json.dumps(value, default=json_default))``
    gives it (numpy arrays and scalars as lists and numbers, tuples as lists), without
    writing it out and reading it back."""
    if type(value) in _JSON_SCALARS or value is None:
        return value
    if isinstance(value, np.generic | np.ndarray):
        return _plain(json_default(value))
    if isinstance(value, dict):  # a row: text keys, mostly numbers (no call for those)
        return {k if type(k) is str else _plain_key(k):
                v if type(v) in _JSON_SCALARS or v is None else _plain(v)
                for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [v if type(v) in _JSON_SCALARS or v is None else _plain(v) for v in value]
    if isinstance(value, str | int | float):  # a subclass (an enum), as json writes it
        return json.loads(json.dumps(value))
    return _plain(json_default(value))  # raises TypeError, naming the type


def _plain_key(key: Any) -> str:
    """A key as json writes it (a number, None or an enum's value as text)."""
    return json.loads(json.dumps({key: 0}, default=json_default)).popitem()[0]


def run_sample(scenario_path: str, sets: Sequence[str], sample: Mapping[str, Any],
               memory_limit: float | None = None) -> dict:
    """Run one sample of a sweep and reduce it to a row (never raises for a bad sample).

    This builds the sample from the scenario file, as ``scara-pin run`` would; a sweep's
    workers run their samples with :func:`run_batch`, which builds once what the samples
    share and gives the same rows.

    Parameters
    ----------
    scenario_path : str
    sets : sequence of str
        Fixed assignments.
    sample : mapping
        ``{"index", "seed", "values"}`` from the plan.
    memory_limit : float, optional
        Largest result of this sample [bytes] (default: half the memory available to the
        worker); a larger one is a failed row.

    Returns
    -------
    dict
        The row: index, seed, varied values, ``ok``, ``error`` and the summary metrics.
    """
    assigns = [*sets, f"seed={sample['seed']}"]
    assigns += [f"{k}={toml_value(v)}" for k, v in sample["values"].items()]

    def simulate() -> tuple[Any, dict, Any]:
        scenario, path = load_scenario(scenario_path, assigns)
        return simulate_scenario(scenario, path.parent, progress=False,
                                 memory_limit=memory_limit)

    return _row(sample, simulate)


#: This process's sample runners, by scenario, fixed assignments and file state.
_RUNNERS: dict[tuple[Any, ...], SampleRunner] = {}
_RUNNERS_LOCK = threading.Lock()
_KEEP_RUNNERS = 8


def _file_state(scenario_path: str) -> tuple[int, int] | None:
    try:
        st = os.stat(scenario_path)
    except OSError:
        return None
    return st.st_mtime_ns, st.st_size


def sample_runner(scenario_path: str, sets: Sequence[str]) -> SampleRunner:
    """This process's (and thread's) :class:`SampleRunner` of a sweep, made once.

    A new one is made when the scenario file changed (its modification time or size).

    Parameters
    ----------
    scenario_path : str
    sets : sequence of str

    Returns
    -------
    SampleRunner
    """
    key = (scenario_path, tuple(sets), _file_state(scenario_path), threading.get_ident())
    with _RUNNERS_LOCK:
        runner = _RUNNERS.get(key)
        if runner is None:
            for old in [k for k in _RUNNERS if k[0] == key[0] and k[1] == key[1]
                        and k[3] == key[3]]:
                del _RUNNERS[old]  # the file changed: forget what was built from it
            while len(_RUNNERS) >= _KEEP_RUNNERS:  # the oldest first (insertion order)
                del _RUNNERS[next(iter(_RUNNERS))]
            runner = _RUNNERS[key] = SampleRunner(scenario_path, sets)
    return runner


def build_sweep_loop(plan: SweepPlan, samples: Sequence[Mapping[str, Any]],
                     notify: Callable[[str], None] | None = None,
                     load: bool = False) -> str | None:
    """Compile, in this process, the loop the sweep's samples run, if it is not built yet.

    Called before the local workers get their samples, so that an empty cache costs one
    compilation (said once through ``notify``), not one per worker at the same time; when
    numba's cache holds the loop it is only looked up here, or loaded with ``load`` (the
    workers forked from this process then have it, and this process's
    :class:`SampleRunner`).

    Parameters
    ----------
    plan : SweepPlan
    samples : sequence of mapping
        The samples to run; the first that builds decides (a sample that cannot be built
        is a failed row later, as it would be anyway).
    notify : callable, optional
    load : bool, optional

    Returns
    -------
    str or None
        What :meth:`SampleRunner.build_loop` said, None when no sample builds.
    """
    runner = sample_runner(plan.scenario_path, plan.sets)
    for sample in samples[:3]:
        try:
            return runner.build_loop(sample["seed"], sample["values"], notify, load)
        except ScaraPinError:
            continue
    return None


def worker_started() -> int:
    """A worker's first task: unpickling it imports this module (Pinocchio, numba, the
    app), so that a pool's processes start and import while the sweep's process does
    something else (:func:`build_sweep_loop`).

    Returns
    -------
    int
        The worker's process id.
    """
    return os.getpid()


def run_batch(scenario_path: str, sets: Sequence[str], samples: Sequence[Mapping[str, Any]],
              memory_limit: float | None = None) -> list[dict]:
    """Run several samples of a sweep in this process, one after the other.

    A sweep hands each worker process batches of samples rather than one sample at a time
    (fewer round trips, and the compiled engine's kernels stay loaded).  The worker builds
    what the samples share once (:func:`sample_runner`: the scenario's data, the robot
    models, the sliding conditions' report) and each sample changes only the numbers it
    varies; its row is the one :func:`run_sample` gives, bit for bit: a failed or diverged
    sample is a row like the others, and a row depends only on its sample (its seed and
    values), not on the batch it ran in.

    Parameters
    ----------
    scenario_path : str
    sets : sequence of str
        Fixed assignments.
    samples : sequence of mapping
        ``{"index", "seed", "values"}`` of each sample.
    memory_limit : float, optional
        Largest result of one sample [bytes] (default: half the memory available when
        the batch starts, read once for its samples).

    Returns
    -------
    list of dict
        The rows, in the order of ``samples``.
    """
    runner = sample_runner(scenario_path, sets)
    limit = default_memory_limit() if memory_limit is None else memory_limit
    return [_row(s, lambda s=s: runner.simulate(s["seed"], s["values"], limit))
            for s in samples]


def _batches(todo: Sequence[dict], workers: int) -> list[list[dict]]:
    """Consecutive batches, smaller towards the end (a quarter of what is left per
    worker, at most 16 samples each): few round trips while there is much to do, and the
    workers finish together."""
    out: list[list[dict]] = []
    i, n = 0, len(todo)
    while i < n:
        size = max(1, min(16, (n - i) // (4 * max(workers, 1))))
        out.append(list(todo[i:i + size]))
        i += size
    return out


# ---------------------------------------------------------------- the workers
def _exit_with_parent(parent: int) -> None:
    """Exit this worker as soon as the sweep process ``parent`` is gone (killed)."""
    while os.getppid() == parent:
        time.sleep(_PARENT_POLL)
    os._exit(1)  # nothing of the worker's is to be saved: its sample is run again


def _worker_init(parent: int) -> None:
    """Start a local worker: the sweep process handles Ctrl-C and SIGTERM (and stops the
    workers), and the worker does not outlive it."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # a forked one has the CLI's handler
    threading.Thread(target=_exit_with_parent, args=(parent,), daemon=True,
                     name="exit-with-parent").start()


def _stop_local_workers(executor: cf.Executor, before: set[Any]) -> None:
    """Cancel the samples not started and end the pool's processes (those started since
    ``before``, the children that existed when the pool was made)."""
    executor.shutdown(wait=False, cancel_futures=True)
    mine = [p for p in mp.active_children() if p not in before]
    for p in mine:
        p.terminate()
    for p in mine:
        p.join(timeout=5)
        if p.is_alive():
            p.kill()
            p.join(timeout=5)


def _read_samples(log: Path, plan: SweepPlan) -> dict[int, dict]:
    """The finished rows of ``samples.jsonl``; corrupt lines are reported and dropped."""
    seeds = {s["index"]: s["seed"] for s in plan.samples}
    done: dict[int, dict] = {}
    if not log.exists():
        return done
    text = log.read_text(encoding="utf-8", errors="replace")
    good, bad = [], []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            row = None
        index = row.get("index") if isinstance(row, dict) else None
        if not (isinstance(index, int) and not isinstance(index, bool)
                and seeds.get(index, None) == row.get("seed")):
            bad.append(number)
            continue
        done[index] = row
        good.append(line)
    if bad:
        listed = ", ".join(str(n) for n in bad[:20]) + (", ..." if len(bad) > 20 else "")
        sys.stderr.write(
            f"scara-pin: warning: {log}: {len(bad)} corrupt line{'s' * (len(bad) > 1)} "
            f"(line{'s' * (len(bad) > 1)} {listed}) dropped; those samples will be re-run\n")
    if bad or (text and not text.endswith("\n")):  # appending must start on a fresh line
        atomic_write_text(log, "".join(line + "\n" for line in good))
    return done


# ---------------------------------------------------------------- the sweep
def _local_workers(workers: int | None) -> int:
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise ScaraPinError(f"--workers {n}: expected at least 1")
    return n


def _executor(workers: int | None, scheduler: str | None,
              fork: bool = False) -> tuple[cf.Executor, Any]:
    if scheduler:
        try:
            from distributed import Client  # optional: the dask extra
        except ImportError:
            raise ScaraPinError(
                "--scheduler needs Dask: pip install 'scara-pin[dask]'"
            ) from None
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, TimeoutError) as exc:
            raise ScaraPinError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
        return client.get_executor(), client

    return local_pool(_local_workers(workers), fork), None


def forks() -> bool:
    """Whether local workers are forked from this process (POSIX, no other thread running
    here), rather than spawned.

    A forked worker starts with what this process has imported, loaded and built: the
    modules, the compiled loop, the sweep's :class:`SampleRunner` (about 3 s of imports
    and loading saved per worker).  A process that runs other threads spawns them (a fork
    copies a lock another thread may hold).

    Returns
    -------
    bool
    """
    return "fork" in mp.get_all_start_methods() and threading.active_count() == 1


def local_pool(n: int, fork: bool | None = None) -> cf.ProcessPoolExecutor:
    """A pool of ``n`` local worker processes, forked or spawned.

    Parameters
    ----------
    n : int
    fork : bool, optional
        Fork them (default: when :func:`forks`); else spawn them.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    context = mp.get_context("fork" if (forks() if fork is None else fork) else "spawn")
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=context,
                                  initializer=_worker_init, initargs=(os.getpid(),))


def run_sweep(
    plan: SweepPlan,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: cf.Executor | None = None,
    progress: bool | None = None,
    memory_limit: float | None = None,
    force: bool = False,
    notify: Callable[[str], None] | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) a sweep into folder ``out``; return the rows in sample order.

    ``out`` must be new, empty, or hold this plan (a resume); a folder with other files
    is refused unless ``force``, one holding another plan always
    (:func:`scara_pin.app.sweep.folder.check_sweep_folder`).  The sweep holds the
    folder's lock while it runs: a second sweep into the same folder is refused
    (:func:`scara_pin.app.sweep.folder.sweep_lock`; a killed sweep leaves no lock).

    On local workers, a sweep whose samples running at once would not fit in memory is
    refused before it starts (:func:`check_sweep_memory`), and each sample may hold its
    share of the limit.

    Parameters
    ----------
    plan : SweepPlan
    out : path
        The sweep folder: ``plan.json``, ``samples.jsonl`` (appended as samples finish),
        then ``table.csv``, ``sweep.png``, ``report.txt``.
    workers : int, optional
        Local processes (default: all cores).
    scheduler : str, optional
        Address of a Dask distributed scheduler.
    executor : concurrent.futures.Executor, optional
        Any executor to use instead (e.g. one made by a test).
    progress : bool, optional
        Progress bar (default: on a terminal).
    memory_limit : float, optional
        Bytes the results of the samples running at once may hold, on local workers
        (default: half the available memory); with Dask or ``executor``, the limit of each
        sample (default: half the memory available to its worker).
    force : bool, optional
        Write into a folder that holds files of its own (not a sweep).
    notify : callable, optional
        Told in one line when the compiled loop is compiled (on local workers, this
        process compiles it once while the workers start: :func:`build_sweep_loop`).

    Returns
    -------
    list of dict

    Raises
    ------
    ResourceError
        On local workers: the largest sample times the workers exceeds the limit.
    ScaraPinError
        ``out`` holds another sweep, or other files (without ``force``), or a sweep is
        running in it.
    """
    plan_file = out / "plan.json"
    plan_json = plan.to_json()
    check_sweep_folder(out, plan_json, force=force)  # nothing of the user's overwritten
    log = out / "samples.jsonl"
    own = executor is None
    if own and not scheduler:  # the samples that run at once share this machine
        _local_workers(workers)
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    try:
        with sweep_lock(out):  # one sweep at a time per folder
            check_sweep_folder(out, plan_json, force=force)  # another sweep may have begun
            return _run_locked(plan, out, log, plan_file, plan_json, workers=workers,
                               scheduler=scheduler, executor=executor, progress=progress,
                               memory_limit=memory_limit, notify=notify)
    except BaseException:
        if created:  # refused before a sample ran (memory): leave no empty folder behind
            remove_if_unused(out)
        raise


def _run_locked(plan: SweepPlan, out: Path, log: Path, plan_file: Path, plan_json: str,
                **how: Any) -> list[dict[str, Any]]:
    """:func:`run_sweep` once the folder is checked and locked (``how``: its keywords)."""
    # the figure's process imports matplotlib while this one loads the loop and the
    # samples run; None: the figure is drawn here
    painter = start_figure_process("scara_pin.app.sweep.figure")
    try:
        rows = _run_samples(plan, out, log, plan_file, plan_json, **how)
        from .outputs import write_outputs  # matplotlib: only where the figure is drawn

        write_outputs(plan, rows, out, painter=painter)
        return rows
    finally:
        if painter is not None:
            painter.close(stop=True)  # (ended already, unless the sweep failed)


def _run_samples(plan: SweepPlan, out: Path, log: Path, plan_file: Path, plan_json: str, *,
                 workers: int | None, scheduler: str | None, executor: cf.Executor | None,
                 progress: bool | None, memory_limit: float | None,
                 notify: Callable[[str], None] | None) -> list[dict[str, Any]]:
    """The rows of every sample, those missing run (:func:`_run_locked`)."""
    done = _read_samples(log, plan)
    todo = [s for s in plan.samples if s["index"] not in done]
    per_sample = memory_limit
    own = executor is None
    if todo and own and not scheduler:
        concurrent = min(_local_workers(workers), len(todo))
        check_sweep_memory(plan, concurrent, memory_limit)  # before a sample runs
        total = default_memory_limit() if memory_limit is None else memory_limit
        per_sample = total / concurrent
    if not plan_file.exists():
        atomic_write_text(plan_file, plan_json)
    if todo:
        client = None
        before = set(mp.active_children())
        if own:
            fork = not scheduler and forks()
            if fork:  # the loop built and loaded, the runner made: the workers inherit them
                build_sweep_loop(plan, todo, notify, load=True)
            executor, client = _executor(workers, scheduler, fork)
            if client is None and not fork:  # spawned: they import while the loop builds
                for _ in range(_local_workers(workers)):
                    executor.submit(worker_started)
                build_sweep_loop(plan, todo, notify)
        bar = None
        if progress or (progress is None and sys.stderr.isatty()):
            bar = tqdm(total=len(plan.samples), initial=len(done), unit="run", file=sys.stderr)
        futures: list[cf.Future] = []
        try:
            with open(log, "a", encoding="utf-8") as fh:
                n_workers = _local_workers(workers) if own and not scheduler else 8
                futures = [executor.submit(run_batch, plan.scenario_path, plan.sets, batch,
                                           per_sample) for batch in _batches(todo, n_workers)]
                for fut in cf.as_completed(futures):
                    for row in fut.result():
                        fh.write(json.dumps(row) + "\n")
                        done[row["index"]] = row
                    fh.flush()
                    if bar is not None:
                        bar.update(len(fut.result()))
        except cf.BrokenExecutor:
            if own and client is None:
                _stop_local_workers(executor, before)
            raise ScaraPinError(
                f"a worker process of the sweep in '{out}' died (killed, or out of memory?); "
                f"{len(done)} of {len(plan.samples)} samples are kept: run the same command "
                "again to resume") from None
        except BaseException:  # interrupted (Ctrl-C, SIGTERM) or failed: stop the workers
            if own and client is None:
                _stop_local_workers(executor, before)
            else:
                for fut in futures:
                    fut.cancel()
            raise
        finally:
            if bar is not None:
                bar.close()
            if own:
                if client is not None:
                    executor.shutdown(wait=True)
                    client.close()
                else:
                    executor.shutdown(wait=True, cancel_futures=True)
    return [done[s["index"]] for s in plan.samples]
