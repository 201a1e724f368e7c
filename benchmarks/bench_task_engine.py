"""The task-space laws on both engines: ``examples/ur5_press.toml`` compiled and reference.

The UR5 presses 10 N on a 5000 N/m table while its tool follows a 5 cm circle (13 s at
1 kHz, the hybrid force/motion law, implicit).  Prints each engine's simulation time
(``scara_pin.simulate`` alone, the scenario built once; best of ``--repeats``, in one
process, the kernels' compilation excluded by a warm-up run) and the largest relative
difference between the two engines' summary metrics (whole runs of the scenario).

    python benchmarks/bench_task_engine.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from scara_pin import simulate
from scara_pin.app.build import build
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
SKIP = {"wall_time_s", "engine", "engine_reason", "versions"}


def _numbers(x, path=""):
    if isinstance(x, dict):
        for k, v in x.items():
            if k not in SKIP:
                yield from _numbers(v, f"{path}.{k}")
    elif isinstance(x, list):
        for i, v in enumerate(x):
            yield from _numbers(v, f"{path}[{i}]")
    elif isinstance(x, int | float) and not isinstance(x, bool):
        yield path, float(x)


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Measure and print; returns the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="2 s instead of 13 s")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    sets = ["duration=2.0"] if args.quick else []
    scenario, path = load_scenario(str(ROOT / "examples" / "ur5_press.toml"), sets)
    times, summaries = {}, {}
    for engine in ("compiled", "reference"):
        _, summaries[engine], _ = simulate_scenario(scenario, path.parent, engine=engine,
                                                    progress=False)  # and the warm-up
        best = math.inf
        for _ in range(args.repeats):
            b = build(scenario, path.parent)
            t0 = time.perf_counter()
            simulate(b.plant, b.controller, b.q0, b.v0, scenario.duration, dt=scenario.dt,
                     control_period=b.control_period, engine=engine)
            best = min(best, time.perf_counter() - t0)
        times[engine] = best
    a, b = dict(_numbers(summaries["reference"])), dict(_numbers(summaries["compiled"]))
    worst, where = 0.0, ""
    for key, x in a.items():
        y = b.get(key)
        if y is None or (math.isnan(x) and math.isnan(y)):
            continue
        d = abs(x - y) / max(abs(x), abs(y), 1e-300)
        if d > worst:
            worst, where = d, key
    print(f"ur5_press ({scenario.duration:g} s): compiled {times['compiled']:.3f} s, "
          f"reference {times['reference']:.3f} s, x {times['reference'] / times['compiled']:.1f} "
          f"(target >= 10); metrics agree to {worst:.2g} relative (worst: {where})")
    return {"compiled_s": times["compiled"], "reference_s": times["reference"],
            "worst_relative": worst}


if __name__ == "__main__":
    main()
