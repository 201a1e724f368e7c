"""Scenarios: TOML files validated with pydantic, turned into a plant and a controller.

A scenario names the robot (the packaged SCARA, an example-robot-data robot or a URDF
path), separate parameter overrides for the plant's model and the controller's model
(model mismatch), friction, contacts, disturbances, the control laws with their gains and
trajectories, the time steps, the duration and the seed.  ``scara_pin/scenarios/paper.toml``
is Section IV of the paper.

Angles may be written as numbers or as simple expressions of ``pi`` (``"pi/4"``,
``"-pi/2"``, ``"0.5*pi"``).
"""

from __future__ import annotations

import ast
import copy
import math
import operator
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    ValidationError,
    model_validator,
)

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

__all__ = [
    "Scenario",
    "apply_set",
    "build",
    "load_scenario",
    "packaged_scenario",
    "packaged_scenarios",
]

_SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"

# ---------------------------------------------------------------- numbers with pi
_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.Div: operator.truediv, ast.USub: operator.neg, ast.UAdd: operator.pos}


def _eval_expr(node: ast.AST) -> float:
    if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == "pi":
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_eval_expr(node.left), _eval_expr(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
        return _OPS[type(node.op)](_eval_expr(node.operand))
    raise ValueError("only numbers, pi, + - * / are allowed")


def _number(value: Any) -> Any:
    if isinstance(value, str):
        try:
            return _eval_expr(ast.parse(value.strip(), mode="eval").body)
        except (SyntaxError, ValueError, ZeroDivisionError) as exc:
            raise ValueError(f"expected a number or an expression of pi like 'pi/4', got "
                             f"{value!r} ({exc})") from None
    return value


Num = Annotated[float, BeforeValidator(_number)]
PosNum = Annotated[float, BeforeValidator(_number), Field(gt=0)]
NonNegNum = Annotated[float, BeforeValidator(_number), Field(ge=0)]
Gain = PosNum | list[PosNum]
JointValues = NonNegNum | list[NonNegNum] | dict[str, NonNegNum]


class _Strict(BaseModel):
    """Unknown keys are named, with the keys that exist."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            known = set(cls.model_fields)
            for key in data:
                if key not in known:
                    raise ValueError(
                        f"unknown key '{key}'; keys are {sorted(known)}"
                    )
        return data


# ---------------------------------------------------------------- schema
class RobotSpec(_Strict):
    """Which robot: ``"scara"``, an example-robot-data name, or a URDF path."""

    urdf: str = "scara"
    gravity: Num = 9.80665
    overrides: dict[str, Any] = {}


class SinusoidSpec(_Strict):
    type: Literal["sinusoid"]
    amplitude: Num
    omega: Num = 1.0
    phase: Num = 0.0
    offset: Num = 0.0


class ConstantSpec(_Strict):
    type: Literal["constant"]
    value: Num


class NoiseSpec(_Strict):
    type: Literal["noise"]
    bound: NonNegNum
    period: PosNum = 0.05
    seed_offset: int = 0


SignalSpec = Annotated[SinusoidSpec | ConstantSpec | NoiseSpec, Field(discriminator="type")]


class ContactSpec(_Strict):
    joint: str
    k: PosNum
    d0: Num


class PlantSpec(_Strict):
    """The robot as it is: its own overrides, friction, contacts, disturbances."""

    overrides: dict[str, Any] = {}
    friction: JointValues = 0.0
    viscous: JointValues = 0.0
    contacts: list[ContactSpec] = []
    disturbance: dict[str, SignalSpec] = {}


class SinusoidsTrajectory(_Strict):
    type: Literal["sinusoids"]
    amplitude: list[Num]
    omega: Num | list[Num] = 1.0
    phase: Num | list[Num] = 0.0
    offset: Num | list[Num] = 0.0


class ConstantTrajectory(_Strict):
    type: Literal["constant"]
    values: list[Num]


class WaypointsTrajectory(_Strict):
    type: Literal["waypoints"]
    times: list[Num]
    positions: list[list[Num]]


TrajectorySpec = Annotated[
    SinusoidsTrajectory | ConstantTrajectory | WaypointsTrajectory, Field(discriminator="type")
]


class SlidingModeSpec(_Strict):
    type: Literal["sliding_mode"]
    joints: list[str] | None = None
    trajectory: TrajectorySpec
    mu: Gain
    lam: Gain
    beta: Gain
    switching: Literal["unit_vector", "sign", "boundary_layer"] = "unit_vector"
    boundary_layer: PosNum | None = None


class IntegralForceSpec(_Strict):
    type: Literal["integral_force"]
    joint: str
    k: PosNum
    d0: Num
    f_desired: PosNum
    mu: PosNum
    lam: PosNum
    beta: PosNum
    gamma: PosNum
    s0: Num | None = None
    switching: Literal["sign", "unit_vector", "boundary_layer"] = "sign"
    boundary_layer: PosNum | None = None


class PDSpec(_Strict):
    type: Literal["pd"]
    joints: list[str] | None = None
    trajectory: TrajectorySpec
    kp: Gain
    kd: Gain


class HoldSpec(_Strict):
    """Hold joints at their initial position with a computed-torque PD (default: every
    joint no other law controls)."""

    type: Literal["hold"]
    joints: list[str] | None = None
    kp: Gain = 100.0
    kd: Gain = 20.0


LawSpec = Annotated[
    SlidingModeSpec | IntegralForceSpec | PDSpec | HoldSpec, Field(discriminator="type")
]


class ControllerSpec(_Strict):
    """The control laws, their discretisation and the controller's own model overrides."""

    discretization: Literal["explicit", "implicit"] = "implicit"
    disturbance_estimation: bool | None = None
    overrides: dict[str, Any] = {}
    laws: list[LawSpec] = Field(min_length=1)


class InitialSpec(_Strict):
    q: list[Num] | dict[str, Num] | None = None
    v: list[Num] | dict[str, Num] | None = None


class BoundsSpec(_Strict):
    """Known bounds for the gain checks: ``|w_i| <= A_i`` and ``alpha_i <= B_i``."""

    disturbance: JointValues | None = None
    friction: JointValues | None = None


class Scenario(_Strict):
    """A whole scenario (see the module docstring); ``Scenario.model_fields`` lists keys."""

    name: str
    description: str = ""
    seed: int = 0
    duration: PosNum
    dt: PosNum
    control_period: PosNum | None = None
    robot: RobotSpec = RobotSpec()
    plant: PlantSpec = PlantSpec()
    controller: ControllerSpec
    initial: InitialSpec = InitialSpec()
    bounds: BoundsSpec = BoundsSpec()

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form.

        Returns
        -------
        dict
        """
        return self.model_dump(mode="json")


# ---------------------------------------------------------------- loading
def packaged_scenarios() -> list[str]:
    """Names of the scenarios shipped inside the package.

    Returns
    -------
    list of str
    """
    return sorted(p.stem for p in _SCENARIO_DIR.glob("*.toml"))


def packaged_scenario(name: str) -> Path:
    """Path of a packaged scenario, e.g. ``"paper"``.

    Parameters
    ----------
    name : str

    Returns
    -------
    pathlib.Path
    """
    path = _SCENARIO_DIR / f"{name}.toml"
    if not path.is_file():
        raise ScenarioError(
            f"no packaged scenario '{name}'; packaged scenarios are {packaged_scenarios()}"
        )
    return path


def parse_value(text: str) -> Any:
    """Read one ``--set`` or ``--vary`` value as TOML; a bare word is a string.

    Parameters
    ----------
    text : str

    Returns
    -------
    value
    """
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare string


def apply_set(data: dict[str, Any], assignment: str) -> dict[str, Any]:
    """Apply one ``dotted.key=value`` assignment to raw scenario data (a copy is returned).

    The value is read as a TOML value (``1e-3``, ``[1, 2]``, ``true``, ``"text"``); a
    bare word is a string.  List elements are addressed by index
    (``controller.laws.0.beta=0.8``).  Override keys, which contain dots themselves, go
    last: ``plant.overrides.link3.mass=0.3``.

    Parameters
    ----------
    data : dict
    assignment : str

    Returns
    -------
    dict
    """
    if "=" not in assignment:
        raise ScenarioError(f"--set {assignment!r}: expected KEY=VALUE, e.g. dt=1e-4")
    key, _, text = assignment.partition("=")
    key = key.strip()
    if not key:
        raise ScenarioError(f"--set {assignment!r}: empty key")
    value = parse_value(text.strip())
    out = copy.deepcopy(data)
    parts = key.split(".")
    node: Any = out
    i = 0
    while i < len(parts) - 1:
        part = parts[i]
        if isinstance(node, dict) and part == "overrides":
            node = node.setdefault("overrides", {})
            node[".".join(parts[i + 1:])] = value
            return out
        if isinstance(node, list):
            try:
                node = node[int(part)]
            except (ValueError, IndexError):
                raise ScenarioError(
                    f"--set {key}: '{part}' is not an index of a list of {len(node)} items"
                ) from None
        elif isinstance(node, dict):
            node = node.setdefault(part, {})
        else:
            raise ScenarioError(f"--set {key}: '{parts[i - 1]}' is a value, not a table")
        i += 1
    last = parts[-1]
    if isinstance(node, list):
        try:
            node[int(last)] = value
        except (ValueError, IndexError):
            raise ScenarioError(f"--set {key}: '{last}' is not an index of the list") from None
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise ScenarioError(f"--set {key}: '{parts[-2]}' is a value, not a table")
    return out


def _format_validation(source: str, exc: ValidationError) -> str:
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err["loc"] if not any(ch in str(p) for ch in "[(-"))
    msg = err["msg"]
    if msg.startswith("Value error, "):
        msg = msg[len("Value error, "):]
    where = f" at '{loc}'" if loc else ""
    more = f" (and {len(exc.errors()) - 1} more problems)" if len(exc.errors()) > 1 else ""
    return f"scenario {source}{where}: {msg}{more}"


def validate_scenario(data: Mapping[str, Any], source: str = "<data>") -> Scenario:
    """Validate raw scenario data.

    Parameters
    ----------
    data : mapping
    source : str
        For messages.

    Returns
    -------
    Scenario
    """
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_format_validation(source, exc)) from None


def load_scenario(
    path_or_name: str | Path, sets: Sequence[str] = ()
) -> tuple[Scenario, Path]:
    """Read, modify (``--set``) and validate a scenario file or packaged scenario.

    Parameters
    ----------
    path_or_name : str or path
        A TOML file, or the name of a packaged scenario (``"paper"``).
    sets : sequence of str
        ``dotted.key=value`` assignments applied before validation.

    Returns
    -------
    scenario : Scenario
    path : pathlib.Path
        The file read (relative URDF paths are resolved against its folder).
    """
    path = Path(path_or_name)
    if not path.is_file():
        if isinstance(path_or_name, str) and path.suffix != ".toml" and "/" not in path_or_name:
            path = packaged_scenario(path_or_name)
        else:
            raise ScenarioError(f"scenario file '{path}' does not exist")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario '{path}' is not valid TOML: {exc}") from None
    for assignment in sets:
        data = apply_set(data, assignment)
    return validate_scenario(data, f"'{path.name}'"), path


# ---------------------------------------------------------------- building
@dataclass
class Built:
    """What a scenario becomes: models, plant, controller, initial state."""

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
    q0 = _joint_vector(plant_model, scenario.initial.q, "initial.q", plant_model.neutral())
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
                    ctrl_model, Trajectory.constant(q0[idx]), joints=joints, kp=law.kp,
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
