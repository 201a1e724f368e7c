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
from typing import TYPE_CHECKING as _TYPE_CHECKING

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

if _TYPE_CHECKING:  # the names below are imported on first use (see __getattr__)
    from scara_pin.control import Controller, Law, LawSession, LawState
    from scara_pin.model import STANDARD_GRAVITY, RobotModel
    from scara_pin.model.robots import (
        example_robot_data_dir,
        example_robot_names,
        scara_urdf_path,
    )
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


# Where each public name lives: importing ``scara_pin`` (or ``scara_pin.errors``, or the
# command line for ``--version``) loads none of numpy, Pinocchio or numba; a name is
# imported from its module the first time it is used.
_LAZY = {
    **dict.fromkeys(("Controller", "Law", "LawSession", "LawState"), "scara_pin.control"),
    **dict.fromkeys(("STANDARD_GRAVITY", "RobotModel"), "scara_pin.model"),
    **dict.fromkeys(("example_robot_data_dir", "example_robot_names", "scara_urdf_path"),
                    "scara_pin.model.robots"),
    **dict.fromkeys(("BoundedNoise", "Constant", "CoulombFriction", "FrameContact", "Plant",
                     "Signal", "Sinusoid", "UnilateralSpring"), "scara_pin.plant"),
    **dict.fromkeys(("RobotInfo", "RunMetadata", "SimResult"), "scara_pin.results"),
    **dict.fromkeys(("ZeroController", "control_ratio", "simulate"), "scara_pin.simulate"),
    **dict.fromkeys(("solve_norm", "solve_sgn", "solve_sgn_1d"),
                    "scara_pin.solvers.setvalued"),
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once: later look-ups do not come here
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _Package(_sys.modules[__name__].__class__):
    """This package's module type: ``scara_pin.simulate`` stays the function.

    The function :func:`simulate` and the module that defines it share a name.  When the
    module is first imported (by whoever imports it first), the import system sets the
    package's attribute to the module; the function is kept there instead, as when the
    package imported everything up front.  ``sys.modules["scara_pin.simulate"]`` and
    ``from scara_pin.simulate import ...`` are the module, as always.
    """

    def __setattr__(self, name: str, value) -> None:
        if name == "simulate" and isinstance(value, type(_sys)):
            value = value.simulate
        super().__setattr__(name, value)


_sys.modules[__name__].__class__ = _Package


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
