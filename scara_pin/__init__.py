"""scara-pin: robust control of robot manipulators in contact, on Pinocchio dynamics.

The library layer: robot models (:class:`RobotModel`), the plant with set-valued Coulomb
friction, unilateral springs and disturbances (:class:`Plant`), the time-stepping
integrator (:func:`simulate`) and its results (:class:`SimResult`).
"""

from __future__ import annotations

from .errors import (
    ModelError,
    OverrideError,
    ScaraPinError,
    ScenarioError,
    ShapeError,
    SimulationDiverged,
    SolverError,
    StepSizeError,
    URDFError,
)
from .model import (
    STANDARD_GRAVITY,
    RobotModel,
    example_robot_data_dir,
    example_robot_names,
    scara_urdf_path,
)

__version__ = "0.1.0"

__all__ = [
    "STANDARD_GRAVITY",
    "ModelError",
    "OverrideError",
    "RobotModel",
    "ScaraPinError",
    "ScenarioError",
    "ShapeError",
    "SimulationDiverged",
    "SolverError",
    "StepSizeError",
    "URDFError",
    "__version__",
    "example_robot_data_dir",
    "example_robot_names",
    "scara_urdf_path",
]
