"""The plant's mass matrix and nonlinear effects, generic kernel against straight-line code.

Run ``python benchmarks/bench_specialised_dynamics.py`` (about a minute: the Panda's
straight-line kernel takes numba a while).  For the SCARA, the UR5 and the Panda it
prints the nanoseconds of one call of :func:`scara_pin.engines.dynamics.crba_nle_into`
and of the same kernel traced into straight-line code with the robot's structure folded
in (:mod:`scara_pin.engines.straight_line`), each from a compiled loop (best of several
repetitions), and on how many of ``--states`` random states the two give different
numbers (``numpy.array_equal``: a zero's sign is not told apart).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import fmt, machine_info, machine_lines, status, table, write_json
from benchmarks.bench_loop_parts import _timing_loops
from scara_pin import RobotModel
from scara_pin.engines.compiled_model import compile_model
from scara_pin.engines.dynamics import crba_nle_into
from scara_pin.engines.straight_line import specialised_kernel


def _straight_loop(kernel: Any) -> Any:
    """A compiled loop calling the straight-line ``kernel`` ``n`` times, as
    :func:`benchmarks.bench_loop_parts._timing_loops`' ``dynamics`` loop calls the generic
    one (its input nudged each call, so that nothing is hoisted out of the loop)."""
    from numba import njit

    @njit
    def loop(n, jreal, arm, q, v, M, nle):  # pragma: no cover
        acc = 0.0
        for _ in range(n):
            q[0] += 1e-12
            kernel(jreal, arm, q, v, M, nle)
            acc += M[0, 0]
        return acc

    return loop


def measure(name: str, pin_model: Any, calls: int, repeats: int, states: int) -> dict:
    """One robot's figures (see the module docstring)."""
    status(f"specialised dynamics: {name} (tracing and compiling)")
    cm = compile_model(pin_model)
    jint, jreal, grav, arm = cm.arrays
    nv = len(arm)
    t0 = time.perf_counter()
    kernel, source = specialised_kernel(cm)
    rng = np.random.default_rng(0)
    M1, M2, n1, n2 = np.empty((nv, nv)), np.empty((nv, nv)), np.empty(nv), np.empty(nv)
    ws = cm.workspace()
    differ = 0
    for _ in range(states):
        q = rng.uniform(-3.0, 3.0, nv)
        v = rng.uniform(-2.0, 2.0, nv)
        crba_nle_into(jint, jreal, grav, arm, q, v, M1, n1, ws)
        kernel(jreal, arm, q, v, M2, n2)
        differ += not (np.array_equal(M1, M2) and np.array_equal(n1, n2))
    build_s = time.perf_counter() - t0
    generic = _timing_loops()["dynamics"]
    loop = _straight_loop(kernel)
    q = rng.uniform(-1.0, 1.0, nv)
    v = rng.uniform(-1.0, 1.0, nv)
    generic(10, jint, jreal, grav, arm, q.copy(), v, M1, n1, ws)
    loop(10, jreal, arm, q.copy(), v, M2, n2)
    g, s = [], []
    for _ in range(repeats):  # in turn, so that a slow moment slows both
        t = time.perf_counter()
        generic(calls, jint, jreal, grav, arm, q.copy(), v, M1, n1, ws)
        g.append((time.perf_counter() - t) / calls * 1e9)
        t = time.perf_counter()
        loop(calls, jreal, arm, q.copy(), v, M2, n2)
        s.append((time.perf_counter() - t) / calls * 1e9)
    return {"generic_ns": min(g), "straight_ns": min(s), "ratio": min(s) / min(g),
            "lines": source.count("\n"), "states": states, "differ": differ,
            "trace_and_compile_s": build_s}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Measure, print and write ``specialised_dynamics.json``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=200_000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--states", type=int, default=2000)
    ap.add_argument("--out", type=Path, default=None,
                    help="output folder (default runs/benchmarks)")
    args = ap.parse_args(argv)
    panda = RobotModel.from_example_robot_data("panda", mimic="independent")
    robots = [("scara", RobotModel.scara().pin_model),
              ("ur5", RobotModel.from_example_robot_data("ur5").pin_model),
              ("panda", panda.pin_model)]
    res = {"machine": machine_info(),
           "robots": {n: measure(n, m, args.calls, args.repeats, args.states) for n, m in robots}}
    lines = machine_lines(res["machine"])
    lines += table(["robot", "generic ns", "straight-line ns", "ratio", "lines", "differ",
                    "trace + compile s"],
                   [(n, fmt(r["generic_ns"]), fmt(r["straight_ns"]), fmt(r["ratio"]), r["lines"],
                     f"{r['differ']} of {r['states']}", fmt(r["trace_and_compile_s"]))
                    for n, r in res["robots"].items()],
                   title="crba_nle_into, one call from a compiled loop (best of the repeats)")
    print("\n".join(lines))
    print(f"written: {write_json('specialised_dynamics', res, args.out)}")
    return res


if __name__ == "__main__":
    main()
