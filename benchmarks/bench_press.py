"""Force and path accuracy of the hybrid force/motion law: the UR5 and Panda press examples.

Run ``python benchmarks/bench_press.py``.  It runs ``examples/ur5_press.toml`` and
``examples/panda_press.toml`` (13 s at 1 kHz: 10 N on a 5000 N/m table while drawing a
5 cm-radius circle at 0.5 rad/s, orientation held, Coulomb friction 0.5 on every joint and
disturbances), with the implicit laws (one-sample estimate) and the explicit laws, and
reports after the contact has settled (t >= duration / 2):

- the steady normal-force error ``max |f - f_d|`` [N] (target <= 0.05, implicit);
- the steady path error ``max |(I - n n^T)(x - x_des)|`` [m] (target <= 1e-4, implicit);
- the force's settling time (last time ``|f - f_d| > 2 % f_d``), the first contact and
  the number of contact losses;
- the steady control total variation per second (chattering), summed over the joints;
- the wall time.

The figures go to ``runs/benchmarks/press.json``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # run as a script: make ``benchmarks`` importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from benchmarks._common import fmt, machine_info, machine_lines, status, table, write_json
from scara_pin.app.runner import simulate_scenario
from scara_pin.app.scenario import load_scenario

ROOT = Path(__file__).resolve().parent.parent
EXAMPLES = ("ur5_press", "panda_press")
TARGET_FORCE = 0.05  # N
TARGET_PATH = 1e-4  # m


def run(duration: float | None = None) -> dict[str, Any]:
    """Run both examples with both discretisations; return the figures.

    Parameters
    ----------
    duration : float, optional
        Shorter runs (default: the scenarios' 13 s).

    Returns
    -------
    dict
    """
    out: dict[str, Any] = {"machine": machine_info(), "runs": {}}
    for name in EXAMPLES:
        for disc in ("implicit", "explicit"):
            status(f"press: {name} {disc}")
            sets = [] if duration is None else [f"duration={duration!r}"]
            scenario, path = load_scenario(str(ROOT / "examples" / f"{name}.toml"), sets)
            _, s, _ = simulate_scenario(scenario, path.parent, discretization=disc,
                                        progress=False)
            out["runs"][f"{name}_{disc}"] = {
                "robot": name.split("_")[0], "discretization": disc,
                "steady_force_error": s["steady_max_force_error"],
                "steady_path_error": s["steady_path_error"][0],
                "force_settling_time": s["force_settling_time"],
                "first_contact_time": s["first_contact_time"],
                "contact_losses": s["contact_losses"],
                "steady_tv_per_s": float(np.sum(s["steady_control_total_variation_per_s"])),
                "wall_time_s": s["wall_time_s"],
            }
    return out


def summary_lines(res: dict[str, Any]) -> list[str]:
    """The table of :func:`run`'s figures, targets marked (``*``: missed).

    Parameters
    ----------
    res : dict

    Returns
    -------
    list of str
    """
    rows = []
    for r in res["runs"].values():
        implicit = r["discretization"] == "implicit"
        f_mark = "*" if implicit and not r["steady_force_error"] <= TARGET_FORCE else ""
        p_mark = "*" if implicit and not r["steady_path_error"] <= TARGET_PATH else ""
        rows.append([r["robot"], r["discretization"], fmt(r["steady_force_error"]) + f_mark,
                     fmt(r["steady_path_error"]) + p_mark, fmt(r["force_settling_time"]),
                     fmt(r["first_contact_time"]), str(r["contact_losses"]),
                     fmt(r["steady_tv_per_s"]), fmt(r["wall_time_s"])])
    return table(["robot", "laws", "|f-fd| [N]", "path [m]", "settle [s]", "contact [s]",
                  "losses", "TV/s [Nm/s]", "wall [s]"], rows,
                 title=f"hybrid force/motion, 1 kHz, t >= T/2 (targets, implicit: "
                       f"<= {TARGET_FORCE} N, <= {TARGET_PATH:g} m)")


def main() -> None:
    """Command line: run, print, write ``runs/benchmarks/press.json``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    res = run(args.duration)
    print("\n".join(machine_lines(res["machine"])))
    print("\n".join(summary_lines(res)))
    print(f"wrote {write_json('press.json', res, args.out)}")


if __name__ == "__main__":
    main()
