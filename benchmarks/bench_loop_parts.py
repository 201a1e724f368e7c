"""Where a step of the compiled closed loop goes, on the paper's scenario.

Run ``python benchmarks/bench_loop_parts.py`` (about a minute; the first time numba
compiles the small timing loops below, about 20 s more).  Three kinds of figure:

variants of the run
    The paper's 20 s run on the compiled engine, the loop alone (``wall_time_s`` of the
    summary, best of several), and the same run with one part changed: the controller
    sampled every 10 steps instead of every step (the difference is the cost of a
    control sample), no Coulomb friction (the exact friction step), the explicit
    discretisation (the implicit laws' own cost).  A variant compiles its own loop the
    first time (a minute).
the loop's kernels, one call each
    The plant's ``crba_nle_into`` (mass matrix and nonlinear effects), the Cholesky
    factor and solve, the inverse from the factor, and the friction step
    (``coulomb_step_ws``, sliding and near sticking), each called 200,000 times in a
    compiled loop at the paper's initial state, in nanoseconds a call.
allocations
    numba's allocation count (``NRT`` statistics) of the loop per step: the heap
    allocations the step makes (each with its reference-counted free).

Written to ``runs/benchmarks/loop_parts.json``.  The figures are of this machine and
hour: read them as proportions of the step.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np

from benchmarks._common import fmt, machine_info, machine_lines, status, table, write_json

#: The paper's run with one part changed (``--set`` assignments).
VARIANTS = {
    "paper": [],
    "control sampled every 10 steps": ["control_period=1e-2"],
    "no Coulomb friction": [f"plant.friction.{j}=0.0" for j in ("q1", "q2", "q3", "d1")],
    "explicit laws": ["controller.discretization='explicit'"],
}


def run_variants(repeats: int = 5) -> dict[str, dict[str, float]]:
    """The loop's seconds for the paper's run and each variant (best of ``repeats``)."""
    from scara_pin.app.runner import simulate_scenario
    from scara_pin.app.scenario import load_scenario

    out = {}
    for name, sets in VARIANTS.items():
        status(f"loop parts: the run '{name}'")
        scenario, path = load_scenario("paper", sets)
        simulate_scenario(scenario, path.parent, progress=False)  # compiled (and loaded)
        walls = []
        for _ in range(repeats):
            _, summary, _ = simulate_scenario(scenario, path.parent, progress=False)
            walls.append(summary["wall_time_s"])
        steps = round(scenario.duration / scenario.dt)
        out[name] = {"best_s": min(walls), "per_step_us": min(walls) / steps * 1e6,
                     "steps": steps, "engine": summary.get("engine", "compiled")}
    return out


def _timing_loops() -> dict[str, Any]:
    """Compiled loops that call one kernel ``n`` times (its input nudged each call, so
    that nothing is hoisted out of the loop)."""
    from numba import njit

    from scara_pin.engines.dynamics import cholesky_into, cholesky_solve_into, crba_nle_into
    from scara_pin.engines.loop import spd_inverse
    from scara_pin.solvers.setvalued import coulomb_step_ws

    @njit
    def dynamics(n, jint, jreal, grav, arm, q, v, M, nle, ws):  # pragma: no cover
        acc = 0.0
        for _ in range(n):
            q[0] += 1e-12
            crba_nle_into(jint, jreal, grav, arm, q, v, M, nle, ws)
            acc += M[0, 0]
        return acc

    @njit
    def factor(n, M, L, b, x):  # pragma: no cover
        acc = 0.0
        for _ in range(n):
            M[0, 0] += 1e-15
            cholesky_into(M, L)
            cholesky_solve_into(L, b, x)
            acc += x[0]
        return acc

    @njit
    def inverse(n, L, Minv, work):  # pragma: no cover
        acc = 0.0
        for _ in range(n):
            L[0, 0] += 1e-15
            spd_inverse(L, Minv, work)
            acc += Minv[0, 0]
        return acc

    @njit
    def friction(n, v, a, Minv, alpha, h, active, status, v_next, fric, pivots, W, vec,
                 stuck, act, A):  # pragma: no cover
        acc = 0.0
        for _ in range(n):
            v[0] += 1e-15
            coulomb_step_ws(v, a, Minv, alpha, h, active, status, v_next, fric, pivots, W,
                            vec, stuck, act, A)
            acc += v_next[0]
        return acc

    return {"dynamics": dynamics, "factor": factor, "inverse": inverse,
            "friction": friction}


def kernel_calls(calls: int = 200_000) -> dict[str, float]:
    """Nanoseconds per call of the loop's plant kernels at the paper's initial state."""
    from scara_pin.app.build import build
    from scara_pin.app.scenario import load_scenario
    from scara_pin.engines.compiled import plant_arrays
    from scara_pin.engines.dynamics import cholesky_into, crba_nle_into
    from scara_pin.engines.loop import spd_inverse

    status("loop parts: the kernels, one call each (compiling the timing loops)")
    loops = _timing_loops()
    scenario, path = load_scenario("paper")
    built = build(scenario, path.parent)
    pa = plant_arrays(built.plant, scenario.duration)
    nv = built.plant.model.nv
    q = np.array(built.q0, dtype=float)
    v = np.array([0.1, -0.2, 0.3, 0.01])[:nv]
    M, nle = np.empty((nv, nv)), np.empty(nv)
    crba_nle_into(pa.jint, pa.jreal, pa.grav, pa.armature, q, v, M, nle, pa.ws)
    L, Minv, work = np.empty((nv, nv)), np.empty((nv, nv)), np.empty((nv, nv))
    cholesky_into(M, L)
    spd_inverse(L, Minv, work)

    def per_call(fn: Any, *args: Any) -> float:
        fn(10, *args)  # compiled for these types
        t0 = time.perf_counter()
        fn(calls, *args)
        return (time.perf_counter() - t0) / calls * 1e9

    def friction_args(v0: np.ndarray, a: np.ndarray) -> tuple:
        return (v0, a, Minv, pa.alpha, scenario.dt, pa.active, np.zeros(nv), np.empty(nv),
                np.empty(nv), pa.max_pivots, np.empty((nv, nv)), np.empty((4, nv)),
                np.empty(nv, np.int64), np.empty(nv, np.bool_), np.empty((nv, nv)))

    accel = np.array([0.5, -1.0, 2.0, 0.1])[:nv]
    return {
        "crba_nle_into": per_call(loops["dynamics"], pa.jint, pa.jreal, pa.grav,
                                  pa.armature, q.copy(), v, M.copy(), nle, pa.ws.copy()),
        "cholesky_into + cholesky_solve_into": per_call(
            loops["factor"], M.copy(), L.copy(), nle.copy(), np.empty(nv)),
        "spd_inverse": per_call(loops["inverse"], L.copy(), Minv.copy(), work),
        "coulomb_step_ws, sliding": per_call(loops["friction"],
                                             *friction_args(v.copy(), accel)),
        "coulomb_step_ws, near sticking": per_call(
            loops["friction"], *friction_args(np.zeros(nv), 1e-3 * accel)),
    }


def allocations(steps: int = 2000) -> float | None:
    """numba's heap allocations per step of the paper's loop (None without statistics)."""
    from numba.core.runtime import _nrt_python, rtsys

    from scara_pin.app.build import build
    from scara_pin.app.scenario import load_scenario
    from scara_pin.engines.compiled import support

    sim = importlib.import_module("scara_pin.simulate")
    try:
        _nrt_python.memsys_enable_stats()
    except AttributeError:  # pragma: no cover - another numba
        return None
    scenario, path = load_scenario("paper")
    built = build(scenario, path.parent)
    _, lowered = support(built.plant, built.controller)
    far = np.full(built.plant.model.nq, np.inf)

    def count(n: int) -> int:
        module, args, _ = sim._loop_args(
            built.plant, built.controller, lowered, np.array(built.q0, dtype=float),
            np.array(built.v0, dtype=float), 0.0, n * scenario.dt, scenario.dt,
            scenario.dt, 1, n, 1, n + 1, -far, far)
        before = rtsys.get_allocation_stats().alloc
        module.run_loop(*args)
        return rtsys.get_allocation_stats().alloc - before

    count(10)
    return (count(3 * steps) - count(steps)) / (2 * steps)


def run(repeats: int = 5, calls: int = 200_000) -> dict[str, Any]:
    """All the figures (:data:`VARIANTS`, :func:`kernel_calls`, :func:`allocations`)."""
    return {"machine": machine_info(), "variants": run_variants(repeats),
            "kernels_ns": kernel_calls(calls), "allocations_per_step": allocations()}


def report(res: dict[str, Any]) -> list[str]:
    """The tables of :func:`run`'s figures."""
    var = res["variants"]
    base = var["paper"]["per_step_us"]
    lines = machine_lines(res["machine"])
    lines += table(["run (20 s, compiled)", "loop s", "us a step", "vs the paper's"], [
        (name, fmt(v["best_s"]), fmt(v["per_step_us"]), fmt(v["per_step_us"] - base))
        for name, v in var.items()], title="the loop, whole runs (best of several)")
    every10 = var["control sampled every 10 steps"]["per_step_us"]
    lines.append(f"a control sample: {fmt((base - every10) / 0.9)} us "
                 "(the difference spread over the 9 samples in 10 left out)")
    lines += table(["kernel", "ns a call"],
                   [(name, fmt(ns)) for name, ns in res["kernels_ns"].items()],
                   title="the plant's kernels at the initial state")
    alloc = res["allocations_per_step"]
    lines.append("heap allocations a step: "
                 + ("not counted (numba without statistics)" if alloc is None
                    else fmt(alloc)))
    return lines


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--calls", type=int, default=200_000)
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default runs/benchmarks)")
    args = parser.parse_args(argv)
    res = run(args.repeats, args.calls)
    print("\n".join(report(res)))
    print(f"written: {write_json('loop_parts.json', res, args.out)}")
    return res


if __name__ == "__main__":
    main()
