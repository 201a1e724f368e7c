"""The compiled closed loop (``scara_pin.engines.compiled``) against the reference and MuJoCo.

Run ``python benchmarks/bench_engine.py`` (``--help``).  Measured side by side in one run:

- **step**: one closed-loop step of the paper scenario (plant with exact Coulomb friction,
  the spring and the disturbances, both implicit laws with the estimate, recording), as
  the 20 s run's time divided by its 20 000 steps, best of 5 after warm-up; against one
  ``mujoco.mj_step`` of the same SCARA (frictionloss on, no controller, called from a
  Python loop: ``benchmarks/bench_mujoco.py``).  Target: ratio <= 1.
- **paper run**: 20 s at 1 kHz, implicit, compiled (target <= 50 ms) and reference.
- **first run**: a fresh process with an empty numba cache (compilation), and the same
  with the cache filled (what every later process pays).
- **agreement**: compiled against reference on the paper scenario, implicit and
  explicit: the largest difference of the trajectories and the largest relative
  difference of the summary metrics.
- **approach**: what the alternatives cost per call on the SCARA: Pinocchio's ABA called
  from Python, ``pinocchio.abaInParallel`` on a batch (2 threads), the compiled kernel.
- **sweep**: ``scara-pin sweep paper --samples 1000`` (20 s each) on 2 workers, wall time
  with start-up (target <= 60 s); and the scaling from 1 to 2 workers (100 samples on a
  warmed pool) against the scaling of a pure-Python load in 1 and 2 processes (target:
  >= 0.85 of it).

The figures go to ``runs/benchmarks/engine.json``.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import (
    fmt,
    machine_info,
    machine_lines,
    no_gc,
    status,
    table,
    write_json,
)
from scara_pin import simulate
from scara_pin.app.build import build
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
TARGET_RUN_S = 0.050
TARGET_SWEEP_S = 60.0
TARGET_SCALING = 0.85


def _best(fn: Any, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        with no_gc():
            t0 = time.perf_counter()
            fn()
            times.append(time.perf_counter() - t0)
    return min(times)


def paper_times(repeats: int = 5) -> dict[str, Any]:
    """The paper run on both engines (implicit), and the step it implies."""
    scenario, path = load_scenario("paper")
    b = build(scenario, path.parent)

    def run(engine: str) -> Any:
        return simulate(b.plant, b.controller, b.q0, b.v0, scenario.duration, dt=scenario.dt,
                        control_period=b.control_period, engine=engine)

    run("compiled")
    compiled = _best(lambda: run("compiled"), repeats)
    reference = _best(lambda: run("reference"), 2)
    steps = round(scenario.duration / scenario.dt)
    return {"compiled_s": compiled, "reference_s": reference, "steps": steps,
            "compiled_step_us": compiled / steps * 1e6,
            "reference_step_us": reference / steps * 1e6, "speedup": reference / compiled}


def first_run() -> dict[str, Any]:
    """A fresh process running the paper (compiled): empty numba cache, then filled."""
    code = ("import time; t=time.perf_counter(); "
            "from scara_pin.app.scenario import load_scenario; "
            "from scara_pin.app.runner import simulate_scenario; "
            "s,p=load_scenario('paper'); simulate_scenario(s,p.parent,engine='compiled',"
            "progress=False); print(time.perf_counter()-t)")
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for key in ("empty_cache_s", "filled_cache_s"):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", code], env=env, check=True,
                           capture_output=True)
            out[key] = time.perf_counter() - t0
    return out


def _relative(a: Any, b: Any, worst: list[float]) -> None:
    if isinstance(a, dict):
        for k in a:
            if k not in ("wall_time_s", "engine", "engine_reason", "versions"):
                _relative(a[k], b.get(k), worst)
    elif isinstance(a, list) and isinstance(b, list):
        for x, y in zip(a, b, strict=False):
            _relative(x, y, worst)
    elif isinstance(a, float) and isinstance(b, float) and math.isfinite(a):
        worst.append(abs(a - b) / max(abs(a), 1e-300))


def agreement() -> dict[str, Any]:
    """Compiled against reference on the paper, implicit and explicit laws."""
    out = {}
    for disc in ("implicit", "explicit"):
        scenario, path = load_scenario("paper")
        ref, rs, _ = simulate_scenario(scenario, path.parent, discretization=disc,
                                       engine="reference", progress=False)
        comp, cs, _ = simulate_scenario(scenario, path.parent, discretization=disc,
                                        engine="compiled", progress=False)
        worst: list[float] = []
        _relative(rs, cs, worst)
        keys = ("steady_max_abs_error", "tracking_rmse", "steady_max_force_error")
        out[disc] = {
            "q_max_diff": float(np.max(np.abs(ref.q - comp.q))),
            "v_max_diff": float(np.max(np.abs(ref.v - comp.v))),
            "summary_max_rel_diff": max(worst) if worst else 0.0,
            "metrics": {k: {"reference": rs[k], "compiled": cs[k]} for k in keys},
        }
    return out


def approach(n: int = 2000) -> dict[str, Any]:
    """Per-call cost of forward dynamics on the SCARA, three ways."""
    import pinocchio as pin

    from benchmarks.dynamics_variants import aba_into
    from scara_pin import RobotModel
    from scara_pin.engines.compiled_model import compile_model
    from scara_pin.jit import jit

    model = RobotModel.scara()
    pm = model.pin_model
    data = pm.createData()
    rng = np.random.default_rng(0)
    q, v, tau = (rng.uniform(-1, 1, (n, 4)) for _ in range(3))

    def python_loop() -> None:
        for i in range(n):
            pin.aba(pm, data, q[i], v[i], tau[i])

    out: dict[str, Any] = {"python_aba_us": _best(python_loop, 5) / n * 1e6}
    try:
        pool = pin.ModelPool(pm, 2)
        a = np.zeros((4, n))
        qT, vT, tT = (np.asfortranarray(x.T) for x in (q, v, tau))
        pin.abaInParallel(2, pool, qT, vT, tT, a)
        out["aba_in_parallel_2_threads_us"] = _best(
            lambda: pin.abaInParallel(2, pool, qT, vT, tT, a), 5) / n * 1e6
    except (AttributeError, TypeError, RuntimeError) as exc:
        out["aba_in_parallel_2_threads_us"] = None
        out["aba_in_parallel_error"] = str(exc)
    cm = compile_model(pm)
    ws = cm.workspace()
    acc = np.empty(4)

    @jit
    def kernel_loop(j, r, g, arm, q, v, tau, acc, ws):  # pragma: no cover - compiled
        for i in range(q.shape[0]):
            aba_into(j, r, g, arm, q[i], v[i], tau[i], acc, ws)

    kernel_loop(*cm.arrays, q, v, tau, acc, ws)
    out["compiled_aba_us"] = _best(lambda: kernel_loop(*cm.arrays, q, v, tau, acc, ws),
                                   5) / n * 1e6
    return out


def sweep(samples: int = 1000, scaling_samples: int = 100) -> dict[str, Any]:
    """The 1000-sample sweep on 2 workers (start-up included) and the worker scaling."""
    from benchmarks.bench_sweep import scaling_rounds

    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-c", "import sys; from scara_pin.app.cli import main; "
               "sys.exit(main())", "sweep", "paper", "--samples",
               str(samples), "--vary", "plant.friction.q3=uniform(0.05,0.2)", "--vary",
               "plant.overrides.link3.mass=uniform(0.2,0.3)", "--workers", "2", "--out",
               str(Path(tmp) / "sweep"), "--quiet"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, cwd=ROOT)
        wall = time.perf_counter() - t0
    sc = scaling_rounds(scaling_samples, 20.0, rounds=1)
    one, two = sc["cases"]
    return {"samples": samples, "wall_s": wall, "scaling_samples": scaling_samples,
            "runs_per_s_1": one["runs_per_s"], "runs_per_s_2": two["runs_per_s"],
            "scaling": sc["scaling_2_vs_1"], "python_scaling": sc["python_scaling"],
            "scaling_fraction": sc["scaling_fraction"]}


def run(quick: bool = False) -> dict[str, Any]:
    """Every figure of the module docstring (``quick``: no sweep, no first run).

    Parameters
    ----------
    quick : bool, optional

    Returns
    -------
    dict
    """
    from benchmarks.bench_mujoco import run as mujoco_run

    out: dict[str, Any] = {"machine": machine_info()}
    status("engine: paper run, both engines")
    out["paper"] = paper_times()
    status("engine: mujoco")
    out["mujoco"] = mujoco_run()
    mj = out["mujoco"].get("reference_us")
    out["step_ratio"] = out["paper"]["compiled_step_us"] / mj if mj else None
    status("engine: agreement")
    out["agreement"] = agreement()
    status("engine: approach")
    out["approach"] = approach()
    if not quick:
        status("engine: first run")
        out["first_run"] = first_run()
        status("engine: 1000-sample sweep and scaling")
        out["sweep"] = sweep()
    return out


def summary_lines(res: dict[str, Any]) -> list[str]:
    """The tables of :func:`run`.

    Parameters
    ----------
    res : dict

    Returns
    -------
    list of str
    """
    p = res["paper"]
    ratio = res.get("step_ratio")
    rows = [
        ["closed-loop step, compiled / mj_step [µs]",
         f"{fmt(p['compiled_step_us'])} / {fmt(res['mujoco'].get('reference_us'))}",
         f"ratio {fmt(ratio)}" + ("" if ratio is None or ratio <= 1.0 else " MISS"), "<= 1"],
        ["paper 20 s implicit, compiled [ms]", fmt(p["compiled_s"] * 1e3),
         "" if p["compiled_s"] <= TARGET_RUN_S else "MISS", "<= 50"],
        ["paper 20 s implicit, reference [s]", fmt(p["reference_s"]),
         f"× {fmt(p['speedup'])}", ""],
    ]
    fr = res.get("first_run")
    if fr:
        rows.append(["first process, empty / filled numba cache [s]",
                     f"{fmt(fr['empty_cache_s'])} / {fmt(fr['filled_cache_s'])}", "", ""])
    sw = res.get("sweep")
    if sw:
        rows.append([f"sweep {sw['samples']} × 20 s, 2 workers [s]", fmt(sw["wall_s"]),
                     "" if sw["wall_s"] <= TARGET_SWEEP_S else "MISS", "<= 60"])
        rows.append(["scaling 1 → 2 workers, sweep / pure Python",
                     f"{fmt(sw['scaling'])} / {fmt(sw['python_scaling'])}",
                     f"{fmt(sw['scaling_fraction'])}" + (
                         "" if sw["scaling_fraction"] >= TARGET_SCALING else " MISS"),
                     ">= 0.85"])
    a = res["approach"]
    rows.append(["ABA per call: Python / abaInParallel(2) / kernel [µs]",
                 f"{fmt(a['python_aba_us'])} / {fmt(a['aba_in_parallel_2_threads_us'])} / "
                 f"{fmt(a['compiled_aba_us'])}", "", ""])
    lines = table(["figure", "measured", "", "target"], rows,
                  title="compiled closed loop (scara_pin.engines.compiled)")
    ag = res["agreement"]
    arows = [[d, fmt(ag[d]["q_max_diff"]), fmt(ag[d]["v_max_diff"]),
              fmt(ag[d]["summary_max_rel_diff"])] for d in ag]
    lines += ["", *table(["laws", "max |q_c - q_r|", "max |v_c - v_r|",
                          "summary max rel. diff"], arows,
                         title="compiled vs reference, paper 20 s")]
    return lines


def main() -> None:
    """Command line: run, print, write ``runs/benchmarks/engine.json``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="no sweep, no first run")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    res = run(args.quick)
    print("\n".join(machine_lines(res["machine"])))
    print("\n".join(summary_lines(res)))
    print(f"wrote {write_json('engine.json', res, args.out)}")


if __name__ == "__main__":
    main()
