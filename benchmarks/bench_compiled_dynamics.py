"""Time per call of the compiled dynamics against Pinocchio's Python bindings.

Run ``python benchmarks/bench_compiled_dynamics.py`` (``--help`` for options). For the
SCARA, the UR5 and the Panda it prints, for each of rnea, nonlinear effects, gravity,
crba, aba and M^-1 (both variants of each), the time of one call:

pinocchio
    the Python call ``pinocchio.rnea(model, data, ...)`` etc., in a Python loop;
wrapper
    the Python wrapper of :mod:`scara_pin.engines.dynamics` (``rnea(cm, q, v, a)``), in a
    Python loop (allocates its output and workspace);
kernel, jit loop
    the raw ``*_into`` kernel called from a compiled (numba) loop over precomputed random
    states, into preallocated arrays: what a compiled closed loop pays.

Each figure is the best of several repetitions (the least disturbed by other processes)
of a loop over ``--calls`` random states. The kernels are compiled (or loaded from numba's
on-disk cache) before anything is timed.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pinocchio as pin

from benchmarks import dynamics_variants as dv
from benchmarks._common import fmt, machine_info, machine_lines, no_gc, table
from scara_pin import RobotModel
from scara_pin.engines import compiled_model as cmodel
from scara_pin.engines import dynamics as cd
from scara_pin.jit import jit


@jit
def _loop_rnea(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover - compiled
    for k in range(Q.shape[0]):
        cd.rnea_into(jint, jreal, grav, arm, Q[k], V[k], A[k], out, ws)


@jit
def _loop_nle(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover - compiled
    for k in range(Q.shape[0]):
        cd.nonlinear_effects_into(jint, jreal, grav, arm, Q[k], V[k], out, ws)


@jit
def _loop_gravity(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover - compiled
    for k in range(Q.shape[0]):
        cd.gravity_into(jint, jreal, grav, arm, Q[k], out, ws)


@jit
def _loop_crba(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover - compiled
    for k in range(Q.shape[0]):
        cd.crba_into(jint, jreal, grav, arm, Q[k], out, ws)


@jit
def _loop_aba_crba(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover
    for k in range(Q.shape[0]):
        dv.aba_crba_into(jint, jreal, grav, arm, Q[k], V[k], A[k], out, ws)


@jit
def _loop_aba_art(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover
    for k in range(Q.shape[0]):
        dv.aba_articulated_into(jint, jreal, grav, arm, Q[k], V[k], A[k], out, ws)


@jit
def _loop_aba(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover - compiled
    for k in range(Q.shape[0]):
        dv.aba_into(jint, jreal, grav, arm, Q[k], V[k], A[k], out, ws)


@jit
def _loop_minv_art(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover
    for k in range(Q.shape[0]):
        dv.minverse_articulated_into(jint, jreal, grav, arm, Q[k], out, ws)


@jit
def _loop_minv_ltl(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover
    for k in range(Q.shape[0]):
        dv.minverse_ltl_into(jint, jreal, grav, arm, Q[k], out, ws)


@jit
def _loop_minv(jint, jreal, grav, arm, Q, V, A, out, ws):  # pragma: no cover - compiled
    for k in range(Q.shape[0]):
        dv.minverse_into(jint, jreal, grav, arm, Q[k], out, ws)


def _best_per_call(fn, calls: int, repeats: int) -> float:
    """Best over ``repeats`` of the time of ``fn()`` divided by ``calls`` [s]."""
    best = float("inf")
    for _ in range(repeats):
        with no_gc():
            t0 = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t0)
    return best / calls


def bench_robot(name: str, model: pin.Model, calls: int, repeats: int) -> list[list[str]]:
    """Rows of the table for one robot: per-call times in microseconds.

    Parameters
    ----------
    name : str
        Robot name printed in the table.
    model : pinocchio.Model
    calls : int
        Random states per timed loop.
    repeats : int
        Timed loops per figure (the best is kept).

    Returns
    -------
    list of list of str
    """
    data = model.createData()
    cm = cmodel.compile_model(model)
    rng = np.random.default_rng(0)
    Q = np.array([pin.randomConfiguration(model) for _ in range(calls)])
    V = rng.standard_normal((calls, model.nv))
    A = rng.standard_normal((calls, model.nv))
    n = model.nv
    vec = np.empty(n)
    mat = np.empty((n, n))
    ws = cm.workspace()
    args = cm.arrays
    ops = [
        ("rnea", lambda k: pin.rnea(model, data, Q[k], V[k], A[k]),
         lambda k: cd.rnea(cm, Q[k], V[k], A[k]), _loop_rnea, vec),
        ("nonlinear_effects", lambda k: pin.nonLinearEffects(model, data, Q[k], V[k]),
         lambda k: cd.nonlinear_effects(cm, Q[k], V[k]), _loop_nle, vec),
        ("gravity", lambda k: pin.computeGeneralizedGravity(model, data, Q[k]),
         lambda k: cd.gravity(cm, Q[k]), _loop_gravity, vec),
        ("crba", lambda k: pin.crba(model, data, Q[k]),
         lambda k: cd.crba(cm, Q[k]), _loop_crba, mat),
        ("aba (= aba_into)", lambda k: pin.aba(model, data, Q[k], V[k], A[k]),
         lambda k: dv.aba(cm, Q[k], V[k], A[k]), _loop_aba, vec),
        ("  aba_crba_into", None, None, _loop_aba_crba, vec),
        ("  aba_articulated_into", None, None, _loop_aba_art, vec),
        ("minverse (= minverse_into)", lambda k: pin.computeMinverse(model, data, Q[k]),
         lambda k: dv.minverse(cm, Q[k]), _loop_minv, mat),
        ("  minverse_ltl_into", None, None, _loop_minv_ltl, mat),
        ("  minverse_articulated_into", None, None, _loop_minv_art, mat),
    ]
    rows = []
    for op, pin_call, wrap_call, loop, out in ops:
        loop(*args, Q[:1], V[:1], A[:1], out, ws)  # compile / load from the cache
        t_pin = t_wrap = None
        if pin_call is not None:
            def run_pin(pin_call=pin_call):
                for k in range(calls):
                    pin_call(k)

            def run_wrap(wrap_call=wrap_call):
                for k in range(calls):
                    wrap_call(k)

            t_pin = _best_per_call(run_pin, calls, repeats)
            t_wrap = _best_per_call(run_wrap, calls, repeats)
        t_jit = _best_per_call(lambda loop=loop, out=out: loop(*args, Q, V, A, out, ws),
                               calls, repeats)
        rows.append([f"{name} (nv={n}) {op}", fmt(None if t_pin is None else t_pin * 1e6),
                     fmt(None if t_wrap is None else t_wrap * 1e6), fmt(t_jit * 1e6),
                     "-" if t_pin is None else f"{t_pin / t_jit:.1f}x"])
    return rows


def main(argv: list[str] | None = None) -> int:
    """Print the table.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (``--calls``, ``--repeats``).

    Returns
    -------
    int
        Exit status.
    """
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20000, help="states per timed loop")
    parser.add_argument("--repeats", type=int, default=5, help="timed loops per figure")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    cm = cmodel.compile_model(RobotModel.scara().pin_model)
    dv.aba(cm, np.zeros(4), np.zeros(4), np.zeros(4))
    warm = time.perf_counter() - t0
    robots = [
        ("scara", RobotModel.scara().pin_model),
        ("ur5", RobotModel.from_example_robot_data("ur5").pin_model),
        ("panda", RobotModel.from_example_robot_data("panda", mimic="independent").pin_model),
    ]
    rows = []
    for name, model in robots:
        rows += bench_robot(name, model, args.calls, args.repeats)
    lines = machine_lines(machine_info())
    lines.append(f"compile_model + first aba (compile or load from cache): {warm:.2f} s")
    lines += table(
        ["time per call [us]", "pinocchio", "wrapper", "kernel, jit loop", "pin / kernel"],
        rows,
        title=f"compiled dynamics vs Pinocchio (best of {args.repeats} x {args.calls} calls)",
    )
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
