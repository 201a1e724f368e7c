"""Sweep throughput: a sample's set-up, 1 and 2 worker processes, and the batch API.

Each sample is a whole scenario run (the packaged paper scenario, varied friction and
link-3 mass) reduced to its summary, as ``scara-pin sweep`` does.  Measured in one run:

* **set-up per sample**: samples of one step (``duration = dt``), so that the time is
  all set-up: the full route (:func:`run_sample`: TOML, URDF and models built for each
  sample) against a worker's (:func:`run_batch`: built once, each sample's numbers applied
  to them), alternately, CPU time of this process; set on the scale of the machine the
  2 ms target was set on (2026-12-18) by the import of numpy, Pinocchio and matplotlib
  measured before and after it (``× 0.66 s / import``: both are Python's work);
* **workers**: a warmed local process pool of 1 and then 2 workers (workers import
  Pinocchio and load the compiled kernels once before the clock starts): runs per second,
  the scaling between them, and the same machine's scaling of a pure-Python load in 1
  and 2 processes (target: the sweep's at least 0.9 of the machine's), in ``--rounds``
  alternated rounds (:func:`scaling_rounds`: the median of the rounds' ratios); the whole call,
  and the rows alone (to the last row written, before the table, figure and report,
  about a second in this process whatever the workers: with 40 samples it weighs on the
  whole call's scaling);
* **batch API**: :func:`scara_pin.app.batch.rollout` of the same samples on 1 and 2 threads,
  against the process sweep on 2 workers;
* **the command** (``--cli-samples``, default 1000): ``scara-pin sweep paper --samples N
  --workers 2`` (20 s each, the two parameters above varied), start-up included, timed
  as a user waits for it, against what its compiled loops alone take: the loop
  (``run_loop``) timed in this process on ``--loop-samples`` of the same samples, times
  ``N`` over the machine's own two-process scaling.  The issue's target (28 s for
  simulations that took 22 s, 44 ms each) is this ratio at most 28 / 22 = 1.27, and 28 s
  when the loop takes 44 ms.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import (
    IMPORTS,
    REFERENCE_IMPORT_S,
    fmt,
    machine_info,
    machine_lines,
    median_wall,
    status,
    table,
    write_json,
)
from scara_pin.app.sweep import parse_vary, plan_sweep, run_sweep

TARGET_SETUP_MS = 2.0
TARGET_FRACTION = 0.9
#: 28 s for 1000 runs whose loops took 22 s on 2 workers (the issue's figures).
TARGET_LOOP_RATIO = 28.0 / 22.0
VARY = ("plant.friction.q3=uniform(0.05,0.3)", "plant.overrides.link3.mass=uniform(0.2,0.3)")


def _plan(samples: int, duration: float, seed: int = 0) -> Any:
    return plan_sweep("paper", [parse_vary(v) for v in VARY], samples=samples, seed=seed,
                      sets=[f"duration={duration!r}"])


def _warm(delay: float) -> int:
    """Import and compile in a worker (and hold it so every worker gets one)."""
    import os

    from scara_pin.app.runner import simulate_scenario
    from scara_pin.app.scenario import load_scenario

    scenario, path = load_scenario("paper", ["duration=0.01"])
    simulate_scenario(scenario, path.parent, progress=False)
    time.sleep(delay)
    return os.getpid()


def setup_cost(samples: int = 200, rounds: int = 3) -> dict[str, Any]:
    """CPU milliseconds per one-step sample: the full route and a worker's, alternately."""
    from scara_pin.app.sweep.run import run_batch, run_sample

    plan = _plan(samples, 1e-3, seed=1)
    path, sets = plan.scenario_path, plan.sets
    run_batch(path, sets, plan.samples[:5])
    [run_sample(path, sets, s) for s in plan.samples[:5]]
    full, worker = [], []
    for _ in range(rounds):
        t0 = time.process_time()
        rows_full = [run_sample(path, sets, s) for s in plan.samples]
        full.append((time.process_time() - t0) / samples * 1e3)
        t0 = time.process_time()
        rows_worker = run_batch(path, sets, plan.samples)
        worker.append((time.process_time() - t0) / samples * 1e3)
    return {"samples": samples, "full_route_ms": min(full), "worker_ms": min(worker),
            "full_route_all_ms": full, "worker_all_ms": worker,
            "identical_rows": rows_full == rows_worker}


def throughput(workers: int, samples: int, duration: float) -> dict[str, Any]:
    """Time one sweep of ``samples`` runs on a warmed pool of ``workers`` processes."""
    plan = _plan(samples, duration)
    with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
        pids = set(ex.map(_warm, [0.5] * workers))
        with tempfile.TemporaryDirectory() as tmp:
            start, clock = time.perf_counter(), time.time()
            rows = run_sweep(plan, Path(tmp) / "sweep", executor=ex, progress=False)
            wall = time.perf_counter() - start
            # the last row written (samples.jsonl), before the table, figure and report
            rows_wall = (Path(tmp) / "sweep" / "samples.jsonl").stat().st_mtime - clock
    ok = sum(bool(r["ok"]) for r in rows)
    return {"workers": workers, "distinct_worker_pids": len(pids), "samples": samples,
            "duration_s": duration, "wall_s": wall, "runs_per_s": samples / wall,
            "rows_wall_s": rows_wall, "ok": ok, "rows": rows}


def scaling_rounds(samples: int, duration: float, rounds: int = 3) -> dict[str, Any]:
    """The sweep's 1 -> 2 worker scaling against the machine's, in alternated rounds.

    Each round times the sweep on 1 and then 2 workers (:func:`throughput`) and then the
    machine's own two processes (:func:`benchmarks._common.python_scaling`), so that a
    round's ratio compares figures of the same minutes: on a host whose speed drifts, a
    yardstick timed once after the sweeps measured more than two processors can give
    (2.09 and 2.23 on 2026-12-25).  The figures are the medians of the rounds' ratios.

    Parameters
    ----------
    samples : int
        Samples of each sweep.
    duration : float
        Seconds each sample simulates.
    rounds : int, optional
        Rounds (at least 1).

    Returns
    -------
    dict
        ``cases`` (every round's 1- and 2-worker timings, ``round`` in each); the
        medians of the rounds' ``scaling_2_vs_1``, ``rows_scaling_2_vs_1``,
        ``python_scaling``, ``scaling_fraction`` and ``rows_scaling_fraction``, and each
        round's value under the same name with ``_all``; ``identical_1_vs_2_workers``
        (every round's rows the same).
    """
    import statistics

    from benchmarks._common import python_scaling

    if rounds < 1:
        raise ValueError(f"rounds={rounds!r}; expected at least 1")
    out: dict[str, Any] = {"rounds": rounds, "cases": []}
    per: dict[str, list[float]] = {k: [] for k in (
        "scaling_2_vs_1", "rows_scaling_2_vs_1", "python_scaling", "scaling_fraction",
        "rows_scaling_fraction")}
    first_rows, identical = None, True
    for r in range(rounds):
        one, two = (throughput(w, samples, duration) for w in (1, 2))
        for case in (one, two):
            rows = case.pop("rows")
            first_rows = rows if first_rows is None else first_rows
            identical = identical and rows == first_rows
            out["cases"].append({**case, "round": r})
        py = python_scaling()
        per["scaling_2_vs_1"].append(two["runs_per_s"] / one["runs_per_s"])
        per["rows_scaling_2_vs_1"].append(one["rows_wall_s"] / two["rows_wall_s"])
        per["python_scaling"].append(py)
        per["scaling_fraction"].append(per["scaling_2_vs_1"][-1] / py)
        per["rows_scaling_fraction"].append(per["rows_scaling_2_vs_1"][-1] / py)
    for name, values in per.items():
        out[f"{name}_all"] = values
        out[name] = statistics.median(values)
    out["identical_1_vs_2_workers"] = identical
    return out


def batch(threads: int, samples: int, duration: float) -> dict[str, Any]:
    """Time :func:`scara_pin.app.batch.rollout` of the sweep's samples on ``threads``."""
    from scara_pin.app.batch import rollout

    plan = _plan(samples, duration)
    params = [{**s["values"], "seed": s["seed"]} for s in plan.samples]
    rollout("paper", params[:2], threads=1, sets=list(plan.sets))  # loaded, as the pool is
    start = time.perf_counter()
    out = rollout("paper", params, threads=threads, sets=list(plan.sets))
    wall = time.perf_counter() - start
    return {"threads": threads, "samples": samples, "wall_s": wall,
            "runs_per_s": samples / wall, "ok": int(out.ok.sum()),
            "tracking_rmse_q1": out.metrics["tracking_rmse.q1"].tolist()}


def loop_time(samples: int, duration: float) -> float:
    """Mean seconds of the compiled loop alone (``run_loop``) per sample of the sweep."""
    import importlib

    from scara_pin.app.sweep.run import run_batch

    sim = importlib.import_module("scara_pin.simulate")
    plan = _plan(samples, duration, seed=0)
    run_batch(plan.scenario_path, plan.sets, plan.samples[:1])  # loaded
    spent = [0.0]
    original = sim._loop_args

    def timed_args(*a: Any) -> Any:
        module, args, layout = original(*a)
        run = module.run_loop
        if not isinstance(run, _Timed):
            module.run_loop = _Timed(run, spent)
        return module, args, layout

    sim._loop_args = timed_args
    try:
        run_batch(plan.scenario_path, plan.sets, plan.samples)
    finally:
        sim._loop_args = original
        for mod in list(sys.modules.values()):
            if isinstance(getattr(mod, "run_loop", None), _Timed):
                mod.run_loop = mod.run_loop.dispatcher
    return spent[0] / samples


class _Timed:
    """A compiled loop's dispatcher that adds the time of each call to ``spent[0]``."""

    def __init__(self, dispatcher: Any, spent: list[float]) -> None:
        self.dispatcher, self.spent = dispatcher, spent
        self.overloads = dispatcher.overloads

    def __call__(self, *args: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return self.dispatcher(*args)
        finally:
            self.spent[0] += time.perf_counter() - t0


def cli_sweep(samples: int, duration: float) -> dict[str, Any]:
    """Wall time of ``scara-pin sweep paper --samples N --workers 2``, start-up included."""
    import shutil
    import subprocess

    exe = shutil.which("scara-pin") or "scara-pin"
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [exe, "sweep", "paper", "--samples", str(samples), "--workers", "2",
               "--set", f"duration={duration!r}", "--quiet", "--out", str(Path(tmp) / "s"),
               *(a for v in VARY for a in ("--vary", v))]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - start
    return {"samples": samples, "duration_s": duration, "wall_s": wall}


def run(samples: int = 40, duration: float = 20.0, setup_samples: int = 200,
        cli_samples: int = 1000, loop_samples: int = 40, rounds: int = 3) -> dict[str, Any]:
    """Every figure of the module docstring, in one run."""
    out: dict[str, Any] = {"machine": machine_info(), "cases": [], "batch": []}
    status(f"sweep: set-up of {setup_samples} one-step samples, full route vs worker")
    before = median_wall(IMPORTS, 5)["median_s"]
    out["setup"] = setup_cost(setup_samples)
    # the set-up is Python, as the import is: on the scale of the machine of the target
    out["setup"]["import_s"] = 0.5 * (before + median_wall(IMPORTS, 5)["median_s"])
    out["setup"]["worker_ms_reference"] = (out["setup"]["worker_ms"] * REFERENCE_IMPORT_S
                                           / out["setup"]["import_s"])
    status(f"sweep: {rounds} rounds of {samples} runs of {duration:g} s on 1 and 2 "
           "workers, and of a pure-Python load on 1 and 2 processes")
    out.update(scaling_rounds(samples, duration, rounds))
    for t in (1, 2):
        status(f"batch: {samples} runs of {duration:g} s on {t} thread(s)")
        out["batch"].append(batch(t, samples, duration))
    b1, b2 = out["batch"]
    out["identical_1_vs_2_threads"] = b1["tracking_rmse_q1"] == b2["tracking_rmse_q1"]
    if cli_samples:
        status(f"sweep command: {cli_samples} runs of {duration:g} s on 2 workers")
        out["cli"] = cli_sweep(cli_samples, duration)
        status(f"the compiled loop alone: {loop_samples} runs of {duration:g} s")
        out["cli"]["loop_s"] = loop_time(loop_samples, duration)
        out["cli"]["loops_alone_s"] = cli_samples * out["cli"]["loop_s"] / out[
            "python_scaling"]
        out["cli"]["ratio"] = out["cli"]["wall_s"] / out["cli"]["loops_alone_s"]
    return out


def summary_lines(res: dict[str, Any]) -> list[str]:
    """The tables."""
    su = res["setup"]
    ref = su["worker_ms_reference"]
    lines = table(["set-up per sample (CPU)", "ms", "target"], [
        ["full route (run_sample)", fmt(su["full_route_ms"]), ""],
        ["worker (run_batch)", fmt(su["worker_ms"]), ""],
        [f"worker x {REFERENCE_IMPORT_S:g} s / import {su['import_s']:.2f} s", fmt(ref),
         f"<= {TARGET_SETUP_MS:g}  {'ok' if ref <= TARGET_SETUP_MS else 'MISS'}"],
        ["rows identical", str(su["identical_rows"]), ""],
    ], title=f"SWEEP SET-UP ({su['samples']} one-step samples of the paper scenario; "
             "on the scale of the machine of the target: import 0.66 s)")
    rows = [[f"{c['workers']} worker(s), round {c.get('round', 0) + 1}",
             f"{c['samples']} x {c['duration_s']:g} s", fmt(c["wall_s"]),
             fmt(c["runs_per_s"]), ""] for c in res["cases"]]

    def spread(key: str) -> str:  # the median, and the rounds' range when there are several
        every = res.get(f"{key}_all", [])
        return fmt(res[key]) + (f" ({fmt(min(every))}-{fmt(max(every))})"
                                if len(every) > 1 else "")

    frac, rfrac = res["scaling_fraction"], res["rows_scaling_fraction"]
    rows.append(["scaling 2 vs 1, median", "", "", spread("scaling_2_vs_1"), ""])
    rows.append(["pure Python 2 vs 1, median", "", "", spread("python_scaling"), ""])
    rows.append(["sweep / machine, median", "", "", spread("scaling_fraction"),
                 f">= {TARGET_FRACTION}  {'ok' if frac >= TARGET_FRACTION else 'MISS'}"])
    rows.append(["  the rows alone", "", "", spread("rows_scaling_fraction"),
                 f">= {TARGET_FRACTION}  {'ok' if rfrac >= TARGET_FRACTION else 'MISS'}"])
    rows += [[f"rollout, {b['threads']} thread(s)", f"{b['samples']} x "
              f"{res['cases'][0]['duration_s']:g} s", fmt(b["wall_s"]), fmt(b["runs_per_s"]),
              ""] for b in res["batch"]]
    lines += table(["sweep", "runs", "wall [s]", "runs/s", "target"], rows,
                   title="SWEEP THROUGHPUT (paper scenario, warmed process pool / threads)")
    lines.append(f"rows identical on 1 and 2 workers: {res['identical_1_vs_2_workers']}; "
                 f"on 1 and 2 threads: {res['identical_1_vs_2_threads']}")
    cli = res.get("cli")
    if cli:
        ok = cli["ratio"] <= TARGET_LOOP_RATIO
        lines += table(["sweep command", "wall [s]", "loops alone [s]", "ratio", "target"], [
            [f"{cli['samples']} x {cli['duration_s']:g} s, 2 workers", fmt(cli["wall_s"]),
             fmt(cli["loops_alone_s"]), fmt(cli["ratio"]),
             f"<= {TARGET_LOOP_RATIO:.2f}  {'ok' if ok else 'MISS'}"]],
            title=f"SCARA-PIN SWEEP (start-up included; the loop {cli['loop_s'] * 1e3:.1f} ms "
                  "a run here, 44 ms when the 28 s target was set)")
    return lines


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=40)
    parser.add_argument("--duration", type=float, default=20.0)
    parser.add_argument("--setup-samples", type=int, default=200)
    parser.add_argument("--cli-samples", type=int, default=1000,
                        help="samples of the timed scara-pin sweep command (0: skip it)")
    parser.add_argument("--loop-samples", type=int, default=40)
    parser.add_argument("--rounds", type=int, default=3,
                        help="alternated rounds of the worker-scaling measurement")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    res = run(args.samples, args.duration, args.setup_samples, args.cli_samples,
              args.loop_samples, args.rounds)
    print("\n".join(machine_lines(res["machine"])))
    print("\n".join(summary_lines(res)))
    print(f"written: {write_json('sweep.json', res, args.out)}")
    return res


if __name__ == "__main__":
    main()
