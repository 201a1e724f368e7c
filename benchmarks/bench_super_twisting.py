"""Sliding accuracy against the period: first-order implicit and super-twisting laws.

Run ``python benchmarks/bench_super_twisting.py`` (``--help`` for options).  On the
paper's robot and run (Section IV: its disturbances, trajectory, initial state, spring and
force objective, 20 s), plant and controller at the same period ``T = 4e-3, 2e-3, 1e-3,
5e-4, 2.5e-4`` s, three controllers:

- ``first-order implicit``: the packaged ``paper.toml`` (eq. 9 tracker and eqs. 16-18
  force law, implicit, with the disturbance estimate);
- ``super-twisting explicit`` and ``super-twisting implicit``: the packaged
  ``paper_super_twisting.toml`` (same ``s = mu e + edot``, same ``mu``), as written and
  implicit (Brogliato, Polyakov & Efimov 2020, with the estimate), and implicit without
  the estimate (``phi_hat = 0``: the published scheme as it stands);

each on two plants: the paper's **without Coulomb friction** (the perturbation is then
Lipschitz: the sinusoidal disturbances through ``W^-1``) and **with** it (a jump at each
velocity reversal).  Per run: steady (``t >= 10`` s) ``max |s|`` and ``max |e|`` per
tracked joint, the force error, and the control's total variation per second over
``t >= 10`` s; per controller and plant the slope of ``log max|s|`` (and ``|e|``)
against ``log T`` fitted by least squares over the five periods (2: second order).

The figures go to ``runs/benchmarks/super_twisting.json``; ``--figure PATH`` draws the
log-log figure (``docs/super_twisting_accuracy.png``).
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
from scara_pin import simulate
from scara_pin.app.build import build
from scara_pin.app.scenario import load_scenario

PERIODS = (4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4)
T_FINAL = 20.0
T_STEADY = 10.0
TRACKED = ("q1", "q2", "q3")
F_DESIRED = 5.0
#: (key, label, packaged scenario, discretization)
LAWS = (
    ("first_order_implicit", "1st-order impl.", "paper", "implicit"),
    ("super_twisting_explicit", "ST expl.", "paper_super_twisting", "explicit"),
    ("super_twisting_implicit", "ST impl.", "paper_super_twisting", "implicit"),
    ("super_twisting_implicit_no_estimate", "ST impl. no est.", "paper_super_twisting",
     "implicit_no_estimate"),
)
PLANTS = (("no_coulomb", "without Coulomb friction"), ("coulomb", "with Coulomb friction"))


def _sets(law_scenario: str, disc: str, plant: str, T: float, t_final: float) -> list[str]:
    sets = [f"dt={T!r}", f"control_period={T!r}", f"duration={t_final!r}"]
    if disc == "implicit_no_estimate":  # the published scheme as it stands: phi_hat = 0
        disc = "implicit"
        sets.append("controller.disturbance_estimation=false")
    sets.append(f"controller.discretization={disc}")
    if law_scenario == "paper_super_twisting":
        sets += [f"controller.laws.0.discretization={disc}",
                 f"controller.laws.1.discretization={disc}"]
    if plant == "no_coulomb":
        sets += [f"plant.friction.{j}=0.0" for j in (*TRACKED, "d1")]
    return sets


def run_case(law_scenario: str, disc: str, plant: str, T: float,
             t_final: float) -> dict[str, Any]:
    """One run's figures (module docstring) and its wall time."""
    scenario, path = load_scenario(law_scenario, _sets(law_scenario, disc, plant, T, t_final))
    b = build(scenario, path.parent)
    t0 = time.perf_counter()
    res = simulate(b.plant, b.controller, b.q0, b.v0, t_final, dt=T, control_period=T,
                   engine="compiled", progress=False)
    wall = time.perf_counter() - t0
    ss = res.t >= min(T_STEADY, t_final / 2)
    n = len(TRACKED)
    s = np.abs(res.logs["s"][ss, :n]).max(axis=0)
    e = np.abs(res.q[ss, :n] - res.logs["q_des"][ss, :n]).max(axis=0)
    f = float(np.abs(res.contact_force[ss, 0] - F_DESIRED).max())
    tau = res.tau[ss]
    tv = np.abs(np.diff(tau, axis=0)).sum(axis=0) / float(res.t[ss][-1] - res.t[ss][0])
    finite = bool(np.all(np.isfinite(res.q)))
    return {"T": T, "max_abs_s": s.tolist(), "max_abs_e": e.tolist(), "force_error": f,
            "tv_per_s": tv.tolist(), "finite": finite, "wall_s": wall}


def slope(T: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of ``log y`` against ``log T`` (NaN when a value is not > 0)."""
    y = np.asarray(y, dtype=float)
    if not np.all(np.isfinite(y) & (y > 0.0)):
        return float("nan")
    return float(np.polyfit(np.log(T), np.log(y), 1)[0])


def run(*, t_final: float = T_FINAL, periods: tuple[float, ...] = PERIODS) -> dict[str, Any]:
    """Run every case; return the figures and fitted slopes."""
    info = machine_info()
    t_start = time.perf_counter()
    out: dict[str, Any] = {}
    for plant, plant_label in PLANTS:
        for key, label, scen, disc in LAWS:
            rows = []
            for T in periods:
                status(f"super-twisting: {label} {plant_label} T={T:g} ...")
                rows.append(run_case(scen, disc, plant, T, t_final))
            Ts = np.array([r["T"] for r in rows])
            fits = {
                "s": [slope(Ts, [r["max_abs_s"][i] for r in rows]) for i in range(3)],
                "e": [slope(Ts, [r["max_abs_e"][i] for r in rows]) for i in range(3)],
            }
            out[f"{key}/{plant}"] = {"law": key, "label": label, "plant": plant,
                                     "runs": rows, "slopes": fits}
    return {"benchmark": "super_twisting", "machine": info, "t_final": t_final,
            "t_steady": min(T_STEADY, t_final / 2), "periods": list(periods),
            "cases": out, "wall_s": time.perf_counter() - t_start}


def report(results: dict[str, Any]) -> list[str]:
    """The printable tables."""
    lines = machine_lines(results["machine"])
    headers = ["law / plant", *(f"T={T:g}" for T in results["periods"]), "slope"]
    for what, index, title in (("max_abs_s", "s", "steady max|s|"),
                               ("max_abs_e", "e", "steady max|e| [rad]")):
        for i, j in enumerate(TRACKED):
            rows = []
            for case in results["cases"].values():
                rows.append([f"{case['label']} / {case['plant']}",
                             *(fmt(r[what][i]) for r in case["runs"]),
                             fmt(case["slopes"][index][i], 2)])
            lines += table(headers, rows, title=f"{title}, {j}")
    rows = []
    for case in results["cases"].values():
        rows.append([f"{case['label']} / {case['plant']}",
                     *(fmt(r["tv_per_s"][0]) + "/" + fmt(r["tv_per_s"][2])
                       for r in case["runs"]), ""])
    lines += table(headers, rows, title="control TV/s, t>=10 s, q1/q3 [N m/s]")
    rows = [[f"{c['label']} / {c['plant']}", *(fmt(r["force_error"]) for r in c["runs"]), ""]
            for c in results["cases"].values()]
    lines += table(headers, rows, title="steady max|f - f_d| [N]")
    return lines


def figure(results: dict[str, Any], path: Path) -> None:
    """The log-log figure: steady max|s| on q1, q2 against T, both plants."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    styles = {"first_order_implicit": ("C0", "o"), "super_twisting_explicit": ("C1", "s"),
              "super_twisting_implicit": ("C2", "^"),
              "super_twisting_implicit_no_estimate": ("C3", "v")}
    for ax, (plant, plant_label) in zip(axes, PLANTS, strict=True):
        for case in results["cases"].values():
            if case["plant"] != plant:
                continue
            color, marker = styles[case["law"]]
            T = [r["T"] for r in case["runs"]]
            wide = case["law"] == "first_order_implicit"  # under the implicit ST's line
            for i, ls in ((0, "-"), (1, "--")):
                ax.loglog(T, [r["max_abs_s"][i] for r in case["runs"]], ls, color=color,
                          marker=marker, ms=7 if wide else 4, lw=4 if wide else 1.5,
                          alpha=0.45 if wide else 1.0,
                          label=f"{case['label']} {TRACKED[i]} "
                                f"(slope {case['slopes']['s'][i]:.2f})")
        ax.set_xticks(results["periods"], [f"{T:g}" for T in results["periods"]])
        ax.minorticks_off()
        ax.set_title(plant_label)
        ax.set_xlabel("period T [s]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=6)
    axes[0].set_ylabel("steady max |s|")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true",
                        help="a smoke test: 2 s runs, three periods (figures not comparable)")
    parser.add_argument("--figure", type=Path, default=None, help="write the log-log PNG")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder (default runs/benchmarks)")
    args = parser.parse_args(argv)
    if args.quick:
        results = run(t_final=2.0, periods=PERIODS[:3])
    else:
        results = run()
    results["quick"] = bool(args.quick)
    path = write_json("super_twisting_quick.json" if args.quick else "super_twisting.json",
                      results, args.out)
    print("\n".join(report(results)))
    print(f"figures: {path}")
    if args.figure is not None:
        figure(results, args.figure)
        print(f"figure: {args.figure}")
    return results


if __name__ == "__main__":
    main()
