"""The errors of the replay: a result, model or option that cannot be replayed, and a meshcat
server (the live viewer) that fails."""

from __future__ import annotations

from scara_pin.errors import ScaraPinError

__all__ = ["MeshcatServerError", "ReplayError"]


class ReplayError(ScaraPinError, ValueError):
    """A result, model or option that cannot be replayed (the message names it)."""


class MeshcatServerError(ScaraPinError, RuntimeError):
    """The meshcat server could not start, or stopped answering."""
