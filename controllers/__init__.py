"""Control laws for any :class:`scara_pin.RobotModel`.

They know the model interface (M(q), C(q, v) v + g(q) by RNEA), never the integrator.
"""

from __future__ import annotations

if __name__ != "scara_pin.controllers":  # the folder is installed as scara_pin/controllers
    raise ImportError(
        "scara-pin's control laws are the package 'scara_pin.controllers'; import them as "
        "'from scara_pin.controllers import ...', not as a top-level 'controllers'"
    )

from .conditions import Check, SlidingReport, check_sliding_conditions
from .sliding import (
    SWITCHINGS,
    ComputedTorquePD,
    IntegralSlidingModeForce,
    SlidingModeTracker,
    Stack,
)
from .trajectory import Trajectory

__all__ = [
    "SWITCHINGS",
    "Check",
    "ComputedTorquePD",
    "IntegralSlidingModeForce",
    "SlidingModeTracker",
    "SlidingReport",
    "Stack",
    "Trajectory",
    "check_sliding_conditions",
]
