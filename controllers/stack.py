r"""Several joint-space laws on disjoint joint groups, as one law with one RNEA."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import Law, LawState, LoweredController
from scara_pin.engines.reference import ReferenceController
from scara_pin.errors import ModelError

from .base import JointLaw

__all__ = ["Stack"]


class Stack(Law):
    """Several joint-space laws on disjoint joint groups, as one law.

    The laws' desired accelerations are gathered into one acceleration vector and one
    RNEA gives ``M a + C q̇ + g`` for all their joints at once, so the inertial coupling
    between the groups (``M_JR a_R``) is compensated too; each law then adds its own
    switching and feed-forward terms on its joints (their kernels' ``extra``).  Joints of
    no law get zero torque.

    The stack holds no state of its own: a run's state is the tuple of its laws' states,
    so the same law can be part of several stacks and runs.  Log channels of shape
    ``(nv,)`` are per joint and shared (each law writes its joints, NaN where no law
    does); other channels (``f_des``) are concatenated over the laws that declare them,
    in the stack's order.

    Parameters
    ----------
    controllers : sequence of JointLaw
        Laws of this package (tracker, force law, PD), all on the same model, with
        disjoint joints and compatible periods.
    """

    def __init__(self, controllers: Sequence[JointLaw]) -> None:
        controllers = tuple(controllers)
        if not controllers:
            raise ModelError("Stack needs at least one controller")
        for i, c in enumerate(controllers):
            if not isinstance(c, JointLaw):
                raise ModelError(
                    f"Stack: controllers[{i}] is a {type(c).__name__}; expected a joint-space "
                    "law of scara_pin.controllers (SlidingModeTracker, "
                    "IntegralSlidingModeForce, ComputedTorquePD)"
                )
        model = controllers[0].model
        seen: dict[int, str] = {}
        for c in controllers:
            if c.model is not model:
                raise ModelError("Stack: the controllers must share one RobotModel")
            for i, name in zip(c.joint_idx, c.joint_names, strict=True):
                if int(i) in seen:
                    raise ModelError(
                        f"Stack: joint '{name}' is controlled by both {seen[int(i)]} and "
                        f"{type(c).__name__}; expected disjoint joint groups"
                    )
                seen[int(i)] = type(c).__name__
        periods = {c.period for c in controllers if c.period is not None}
        if len(periods) > 1:
            raise ModelError(
                f"Stack: the laws are built for different periods {sorted(periods)}; "
                "expected one (or none, to take the run's)"
            )
        self.controllers = controllers
        self.model = model
        self.nq = model.nq
        self.nv = model.nv
        self.period = periods.pop() if periods else None
        self.needs_period = any(c.needs_period for c in controllers)
        self.joint_idx = np.array(sorted(seen), dtype=int)
        self.joint_names = tuple(model.joint_names[i] for i in self.joint_idx)
        self.tracked_joints = tuple(n for c in controllers for n in c.tracked_joints)
        self.switching_gains = {k: v for c in controllers for k, v in c.switching_gains.items()}
        shapes: dict[str, tuple[int, ...]] = {}
        self._slices: list[dict[str, slice]] = []  # where each law's stacked channels go
        for c in controllers:
            mine = {}
            for name, shape in c.log_shapes.items():
                if tuple(shape) == (self.nv,):
                    if shapes.setdefault(name, (self.nv,)) != (self.nv,):
                        raise ModelError(f"Stack: log channel '{name}' has two shapes")
                    continue
                if len(shape) != 1:
                    raise ModelError(
                        f"Stack: log channel '{name}' of {type(c).__name__} has shape "
                        f"{shape}; expected (nv,) or a 1-D shape to concatenate"
                    )
                start = shapes.get(name, (0,))[0]
                shapes[name] = (start + shape[0],)
                mine[name] = slice(start, start + shape[0])
            self._slices.append(mine)
        self.log_shapes = shapes

    def initial_state(self, period: float) -> LawState:
        """The laws' fresh states, and this run's workspace.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
            With ``state.children``, one state per law.
        """
        state = LawState(period)
        state.children = tuple(c.initial_state(period) for c in self.controllers)
        state.runner = None  # the reference engine's controller, made at the first sample
        return state

    def output(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
               log: dict) -> np.ndarray:
        """The laws' kernels at one sample, assembled with one RNEA (reference engine).

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        numpy.ndarray, shape (nv,)
        """
        runner = state.runner
        if runner is None or runner[1] is not log:
            runner = state.runner = (ReferenceController(
                self.lower(), state.period, tuple(cs.flat for cs in state.children), log), log)
        return runner[0](t, q, v)

    def lower(self) -> LoweredController:
        """The stack as a controller of both engines: its laws' kernels, in order.

        Returns
        -------
        LoweredController
        """
        views = []
        for c, mine in zip(self.controllers, self._slices, strict=True):
            views.append({name: ((mine[name].start, mine[name].stop) if name in mine
                                 else (0, int(np.prod(shape))))
                          for name, shape in c.log_shapes.items()})
        return LoweredController(self.model, tuple(c.lower_law() for c in self.controllers),
                                 dict(self.log_shapes), tuple(views))

    def describe(self) -> list[dict[str, Any]]:
        """Descriptions of the stacked laws.

        Returns
        -------
        list of dict
        """
        return [c.describe() for c in self.controllers]
