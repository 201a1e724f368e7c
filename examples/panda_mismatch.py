"""Robustness to model mismatch on the Panda: sliding mode vs computed-torque PD.

The plant's links are 30 % heavier than the controller's URDF says (and its joints have a
little Coulomb friction the controller does not model).  Both laws track the same joint
trajectory, matched and mismatched; the figure shows their errors.  Run
``python examples/panda_mismatch.py`` (writes ``runs/panda-mismatch/errors.png``).
"""

from __future__ import annotations

import argparse
import io
from pathlib import Path

import numpy as np

from scara_pin import CoulombFriction, Plant, RobotModel, simulate
from scara_pin.controllers import ComputedTorquePD, SlidingModeTracker, Stack, Trajectory
from scara_pin.io import atomic_write_bytes

ARM = [f"panda_joint{i}" for i in range(1, 8)]
FINGERS = ["panda_finger_joint1", "panda_finger_joint2"]
Q0 = np.array([0.0, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8, 0.02, 0.02])
BETA = [8.0, 15.0, 6.0, 10.0, 3.0, 3.0, 2.0]


def run(law: str, mismatch: float, duration: float, dt: float = 1e-3):
    """One run; returns (t, tracking error of the arm (N, 7))."""
    nominal = RobotModel.from_example_robot_data("panda", mimic="independent")
    real = nominal.with_overrides({"*.mass": f"*{1.0 + mismatch}"}) if mismatch else nominal
    # what differs from the controller's model: the masses, and a little Coulomb friction
    plant = Plant(real, CoulombFriction(0.05))
    trajectory = Trajectory.sinusoids([0.3, 0.2, 0.3, 0.3, 0.3, 0.3, 0.3], offset=Q0[:7])
    if law == "sliding_mode":
        arm = SlidingModeTracker(nominal, trajectory, joints=ARM, mu=10.0, lam=20.0, beta=BETA,
                                 switching="sign", discretization="implicit")
    else:
        arm = ComputedTorquePD(nominal, trajectory, joints=ARM, kp=200.0, kd=30.0)
    hold = ComputedTorquePD(nominal, Trajectory.constant(Q0[7:]), joints=FINGERS, kp=400.0,
                            kd=40.0)
    res = simulate(plant, Stack([arm, hold]), Q0, np.zeros(9), duration, dt=dt,
                   control_period=dt)  # the implicit law's period, given once
    return res.t, res.q[:, :7] - res["q_des"][:, :7]


def main(duration: float = 6.0, out: Path = Path("runs/panda-mismatch"), mismatch: float = 0.3):
    """Run the four cases, print the steady RMS errors, write the figure; return them."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    steady = {}
    fig = Figure(figsize=(8, 5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for law, color in (("sliding_mode", "tab:blue"), ("pd", "tab:red")):
        for mis, style in ((0.0, ":"), (mismatch, "-")):
            t, e = run(law, mis, duration)
            norm = np.max(np.abs(e), axis=1)
            # RMS over the arm joints and the second half of the run
            steady[(law, mis)] = float(np.sqrt(np.mean(e[t >= duration / 2] ** 2)))
            ax.semilogy(t, norm + 1e-12, style, color=color,
                        label=f"{law.replace('_', ' ')}, masses {'+' if mis else ''}"
                              f"{mis * 100:.0f} %")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("max_i |e_i| [rad]")
    ax.set_title("Panda: tracking error with the plant's masses 30 % off")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(out / "errors.png", buf.getvalue())
    for (law, mis), val in steady.items():
        print(f"{law:>12}  mismatch {mis:4.0%}: steady RMS error = {val:.3g} rad")
    return steady


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=6.0)
    parser.add_argument("--out", type=Path, default=Path("runs/panda-mismatch"))
    args = parser.parse_args()
    main(args.duration, args.out)
