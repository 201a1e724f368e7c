"""Unilateral contacts of a plant: a spring on a joint, a frame point against a plane,
and the kernels of their forces (the reference plant and the compiled loop call them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from scara_pin.errors import ModelError
from scara_pin.jit import current, inline_jit
from scara_pin.model.frames import ContactPlane, offset_vector

__all__ = ["Contact", "FrameContact", "UnilateralSpring", "frame_contact_force",
           "spring_force"]

@inline_jit
def spring_force(k, d0, d):  # pragma: no cover - compiled
    """A joint spring's force (eq. 4): ``k (d - d0)`` for ``d >= d0``, else 0."""
    return k * (d - d0) if d >= d0 else 0.0


@inline_jit
def frame_contact_force(k, c, depth, rate):  # pragma: no cover - compiled
    """A frame contact's normal force: ``max(0, k delta - c n.J_p v)`` inside, else 0.

    ``rate`` is ``n . J_p v`` (minus the penetration rate).
    """
    if depth <= 0.0:
        return 0.0
    f = k * depth
    if c > 0.0:
        f = max(0.0, f - c * rate)
    return f


@dataclass(frozen=True)
class UnilateralSpring:
    """A one-sided spring on a joint (eq. 4): ``f_c = k (d - d0)`` for ``d >= d0``, else 0.

    The force acts against the joint (it pushes ``d`` back below ``d0``).

    Parameters
    ----------
    joint : str
        The joint, e.g. ``"d1"``.
    k : float
        Stiffness [N/m or N m/rad], > 0.
    d0 : float
        Joint position at which the spring starts to be compressed.
    """

    joint: str
    k: float
    d0: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.k) and self.k > 0.0):
            raise ModelError(f"UnilateralSpring on '{self.joint}': k={self.k}; expected > 0")
        if not math.isfinite(self.d0):
            raise ModelError(f"UnilateralSpring on '{self.joint}': d0={self.d0}; expected finite")

    def force(self, d: float) -> float:
        """Spring force at joint position ``d`` (eq. 4).

        Parameters
        ----------
        d : float

        Returns
        -------
        float
        """
        return current(spring_force)(self.k, self.d0, float(d))

    def describe(self) -> dict[str, Any]:
        """``{"joint", "k", "d0"}`` (JSON; the run metadata's description of the contact).

        Returns
        -------
        dict
        """
        return {"joint": self.joint, "k": self.k, "d0": self.d0}


@dataclass(frozen=True)
class FrameContact:
    r"""A point of a robot frame against a plane: a unilateral contact in the workspace.

    With the penetration ``delta = n . (p0 - p(q))`` of the point (positive inside the
    surface) and its rate ``delta_dot``, the normal force is

    .. math::  f = \max(0,\ k\,\delta + c\,\dot\delta) \ \text{if}\ \delta > 0,
               \qquad f = 0 \ \text{otherwise},

    (damping only in contact, and never pulling), applied to the robot as the
    generalised force ``J_p(q)^T n f`` (:mod:`scara_pin.model.frames`).

    Parameters
    ----------
    frame : str
        A frame of the URDF (a link or joint name), e.g. ``"tool0"``.
    k : float
        Normal stiffness [N/m], > 0.
    plane_point : array_like, shape (3,)
        A point of the plane [m], world coordinates.
    normal : array_like, shape (3,)
        Outward normal of the plane (into free space); normalised.
    offset : array_like, shape (3,), optional
        The contact point in the frame's coordinates [m] (default its origin).
    damping : float, optional
        Normal damping ``c`` [N s/m], >= 0 (default 0).
    """

    frame: str
    k: float
    plane_point: Any
    normal: Any
    offset: Any = None
    damping: float = 0.0
    plane: ContactPlane = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.frame, str) or not self.frame:
            raise ModelError(f"FrameContact: frame={self.frame!r}; expected a frame name")
        what = f"FrameContact on '{self.frame}'"
        if not (isinstance(self.k, int | float) and math.isfinite(self.k) and self.k > 0.0):
            raise ModelError(f"{what}: k={self.k!r}; expected a stiffness > 0")
        if not (isinstance(self.damping, int | float) and math.isfinite(self.damping)
                and self.damping >= 0.0):
            raise ModelError(f"{what}: damping={self.damping!r}; expected a value >= 0")
        try:
            plane = ContactPlane(self.plane_point, self.normal)
            offset = offset_vector(self.offset)
        except ModelError as exc:
            raise ModelError(f"{what}: {exc}") from None
        offset.flags.writeable = False
        object.__setattr__(self, "plane", plane)
        object.__setattr__(self, "plane_point", plane.point)
        object.__setattr__(self, "normal", plane.normal)
        object.__setattr__(self, "offset", offset)
        object.__setattr__(self, "k", float(self.k))
        object.__setattr__(self, "damping", float(self.damping))

    def describe(self) -> dict[str, Any]:
        """``{"frame", "offset", "plane_point", "normal", "k", "damping"}`` (JSON).

        Returns
        -------
        dict
        """
        return {"frame": self.frame, "offset": self.offset.tolist(),
                "plane_point": self.plane_point.tolist(), "normal": self.normal.tolist(),
                "k": self.k, "damping": self.damping}


Contact = UnilateralSpring | FrameContact
