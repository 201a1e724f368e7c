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
from .plant import (
    BoundedNoise,
    Constant,
    CoulombFriction,
    Plant,
    Signal,
    Sinusoid,
    UnilateralSpring,
)
from .results import SimResult
from .setvalued import solve_norm, solve_sgn, solve_sgn_1d
from .simulate import Controller, ZeroController, control_ratio, simulate

__version__ = "0.1.0"

__all__ = [
    "STANDARD_GRAVITY",
    "BoundedNoise",
    "Constant",
    "Controller",
    "CoulombFriction",
    "ModelError",
    "OverrideError",
    "Plant",
    "RobotModel",
    "ScaraPinError",
    "ScenarioError",
    "ShapeError",
    "Signal",
    "SimResult",
    "SimulationDiverged",
    "Sinusoid",
    "SolverError",
    "StepSizeError",
    "URDFError",
    "UnilateralSpring",
    "ZeroController",
    "__version__",
    "control_ratio",
    "example_robot_data_dir",
    "example_robot_names",
    "scara_urdf_path",
    "simulate",
    "solve_norm",
    "solve_sgn",
    "solve_sgn_1d",
]
