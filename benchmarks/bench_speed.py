"""Speed of the plant step, the control laws and whole runs of the paper scenario.

Run ``python benchmarks/bench_speed.py`` (``--help`` for options).  It prints a table of
the figures measured, best and median of several repetitions, beside the targets, and
writes them to ``runs/benchmarks/speed.json``.

What is timed
-------------
plant step
    :meth:`Plant.step` of the paper plant (Coulomb friction on all joints, the spring on
    ``d1``, the disturbances) in a loop that advances the state, under the torques a
    closed-loop paper run applied: the replay retraces that run bit for bit, so the
    friction solver sees real sticking and slipping and the spring real contact.
plant step + simple controller
    :func:`simulate` of the paper plant under a computed-torque PD on all four joints at
    ``dt = 1e-4`` for 20 s: everything a run costs per step (controller, recording).
controller calls
    Each law called over the states of a recorded paper run (1 kHz), in a loop, reset
    before each repetition.
paper runs
    :func:`simulate` of the whole Section IV scenario, 20 s, plant and controller at the
    same rate (1 kHz, 10 kHz), explicit and implicit.

Every timing is repeated; the best is the figure least disturbed by other processes, the
median shows the spread.  The numba kernels are compiled (or loaded from their on-disk
cache) by a warm-up before anything is timed.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pinocchio as pin

from benchmarks._common import (
    fmt,
    machine_info,
    machine_lines,
    repeat_timing,
    stats,
    status,
    table,
    verdict,
    write_json,
)
from benchmarks.paper_setup import (
    paper_built,
    paper_controller,
    paper_plant,
    paper_setup,
    paper_trajectory,
)
from scara_pin import Law, RobotModel, Sinusoid, simulate
from scara_pin.controllers import (
    ComputedTorquePD,
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Trajectory,
)
from scara_pin.model import dynamics
from scara_pin.solvers.setvalued import implicit_switch, norm_kernel, sgn_pivot, solve_norm

T_FINAL = 20.0
#: Targets from the issues [µs or s].
TARGET_PLANT_STEP_US = 10.0
TARGET_TRACKER_EXPLICIT_US = 10.0
TARGET_TRACKER_IMPLICIT_US = 30.0
TARGET_PAPER_1KHZ_WALL_S = 1.0


# ---------------------------------------------------------------------- recorded states
def record_paper_run(dt: float = 1e-3, t_final: float = T_FINAL):
    """A closed-loop paper run (implicit, unit vector) whose states and torques are replayed."""
    plant, ctrl, q0, v0 = paper_setup("implicit", "unit_vector", dt=dt)
    res = simulate(plant, ctrl, q0, v0, t_final, dt=dt, progress=False)
    return res


def warm_up() -> None:
    """Compile (or load from cache) every numba kernel and touch every code path once."""
    for disc in ("explicit", "implicit"):
        for sw in ("unit_vector", "sign"):
            plant, ctrl, q0, v0 = paper_setup(disc, sw, dt=1e-3)
            simulate(plant, ctrl, q0, v0, 0.5, dt=1e-3, progress=False)
    plant = paper_plant()
    pd = simple_controller(plant.model)
    simulate(plant, pd, np.array([math.pi / 4] * 3 + [0.0]), np.zeros(4), 0.05, dt=1e-4,
             progress=False)


# ---------------------------------------------------------------------- plant step
def bench_plant_step(res, repeats: int) -> dict[str, Any]:
    """µs per Plant.step, replaying the torques of a recorded run (the state advances)."""
    plant = paper_plant()  # its own model: the recording's is untouched
    dt = float(res.t[1] - res.t[0])
    t_list = [float(t) for t in res.t[:-1]]
    taus = [np.ascontiguousarray(x) for x in res.tau[:-1]]
    q0 = res.q[0].copy()
    v0 = res.v[0].copy()
    n = len(t_list)
    final: dict[str, np.ndarray] = {}

    def loop() -> None:
        plant.reset()
        q, v = q0, v0
        step = plant.step
        for t, tau in zip(t_list, taus, strict=True):
            q, v, _, _, _ = step(t, q, v, tau, dt)
        final["q"] = q

    times = repeat_timing(loop, repeats)
    # the open-loop replay of the closed-loop torques is the same trajectory, bit for bit
    retraced = bool(np.array_equal(final["q"], res.q[-1]))
    contact = float(np.mean(res.contact_force[:, 0] > 0.0))
    stuck = float(np.mean(res.v == 0.0))
    return {
        "us_per_step": stats(times, 1e6 / n),
        "steps": n,
        "dt": dt,
        "replay_bit_identical": retraced,
        "fraction_steps_in_contact": contact,
        "fraction_joint_steps_stuck": stuck,
        "target_us": TARGET_PLANT_STEP_US,
    }


# ---------------------------------------------------------------------- simple controller
def simple_controller(model: RobotModel) -> ComputedTorquePD:
    """Computed-torque PD on all four joints: the paper's q_d and d1 held at d_d1 = 0.51 m.

    Computed torque scales the gains by M(q); the tool axis q3 has so little inertia
    (I3 = 1.5e-5 kg m^2) that its 0.4 N m disturbance needs kp ~ 1e6 /s^2 to stay within a
    few centiradians (kp = 400 lets q3 spin away).  kd = 2 sqrt(kp): critically damped,
    and kd dt = 0.2 at dt = 1e-4, well inside the sampled loop's stability.
    """
    traj = Trajectory.sinusoids(
        [0.1, 0.2, 0.1, 0.0], phase=[0.0, math.pi / 2, 0.0, 0.0],
        offset=[0.0, 0.0, 0.0, 0.51],  # d0 + f_d / k of the scenario
    )
    return ComputedTorquePD(model, traj, kp=1.0e6, kd=2.0e3)


def bench_simple_controller(repeats: int, dt: float = 1e-4,
                            t_final: float = T_FINAL) -> dict[str, Any]:
    """simulate() of the paper plant under a PD: µs per step and real-time factor."""
    plant = paper_plant()
    ctrl = simple_controller(RobotModel.scara())
    q0 = np.array([math.pi / 4] * 3 + [0.0])
    v0 = np.zeros(4)
    n = round(t_final / dt)

    def run() -> None:
        simulate(plant, ctrl, q0, v0, t_final, dt=dt, progress=False)

    times = repeat_timing(run, repeats)
    return {
        "us_per_step": stats(times, 1e6 / n),
        "wall_s": stats(times),
        "real_time_factor": {"best": t_final / min(times),
                             "median": t_final / float(np.median(times))},
        "steps": n,
        "dt": dt,
        "t_final": t_final,
        "target_us": TARGET_PLANT_STEP_US,
    }


# ---------------------------------------------------------------------- controller calls
def _tracker(discretization: str, switching: str, T: float) -> SlidingModeTracker:
    return paper_built(discretization, switching, dt=T).laws[0]


def _force(discretization: str, T: float) -> IntegralSlidingModeForce:
    return paper_built(discretization, dt=T).laws[1]


def controller_cases(T: float) -> list[tuple[str, str, Any, float | None]]:
    """(key, label, controller, target µs) of the laws whose call is timed."""
    model = RobotModel.scara()
    cases: list[tuple[str, str, Any, float | None]] = []
    for disc, target in (("explicit", TARGET_TRACKER_EXPLICIT_US),
                         ("implicit", TARGET_TRACKER_IMPLICIT_US)):
        for sw in ("unit_vector", "sign"):
            extra = " + estimation" if disc == "implicit" else ""
            cases.append((f"tracker_{disc}_{sw}", f"tracker {disc} {sw}{extra}",
                          _tracker(disc, sw, T), target))
    for disc in ("explicit", "implicit"):
        extra = " + estimation" if disc == "implicit" else ""
        cases.append((f"force_{disc}", f"force law {disc}{extra}", _force(disc, T),
                      None))
    for disc in ("explicit", "implicit"):
        cases.append((f"stack_{disc}", f"Stack (tracker+force) {disc}",
                      paper_controller(discretization=disc, dt=T), None))
    cases.append(("computed_torque_pd", "ComputedTorquePD (4 joints)",
                  simple_controller(model), None))
    return cases


def bench_controller_calls(res, repeats: int) -> dict[str, Any]:
    """µs per call of each law over the recorded states (a fresh state each repetition)."""
    T = float(res.t[1] - res.t[0])
    states = [(float(t), np.ascontiguousarray(q), np.ascontiguousarray(v))
              for t, q, v in zip(res.t, res.q, res.v, strict=True)]
    n = len(states)
    out: dict[str, Any] = {}
    for key, label, ctrl, target in controller_cases(T):

        def loop(ctrl=ctrl) -> None:
            # what simulate does: a fresh state and log row per run, output() per sample
            state, log, output = ctrl.initial_state(T), ctrl.new_log(), ctrl.output
            for t, q, v in states:
                output(t, q, v, state, log)

        loop()  # first pass: any lazy set-up
        times = repeat_timing(loop, repeats)
        out[key] = {"label": label, "us_per_call": stats(times, 1e6 / n), "calls": n,
                    "target_us": target}

    def empty() -> None:
        for _t, _q, _v in states:
            pass

    out["loop_overhead"] = {"label": "(empty loop over the states)",
                            "us_per_call": stats(repeat_timing(empty, repeats), 1e6 / n),
                            "calls": n, "target_us": None}
    return out


# ---------------------------------------------------------------------- paper runs
def bench_paper_runs(repeats_1k: int, repeats_10k: int,
                     t_final: float = T_FINAL) -> dict[str, Any]:
    """Wall time and real-time factor of the paper scenario at 1 kHz and 10 kHz."""
    out: dict[str, Any] = {}
    for rate, repeats in ((1000, repeats_1k), (10000, repeats_10k)):
        dt = 1.0 / rate
        for disc in ("explicit", "implicit"):
            plant, ctrl, q0, v0 = paper_setup(disc, "unit_vector", dt=dt)
            status(f"  paper run {disc} {rate // 1000} kHz x{repeats} ...")

            def run(plant=plant, ctrl=ctrl, q0=q0, v0=v0, dt=dt) -> None:
                simulate(plant, ctrl, q0, v0, t_final, dt=dt, progress=False)

            times = repeat_timing(run, repeats)
            n = round(t_final / dt)
            out[f"{disc}_{rate // 1000}kHz"] = {
                "discretization": disc,
                "rate_hz": rate,
                "wall_s": stats(times),
                "us_per_step": stats(times, 1e6 / n),
                "real_time_factor": {"best": t_final / min(times),
                                     "median": t_final / float(np.median(times))},
                "steps": n,
                "t_final": t_final,
                "target_wall_s": TARGET_PAPER_1KHZ_WALL_S if rate == 1000 else None,
            }
    return out


# ---------------------------------------------------------------------- where time goes
class _Replay(Law):
    """A law that returns a recorded run's torques and logs, sample by sample."""

    def __init__(self, res) -> None:
        self._taus = list(res.tau)
        self._logs = {key: list(res.logs[key]) for key in res.logs}
        self.log_shapes = {key: res.logs[key].shape[1:] for key in res.logs}
        self.state_shapes = {"k": ()}

    def output(self, t: float, q: np.ndarray, v: np.ndarray, state: Any,
               log: dict) -> np.ndarray:
        k = int(state["k"])
        state["k"][()] = k + 1
        for key, rows in self._logs.items():
            log[key][...] = rows[k]
        return self._taus[k]


def bench_simulate_overhead(res, plant_step_us: float, repeats: int) -> dict[str, Any]:
    """What simulate() adds per step: a replay of the recorded run, minus the plant step.

    The replay controller hands back the recorded torques and logs (so simulate records
    as many arrays as in a real run), and the run retraces the recording bit for bit.
    """
    plant = paper_plant()
    replay = _Replay(res)
    dt = float(res.t[1] - res.t[0])
    t_final = float(res.t[-1])
    n = len(res.t) - 1
    out: dict[str, Any] = {}

    def run() -> None:
        out["res"] = simulate(plant, replay, res.q[0], res.v[0], t_final, dt=dt,
                              progress=False)

    times = repeat_timing(run, repeats)
    same = bool(np.array_equal(out["res"].q, res.q))
    total = stats(times, 1e6 / n)
    return {
        "us_per_step_total": total,
        "us_per_step_overhead_best": total["best"] - plant_step_us,
        "retraced_bit_identical": same,
    }


def _per_call_us(fn, n: int = 20000, repeats: int = 5) -> float:
    best = min(repeat_timing(lambda: [fn() for _ in range(n)], repeats))
    return best * 1e6 / n


def breakdown(res) -> dict[str, float]:
    """Best-of-5 µs of the pieces of a plant step and of an implicit tracker call.

    cProfile cannot see inside Pinocchio's (Boost.Python) functions nor the numba
    kernels; timing them alone shows what the Python around them costs.
    """
    plant = paper_plant()
    model = plant.model
    pm, pd = model.pin_model, model.pin_data
    k = len(res.t) // 2
    q, v, tau = res.q[k].copy(), res.v[k].copy(), res.tau[k].copy()
    t = float(res.t[k])
    h = float(res.t[1] - res.t[0])
    ext = tau.copy()
    Minv = np.array(pin.computeMinverse(pm, pd, q))
    u = v + h * pin.aba(pm, pd, q, v, ext)
    W = Minv * (h * plant.alpha)
    active = plant.alpha > 0.0
    status_ = np.zeros(4)
    x, xi = np.empty(4), np.empty(4)
    M3 = np.ascontiguousarray(model.mass_matrix(q)[:3, :3])
    b3 = M3 @ np.array([0.01, -0.02, 0.005])
    c3 = 1e-3 * np.array([0.6, 0.6, 0.7])
    b_in = 0.1 * c3  # inside the unit ball: the sliding case, s_{k+1} = 0
    x3, xi3 = np.empty(3), np.empty(3)
    st3 = np.zeros(3)
    traj = paper_trajectory()
    sig = Sinusoid(0.3)  # the paper's w1
    items = {
        "pin.aba": lambda: pin.aba(pm, pd, q, v, ext),
        "pin.computeMinverse": lambda: pin.computeMinverse(pm, pd, q),
        "pin.crba": lambda: pin.crba(pm, pd, q),
        "pin.rnea": lambda: pin.rnea(pm, pd, q, v, ext),
        "pin.integrate": lambda: pin.integrate(pm, q, v * h),
        "setvalued.sgn_pivot (friction, warm)": lambda: sgn_pivot(u, W, active, status_, x, xi,
                                                                  60),
        "Plant.disturbance (4 sinusoids)": lambda: plant.disturbance(t),
        "Sinusoid.__call__": lambda: sig(t),
        "Plant.contact_force": lambda: plant.contact_force(q),
        "Plant.step (whole)": lambda: plant.step(t, q, v, tau, h),
        "dynamics.mass_matrix": lambda: dynamics.mass_matrix(pm, pd, q),
        "solve_norm (3x3, sliding: |b/c|<=1)": lambda: solve_norm(M3, b_in, c3),
        "solve_norm (3x3, reaching: Newton)": lambda: solve_norm(M3, b3, c3),
        "setvalued.norm_kernel alone (sliding)": lambda: norm_kernel(M3, b_in, c3, x3, xi3,
                                                                     1e-14, 100),
        "np.any(c <= 0) (check in solve_norm)": lambda: np.any(c3 <= 0.0),
        "implicit_switch (3x3 sign, estimate + solve)": lambda: implicit_switch(
            dynamics.mass_matrix(pm, pd, q), np.arange(3), b3, None, 1.0 - 1e-3 * np.full(3, 40.0),
            np.array([0.6, 0.6, 0.7]), 1e-3, False, st3, np.zeros(3)),
        "Trajectory.sinusoids evaluate": lambda: traj(t),
    }
    return {name: _per_call_us(fn) for name, fn in items.items()}


def profiles(res, top: int = 12) -> dict[str, str]:
    """cProfile (sorted by own time) of a plant-step loop and of implicit tracker calls."""
    plant = paper_plant()
    dt = float(res.t[1] - res.t[0])
    t_list = [float(t) for t in res.t[:-1]]
    taus = list(res.tau[:-1])
    tracker = _tracker("implicit", "unit_vector", dt)
    states = list(zip([float(t) for t in res.t], res.q, res.v, strict=True))

    def plant_loop() -> None:
        plant.reset()
        q, v = res.q[0].copy(), res.v[0].copy()
        for t, tau in zip(t_list, taus, strict=True):
            q, v, _, _, _ = plant.step(t, q, v, tau, dt)

    def tracker_loop() -> None:
        state, log, output = tracker.initial_state(dt), tracker.new_log(), tracker.output
        for t, q, v in states:
            output(t, q, v, state, log)

    plant_ctrl, paper_ctrl, q0, v0 = paper_setup("implicit", dt=dt)

    def paper_run() -> None:
        simulate(plant_ctrl, paper_ctrl, q0, v0, T_FINAL, dt=dt, progress=False)

    out = {}
    for name, fn in (("plant_step", plant_loop), ("tracker_implicit_unit_vector", tracker_loop),
                     ("paper_run_implicit_1kHz", paper_run)):
        prof = cProfile.Profile()
        prof.runcall(fn)
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).strip_dirs().sort_stats("tottime").print_stats(top)
        text = buf.getvalue()
        # keep the table only (drop the header lines pstats prints)
        lines = text.splitlines()
        start = next((i for i, ln in enumerate(lines) if ln.strip().startswith("ncalls")), 0)
        total = next((ln.strip() for ln in lines if "function calls" in ln), "")
        out[name] = "\n".join([total, *[ln for ln in lines[start:] if ln.strip()]])
    return out


# ---------------------------------------------------------------------- report
def summary_lines(results: dict[str, Any]) -> list[str]:
    """The speed table: figure, best, median, target, verdict."""
    rows = []
    ps = results["plant_step"]
    rows.append(["plant step [µs]", fmt(ps["us_per_step"]["best"]),
                 fmt(ps["us_per_step"]["median"]), "<= 10",
                 verdict(ps["us_per_step"]["best"], TARGET_PLANT_STEP_US)])
    sc = results["simple_controller"]
    rows.append([f"plant + PD, dt=1e-4, {sc['t_final']:g} s [µs/step]",
                 fmt(sc["us_per_step"]["best"]), fmt(sc["us_per_step"]["median"]), "<= 10",
                 verdict(sc["us_per_step"]["best"], TARGET_PLANT_STEP_US)])
    rows.append(["  real-time factor [-]", fmt(sc["real_time_factor"]["best"]),
                 fmt(sc["real_time_factor"]["median"]), ">= 10",
                 verdict(sc["real_time_factor"]["best"], 10.0, at_most=False)])
    for c in results["controller_calls"].values():
        target = c["target_us"]
        rows.append([f"{c['label']} [µs/call]", fmt(c["us_per_call"]["best"]),
                     fmt(c["us_per_call"]["median"]),
                     "-" if target is None else f"<= {target:g}",
                     "" if target is None else verdict(c["us_per_call"]["best"], target)])
    for key, r in results["paper_runs"].items():
        target = r["target_wall_s"]
        label = f"paper {r['t_final']:g} s {key.replace('_', ' ')} wall [s]"
        rows.append([label, fmt(r["wall_s"]["best"]), fmt(r["wall_s"]["median"]),
                     "-" if target is None else f"<= {target:g}",
                     "" if target is None else verdict(r["wall_s"]["best"], target)])
        rows.append(["  µs/step | real-time factor",
                     f"{fmt(r['us_per_step']['best'])} | {fmt(r['real_time_factor']['best'])}",
                     f"{fmt(r['us_per_step']['median'])} | "
                     f"{fmt(r['real_time_factor']['median'])}", "", ""])
    reps = results["repeats"]
    title = (f"SPEED (best / median of {reps['micro']} repetitions; "
             f"10 kHz runs: {reps['runs_10k']}, 1 kHz runs: {reps['runs_1k']})")
    return table(["figure", "best", "median", "target", ""], rows, title=title)


def detail_lines(results: dict[str, Any]) -> list[str]:
    """Breakdown and profiles (printed after the table)."""
    lines: list[str] = []
    ps = results["plant_step"]
    lines.append(
        f"plant-step replay: {ps['steps']} steps at dt={ps['dt']:g}, bit-identical to the "
        f"closed-loop run: {ps['replay_bit_identical']}; in contact "
        f"{100 * ps['fraction_steps_in_contact']:.0f}% of steps, "
        f"{100 * ps['fraction_joint_steps_stuck']:.1f}% of joint-steps stuck (v == 0)"
    )
    if "simulate_overhead" in results:
        so = results["simulate_overhead"]
        lines.append(
            f"simulate() loop with a replay controller: "
            f"{fmt(so['us_per_step_total']['best'])} µs/step best "
            f"(bit-identical: {so['retraced_bit_identical']}), i.e. "
            f"{fmt(so['us_per_step_overhead_best'])} µs/step on top of the plant step "
            f"(recording, zero-order hold, checks)"
        )
    if "breakdown_us" in results:
        rows = [[name, fmt(us)] for name, us in results["breakdown_us"].items()]
        lines += table(["piece (one call, best of 5 x 20000)", "µs"], rows,
                       title="WHERE TIME GOES")
    for name, text in results.get("profiles", {}).items():
        lines.append(f"cProfile, {name} (top by own time):")
        lines += ["  " + ln for ln in text.splitlines()]
    return lines


def run(*, repeats: int = 5, repeats_10k: int = 3, repeats_1k: int = 5,
        detail: bool = True, t_final: float = T_FINAL) -> dict[str, Any]:
    """Run the speed benchmark and return its figures."""
    info = machine_info()
    status("speed: warm-up (numba kernels load from their cache or compile) ...")
    t_start = time.perf_counter()
    warm_up()
    status("speed: recording a 1 kHz paper run for the replayed states ...")
    res = record_paper_run(1e-3, t_final)
    status("speed: plant step ...")
    plant_step = bench_plant_step(res, repeats)
    status("speed: controller calls ...")
    calls = bench_controller_calls(res, repeats)
    status("speed: plant + simple controller (dt=1e-4) ...")
    simple = bench_simple_controller(min(repeats, 3), t_final=t_final)
    status("speed: paper runs ...")
    runs = bench_paper_runs(repeats_1k, repeats_10k, t_final=t_final)
    results: dict[str, Any] = {
        "machine": info,
        "repeats": {"micro": repeats, "simple_controller": min(repeats, 3),
                    "runs_1k": repeats_1k, "runs_10k": repeats_10k},
        "plant_step": plant_step,
        "simple_controller": simple,
        "controller_calls": calls,
        "paper_runs": runs,
    }
    if detail:
        status("speed: breakdown and profiles ...")
        results["simulate_overhead"] = bench_simulate_overhead(
            res, plant_step["us_per_step"]["best"], repeats)
        results["breakdown_us"] = breakdown(res)
        results["profiles"] = profiles(res)
    results["benchmark_wall_s"] = time.perf_counter() - t_start
    results["machine"]["load_average_end"] = machine_info()["load_average_1_5_15min"]
    return results


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5,
                        help="repetitions of the micro-benchmarks (default 5)")
    parser.add_argument("--repeats-1k", type=int, default=5,
                        help="repetitions of the 1 kHz paper runs (default 5)")
    parser.add_argument("--repeats-10k", type=int, default=3,
                        help="repetitions of the 10 kHz paper runs (default 3)")
    parser.add_argument("--no-detail", action="store_true",
                        help="skip the breakdown and the cProfile tables")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke test: 2 s runs, 2 repetitions (figures not comparable)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default runs/benchmarks)")
    args = parser.parse_args(argv)
    kw: dict[str, Any] = dict(repeats=args.repeats, repeats_1k=args.repeats_1k,
                              repeats_10k=args.repeats_10k, detail=not args.no_detail)
    if args.quick:
        kw.update(repeats=2, repeats_1k=2, repeats_10k=1, t_final=2.0)
    results = run(**kw)
    results["quick"] = bool(args.quick)
    # a smoke test never overwrites the real figures
    name = "speed_quick.json" if args.quick else "speed.json"
    path = write_json(name, results, args.out)
    print("\n".join(machine_lines(results["machine"])))
    print("\n".join(summary_lines(results)))
    if not args.no_detail:
        print()
        print("\n".join(detail_lines(results)))
    print(f"written: {path}  (benchmark took {results['benchmark_wall_s']:.0f} s)")
    return results


if __name__ == "__main__":
    main()
