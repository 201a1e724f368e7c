"""The plant: a robot model plus what Pinocchio does not model, and its step.

* :mod:`~scara_pin.plant.plant`: :class:`Plant` (its exact friction step) and
  :class:`CoulombFriction`;
* :mod:`~scara_pin.plant.contacts`: joint springs and frame contacts, and the kernels of
  their forces;
* :mod:`~scara_pin.plant.signals`: the disturbance signals and their kernel.
"""

from __future__ import annotations

from .contacts import FrameContact, UnilateralSpring
from .plant import CoulombFriction, Plant
from .signals import BoundedNoise, Constant, Signal, Sinusoid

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
