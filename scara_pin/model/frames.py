r"""Points of robot frames and planes: the geometry of frame contacts and task-space laws.

A *contact point* is a point fixed in a frame of the URDF (a frame name, plus an offset
``r`` in that frame's coordinates).  Its world position and its Jacobian are

.. math::  p = o_f + R_f r, \qquad \dot p = J_p(q)\,\dot q, \quad
           J_p = J_{lin} - [R_f r]_\times J_{ang},

where ``J_lin``, ``J_ang`` are the rows of Pinocchio's frame Jacobian in the
``LOCAL_WORLD_ALIGNED`` convention (:func:`point_kinematics`).

A :class:`ContactPlane` is a point and an outward unit normal ``n``.  The *penetration*
of a point is ``delta = n . (p0 - p)`` (positive inside the surface) and its Jacobian
``J_delta = -n^T J_p``.  A normal force ``f >= 0`` pushes the robot out of the surface:
its generalised force is ``J_p^T n f = -J_delta^T f``.  The tangent basis
(:attr:`ContactPlane.tangents`) is the one every part of the library uses for in-plane
coordinates (paths, figures, metrics).

Every function here takes a Pinocchio model and *the caller's* ``Data`` (no shared
workspace) and checks nothing in its hot path; the constructors check their inputs.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.errors import ModelError

__all__ = [
    "ContactPlane",
    "deepest_reach",
    "frame_id",
    "offset_vector",
    "point_acceleration_bias",
    "point_kinematics",
    "point_position",
    "rotation_error",
]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _vector3(value: Any, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ModelError(f"{what}: expected 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{what}: expected 3 finite numbers, got {np.asarray(value).tolist()}")
    return arr


@dataclass(frozen=True)
class ContactPlane:
    """A plane: a point on it and its outward unit normal (pointing into free space).

    Parameters
    ----------
    point : array_like, shape (3,)
        A point of the plane, in world coordinates [m].
    normal : array_like, shape (3,)
        The outward normal; normalised here.  A zero or non-finite normal is refused.

    Attributes
    ----------
    tangents : numpy.ndarray, shape (2, 3)
        An orthonormal basis ``(t1, t2)`` of the plane with ``t1 x t2 = n``: ``t1`` is the
        world axis least aligned with ``n`` (the first of equals), projected on the plane.
        For ``n = +z`` it is ``(x, y)``.
    """

    point: Any
    normal: Any
    tangents: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        p = _vector3(self.point, "plane point")
        n = _vector3(self.normal, "plane normal")
        length = float(np.linalg.norm(n))
        if not length > 1e-12:
            raise ModelError(f"plane normal {n.tolist()} is zero; expected a nonzero vector")
        n = n / length
        axis = np.zeros(3)
        axis[int(np.argmin(np.abs(n)))] = 1.0
        t1 = axis - (axis @ n) * n
        t1 /= np.linalg.norm(t1)
        t2 = np.cross(n, t1)
        p.flags.writeable = False
        n.flags.writeable = False
        object.__setattr__(self, "point", p)
        object.__setattr__(self, "normal", n)
        basis = np.array([t1, t2])
        basis.flags.writeable = False
        object.__setattr__(self, "tangents", basis)

    def penetration(self, p: np.ndarray) -> float:
        """``n . (p0 - p)``: how deep the point ``p`` is inside the surface (< 0 outside).

        Parameters
        ----------
        p : numpy.ndarray, shape (3,)

        Returns
        -------
        float
        """
        return float(self.normal @ (self.point - p))

    def in_plane(self, p: np.ndarray) -> np.ndarray:
        """Coordinates of ``p``'s projection on the plane in the basis :attr:`tangents`.

        Parameters
        ----------
        p : numpy.ndarray, shape (3,) or (N, 3)

        Returns
        -------
        numpy.ndarray, shape (2,) or (N, 2)
        """
        return (np.asarray(p, dtype=float) - self.point) @ self.tangents.T

    def describe(self) -> dict[str, list[float]]:
        """``{"point", "normal"}`` as lists (JSON).

        Returns
        -------
        dict
        """
        return {"point": self.point.tolist(), "normal": self.normal.tolist()}


def frame_id(pin_model: pin.Model, name: str, what: str = "frame") -> int:
    """The index of a frame of the model, or a ModelError that lists the frames.

    Parameters
    ----------
    pin_model : pinocchio.Model
    name : str
        A frame name of the URDF (links and joints are frames).
    what : str, optional
        What the frame is for, in the message.

    Returns
    -------
    int
    """
    if not isinstance(name, str) or not pin_model.existFrame(name):
        names = [f.name for f in pin_model.frames if f.name != "universe"]
        raise ModelError(f"{what} {name!r} is not a frame of the robot; frames are {names}")
    return int(pin_model.getFrameId(name))


def offset_vector(offset: Sequence[float] | np.ndarray | None) -> np.ndarray:
    """A point offset in a frame: three finite numbers (None: the frame's origin).

    Parameters
    ----------
    offset : array_like, shape (3,), or None

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    return np.zeros(3) if offset is None else _vector3(offset, "frame offset")


def point_position(pin_model: pin.Model, data: pin.Data, q: np.ndarray, fid: int,
                   offset: np.ndarray) -> np.ndarray:
    """World position of the point ``offset`` of frame ``fid`` at configuration ``q``.

    Parameters
    ----------
    pin_model : pinocchio.Model
    data : pinocchio.Data
        The caller's workspace (its kinematics are updated).
    q : numpy.ndarray, shape (nq,)
    fid : int
        Frame index (:func:`frame_id`).
    offset : numpy.ndarray, shape (3,)

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    pin.framesForwardKinematics(pin_model, data, q)
    M = data.oMf[fid]
    return M.translation + M.rotation @ offset


def point_kinematics(pin_model: pin.Model, data: pin.Data, q: np.ndarray, fid: int,
                     offset: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, point Jacobian and angular Jacobian of a frame point.

    Parameters
    ----------
    pin_model : pinocchio.Model
    data : pinocchio.Data
        The caller's workspace (kinematics and Jacobians are updated).
    q : numpy.ndarray, shape (nq,)
    fid : int
    offset : numpy.ndarray, shape (3,)
        The point in the frame's coordinates.

    Returns
    -------
    p : numpy.ndarray, shape (3,)
        World position.
    Jp : numpy.ndarray, shape (3, nv)
        ``dp/dt = Jp v``.
    Jw : numpy.ndarray, shape (3, nv)
        The frame's angular velocity in world axes is ``Jw v``.
    """
    J = pin.computeFrameJacobian(pin_model, data, q, fid, _LWA)
    M = data.oMf[fid]
    r = M.rotation @ offset
    Jw = J[3:]
    Jp = J[:3] - np.cross(r, Jw, axis=0)
    return M.translation + r, Jp, Jw


def point_acceleration_bias(pin_model: pin.Model, data: pin.Data, q: np.ndarray,
                            v: np.ndarray, fid: int,
                            offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Jdot v`` of a frame point and of the frame's rotation: accelerations at zero ``a``.

    The classical (not spatial) acceleration of the point when the joint accelerations
    are zero, ``d/dt(Jp) v``, and the angular one, ``d/dt(Jw) v``.

    Parameters
    ----------
    pin_model : pinocchio.Model
    data : pinocchio.Data
        The caller's workspace (its kinematics are updated to ``(q, v, 0)``).
    q, v : numpy.ndarray
    fid : int
    offset : numpy.ndarray, shape (3,)

    Returns
    -------
    linear : numpy.ndarray, shape (3,)
    angular : numpy.ndarray, shape (3,)
    """
    pin.forwardKinematics(pin_model, data, q, v, np.zeros(pin_model.nv))
    acc = pin.getFrameClassicalAcceleration(pin_model, data, fid, _LWA)
    vel = pin.getFrameVelocity(pin_model, data, fid, _LWA)
    pin.updateFramePlacement(pin_model, data, fid)
    r = data.oMf[fid].rotation @ offset
    w = vel.angular
    alpha = acc.angular
    linear = acc.linear + np.cross(alpha, r) + np.cross(w, np.cross(w, r))
    return linear, alpha.copy()


def rotation_error(R: np.ndarray, R_desired: np.ndarray) -> np.ndarray:
    """``log3(R R_d^T)``: the rotation vector from the desired to the actual orientation.

    In world axes; its time derivative is the angular velocity for small errors.

    Parameters
    ----------
    R, R_desired : numpy.ndarray, shape (3, 3)

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    return pin.log3(R @ R_desired.T)



def deepest_reach(pin_model: pin.Model, fid: int, offset: np.ndarray, plane: ContactPlane,
                  lower: np.ndarray, upper: np.ndarray, samples: int = 2000,
                  seed: int = 0) -> float:
    """The largest penetration of a frame point into a plane over sampled configurations.

    Joint positions are drawn uniformly within ``[lower, upper]`` (infinite bounds are
    taken as ``[-pi, pi]``), seeded.  A negative value means that no sampled configuration
    reached the plane: it is probably out of the robot's workspace.

    Parameters
    ----------
    pin_model : pinocchio.Model
    fid : int
    offset : numpy.ndarray, shape (3,)
    plane : ContactPlane
    lower, upper : numpy.ndarray, shape (nq,)
        Configuration bounds (a model's ``lowerPositionLimit``/``upperPositionLimit``).
    samples : int, optional
    seed : int, optional

    Returns
    -------
    float
        ``max n . (p0 - p(q))`` [m] over the samples (and the neutral configuration).
    """
    lo = np.where(np.isfinite(lower), lower, -np.pi)
    hi = np.where(np.isfinite(upper), upper, np.pi)
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    rng = np.random.default_rng(seed)
    data = pin_model.createData()
    best = plane.penetration(point_position(pin_model, data, pin.neutral(pin_model), fid,
                                            offset))
    for _ in range(samples):
        q = pin.normalize(pin_model, rng.uniform(lo, hi))
        best = max(best, plane.penetration(point_position(pin_model, data, q, fid, offset)))
    return float(best)
