"""The paper's laws driving another simulator: MuJoCo's model of the same SCARA.

The controller is the paper's (``scara-pin paper``: the implicit sliding-mode tracker on
q1..q3, the implicit integral force law on d1), here with componentwise sign switching,
run compiled in this script's own loop: ``law.start(T, engine="compiled")``, one call per
sample, the same kernels as ``scara-pin paper``.  The plant is MuJoCo's: the MJCF of
``benchmarks/bench_mujoco.py`` (built from the Pinocchio model of ``urdf/scara.urdf``,
the paper's Coulomb friction as joint ``frictionloss``), with what MuJoCo does not model
applied by hand as generalised forces: the paper's unilateral spring on d1 (k = 500 N/m
from d0 = 0.5 m) and its disturbances w(t).

Run from the repository's root (needs ``pip install -e ".[bench]"``)::

    python examples/mujoco_plant.py

It prints the steady (t >= 10 s) tracking errors and the force error.  MuJoCo's friction
is a soft constraint, not the exact set-valued friction of scara-pin's plant, so the
figures differ a little from ``scara-pin paper``'s.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # benchmarks/, from a checkout

from benchmarks.bench_mujoco import PAPER_FRICTION, scara_mjcf
from scara_pin.app.build import build
from scara_pin.app.scenario import load_scenario


def main() -> int:
    """Run 20 s and print the steady errors; 0 when the paper's objectives hold."""
    try:
        import mujoco
    except ImportError:
        print("mujoco_plant.py needs MuJoCo: pip install -e '.[bench]'", file=sys.stderr)
        return 2
    scenario, base = load_scenario("paper", ["controller.laws.0.switching=sign"])
    built = build(scenario, base)
    T = built.control_period
    session = built.controller.start(T, engine="compiled")
    model = mujoco.MjModel.from_xml_string(scara_mjcf(PAPER_FRICTION, timestep=T))
    data = mujoco.MjData(model)
    data.qpos[:] = built.q0
    data.qvel[:] = built.v0
    k, d0, f_desired = 500.0, 0.5, 5.0
    plant = built.plant  # its disturbance signals, w(t)
    steps = round(scenario.duration / T)
    err = np.zeros(3)
    force_err = 0.0
    for i in range(steps):
        t = i * T
        q, v = data.qpos.copy(), data.qvel.copy()
        tau = session(t, q, v)
        spring = k * (q[3] - d0) if q[3] >= d0 else 0.0
        if t >= 10.0:
            err = np.maximum(err, np.abs(q[:3] - session.log["q_des"][:3]))
            force_err = max(force_err, abs(spring - f_desired))
        w = plant.disturbance(t)
        data.qfrc_applied[:] = tau + w
        data.qfrc_applied[3] -= spring
        mujoco.mj_step(model, data)
    print(f"MuJoCo plant, the paper's laws (implicit, sign), {scenario.duration:g} s at "
          f"{1 / T:g} Hz, t >= 10 s: max |e| q1 {err[0]:.2g} rad, q2 {err[1]:.2g} rad, "
          f"q3 {err[2]:.2g} rad; max |f - f_d| {force_err:.2g} N")
    held = bool(np.all(err <= 0.01) and force_err <= 0.1)
    print("objectives " + ("held" if held else "missed") + " (0.01 rad, 0.1 N)")
    return 0 if held else 1


if __name__ == "__main__":
    raise SystemExit(main())
