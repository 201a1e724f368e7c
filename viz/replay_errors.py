"""The error of the replay: a result, model or option that cannot be replayed."""

from __future__ import annotations

from scara_pin.errors import ScaraPinError

__all__ = ["ReplayError"]


class ReplayError(ScaraPinError, ValueError):
    """A result, model or option that cannot be replayed (the message names it)."""
