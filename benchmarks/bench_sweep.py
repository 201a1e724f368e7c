"""Sweep throughput: runs per second with 1 and 2 local worker processes.

Each sample is a whole scenario run (the packaged paper scenario, shortened) reduced to
its summary, as ``scara-pin sweep`` does.  The process pool is started and warmed first
(workers import Pinocchio and load the compiled kernels once), then the sweep is timed:
the figure is the steady throughput a long sweep sees.  Target: 2 workers >= 1.8x 1 worker.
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

from benchmarks._common import fmt, machine_info, machine_lines, status, table, write_json
from scara_pin.app.sweep import parse_vary, plan_sweep, run_sweep

TARGET_SCALING = 1.8


def _warm(delay: float) -> int:
    """Import and compile in a worker (and hold it so every worker gets one)."""
    import os

    from scara_pin.app.runner import simulate_scenario
    from scara_pin.app.scenario import load_scenario

    scenario, path = load_scenario("paper", ["duration=0.01"])
    simulate_scenario(scenario, path.parent, progress=False)
    time.sleep(delay)
    return os.getpid()


def throughput(workers: int, samples: int, duration: float) -> dict[str, Any]:
    """Time one sweep of ``samples`` runs on a warmed pool of ``workers`` processes."""
    plan = plan_sweep("paper", [parse_vary("plant.friction.q3=uniform(0.05,0.3)")],
                      samples=samples, seed=0, sets=[f"duration={duration!r}"])
    with cf.ProcessPoolExecutor(workers, mp_context=mp.get_context("spawn")) as ex:
        pids = set(ex.map(_warm, [0.5] * workers))
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            rows = run_sweep(plan, Path(tmp) / "sweep", executor=ex, progress=False)
            wall = time.perf_counter() - start
    ok = sum(bool(r["ok"]) for r in rows)
    return {"workers": workers, "distinct_worker_pids": len(pids), "samples": samples,
            "duration_s": duration, "wall_s": wall, "runs_per_s": samples / wall, "ok": ok}


def run(samples: int = 16, duration: float = 5.0) -> dict[str, Any]:
    """Throughput with 1 and 2 workers and the scaling between them."""
    out: dict[str, Any] = {"machine": machine_info(), "cases": []}
    for w in (1, 2):
        status(f"sweep: {samples} runs of {duration:g} s on {w} worker(s)")
        out["cases"].append(throughput(w, samples, duration))
    one, two = out["cases"]
    out["scaling_2_vs_1"] = two["runs_per_s"] / one["runs_per_s"]
    return out


def summary_lines(res: dict[str, Any]) -> list[str]:
    """The table."""
    rows = [[f"{c['workers']} worker(s)", f"{c['samples']} x {c['duration_s']:g} s",
             fmt(c["wall_s"]), fmt(c["runs_per_s"]), ""] for c in res["cases"]]
    s = res["scaling_2_vs_1"]
    rows.append(["scaling 2 vs 1", "", "", fmt(s),
                 f">= {TARGET_SCALING}  {'ok' if s >= TARGET_SCALING else 'MISS'}"])
    return table(["sweep", "runs", "wall [s]", "runs/s", "target"], rows,
                 title="SWEEP THROUGHPUT (paper scenario, warmed process pool)")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--samples", type=int, default=16)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    res = run(args.samples, args.duration)
    print("\n".join(machine_lines(res["machine"])))
    print("\n".join(summary_lines(res)))
    print(f"written: {write_json('sweep.json', res, args.out)}")
    return res


if __name__ == "__main__":
    main()
