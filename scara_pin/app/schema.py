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
import math
import operator
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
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


def _number(value: Any) -> Any:
    if isinstance(value, str):
        try:
            return _eval_expr(ast.parse(value.strip(), mode="eval").body)
        except (SyntaxError, ValueError, ZeroDivisionError) as exc:
            raise ValueError(f"expected a number or an expression of pi like 'pi/4', got "
                             f"{value!r} ({exc})") from None
    return value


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


def _at_least_one(n: int) -> int:
    if n < 1:
        raise ValueError(f"must be a whole number >= 1, got {n}")
    return n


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


class ObjectivesSpec(_Strict):
    """What a run must achieve to hold (a sweep's verdict), measured for ``t >= duration/2``.

    ``tracking``: largest steady ``|q - q_d|`` on every tracked joint [rad or m];
    ``force``: largest steady ``|f - f_d|`` of every force law [N].  A force law whose
    contact is lost (zero force) in that window fails, whatever the error.
    """

    tracking: PosNum = 1e-2
    force: PosNum = 0.1


class Scenario(_Strict):
    """A whole scenario (see the module docstring); ``Scenario.model_fields`` lists keys.

    ``record_every`` keeps every k-th plant step in the result (1: all), for long runs.
    """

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
    objectives: ObjectivesSpec = ObjectivesSpec()
    record_every: Annotated[int, AfterValidator(_at_least_one)] = 1

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable form.

        Returns
        -------
        dict
        """
        return self.model_dump(mode="json")
