"""Control laws for any :class:`scara_pin.RobotModel`.

They follow the controller protocol of :mod:`scara_pin.control` (declared state, logs and
period) and know the model interface (M(q), C(q, v) v + g(q) by RNEA), never the
integrator.  They import the core only.
"""

from __future__ import annotations

if __name__ != "scara_pin.controllers":  # the folder is installed as scara_pin/controllers
    raise ImportError(
        "scara-pin's control laws are the package 'scara_pin.controllers'; import them as "
        "'from scara_pin.controllers import ...', not as a top-level 'controllers'"
    )

from .base import JointLaw, gains, selector
from .conditions import (
    Check,
    SlidingReport,
    check_sliding_conditions,
    super_twisting_bound,
    super_twisting_margins,
)
from .force import IntegralSlidingModeForce
from .hybrid import HybridForceMotion
from .pd import ComputedTorquePD
from .sliding import DISCRETIZATIONS, SWITCHINGS, SlidingLaw
from .stack import Stack
from .super_twisting import (
    ST_DISCRETIZATIONS,
    SuperTwistingForce,
    SuperTwistingLaw,
    SuperTwistingTracker,
)
from .task import ORIENTATIONS, TaskSingularityError
from .task_force import TaskSpaceForce
from .task_path import TaskPath
from .tracker import SlidingModeTracker
from .trajectory import Trajectory
from .twisting import TwistingTracker

__all__ = [
    "DISCRETIZATIONS",
    "ORIENTATIONS",
    "ST_DISCRETIZATIONS",
    "SWITCHINGS",
    "Check",
    "ComputedTorquePD",
    "HybridForceMotion",
    "IntegralSlidingModeForce",
    "JointLaw",
    "SlidingLaw",
    "SlidingModeTracker",
    "SlidingReport",
    "Stack",
    "SuperTwistingForce",
    "SuperTwistingLaw",
    "SuperTwistingTracker",
    "TaskPath",
    "TaskSingularityError",
    "TaskSpaceForce",
    "Trajectory",
    "TwistingTracker",
    "check_sliding_conditions",
    "gains",
    "selector",
    "super_twisting_bound",
    "super_twisting_margins",
]
