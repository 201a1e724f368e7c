"""scara-pin: robust control of robot manipulators in contact, on Pinocchio dynamics.

This package is the core: robot models (:class:`RobotModel`), the plant with set-valued
Coulomb friction, unilateral springs and disturbances (:class:`Plant`), the controller
protocol (:mod:`scara_pin.control`), the time-stepping integrator (:func:`simulate`) and
its results (:class:`SimResult`).  Above it, and never imported by it:

* :mod:`scara_pin.controllers`: the control laws (they import the core only);
* :mod:`scara_pin.viz`: figures and the meshcat replay (they read results and models);
* :mod:`scara_pin.app`: scenarios, runner, sweeps, metrics and the command line, the one
  layer that wires the others.
"""

from __future__ import annotations

import importlib.abc as _abc
import importlib.util as _util
import sys as _sys
from pathlib import Path as _Path

from scara_pin.control import Controller, Law, LawSession, LawState
from scara_pin.errors import (
    MetadataError,
    ModelError,
    OverrideError,
    ResourceError,
    ScaraPinError,
    ScenarioError,
    ShapeError,
    SimulationDiverged,
    SolverError,
    StepSizeError,
    URDFError,
)
from scara_pin.model import STANDARD_GRAVITY, RobotModel
from scara_pin.model.robots import example_robot_data_dir, example_robot_names, scara_urdf_path
from scara_pin.plant import (
    BoundedNoise,
    Constant,
    CoulombFriction,
    FrameContact,
    Plant,
    Signal,
    Sinusoid,
    UnilateralSpring,
)
from scara_pin.results import RobotInfo, RunMetadata, SimResult
from scara_pin.simulate import ZeroController, control_ratio, simulate
from scara_pin.solvers.setvalued import solve_norm, solve_sgn, solve_sgn_1d

__version__ = "0.1.0"

__all__ = [
    "STANDARD_GRAVITY",
    "BoundedNoise",
    "Constant",
    "Controller",
    "CoulombFriction",
    "FrameContact",
    "Law",
    "LawSession",
    "LawState",
    "MetadataError",
    "ModelError",
    "OverrideError",
    "Plant",
    "ResourceError",
    "RobotInfo",
    "RobotModel",
    "RunMetadata",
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


class _SourceTreeFinder(_abc.MetaPathFinder):
    """Finds ``scara_pin.controllers`` and ``scara_pin.viz`` in a source checkout.

    The laws and the visualisation live in the top-level folders ``controllers/`` and
    ``viz/`` of the source tree (the project's layout); the wheel installs them as
    ``scara_pin/controllers`` and ``scara_pin/viz`` (pyproject.toml), so an installed
    distribution adds no generic top-level module.  In a checkout or an editable install
    this finder maps exactly those two names to the folders, so that the import names are
    the same in both cases.  It imports nothing itself.
    """

    def __init__(self, packages: dict[str, _Path]) -> None:
        self.packages = packages

    def find_spec(self, fullname, path=None, target=None):
        init = self.packages.get(fullname)
        if init is None:
            return None
        return _util.spec_from_file_location(
            fullname, init, submodule_search_locations=[str(init.parent)]
        )


def _install_source_tree_finder() -> None:
    here = _Path(__file__).resolve().parent
    pyproject = here.parent / "pyproject.toml"  # only in scara-pin's own source tree
    if not (pyproject.is_file() and 'name = "scara-pin"' in pyproject.read_text("utf-8")):
        return
    packages = {
        f"{__name__}.{sub}": here.parent / sub / "__init__.py"
        for sub in ("controllers", "viz")
        if not (here / sub).is_dir() and (here.parent / sub / "__init__.py").is_file()
    }
    if packages and not any(isinstance(f, _SourceTreeFinder) for f in _sys.meta_path):
        _sys.meta_path.append(_SourceTreeFinder(packages))


_install_source_tree_finder()
