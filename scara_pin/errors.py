"""Exceptions of scara-pin.

Every error the library raises on bad input is a :class:`ScaraPinError`; the command line
turns each into one line on stderr and exit status 2.
"""

from __future__ import annotations

__all__ = [
    "MetadataError",
    "ModelError",
    "OverrideError",
    "ResourceError",
    "ScaraPinError",
    "ScenarioError",
    "ShapeError",
    "SimulationDiverged",
    "SolverError",
    "StepSizeError",
    "URDFError",
]


class ScaraPinError(Exception):
    """Base class of every error raised by scara-pin on bad input or failed work."""


class URDFError(ScaraPinError, ValueError):
    """A URDF that cannot be read: missing file, malformed XML, or a model Pinocchio rejects."""


class ModelError(ScaraPinError, ValueError):
    """A robot description that is readable but physically invalid (mass, inertia)."""


class OverrideError(ScaraPinError, KeyError):
    """A parameter override that names an unknown link, joint or field, or a bad value."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class ShapeError(ScaraPinError, ValueError):
    """An array argument of the wrong shape or with non-finite entries."""


class StepSizeError(ScaraPinError, ValueError):
    """A time step or control period that is refused (unstable, inaccurate, or not a multiple)."""


class SolverError(ScaraPinError, RuntimeError):
    """The set-valued solver did not reach its optimality conditions."""


class ScenarioError(ScaraPinError, ValueError):
    """A scenario file or value that does not validate."""


class ResourceError(ScaraPinError, MemoryError):
    """Work refused before it starts because it would need more memory than allowed.

    Parameters
    ----------
    message : str
        What would be needed and the limit.
    needed, limit : float
        Bytes the work would hold, and the limit.
    steps : int, optional
        Time steps the work would take.

    Attributes
    ----------
    needed, limit : float
    steps : int or None
    """

    def __init__(self, message: str, *, needed: float, limit: float,
                 steps: int | None = None) -> None:
        super().__init__(message)
        self.needed = needed
        self.limit = limit
        self.steps = steps


class MetadataError(ScaraPinError, ValueError):
    """Run metadata that cannot be read: a missing or mistyped field of a result file."""


class SimulationDiverged(ScaraPinError, RuntimeError):
    """The simulated state became non-finite or left the joint limits by far.

    Parameters
    ----------
    message : str
        What happened, naming the time and the joint.
    time, joint, result
        Stored as the attributes below.

    Attributes
    ----------
    time : float
        Simulation time at which the divergence was detected.
    joint : str
        Name of the first offending joint.
    result : SimResult or None
        The partial result up to and including the last finite state.
    """

    def __init__(self, message: str, *, time: float, joint: str, result=None) -> None:
        super().__init__(message)
        self.time = time
        self.joint = joint
        self.result = result
