"""Running a sweep: one sample in a worker, and the samples on a process pool or Dask.

Only scenario data and summaries cross process boundaries.  Finished samples are appended
to ``samples.jsonl`` as they arrive: an interrupted sweep keeps them, and running the same
plan again into the same folder resumes it.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import multiprocessing as mp
import os
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from tqdm import tqdm

from scara_pin.errors import ScaraPinError
from scara_pin.io import atomic_write_text

from ..runner import json_default, simulate_scenario
from ..scenario import load_scenario
from .outputs import write_outputs
from .plan import SweepPlan, toml_value

__all__ = ["run_sample", "run_sweep"]


def _flatten(summary: Mapping[str, Any]) -> dict[str, Any]:
    names = summary.get("joint_names", [])
    tracked = summary.get("tracked_joints", [])
    out: dict[str, Any] = {}
    for key, val in summary.items():
        if key in ("versions", "sliding_conditions", "files", "joint_names", "tracked_joints",
                   "message", "compare", "model_mismatch", "scenario", "wall_time_s"):
            continue
        if isinstance(val, list):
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


def run_sample(scenario_path: str, sets: Sequence[str], sample: Mapping[str, Any]) -> dict:
    """Run one sample of a sweep and reduce it to a row (never raises for a bad sample).

    Parameters
    ----------
    scenario_path : str
    sets : sequence of str
        Fixed assignments.
    sample : mapping
        ``{"index", "seed", "values"}`` from the plan.

    Returns
    -------
    dict
        The row: index, seed, varied values, ``ok``, ``error`` and the summary metrics.
    """

    row: dict[str, Any] = {"index": sample["index"], "seed": sample["seed"]}
    row.update({f"vary.{k}": v for k, v in sample["values"].items()})
    assigns = [*sets, f"seed={sample['seed']}"]
    assigns += [f"{k}={toml_value(v)}" for k, v in sample["values"].items()]
    try:
        scenario, path = load_scenario(scenario_path, assigns)
        _, summary, _ = simulate_scenario(scenario, path.parent, progress=False)
    except ScaraPinError as exc:
        row.update(ok=False, error=str(exc).replace("\n", " "))
        return row
    row.update(ok=bool(summary["success"]), error="" if summary["success"] else summary["message"])
    row.update(_flatten(summary))

    return json.loads(json.dumps(row, default=json_default))  # plain types only


# ---------------------------------------------------------------- the sweep
def _executor(workers: int | None, scheduler: str | None) -> tuple[cf.Executor, Any]:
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

    n = workers or os.cpu_count() or 1
    if n < 1:
        raise ScaraPinError(f"--workers {n}: expected at least 1")
    return cf.ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("spawn")), None


def run_sweep(
    plan: SweepPlan,
    out: Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    executor: cf.Executor | None = None,
    progress: bool | None = None,
) -> list[dict[str, Any]]:
    """Run (or resume) a sweep into folder ``out``; return the rows in sample order.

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

    Returns
    -------
    list of dict
    """
    out.mkdir(parents=True, exist_ok=True)
    plan_file = out / "plan.json"
    plan_json = json.dumps(plan.to_dict(), indent=1, sort_keys=True)
    if plan_file.exists():
        if plan_file.read_text() != plan_json:
            raise ScaraPinError(
                f"'{out}' holds another sweep (its plan.json differs); choose another --out"
            )
    else:
        atomic_write_text(plan_file, plan_json)
    done: dict[int, dict] = {}
    log = out / "samples.jsonl"
    if log.exists():
        for line in log.read_text().splitlines():
            with contextlib.suppress(json.JSONDecodeError):
                row = json.loads(line)
                done[row["index"]] = row
    todo = [s for s in plan.samples if s["index"] not in done]
    if todo:
        own = executor is None
        client = None
        if own:
            executor, client = _executor(workers, scheduler)
        bar = None
        if progress or (progress is None and sys.stderr.isatty()):
            bar = tqdm(total=len(plan.samples), initial=len(done), unit="run", file=sys.stderr)
        try:
            with open(log, "a", encoding="utf-8") as fh:
                futures = [executor.submit(run_sample, plan.scenario_path, plan.sets, s)
                           for s in todo]
                for fut in cf.as_completed(futures):
                    row = fut.result()
                    fh.write(json.dumps(row) + "\n")
                    fh.flush()
                    done[row["index"]] = row
                    if bar is not None:
                        bar.update(1)
        finally:
            if bar is not None:
                bar.close()
            if own:
                if client is not None:
                    executor.shutdown(wait=True)
                    client.close()
                else:
                    executor.shutdown(wait=True, cancel_futures=True)
    rows = [done[s["index"]] for s in plan.samples]
    write_outputs(plan, rows, out)
    return rows
