"""The scenario schema: pydantic models of a scenario TOML file and of its parts.

A scenario names the robot (the packaged SCARA, an example-robot-data robot or a URDF
path), separate parameter overrides for the plant's model and the controller's model
(model mismatch), friction, contacts, disturbances, the control laws with their gains and
trajectories, the time steps, the duration and the seed.  Unknown keys are refused with
the keys that exist.

Angles may be written as numbers or as simple expressions of ``pi`` (``"pi/4"``,
``"-pi/2"``, ``"0.5*pi"``).
"""

from __future__ import annotations

import ast
import functools
import math
import operator
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Discriminator,
    Field,
    Tag,
    model_validator,
)

__all__ = ["ObjectivesSpec", "RobotSpec", "Scenario"]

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


@functools.lru_cache(maxsize=256)
def _expression(text: str) -> float:
    """The number an expression of pi stands for (kept: a sweep validates the same few
    texts for every sample)."""
    try:
        return _eval_expr(ast.parse(text.strip(), mode="eval").body)
    except (SyntaxError, ValueError, ZeroDivisionError) as exc:
        raise ValueError(f"expected a number or an expression of pi like 'pi/4', got "
                         f"{text!r} ({exc})") from None


def _number(value: Any) -> Any:
    return _expression(value) if isinstance(value, str) else value


def _finite(x: float) -> float:
    if not math.isfinite(x):
        raise ValueError(f"must be a finite number, got {x}")
    return x


def _positive(x: float) -> float:
    if not (_finite(x) > 0.0):
        raise ValueError(f"must be > 0, got {x:g}")
    return x


def _nonnegative(x: float) -> float:
    if not (_finite(x) >= 0.0):
        raise ValueError(f"must be >= 0, got {x:g}")
    return x


def _whole_nonnegative(n: int) -> int:
    if n < 0:
        raise ValueError(f"must be a whole number >= 0 (a seed), got {n}")
    return n


def _at_least_one(n: int) -> int:
    if n < 1:
        raise ValueError(f"must be a whole number >= 1, got {n}")
    return n


def _folder_name(name: str) -> str:
    """A scenario name is the first part of its run folder's name (``runs/<name>-<time>``):
    one folder name, never a path."""
    bad = sorted({c for c in name if c in "/\\" or ord(c) < 32 or ord(c) == 127})
    if not name.strip():
        raise ValueError("must be a non-empty name")
    if bad:
        shown = ", ".join(repr(c) for c in bad)
        raise ValueError(f"must be a plain name for the run folder, without {shown}, got "
                         f"{name!r} (e.g. {'-'.join(_plain_words(name)) or 'my-run'!r})")
    if name.startswith("."):
        raise ValueError(f"must not start with '.' (a hidden or parent folder), got {name!r}")
    if len(name) > 100:
        raise ValueError(f"must be at most 100 characters, got {len(name)}")
    return name


def _plain_words(name: str) -> list[str]:
    return [w for w in "".join(c if c.isalnum() or c in "_." else " " for c in name).split()
            if w.strip(".")]


# every number of a scenario is finite; the messages say the range it must be in
Num = Annotated[float, BeforeValidator(_number), AfterValidator(_finite)]
PosNum = Annotated[float, BeforeValidator(_number), AfterValidator(_positive)]
NonNegNum = Annotated[float, BeforeValidator(_number), AfterValidator(_nonnegative)]
Gain = PosNum | list[PosNum]
JointValues = NonNegNum | list[NonNegNum] | dict[str, NonNegNum]


class _Strict(BaseModel):
    """Unknown keys are named, with the keys that exist."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @model_validator(mode="before")
    @classmethod
    def _known_keys(cls, data: Any) -> Any:
        if isinstance(data, Mapping):
            known = cls.__pydantic_fields__  # the fields by name (model_fields' mapping)
            for key in data:
                if key not in known:
                    raise ValueError(
                        f"unknown key '{key}'; keys are {sorted(known)}"
                    )
        return data


# ---------------------------------------------------------------- schema
class RobotSpec(_Strict):
    """Which robot: ``"scara"``, an example-robot-data name, or a URDF path (relative to
    the scenario file's folder).

    ``mimic``: a URDF ``<mimic>`` joint is refused (``"refuse"``, the default), or made
    an independent joint (``"independent"``, e.g. the Panda's second finger).
    """

    urdf: str = "scara"
    gravity: Num = 9.80665
    overrides: dict[str, Any] = {}
    mimic: Literal["refuse", "independent"] = "refuse"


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
    seed_offset: Annotated[int, AfterValidator(_whole_nonnegative)] = 0


SignalSpec = Annotated[SinusoidSpec | ConstantSpec | NoiseSpec, Field(discriminator="type")]


def _three(v: list[float]) -> list[float]:
    if len(v) != 3:
        raise ValueError(f"expected 3 numbers (x, y, z), got {len(v)}")
    return v


Vec3 = Annotated[list[Num], AfterValidator(_three)]


def _nonzero(v: list[float]) -> list[float]:
    if math.sqrt(sum(x * x for x in v)) <= 1e-12:
        raise ValueError(f"the normal {v} is zero; expected a nonzero vector")
    return v


class PlaneSpec(_Strict):
    """A plane: a point on it [m, world] and its outward normal (into free space)."""

    point: Vec3
    normal: Annotated[Vec3, AfterValidator(_nonzero)] = [0.0, 0.0, 1.0]


class ContactSpec(_Strict):
    """A one-sided spring on a joint (eq. 4)."""

    joint: str
    k: PosNum
    d0: Num


class FrameContactSpec(_Strict):
    """A point of a frame (``offset`` in its coordinates) against a plane."""

    frame: str
    plane: PlaneSpec
    k: PosNum
    damping: NonNegNum = 0.0
    offset: Vec3 = [0.0, 0.0, 0.0]


def _contact_kind(data: Any) -> str | None:
    if isinstance(data, Mapping):
        return "frame" if "frame" in data else "joint"
    return "frame" if isinstance(data, FrameContactSpec) else "joint"


AnyContactSpec = Annotated[
    Annotated[ContactSpec, Tag("joint")] | Annotated[FrameContactSpec, Tag("frame")],
    Discriminator(_contact_kind),
]


class PlantSpec(_Strict):
    """The robot as it is: its own overrides, friction, contacts, disturbances.

    ``friction`` (Coulomb levels) and ``viscous``: a number for every joint, one value per
    joint, or ``{joint: value}``; a joint they do not give takes the URDF's
    ``<dynamics friction damping>`` (0 without).  Contacts are joint springs
    ``{joint, k, d0}`` or frame contacts ``{frame, plane = {point, normal}, k, damping,
    offset}``.
    """

    overrides: dict[str, Any] = {}
    friction: JointValues | None = None
    viscous: JointValues | None = None
    contacts: list[AnyContactSpec] = []
    disturbance: dict[str, SignalSpec] = {}


class SinusoidsTrajectory(_Strict):
    type: Literal["sinusoids"]
    amplitude: list[Num] = Field(min_length=1)
    omega: Num | list[Num] = 1.0
    phase: Num | list[Num] = 0.0
    offset: Num | list[Num] = 0.0

    @model_validator(mode="after")
    def _same_lengths(self) -> SinusoidsTrajectory:
        n = len(self.amplitude)
        for name in ("omega", "phase", "offset"):
            val = getattr(self, name)
            if isinstance(val, list) and len(val) != n:
                raise ValueError(
                    f"trajectory {name} has {len(val)} values; expected one number or {n} "
                    f"(one per value of amplitude)"
                )
        return self


class ConstantTrajectory(_Strict):
    type: Literal["constant"]
    values: list[Num] = Field(min_length=1)


class WaypointsTrajectory(_Strict):
    type: Literal["waypoints"]
    times: list[Num] = Field(min_length=2)
    positions: list[list[Num]]

    @model_validator(mode="after")
    def _consistent(self) -> WaypointsTrajectory:
        if len(self.positions) != len(self.times):
            raise ValueError(
                f"trajectory positions has {len(self.positions)} rows; expected "
                f"{len(self.times)}, one per time"
            )
        widths = {len(row) for row in self.positions}
        if len(widths) != 1 or 0 in widths:
            raise ValueError(
                f"trajectory positions rows have {sorted(widths)} values; expected one "
                "length > 0 (one value per joint)"
            )
        if any(b <= a for a, b in zip(self.times, self.times[1:], strict=False)):
            raise ValueError("trajectory times must be strictly increasing")
        return self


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


class SuperTwistingSpec(_Strict):
    """The super-twisting tracker (:class:`~scara_pin.controllers.SuperTwistingTracker`);
    ``discretization``: this law's (default: the controller's)."""

    type: Literal["super_twisting"]
    joints: list[str] | None = None
    trajectory: TrajectorySpec
    mu: Gain
    lambda1: Gain
    lambda2: Gain
    discretization: Literal["explicit", "implicit"] | None = None


class TwistingSpec(_Strict):
    """The twisting tracker on joint positions (:class:`~scara_pin.controllers.TwistingTracker`,
    ``r1 > r2 > 0``); ``discretization``: this law's (default: the controller's)."""

    type: Literal["twisting"]
    joints: list[str] | None = None
    trajectory: TrajectorySpec
    r1: Gain
    r2: Gain
    discretization: Literal["explicit", "implicit"] | None = None


class SuperTwistingForceSpec(_Strict):
    """The super-twisting force law on the paper's integral sliding variable (eqs. 16-18,
    :class:`~scara_pin.controllers.SuperTwistingForce`)."""

    type: Literal["super_twisting_force"]
    joint: str
    k: PosNum
    d0: Num
    f_desired: PosNum
    mu: PosNum
    lambda1: PosNum
    lambda2: PosNum
    gamma: PosNum
    s0: Num | None = None
    discretization: Literal["explicit", "implicit"] | None = None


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


class TaskForceSpec(_Strict):
    """The paper's force law (eqs. 16-18) along the normal of a frame contact.

    The frame must have a contact in ``plant.contacts``; the controller assumes its
    plane, stiffness and offset unless ``plane``/``k``/``offset`` say otherwise.
    ``joints``: the joints that realise the force (default: those no other law takes).
    """

    type: Literal["task_force"]
    frame: str
    joints: list[str] | None = None
    f_desired: PosNum
    mu: PosNum
    lam: PosNum
    beta: PosNum
    gamma: PosNum
    s0: Num | None = None
    switching: Literal["sign", "boundary_layer"] = "sign"
    boundary_layer: PosNum | None = None
    k: PosNum | None = None
    plane: PlaneSpec | None = None
    offset: Vec3 | None = None


class CirclePath(_Strict):
    """A circle in the contact plane; ``center`` omitted: the circle through the contact
    point's initial position (projected), where it starts (phase 0)."""

    type: Literal["circle"]
    radius: PosNum
    omega: Num
    phase: Num = 0.0
    center: Vec3 | None = None


class LinePath(_Strict):
    """A segment from ``start`` (default: the contact point's initial projection) to
    ``end`` or ``start + displacement``, in ``duration`` s (quintic time law), then held."""

    type: Literal["line"]
    duration: PosNum
    start: Vec3 | None = None
    end: Vec3 | None = None
    displacement: Vec3 | None = None

    @model_validator(mode="after")
    def _one_end(self) -> LinePath:
        if (self.end is None) == (self.displacement is None):
            raise ValueError("a line path needs exactly one of 'end' and 'displacement'")
        return self


class FixedPath(_Strict):
    """A point held still (default: the contact point's initial projection)."""

    type: Literal["fixed"]
    point: Vec3 | None = None


PathSpec = Annotated[CirclePath | LinePath | FixedPath, Field(discriminator="type")]


class ForceGainsSpec(_Strict):
    """Gains of the force law along the normal (eqs. 17-18)."""

    mu: PosNum
    lam: PosNum
    beta: PosNum
    gamma: PosNum
    s0: Num | None = None


class NullSpaceSpec(_Strict):
    """Posture gains of a redundant arm's null space (the posture: the initial one)."""

    kp: PosNum = 25.0
    kd: PosNum = 10.0


class HybridSpec(_Strict):
    """Hybrid force/motion control of a frame contact: force along the normal, the path
    in the plane and the orientation tracked by the sliding-mode law in task space.

    ``mu``/``lam``/``beta``: gains of the motion block (2 tangential + the orientation's
    coordinates: 3 for ``orientation = "full"``, 1 for ``"normal"``, 0 for ``"none"``).
    ``orientation_rpy``: the orientation to hold as roll, pitch, yaw [rad] (default: the
    frame's initial orientation).
    """

    type: Literal["hybrid"]
    frame: str
    f_desired: PosNum
    path: PathSpec
    mu: Gain
    lam: Gain
    beta: Gain
    force: ForceGainsSpec
    orientation: Literal["full", "normal", "none"] = "full"
    orientation_rpy: Vec3 | None = None
    null_space: NullSpaceSpec = NullSpaceSpec()
    switching: Literal["unit_vector", "sign"] = "unit_vector"
    k: PosNum | None = None
    plane: PlaneSpec | None = None
    offset: Vec3 | None = None


LawSpec = Annotated[
    SlidingModeSpec | IntegralForceSpec | PDSpec | HoldSpec | TaskForceSpec | HybridSpec
    | SuperTwistingSpec | SuperTwistingForceSpec | TwistingSpec,
    Field(discriminator="type"),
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
    """Known bounds for the gain checks: ``|w_i| <= A_i`` and ``alpha_i <= B_i``;
    ``disturbance_rate``: ``|dw_i/dt| <= R_i`` (the super-twisting conditions; default:
    the plant's sinusoids' ``amplitude * omega``)."""

    disturbance: JointValues | None = None
    friction: JointValues | None = None
    disturbance_rate: JointValues | None = None


class ObjectivesSpec(_Strict):
    """What a run must achieve to hold (a sweep's verdict), measured for ``t >= duration/2``.

    ``tracking``: largest steady ``|q - q_d|`` on every tracked joint [rad or m], and
    the largest steady in-plane path error of a hybrid law [m];
    ``force``: largest steady ``|f - f_d|`` of every force law [N].  A force law whose
    contact is lost (zero force) in that window fails, whatever the error.
    """

    tracking: PosNum = 1e-2
    force: PosNum = 0.1


class Scenario(_Strict):
    """A whole scenario (see the module docstring); ``Scenario.model_fields`` lists keys.

    ``name`` names the run folder (``runs/<name>-<time>``): a plain folder name, without
    ``/``, ``\\`` or control characters and not starting with ``.``; a path is refused
    (never sanitised silently), the message suggesting a plain name.

    ``record_every`` keeps every k-th plant step in the result (1: all), for long runs.
    ``engine``: ``"compiled"`` (one compiled loop, :mod:`scara_pin.engines.compiled`),
    ``"reference"`` (the Python loop around Pinocchio), ``"interpreted"`` (the reference
    with its kernels run as Python: nothing compiled) or ``"auto"`` (compiled where every
    part of the scenario is supported, else the reference, saying why; ``scara-pin run``
    runs interpreted while a loop not built yet compiles in the background).
    """

    name: Annotated[str, AfterValidator(_folder_name)]
    description: str = ""
    seed: Annotated[int, AfterValidator(_whole_nonnegative)] = 0
    duration: PosNum
    dt: PosNum
    control_period: PosNum | None = None
    robot: RobotSpec = RobotSpec()
    plant: PlantSpec = PlantSpec()
    controller: ControllerSpec
    initial: InitialSpec = InitialSpec()
    bounds: BoundsSpec = BoundsSpec()
    objectives: ObjectivesSpec = ObjectivesSpec()
    record_every: Annotated[int, AfterValidator(_at_least_one)] = 1
    engine: Literal["auto", "compiled", "reference", "interpreted"] = "auto"

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form.

        Returns
        -------
        dict
        """
        return self.model_dump(mode="json")
