"""The UR5 of example-robot-data under the sliding-mode tracker, replayed in meshcat.

Run ``python examples/ur5_sliding_mode.py`` (writes ``runs/ur5-example/replay.html``;
open it in a browser).  The same library calls work for any URDF.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from scara_pin import CoulombFriction, Plant, RobotModel, Sinusoid, simulate
from scara_pin.controllers import ComputedTorquePD, SlidingModeTracker, Stack, Trajectory
from scara_pin.viz import replay

TRACKED = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
WRIST = ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]


def main(duration: float = 10.0, out: Path = Path("runs/ur5-example"), dt: float = 1e-3):
    """Simulate the UR5 and write its replay; return the result."""
    model = RobotModel.from_example_robot_data("ur5")
    plant = Plant(
        model,
        CoulombFriction({"shoulder_pan_joint": 1.0, "shoulder_lift_joint": 1.0,
                         "elbow_joint": 0.8, **dict.fromkeys(WRIST, 0.2)}),
        disturbance={"shoulder_pan_joint": Sinusoid(1.0),
                     "shoulder_lift_joint": Sinusoid(2.0, omega=2.0)},
    )
    q0 = np.array([0.3, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    trajectory = Trajectory.sinusoids([0.4, 0.3, 0.3], omega=[1.0, 1.5, 2.0],
                                      offset=[0.0, -math.pi / 2, math.pi / 2])
    tracker = SlidingModeTracker(model, trajectory, joints=TRACKED, mu=10.0, lam=20.0,
                                 beta=[3.0, 4.0, 3.0], switching="sign",
                                 discretization="implicit")  # period: simulate's
    hold = ComputedTorquePD(model, Trajectory.constant(q0[3:]), joints=WRIST, kp=400.0,
                            kd=40.0)
    result = simulate(plant, Stack([tracker, hold]), q0, np.zeros(6), duration, dt=dt,
                      control_period=dt)
    out.mkdir(parents=True, exist_ok=True)
    info = replay(result, model, html=out / "replay.html")
    e = result.q[:, :3] - result["q_des"][:, :3]
    late = result.t >= duration / 2
    print(f"steady max |e| = {np.max(np.abs(e[late]), axis=0)} rad; replay: {info.html}")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=Path("runs/ur5-example"))
    args = parser.parse_args()
    main(args.duration, args.out)
