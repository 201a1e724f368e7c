"""The UR5 presses 10 N on a table while it draws a 5 cm circle, its tool's orientation held.

The library-API twin of ``examples/ur5_press.toml``: a frame contact of ``tool0`` with a
table of stiffness 5000 N/m, and the hybrid force/motion sliding-mode law in task space
(the paper's integral force law along the normal, the sliding-mode tracker on the circle
and the orientation).  Run ``python examples/ur5_press.py`` (writes
``runs/ur5-press-example/``: figures and ``replay.html``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from scara_pin import CoulombFriction, FrameContact, Plant, RobotModel, Sinusoid, simulate
from scara_pin.controllers import HybridForceMotion, TaskPath
from scara_pin.model.frames import ContactPlane, frame_id, point_position
from scara_pin.viz import replay, write_figures

TABLE = ContactPlane(point=[0.43, 0.25, 0.42], normal=[0.0, 0.0, 1.0])  # z = 0.42 m
STIFFNESS, FORCE, RADIUS, RATE = 5000.0, 10.0, 0.05, 0.5  # N/m, N, m, rad/s


def main(duration: float = 10.0, out: Path | None = Path("runs/ur5-press-example"),
         dt: float = 1e-3, discretization: str = "implicit"):
    """Simulate the press, write figures and replay into ``out`` (None: nothing); return
    the result and the steady normal-force and path errors."""
    model = RobotModel.from_example_robot_data("ur5")
    q0 = model.configuration([0.3, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])
    plant = Plant(model, CoulombFriction(0.5),
                  [FrameContact("tool0", STIFFNESS, TABLE.point, TABLE.normal)],
                  {"shoulder_pan_joint": Sinusoid(0.5),
                   "shoulder_lift_joint": Sinusoid(0.5, omega=2.0)})
    # the circle through the tool's start, projected on the table
    start = point_position(model.pin_model, model.create_data(), q0,
                           frame_id(model.pin_model, "tool0"), np.zeros(3))
    circle = TaskPath.circle(TABLE, start - RADIUS * TABLE.tangents[0], RADIUS, RATE)
    law = HybridForceMotion(
        model, frame="tool0", plane_point=TABLE.point, normal=TABLE.normal, k=STIFFNESS,
        f_desired=FORCE, path=circle, mu=10.0, lam=20.0, beta=20.0, force_mu=100.0,
        force_lam=20.0, force_beta=5.0, force_gamma=1.0, s0=0.0,
        discretization=discretization)  # the period: simulate's control_period
    result = simulate(plant, law, q0, np.zeros(model.nv), duration, dt=dt,
                      control_period=dt)
    late = result.t >= duration / 2
    force_error = float(np.max(np.abs(result.contact_force[late, 0] - FORCE)))
    d = result["x"] - result["x_des"]
    d -= np.outer(d @ TABLE.normal, TABLE.normal)  # in the table's plane
    path_error = float(np.max(np.linalg.norm(d[late], axis=1)))
    print(f"steady normal-force error {force_error:.3g} N, path error {path_error:.3g} m")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_figures(result, out)
        print(f"replay: {replay(result, model, html=out / 'replay.html').html}")
    return result, force_error, path_error


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=Path("runs/ur5-press-example"))
    parser.add_argument("--discretization", choices=["implicit", "explicit"],
                        default="implicit")
    args = parser.parse_args()
    main(args.duration, args.out, discretization=args.discretization)
