"""Accuracy and chattering of the paper scenario, implicit against explicit laws.

Run ``python benchmarks/bench_accuracy.py`` (``--help`` for options).  It simulates the
Section IV scenario for 20 s, plant and controller at the same rate:

- implicit, with disturbance estimation, at 1 kHz, switching ``unit_vector`` (eq. 9) and
  ``sign``;
- explicit (the law as written, ``unit_vector``) at 1 kHz, 10 kHz and 100 kHz (2 M steps).

and reports per run

- ``max|e|`` for t >= 10 s on q1, q2, q3 [rad] (steady-state tracking error);
- ``max|f - f_d|`` for t >= 10 s [N] (steady-state contact-force error);
- the control's total variation per second, ``sum |tau[k+1] - tau[k]| / duration``, per
  joint, over the whole run and over t >= 10 s (chattering: a smooth control has a small
  total variation, a chattering one a large one);
- the implicit runs' TV/s as a percentage of the explicit run's at the same rate (1 kHz).

The figures go to ``runs/benchmarks/accuracy.json``.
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

from benchmarks._common import (
    fmt,
    machine_info,
    machine_lines,
    status,
    table,
    verdict,
    write_json,
)
from benchmarks.paper_setup import F_DESIRED, TRACKED, paper_setup
from scara_pin import simulate

T_FINAL = 20.0
T_STEADY = 10.0
JOINTS = ("q1", "q2", "q3", "d1")

#: Targets from the issues.
TARGET_E = {"q1": 1e-4, "q2": 1e-4, "q3": 5e-3}  # rad
TARGET_F = 0.01  # N
TARGET_TV_PERCENT = 1.0  # % of the explicit law's TV/s at the same rate

#: (key, label, discretization, switching, rate [Hz])
RUNS = (
    ("implicit_unit_vector_1kHz", "impl. unit 1k", "implicit", "unit_vector", 1000),
    ("implicit_sign_1kHz", "impl. sign 1k", "implicit", "sign", 1000),
    ("explicit_unit_vector_1kHz", "expl. 1k", "explicit", "unit_vector", 1000),
    ("explicit_unit_vector_10kHz", "expl. 10k", "explicit", "unit_vector", 10000),
    ("explicit_unit_vector_100kHz", "expl. 100k", "explicit", "unit_vector", 100000),
)
REFERENCE = "explicit_unit_vector_1kHz"

#: Rough cost of one step of a paper run [µs], for the time estimate of long runs.
_US_PER_STEP_GUESS = 45.0


def total_variation_per_second(tau: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``sum_k |tau[k+1] - tau[k]| / (t[-1] - t[0])`` per column.

    Parameters
    ----------
    tau : numpy.ndarray, shape (N, nv)
        Control, time-major.
    t : numpy.ndarray, shape (N,)
        Times.

    Returns
    -------
    numpy.ndarray, shape (nv,)
    """
    duration = float(t[-1] - t[0])
    return np.abs(np.diff(tau, axis=0)).sum(axis=0) / duration


def metrics(res, t_steady: float = T_STEADY) -> dict[str, Any]:
    """The figures of one run (see the module docstring)."""
    ss = res.t >= t_steady
    n_track = len(TRACKED)
    e = res.q[:, :n_track] - res["q_des"][:, :n_track]
    e_ss = np.abs(e[ss]).max(axis=0)
    f_err = float(np.abs(res.contact_force[ss, 0] - F_DESIRED).max())
    tv_all = total_variation_per_second(res.tau, res.t)
    tv_ss = total_variation_per_second(res.tau[ss], res.t[ss])
    return {
        "max_abs_e_ss": dict(zip(TRACKED, e_ss.tolist(), strict=True)),
        "rms_e_ss": dict(zip(TRACKED, np.sqrt((e[ss] ** 2).mean(axis=0)).tolist(),
                             strict=True)),
        "max_abs_force_error_ss": f_err,
        "tv_per_s_all": dict(zip(JOINTS, tv_all.tolist(), strict=True)),
        "tv_per_s_ss": dict(zip(JOINTS, tv_ss.tolist(), strict=True)),
        "max_abs_tau": dict(zip(JOINTS, np.abs(res.tau).max(axis=0).tolist(), strict=True)),
    }


def run_case(discretization: str, switching: str, rate: int, t_final: float,
             progress: bool | None) -> tuple[dict[str, Any], float]:
    """Simulate one case; return its metrics and the wall time."""
    dt = 1.0 / rate
    plant, ctrl, q0, v0 = paper_setup(discretization, switching, dt=dt)
    t0 = time.perf_counter()
    res = simulate(plant, ctrl, q0, v0, t_final, dt=dt, progress=progress)
    wall = time.perf_counter() - t0
    return metrics(res, min(T_STEADY, t_final / 2)), wall


def run(*, t_final: float = T_FINAL, skip_100k: bool = False,
        progress: bool | None = None) -> dict[str, Any]:
    """Run the accuracy benchmark and return its figures."""
    info = machine_info()
    t_start = time.perf_counter()
    status("accuracy: warm-up ...")
    for disc in ("explicit", "implicit"):
        plant, ctrl, q0, v0 = paper_setup(disc, dt=1e-3)
        simulate(plant, ctrl, q0, v0, 0.2, dt=1e-3, progress=False)
    runs: dict[str, Any] = {}
    for key, label, disc, sw, rate in RUNS:
        if skip_100k and rate == 100000:
            continue
        steps = round(t_final * rate)
        guess = steps * _US_PER_STEP_GUESS * 1e-6
        status(f"accuracy: {disc} {sw} at {rate // 1000} kHz: {steps:,} steps "
               f"(about {guess:.0f} s) ...")
        figures, wall = run_case(disc, sw, rate, t_final, progress)
        status(f"  done in {wall:.1f} s")
        runs[key] = {"label": label, "discretization": disc, "switching": sw,
                     "disturbance_estimation": disc == "implicit", "rate_hz": rate,
                     "steps": steps, "wall_s": wall, **figures}
    ref = runs[REFERENCE]
    for key, r in runs.items():
        if r["rate_hz"] != ref["rate_hz"] or key == REFERENCE:
            continue
        for span in ("all", "ss"):
            r[f"tv_percent_of_explicit_{span}"] = {
                j: 100.0 * r[f"tv_per_s_{span}"][j] / ref[f"tv_per_s_{span}"][j]
                if ref[f"tv_per_s_{span}"][j] > 0 else float("nan") for j in JOINTS
            }
    return {
        "machine": info,
        "t_final": t_final,
        "t_steady": min(T_STEADY, t_final / 2),
        "targets": {"max_abs_e_rad": TARGET_E, "max_abs_force_error_N": TARGET_F,
                    "tv_percent_of_explicit_same_rate": TARGET_TV_PERCENT},
        "runs": runs,
        "benchmark_wall_s": time.perf_counter() - t_start,
    }


def summary_lines(results: dict[str, Any]) -> list[str]:
    """The accuracy table: one column per run, one row per figure, the target last."""
    runs = results["runs"]
    keys = list(runs)
    headers = ["figure", *[runs[k]["label"] for k in keys], "target"]
    rows: list[list[str]] = []

    def mark(value: float, limit: float) -> str:
        return fmt(value) + ("" if verdict(value, limit) == "ok" else "*")

    ts = results["t_steady"]
    for j in TRACKED:
        rows.append([f"max|e_{j}|, t>={ts:g}s [rad]",
                     *[mark(runs[k]["max_abs_e_ss"][j], TARGET_E[j]) for k in keys],
                     f"<= {TARGET_E[j]:g}"])
    rows.append([f"max|f-f_d|, t>={ts:g}s [N]",
                 *[mark(runs[k]["max_abs_force_error_ss"], TARGET_F) for k in keys],
                 f"<= {TARGET_F:g}"])
    for span, what in (("all", "whole run"), ("ss", f"t>={ts:g}s")):
        for j in JOINTS:
            unit = "N/s" if j == "d1" else "N m/s"
            rows.append([f"TV/s {j}, {what} [{unit}]",
                         *[fmt(runs[k][f"tv_per_s_{span}"][j]) for k in keys], ""])
        for j in JOINTS:
            cells = []
            for k in keys:
                pct = runs[k].get(f"tv_percent_of_explicit_{span}")
                cells.append("-" if pct is None else mark(pct[j], TARGET_TV_PERCENT))
            rows.append([f"  TV/s {j} / explicit 1 kHz [%]", *cells,
                         f"<= {TARGET_TV_PERCENT:g}"])
    rows.append(["wall time [s]", *[fmt(runs[k]["wall_s"]) for k in keys], ""])
    title = (f"ACCURACY (paper scenario, {results['t_final']:g} s; plant and controller at the "
             f"same rate; * = target missed)")
    return table(headers, rows, title=title)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--skip-100k", action="store_true",
                        help="leave out the 100 kHz explicit run (2 M steps)")
    parser.add_argument("--quick", action="store_true",
                        help="a smoke test: 2 s runs, no 100 kHz (figures not comparable)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default runs/benchmarks)")
    args = parser.parse_args(argv)
    progress = False if args.no_progress else None
    if args.quick:
        results = run(t_final=2.0, skip_100k=True, progress=progress)
    else:
        results = run(skip_100k=args.skip_100k, progress=progress)
    results["quick"] = bool(args.quick)
    # a smoke test never overwrites the real figures
    name = "accuracy_quick.json" if args.quick else "accuracy.json"
    path = write_json(name, results, args.out)
    print("\n".join(machine_lines(results["machine"])))
    print("\n".join(summary_lines(results)))
    print(f"written: {path}  (benchmark took {results['benchmark_wall_s']:.0f} s)")
    return results


if __name__ == "__main__":
    main()
