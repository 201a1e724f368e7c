"""Building a scenario: models, plant, control laws and initial state (:func:`build`).

The plant's model and the controller's model are built separately, each with its own
overrides (model mismatch).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from scara_pin.controllers import (
    ComputedTorquePD,
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Stack,
    Trajectory,
)
from scara_pin.errors import ScaraPinError, ScenarioError
from scara_pin.model import RobotModel
from scara_pin.plant import (
    BoundedNoise,
    Constant,
    CoulombFriction,
    Plant,
    Sinusoid,
    UnilateralSpring,
)
from scara_pin.robots import example_robot_names
from scara_pin.simulate import control_ratio

from .schema import RobotSpec, Scenario

__all__ = ["Built", "build"]


@dataclass
class Built:
    """What a scenario becomes: models, plant, controller, initial state.

    Attributes
    ----------
    scenario : Scenario
        The scenario built.
    plant_model : RobotModel
        The robot as it is (the plant's overrides).
    controller_model : RobotModel
        The robot as the controller knows it (the controller's overrides).
    plant : Plant
        The plant.
    controller : Any
        The controller: the one law, or a ``Stack`` of the laws.
    laws : list
        The laws, in the scenario's order.
    q0 : numpy.ndarray
        Initial configuration (nq,): the scenario's ``initial.q``, one position per joint,
        through :meth:`RobotModel.configuration` (cosine and sine of a continuous joint's
        angle).
    v0 : numpy.ndarray
        Initial velocity.
    control_period : float
        The controller's period [s].
    """

    scenario: Scenario
    plant_model: RobotModel
    controller_model: RobotModel
    plant: Any
    controller: Any
    laws: list[Any]
    q0: Any
    v0: Any
    control_period: float


def _robot(spec: RobotSpec, overrides: Mapping[str, Any], base: Path | None) -> RobotModel:
    merged = {**spec.overrides, **overrides}
    src = spec.urdf
    if src == "scara":
        return RobotModel.scara(merged, gravity=spec.gravity)
    if src in example_robot_names():
        return RobotModel.from_example_robot_data(src, merged, gravity=spec.gravity)
    path = Path(src)
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise ScenarioError(
            f"robot.urdf = '{src}' is neither 'scara', an example-robot-data name "
            f"{example_robot_names()}, nor an existing URDF file"
        )
    return RobotModel.from_urdf(path, merged, gravity=spec.gravity)


def _joint_vector(model: RobotModel, values: Any, what: str, default: Any) -> Any:
    if values is None:
        return np.array(default, dtype=float)
    if isinstance(values, Mapping):
        out = np.array(default, dtype=float)
        for name, val in values.items():
            out[model.joint_index(name)] = float(val)
        return out
    arr = np.asarray(values, dtype=float)
    if arr.shape != np.shape(default):
        raise ScenarioError(
            f"{what}: expected {len(default)} values (joints {list(model.joint_names)}) or a "
            f"{{joint: value}} table, got {len(arr)}"
        )
    return arr


def _trajectory(spec: Any) -> Any:
    if spec.type == "sinusoids":
        return Trajectory.sinusoids(spec.amplitude, spec.omega, spec.phase, spec.offset)
    if spec.type == "constant":
        return Trajectory.constant(spec.values)
    return Trajectory.waypoints(spec.times, spec.positions)


def build(
    scenario: Scenario,
    base_dir: Path | None = None,
    *,
    discretization: str | None = None,
) -> Built:
    """Build the plant, the controller and the initial state of a scenario.

    Parameters
    ----------
    scenario : Scenario
    base_dir : path, optional
        Folder against which a relative URDF path is resolved.
    discretization : {"explicit", "implicit"}, optional
        Overrides the scenario's (used by ``--compare``).

    Returns
    -------
    Built
    """
    plant_model = _robot(scenario.robot, scenario.plant.overrides, base_dir)
    ctrl_model = _robot(scenario.robot, scenario.controller.overrides, base_dir)
    ps = scenario.plant
    signals = {}
    for joint, sig in ps.disturbance.items():
        if sig.type == "sinusoid":
            signals[joint] = Sinusoid(sig.amplitude, sig.omega, sig.phase, sig.offset)
        elif sig.type == "constant":
            signals[joint] = Constant(sig.value)
        else:
            signals[joint] = BoundedNoise(sig.bound, seed=scenario.seed + sig.seed_offset,
                                          period=sig.period)
    plant = Plant(
        plant_model,
        CoulombFriction(ps.friction, ps.viscous),
        [UnilateralSpring(c.joint, c.k, c.d0) for c in ps.contacts],
        signals or None,
    )
    period = scenario.control_period or scenario.dt
    control_ratio(scenario.dt, period)
    disc = discretization or scenario.controller.discretization
    implicit = disc == "implicit"
    estimation = scenario.controller.disturbance_estimation
    if estimation is None:
        estimation = implicit
    # the laws take the run's control period (simulate's), given once
    common = dict(discretization=disc, disturbance_estimation=bool(estimation and implicit))
    # initial.q is one position per joint (angles of continuous joints too), q0 the
    # configuration (a continuous joint's cos, sin)
    pos0 = _joint_vector(plant_model, scenario.initial.q, "initial.q",
                         plant_model.joint_positions(plant_model.neutral()))
    q0 = plant_model.configuration(pos0)
    v0 = _joint_vector(plant_model, scenario.initial.v, "initial.v", [0.0] * plant_model.nv)
    claimed: set[str] = set()
    for law in scenario.controller.laws:
        if law.type in ("sliding_mode", "pd"):
            claimed.update(law.joints or ctrl_model.joint_names)
        elif law.type == "integral_force":
            claimed.add(law.joint)
    laws = []
    for i, law in enumerate(scenario.controller.laws):
        try:
            if law.type == "hold":
                joints = law.joints or [n for n in ctrl_model.joint_names if n not in claimed]
                if not joints:
                    raise ScenarioError("a 'hold' law has no joint left to hold")
                idx = ctrl_model.joint_indices(joints)
                laws.append(ComputedTorquePD(
                    ctrl_model, Trajectory.constant(pos0[idx]), joints=joints, kp=law.kp,
                    kd=law.kd))
                continue
            if law.type == "sliding_mode":
                laws.append(SlidingModeTracker(
                    ctrl_model, _trajectory(law.trajectory), joints=law.joints, mu=law.mu,
                    lam=law.lam, beta=law.beta, switching=law.switching,
                    boundary_layer=law.boundary_layer, **common))
            elif law.type == "integral_force":
                laws.append(IntegralSlidingModeForce(
                    ctrl_model, joint=law.joint, k=law.k, d0=law.d0, f_desired=law.f_desired,
                    mu=law.mu, lam=law.lam, beta=law.beta, gamma=law.gamma, s0=law.s0,
                    switching=law.switching, boundary_layer=law.boundary_layer, **common))
            else:
                laws.append(ComputedTorquePD(
                    ctrl_model, _trajectory(law.trajectory), joints=law.joints, kp=law.kp,
                    kd=law.kd))
        except (ScaraPinError, ValueError) as exc:
            raise ScenarioError(f"controller.laws.{i} ({law.type}): {exc}") from None
    controller = laws[0] if len(laws) == 1 else Stack(laws)
    return Built(scenario, plant_model, ctrl_model, plant, controller, laws, q0, v0, period)
