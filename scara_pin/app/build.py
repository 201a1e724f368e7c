"""Building a scenario: models, plant, control laws and initial state (:func:`build`).

The plant's model and the controller's model are built separately, each with its own
overrides (model mismatch).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.controllers import (
    ComputedTorquePD,
    HybridForceMotion,
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Stack,
    SuperTwistingForce,
    SuperTwistingTracker,
    TaskPath,
    TaskSpaceForce,
    Trajectory,
    TwistingTracker,
)
from scara_pin.errors import ScaraPinError, ScenarioError
from scara_pin.jit import interpreting
from scara_pin.model import RobotModel
from scara_pin.model.frames import ContactPlane, deepest_reach, frame_id, point_position
from scara_pin.model.robots import example_robot_names
from scara_pin.plant import (
    BoundedNoise,
    Constant,
    CoulombFriction,
    FrameContact,
    Plant,
    Sinusoid,
    UnilateralSpring,
)
from scara_pin.simulate import control_ratio

from .schema import FrameContactSpec, RobotSpec, Scenario
from .start_checks import start_warnings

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
    warnings : list of str
        What looks wrong but does not stop the run (a plane out of the robot's reach).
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
    warnings: list[str] = field(default_factory=list)


def _robot(spec: RobotSpec, overrides: Mapping[str, Any], base: Path | None) -> RobotModel:
    merged = {**spec.overrides, **overrides}
    src = spec.urdf
    if src == "scara":
        return RobotModel.scara(merged, gravity=spec.gravity)
    if src in example_robot_names():
        return RobotModel.from_example_robot_data(src, merged, gravity=spec.gravity,
                                                  mimic=spec.mimic)
    path = Path(src)
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise ScenarioError(
            f"robot.urdf = '{src}' is neither 'scara', an example-robot-data name "
            f"{example_robot_names()}, nor an existing URDF file"
        )
    return RobotModel.from_urdf(path, merged, gravity=spec.gravity, mimic=spec.mimic)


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
    models: Callable[[RobotSpec, Mapping[str, Any], Path | None], RobotModel] | None = None,
    controllers: Callable[[tuple, RobotModel, Callable[[], tuple]], tuple] | None = None,
) -> Built:
    """Build the plant, the controller and the initial state of a scenario.

    Parameters
    ----------
    scenario : Scenario
    base_dir : path, optional
        Folder against which a relative URDF path is resolved.
    discretization : {"explicit", "implicit"}, optional
        Overrides the scenario's (used by ``--compare``).
    models : callable, optional
        ``models(robot_spec, overrides, base_dir)`` makes the plant's and the controller's
        models (default: from the URDF each time); a sweep's worker passes its cache
        (:class:`scara_pin.app.sweep.cache.ModelCache`), which gives the same models.
    controllers : callable, optional
        ``controllers(key, model, make)`` gives the controller and its laws: ``make()``'s,
        or those it made for the same ``key`` (everything the laws are built from) on the
        same controller ``model`` object (a sweep's worker passes its cache,
        :class:`scara_pin.app.sweep.cache.ControllerCache`).  Default: built each time.

    Returns
    -------
    Built

    Notes
    -----
    What building evaluates of the kernels (a trajectory's first sample, the contact
    forces at t = 0) is evaluated interpreted (:func:`scara_pin.jit.interpreting`):
    one-off numbers, the same as compiled, and a run that never compiles (the
    interpreted engine) does not start numba for them (about half a second).
    """
    with interpreting():
        return _build(scenario, base_dir, discretization, models, controllers)


def _build(scenario: Scenario, base_dir: Path | None, discretization: str | None,
           models: Callable[..., RobotModel] | None,
           controllers: Callable[..., tuple] | None) -> Built:
    robot = models or _robot
    plant_model = robot(scenario.robot, scenario.plant.overrides, base_dir)
    ctrl_model = robot(scenario.robot, scenario.controller.overrides, base_dir)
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
    contacts: list[Any] = []
    warnings: list[str] = []
    for i, c in enumerate(ps.contacts):
        try:
            if isinstance(c, FrameContactSpec):
                contact = FrameContact(c.frame, c.k, c.plane.point, c.plane.normal,
                                       offset=c.offset, damping=c.damping)
                frame_id(plant_model.pin_model, c.frame, "frame")
                warnings.extend(_reach_warning(plant_model, contact, i))
            else:
                contact = UnilateralSpring(c.joint, c.k, c.d0)
        except ScaraPinError as exc:
            raise ScenarioError(f"plant.contacts.{i}: {exc}") from None
        contacts.append(contact)
    plant = Plant(
        plant_model,
        CoulombFriction(ps.friction, ps.viscous),
        contacts,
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
    warnings.extend(start_warnings(plant, q0, v0))  # in contact at t = 0, outside limits
    frame_contacts = {c.frame: c for c in contacts if isinstance(c, FrameContact)}

    def make() -> tuple:
        return _controller(scenario, ctrl_model, frame_contacts, pos0, q0, disc, common)

    if controllers is None:
        controller, laws = make()
    else:
        key = (scenario.controller.model_dump_json(), disc,
               tuple(c.model_dump_json() for c in ps.contacts), pos0.tobytes(), q0.tobytes())
        controller, laws = controllers(key, ctrl_model, make)
    return Built(scenario, plant_model, ctrl_model, plant, controller, list(laws), q0, v0,
                 period, warnings)


def _controller(scenario: Scenario, ctrl_model: RobotModel,
                frame_contacts: Mapping[str, FrameContact], pos0: np.ndarray, q0: np.ndarray,
                disc: str, common: Mapping[str, Any]) -> tuple[Any, tuple]:
    """The controller of a scenario and its laws, in the scenario's order."""
    claimed: set[str] = set()
    for law in scenario.controller.laws:
        if law.type in ("sliding_mode", "pd", "super_twisting", "twisting"):
            claimed.update(law.joints or ctrl_model.joint_names)
        elif law.type in ("integral_force", "super_twisting_force"):
            claimed.add(law.joint)
        elif law.type == "hybrid":
            claimed.update(ctrl_model.joint_names)
        elif law.type == "task_force" and law.joints:
            claimed.update(law.joints)
    # a task force law without joints takes those no other law takes (hold laws aside)
    free = [n for n in ctrl_model.joint_names if n not in claimed]
    for law in scenario.controller.laws:
        if law.type == "task_force" and not law.joints:
            claimed.update(free)
    laws = []
    for i, law in enumerate(scenario.controller.laws):
        try:
            if law.type in ("task_force", "hybrid"):
                laws.append(_task_law(law, ctrl_model, frame_contacts, q0, free, common))
                continue
            if law.type == "hold":
                joints = law.joints or [n for n in ctrl_model.joint_names if n not in claimed]
                if not joints:
                    raise ScenarioError("a 'hold' law has no joint left to hold")
                idx = ctrl_model.joint_indices(joints)
                laws.append(ComputedTorquePD(
                    ctrl_model, Trajectory.constant(pos0[idx]), joints=joints, kp=law.kp,
                    kd=law.kd))
                continue
            if law.type in ("super_twisting", "super_twisting_force", "twisting"):
                laws.append(_super_twisting(law, ctrl_model, disc,
                                            scenario.controller.disturbance_estimation))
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
    return (laws[0] if len(laws) == 1 else Stack(laws)), tuple(laws)


def _super_twisting(law: Any, model: RobotModel, disc: str, estimation: bool | None) -> Any:
    """A second-order law of the scenario: its own discretisation, else the controller's
    (the estimate on when implicit, unless the controller turns it off)."""
    own = law.discretization or disc
    common = dict(discretization=own,
                  disturbance_estimation=bool((True if estimation is None else estimation)
                                              and own == "implicit"))
    if law.type == "twisting":
        return TwistingTracker(model, _trajectory(law.trajectory), joints=law.joints,
                               r1=law.r1, r2=law.r2, **common)
    if law.type == "super_twisting":
        return SuperTwistingTracker(model, _trajectory(law.trajectory), joints=law.joints,
                                    mu=law.mu, lambda1=law.lambda1, lambda2=law.lambda2,
                                    **common)
    return SuperTwistingForce(model, joint=law.joint, k=law.k, d0=law.d0,
                              f_desired=law.f_desired, mu=law.mu, lambda1=law.lambda1,
                              lambda2=law.lambda2, gamma=law.gamma, s0=law.s0, **common)


def _reach_warning(model: RobotModel, contact: FrameContact, i: int) -> list[str]:
    """A warning when no sampled configuration brings the contact point to its plane."""
    pm = model.pin_model
    fid = frame_id(pm, contact.frame, "frame")
    reach = deepest_reach(pm, fid, contact.offset, contact.plane, pm.lowerPositionLimit,
                          pm.upperPositionLimit)
    if reach >= 0.0:
        return []
    return [f"plant.contacts.{i}: frame '{contact.frame}' never reaches its plane in 2000 "
            f"sampled configurations within the joint limits (it stays {-reach:.3g} m "
            "away at best): the plane is probably out of the robot's workspace"]


def _task_law(law: Any, model: RobotModel, frame_contacts: Mapping[str, FrameContact],
              q0: np.ndarray, free: list[str], common: Mapping[str, Any]) -> Any:
    """A task-space law of the scenario, on the plant's contact of its frame."""
    contact = frame_contacts.get(law.frame)
    if contact is None:
        frames = sorted(frame_contacts)
        raise ScenarioError(
            f"frame '{law.frame}' has no contact in plant.contacts (frame contacts: "
            f"{frames or 'none'}); a force law needs the contact it presses on")
    plane = (ContactPlane(law.plane.point, law.plane.normal) if law.plane is not None
             else contact.plane)
    k = law.k if law.k is not None else contact.k
    offset = law.offset if law.offset is not None else contact.offset
    if law.type == "task_force":
        joints = law.joints or free
        if not joints:
            raise ScenarioError("the task force law has no joint left to act on; give it "
                                "'joints'")
        return TaskSpaceForce(
            model, frame=law.frame, plane_point=plane.point, normal=plane.normal, k=k,
            offset=offset, joints=joints, f_desired=law.f_desired, mu=law.mu, lam=law.lam,
            beta=law.beta, gamma=law.gamma, s0=law.s0, switching=law.switching,
            boundary_layer=law.boundary_layer, **common)
    start = plane.point + plane.tangents.T @ plane.in_plane(point_position(
        model.pin_model, model.create_data(), q0, frame_id(model.pin_model, law.frame),
        np.asarray(offset, dtype=float)))
    path = _path(law.path, plane, start)
    target = None
    if law.orientation_rpy is not None:
        target = pin.rpy.rpyToMatrix(*law.orientation_rpy)
    f = law.force
    return HybridForceMotion(
        model, frame=law.frame, plane_point=plane.point, normal=plane.normal, k=k,
        offset=offset, f_desired=law.f_desired, path=path, mu=law.mu, lam=law.lam,
        beta=law.beta, force_mu=f.mu, force_lam=f.lam, force_beta=f.beta,
        force_gamma=f.gamma, s0=f.s0, orientation=law.orientation,
        orientation_target=target, null_kp=law.null_space.kp, null_kd=law.null_space.kd,
        switching=law.switching, **common)


def _path(spec: Any, plane: ContactPlane, start: np.ndarray) -> TaskPath:
    """The task path of a hybrid law; ``start``: the contact point's initial projection."""
    if spec.type == "circle":
        if spec.center is not None:
            center = spec.center
        else:  # the circle through the start point, reached at t = 0
            t1, t2 = plane.tangents
            center = start - spec.radius * (math.cos(spec.phase) * t1
                                            + math.sin(spec.phase) * t2)
        return TaskPath.circle(plane, center, spec.radius, spec.omega, spec.phase)
    if spec.type == "line":
        a = start if spec.start is None else np.asarray(spec.start, dtype=float)
        b = (np.asarray(spec.end, dtype=float) if spec.end is not None
             else a + np.asarray(spec.displacement, dtype=float))
        return TaskPath.line(plane, a, b, spec.duration)
    return TaskPath.fixed(plane, start if spec.point is None else spec.point)
