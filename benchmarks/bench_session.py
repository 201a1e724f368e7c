"""A law called from a loop of yours: the compiled session against the reference one.

``law.start(T, engine="compiled")`` runs the paper's Stack (the implicit tracker on
q1..q3, the implicit force law on d1) one sample per call on the SCARA's compiled model,
with the same kernels as ``law.start(T)`` (the reference session: the kernels from
Python, around Pinocchio).  Prints the time per call (best of several repeats) and the
largest difference between the two sessions' torques over the samples.

    python benchmarks/bench_session.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from scara_pin.app.build import build
from scara_pin.app.scenario import load_scenario


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Measure and print; returns the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    scenario, base = load_scenario("paper")
    built = build(scenario, base)
    law, T = built.controller, built.control_period
    n = 2_000 if args.quick else 20_000
    rng = np.random.default_rng(0)
    q0 = built.q0
    states = [(q0 + 0.01 * rng.standard_normal(4), 0.01 * rng.standard_normal(4))
              for _ in range(n)]
    figures = {}
    for engine in ("reference", "compiled"):
        times = []
        for _ in range(3 if args.quick else 5):
            session = law.start(T, engine=engine)
            session(0.0, *states[0])  # compiled: loads the cached kernels
            t0 = time.perf_counter()
            for k, (q, v) in enumerate(states[1:], start=1):
                session(k * T, q, v)
            times.append((time.perf_counter() - t0) / (n - 1))
        figures[engine] = min(times)
    ref, comp = law.start(T), law.start(T, engine="compiled")
    worst = 0.0
    for k, (q, v) in enumerate(states[:2000]):
        a, b = ref(k * T, q, v), comp(k * T, q, v)
        worst = max(worst, float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(a))))))
    figures["max_relative_difference"] = worst
    print(f"paper Stack, one call: reference {1e6 * figures['reference']:.2f} us, compiled "
          f"{1e6 * figures['compiled']:.2f} us (target <= 5 us); largest relative "
          f"difference of the torques over 2000 samples {worst:.2g} (target 1e-12)")
    return figures


if __name__ == "__main__":
    main()
