"""A configuration vector's layout: the joint kinds, and joint positions to and from ``q``.

Joints have one degree of freedom each: revolute, prismatic or continuous (a revolute
joint without limits).  Pinocchio stores a continuous joint's angle as its cosine and sine,
so the configuration ``q`` (size nq) is longer than the velocity (size nv) when the robot
has one.  :func:`configuration_layout` says where each joint sits in ``q``;
:func:`positions_from_configuration` and :func:`configuration_from_positions` convert,
unchecked, for hot loops (:meth:`scara_pin.RobotModel.joint_positions` and
:meth:`scara_pin.RobotModel.configuration` are their checked forms).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from scara_pin.errors import ModelError

__all__ = [
    "JOINT_KINDS",
    "configuration_from_positions",
    "configuration_layout",
    "joint_kind",
    "positions_from_configuration",
    "wrap_to_pi",
]

#: The joint kinds a :class:`RobotModel` accepts, one degree of freedom each (a continuous
#: joint is a revolute joint without limits, stored by Pinocchio as cosine and sine).
JOINT_KINDS = ("revolute", "prismatic", "continuous")

# Pinocchio's names of the joints that are refused, as a URDF or a reader says them
_REFUSED_KINDS = {
    "FreeFlyer": "floating (free-flyer)",
    "Planar": "planar",
    "Spherical": "spherical",
    "SphericalZYX": "spherical",
    "Translation": "translation",
    "Universal": "universal",
    "Composite": "composite",
}


def joint_kind(name: str, joint: Any) -> str:
    """The kind of one Pinocchio joint, or a ModelError naming it and what is supported.

    Parameters
    ----------
    name : str
        The joint's name (for the message).
    joint : pinocchio.JointModel
        The joint, as ``pinocchio.Model.joints`` holds it.

    Returns
    -------
    str
        One of :data:`JOINT_KINDS`.

    Raises
    ------
    ModelError
        If the joint is not one of the supported kinds (a free-flyer, a spherical joint...).
    """
    short = joint.shortname().removeprefix("JointModel")
    nq, nv = int(joint.nq), int(joint.nv)
    if nv == 1 and nq == 2 and (short.startswith("RUB") or "RevoluteUnbounded" in short):
        return "continuous"
    if nv == 1 and nq == 1:
        if short in ("RX", "RY", "RZ", "RevoluteUnaligned"):
            return "revolute"
        if short in ("PX", "PY", "PZ", "PrismaticUnaligned"):
            return "prismatic"
    kind = _REFUSED_KINDS.get(short, short)
    dof = "degree" if nv == 1 else "degrees"
    raise ModelError(
        f"joint {name!r} is a {kind} joint ({nv} {dof} of freedom); expected one of the "
        f"supported kinds {', '.join(JOINT_KINDS)} (one degree of freedom each)"
    )


def configuration_layout(kinds: Iterable[str]) -> tuple[np.ndarray, np.ndarray, int]:
    """Where each joint's position sits in a configuration vector, from the joint kinds.

    Joints are stacked in order: one entry for a revolute or prismatic joint, two (cosine,
    sine) for a continuous one (Pinocchio's layout).

    Parameters
    ----------
    kinds : iterable of str
        The kind of each joint (:data:`JOINT_KINDS`), in the joint order.

    Returns
    -------
    first : numpy.ndarray of int, shape (nv,)
        Index in the configuration of each joint's first entry.
    continuous : numpy.ndarray of bool, shape (nv,)
        Which joints are continuous.
    nq : int
        Size of the configuration.
    """
    kinds = list(kinds)
    for i, kind in enumerate(kinds):
        if kind not in JOINT_KINDS:
            raise ModelError(f"joint kind [{i}] is {kind!r}; expected one of {list(JOINT_KINDS)}")
    continuous = np.array([k == "continuous" for k in kinds], dtype=bool)
    width = np.where(continuous, 2, 1)
    first = np.concatenate(([0], np.cumsum(width)[:-1])).astype(int) if kinds else np.zeros(
        0, dtype=int)
    return first, continuous, int(width.sum())


def positions_from_configuration(
    q: np.ndarray, first: np.ndarray, continuous: np.ndarray
) -> np.ndarray:
    """Joint positions from configurations, unchecked (for hot loops).

    Parameters
    ----------
    q : numpy.ndarray, shape (..., nq)
        Configurations (one per row for a 2-D array).
    first : numpy.ndarray of int, shape (n,)
        Configuration index of each wanted joint's first entry
        (:attr:`RobotModel.configuration_indices`, or a selection of it).
    continuous : numpy.ndarray of bool, shape (n,)
        Which of them are continuous (:attr:`RobotModel.continuous_joints`).

    Returns
    -------
    numpy.ndarray, shape (..., n)
        A new array: ``q`` at ``first``, and ``atan2(sin, cos)`` in (-pi, pi] for the
        continuous joints.
    """
    out = q[..., first]
    if continuous.any():
        c = first[continuous]
        out[..., continuous] = np.arctan2(q[..., c + 1], q[..., c])
    return out


def configuration_from_positions(
    positions: np.ndarray, first: np.ndarray, continuous: np.ndarray, nq: int
) -> np.ndarray:
    """Configurations from the positions of every joint, unchecked (for hot loops).

    Parameters
    ----------
    positions : numpy.ndarray, shape (..., nv)
        Joint positions, in the joint order.
    first : numpy.ndarray of int, shape (nv,)
        Configuration index of each joint's first entry.
    continuous : numpy.ndarray of bool, shape (nv,)
        Which joints are continuous.
    nq : int
        Size of the configuration.

    Returns
    -------
    numpy.ndarray, shape (..., nq)
        A new array: the positions, and ``cos``, ``sin`` of the continuous joints' angles.
    """
    positions = np.asarray(positions, dtype=float)
    out = np.empty((*positions.shape[:-1], nq))
    out[..., first] = positions
    if continuous.any():
        c = first[continuous]
        angle = positions[..., continuous]
        out[..., c] = np.cos(angle)
        out[..., c + 1] = np.sin(angle)
    return out


def wrap_to_pi(x: Any) -> np.ndarray:
    """Angles wrapped to (-pi, pi].

    Parameters
    ----------
    x : array_like
        Angles [rad].

    Returns
    -------
    numpy.ndarray
        ``x + 2 k pi`` in (-pi, pi], elementwise.
    """
    r = np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)
    return np.where(r <= -np.pi, r + 2.0 * np.pi, r)  # mod may round up to 2 pi
