"""The plant: a robot model plus what Pinocchio does not model (friction, contacts,
disturbances), and its step."""

from __future__ import annotations

from .plant import (
    BoundedNoise,
    Constant,
    CoulombFriction,
    FrameContact,
    Plant,
    Signal,
    Sinusoid,
    UnilateralSpring,
)

__all__ = [
    "BoundedNoise",
    "Constant",
    "CoulombFriction",
    "FrameContact",
    "Plant",
    "Signal",
    "Sinusoid",
    "UnilateralSpring",
]
