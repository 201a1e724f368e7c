"""Robot models: Pinocchio from a URDF (with parameter overrides), named robots, the
dynamics helpers every consumer calls with its own workspace, and frame geometry.

* :mod:`~scara_pin.model.robot`: :class:`RobotModel` (one ``pinocchio.Model`` and its
  joint kinds);
* :mod:`~scara_pin.model.configuration`: the configuration's layout, joint positions to
  and from ``q``;
* :mod:`~scara_pin.model.robots`: where the SCARA's and example-robot-data's URDFs are;
* :mod:`~scara_pin.model.urdf_overrides`: URDF parameters swapped with yourdfpy;
* :mod:`~scara_pin.model.dynamics`: M(q), C q̇ + g, RNEA, ABA and M⁻¹ from Pinocchio;
* :mod:`~scara_pin.model.frames`: points of frames, contact planes, their Jacobians.
"""

from __future__ import annotations

from .configuration import (
    JOINT_KINDS,
    configuration_from_positions,
    configuration_layout,
    positions_from_configuration,
    wrap_to_pi,
)
from .robot import STANDARD_GRAVITY, RobotModel

__all__ = [
    "JOINT_KINDS",
    "STANDARD_GRAVITY",
    "RobotModel",
    "configuration_from_positions",
    "configuration_layout",
    "positions_from_configuration",
    "wrap_to_pi",
]
