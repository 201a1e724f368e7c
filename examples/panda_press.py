"""The Panda presses 10 N on a table while it draws a 5 cm circle; orientation and the
redundant arm's null space held.

The library-API twin of ``examples/panda_press.toml``.  The task (normal force, two
tangential positions, three rotations) has 6 coordinates and the Panda 9 joints (7 of
the arm, 2 fingers): the 3 left over hold their initial posture through the null space
of the task Jacobian.  Run ``python examples/panda_press.py`` (writes
``runs/panda-press-example/``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from scara_pin import CoulombFriction, FrameContact, Plant, RobotModel, Sinusoid, simulate
from scara_pin.controllers import HybridForceMotion, TaskPath
from scara_pin.model.frames import ContactPlane, frame_id, point_position
from scara_pin.viz import replay, write_figures

TOOL = "panda_hand_tcp"
TABLE = ContactPlane(point=[0.43, 0.0, 0.43], normal=[0.0, 0.0, 1.0])


def main(duration: float = 10.0, out: Path | None = Path("runs/panda-press-example"),
         dt: float = 1e-3, discretization: str = "implicit"):
    """Simulate, write figures and replay into ``out`` (None: nothing); return the result,
    the steady normal-force error, the path error and the largest null-space drift."""
    model = RobotModel.from_example_robot_data("panda", mimic="independent")
    posture = np.array([0.0, -0.4, 0.0, -2.2, 0.0, 1.8, 0.785, 0.02, 0.02])
    q0 = model.configuration(posture)
    plant = Plant(model, CoulombFriction(0.5), [FrameContact(TOOL, 5000.0, TABLE.point,
                                                             TABLE.normal)],
                  {"panda_joint1": Sinusoid(0.5), "panda_joint2": Sinusoid(0.5, omega=2.0)})
    start = point_position(model.pin_model, model.create_data(), q0,
                           frame_id(model.pin_model, TOOL), np.zeros(3))
    law = HybridForceMotion(
        model, frame=TOOL, plane_point=TABLE.point, normal=TABLE.normal, k=5000.0,
        f_desired=10.0, path=TaskPath.circle(TABLE, start - 0.05 * TABLE.tangents[0], 0.05,
                                             0.5),
        mu=10.0, lam=20.0, beta=20.0, force_mu=100.0, force_lam=20.0, force_beta=5.0,
        force_gamma=1.0, s0=0.0, null_kp=25.0, null_kd=10.0, discretization=discretization)
    result = simulate(plant, law, q0, np.zeros(model.nv), duration, dt=dt,
                      control_period=dt)
    late = result.t >= duration / 2
    force_error = float(np.max(np.abs(result.contact_force[late, 0] - 10.0)))
    d = result["x"] - result["x_des"]
    path_error = float(np.max(np.linalg.norm(d[late][:, :2], axis=1)))  # the table is z = c
    fingers = float(np.max(np.abs(result.joint_positions()[:, 7:] - posture[7:])))
    print(f"steady normal-force error {force_error:.3g} N, path error {path_error:.3g} m, "
          f"fingers moved {fingers:.3g} m")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_figures(result, out)
        print(f"replay: {replay(result, model, html=out / 'replay.html').html}")
    return result, force_error, path_error, fingers


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--out", type=Path, default=Path("runs/panda-press-example"))
    parser.add_argument("--discretization", choices=["implicit", "explicit"],
                        default="implicit")
    args = parser.parse_args()
    main(args.duration, args.out, discretization=args.discretization)
