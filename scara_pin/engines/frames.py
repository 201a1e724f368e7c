r"""Compiled kinematics of a point fixed in a robot frame, built from a Pinocchio model.

The compiled counterpart of :func:`scara_pin.model.frames.point_kinematics`: the world position
``p`` of a point fixed in a URDF frame and its Jacobians in world axes
(Pinocchio's ``LOCAL_WORLD_ALIGNED`` convention),

.. math::  \dot p = J_p(q)\,v, \qquad \omega_f = J_\omega(q)\,v .

:func:`compile_frame_point` reads the frame (its parent joint, its placement in that
joint, the offset of the point in the frame) into a :class:`FramePoint` of plain arrays;
:func:`point_kinematics_into` is a numba kernel on those arrays and the arrays of a
:class:`~scara_pin.engines.dynamics.CompiledModel`, callable from another compiled loop;
:func:`point_kinematics` is its Python wrapper.

Algorithm
---------
One pass from the root to the frame's parent joint along the frame's *support* (the
joints whose motion moves the frame, :attr:`FramePoint.path`) composes the placements
``oMi = oMparent * jointPlacement * exp(joint motion)`` and stores each joint's world
origin ``o_j`` and world axis ``a_j``. With ``p = oMi (t_f + R_f r)``, the column of joint
``j`` is

* revolute: ``J_w[:, j] = a_j``, ``J_p[:, j] = a_j x (p - o_j)``;
* prismatic: ``J_w[:, j] = 0``, ``J_p[:, j] = a_j``;

every column of a joint off the support is zero. The joint kinds are those of
:mod:`scara_pin.engines.dynamics` (revolute and prismatic, any axis); a model with other
kinds is refused by :func:`~scara_pin.engines.dynamics.compile_model` already.

Cost
----
Measured on one (loaded, two-core) machine, :func:`point_kinematics_into` called from a
compiled loop: 0.24 us (SCARA, ``link3``), 0.36 us (UR5, ``tool0``), 0.41 us (Panda,
``panda_hand_tcp``) per call, against 21-31 us for :func:`scara_pin.model.frames.point_kinematics`
(Pinocchio's ``computeFrameJacobian`` from Python); the sines and cosines are about half of
it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from scara_pin.engines.compiled_model import REVOLUTE, CompiledModel
from scara_pin.engines.dynamics import _J_IQ, _J_IV, _J_KIND, _R_AXIS, _R_ROT, _R_TRANS, _inline
from scara_pin.errors import ModelError, ShapeError
from scara_pin.jit import jit
from scara_pin.model.frames import frame_id, offset_vector

__all__ = [
    "FREAL_SIZE",
    "WS_COLS",
    "FramePoint",
    "compile_frame_point",
    "point_kinematics",
    "point_kinematics_into",
    "point_position",
    "point_position_into",
]

# freal layout
_F_POINT = 0  # 3: the point in the parent joint's frame, t_f + R_f r
_F_ROT = 3  # 9: the frame's rotation in the parent joint's frame, R_f, row-major
FREAL_SIZE = 12
"""Entries of ``FramePoint.freal``: the point in the parent joint's frame (3), then the
frame's rotation in that frame (9, row-major; read by
:func:`scara_pin.compiled_task_kinematics.point_task_kinematics_into`)."""

# workspace columns, one row per joint of the support
_WS_O = 0  # 3: world origin of the joint
_WS_A = 3  # 3: world axis of the joint
WS_COLS = 6
"""Columns of a :func:`point_kinematics_into` workspace: joint origin (3), joint axis (3),
both in world coordinates."""


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class FramePoint:
    """A point fixed in a frame of the robot, as the plain arrays of the kernels.

    Arrays are read-only.

    Attributes
    ----------
    frame_name : str
        The URDF frame (link or joint) the point is fixed in.
    frame_id : int
        Its index in ``pinocchio.Model.frames``.
    parent_joint : int
        The frame's parent joint (``Frame.parentJoint``; 0 for a frame of the fixed base).
    placement_rotation : ndarray, shape (3, 3)
        ``Frame.placement.rotation``: the frame in its parent joint's frame.
    placement_translation : ndarray, shape (3,)
        ``Frame.placement.translation``.
    offset : ndarray, shape (3,)
        The point in the frame's coordinates [m].
    path : ndarray of int64, shape (k,)
        Kernel input: the frame's support, the joints from the root to ``parent_joint``
        (both included; empty for a frame of the fixed base), in that order.
    freal : ndarray, shape (FREAL_SIZE,)
        Kernel input: the point in the parent joint's frame,
        ``placement_translation + placement_rotation @ offset`` (entries 0-2), then
        ``placement_rotation`` row-major (entries 3-11).
    """

    frame_name: str
    frame_id: int
    parent_joint: int
    placement_rotation: np.ndarray
    placement_translation: np.ndarray
    offset: np.ndarray
    path: np.ndarray
    freal: np.ndarray

    @property
    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The kernels' frame-point arguments ``(path, freal)``."""
        return (self.path, self.freal)

    def workspace(self) -> np.ndarray:
        """A new zeroed workspace for :func:`point_kinematics_into`.

        Returns
        -------
        ndarray, shape ``(max(1, len(path)), WS_COLS)``
        """
        return np.zeros((max(1, int(self.path.shape[0])), WS_COLS))


def compile_frame_point(pin_model: pin.Model, cm: CompiledModel, frame_name: str,
                        offset: Any = None) -> FramePoint:
    """Read a point fixed in a frame of a Pinocchio model into a :class:`FramePoint`.

    Parameters
    ----------
    pin_model : pinocchio.Model
        The model ``cm`` was compiled from.
    cm : CompiledModel
        ``compile_model(pin_model)``.
    frame_name : str
        A frame of the URDF (links and joints are frames).
    offset : array_like, shape (3,), optional
        The point in the frame's coordinates [m]; None (default) is the frame's origin.

    Returns
    -------
    FramePoint
        A snapshot: later changes of ``pin_model`` are not seen.

    Raises
    ------
    ModelError
        ``frame_name`` is not a frame of the model (the message lists the frames), the
        offset is not three finite numbers, or ``cm`` was not compiled from a model with
        the joints of ``pin_model``.
    """
    fid = frame_id(pin_model, frame_name)
    r = offset_vector(offset)
    names = tuple(str(n) for n in pin_model.names)
    if cm.njoints != pin_model.njoints or cm.joint_names != names:
        raise ModelError(
            f"compiled model '{cm.name}' (joints {list(cm.joint_names[1:])}) was not compiled "
            f"from model '{pin_model.name}' (joints {list(names[1:])})"
        )
    frame = pin_model.frames[fid]
    parent = int(frame.parentJoint)
    path = []
    j = parent
    while j > 0:
        path.append(j)
        j = int(cm.parents[j])
    path.reverse()
    rot = np.array(frame.placement.rotation, dtype=float)
    trans = np.array(frame.placement.translation, dtype=float).reshape(3)
    freal = np.zeros(FREAL_SIZE)
    freal[_F_POINT:_F_POINT + 3] = trans + rot @ r
    freal[_F_ROT:_F_ROT + 9] = rot.reshape(9)
    return FramePoint(
        frame_name=str(frame_name),
        frame_id=int(fid),
        parent_joint=parent,
        placement_rotation=_frozen(rot),
        placement_translation=_frozen(trans),
        offset=_frozen(r.copy()),
        path=_frozen(np.array(path, dtype=np.int64)),
        freal=_frozen(freal),
    )


# ---------------------------------------------------------------------------- kernels
@_inline
def _support_pass(jint, jreal, path, freal, q, p_out, ws):  # pragma: no cover - compiled
    """World origin and axis of every joint of the support into ws, the point into p_out.

    Returns the world rotation of the last joint of the support (row-major, 9 floats;
    the identity for a frame of the fixed base).
    """
    # running placement oMi = (R, t), starting at the universe
    r00, r01, r02 = 1.0, 0.0, 0.0
    r10, r11, r12 = 0.0, 1.0, 0.0
    r20, r21, r22 = 0.0, 0.0, 1.0
    t0, t1, t2 = 0.0, 0.0, 0.0
    for k in range(path.shape[0]):
        i = path[k]
        # oMi <- oMi * jointPlacement[i]
        p00 = jreal[i, _R_ROT]
        p01 = jreal[i, _R_ROT + 1]
        p02 = jreal[i, _R_ROT + 2]
        p10 = jreal[i, _R_ROT + 3]
        p11 = jreal[i, _R_ROT + 4]
        p12 = jreal[i, _R_ROT + 5]
        p20 = jreal[i, _R_ROT + 6]
        p21 = jreal[i, _R_ROT + 7]
        p22 = jreal[i, _R_ROT + 8]
        x0 = jreal[i, _R_TRANS]
        x1 = jreal[i, _R_TRANS + 1]
        x2 = jreal[i, _R_TRANS + 2]
        n0 = r00 * x0 + r01 * x1 + r02 * x2 + t0
        n1 = r10 * x0 + r11 * x1 + r12 * x2 + t1
        n2 = r20 * x0 + r21 * x1 + r22 * x2 + t2
        t0, t1, t2 = n0, n1, n2
        a00 = r00 * p00 + r01 * p10 + r02 * p20
        a01 = r00 * p01 + r01 * p11 + r02 * p21
        a02 = r00 * p02 + r01 * p12 + r02 * p22
        a10 = r10 * p00 + r11 * p10 + r12 * p20
        a11 = r10 * p01 + r11 * p11 + r12 * p21
        a12 = r10 * p02 + r11 * p12 + r12 * p22
        a20 = r20 * p00 + r21 * p10 + r22 * p20
        a21 = r20 * p01 + r21 * p11 + r22 * p21
        a22 = r20 * p02 + r21 * p12 + r22 * p22
        ax0 = jreal[i, _R_AXIS]
        ax1 = jreal[i, _R_AXIS + 1]
        ax2 = jreal[i, _R_AXIS + 2]
        # world axis: the joint's motion keeps its axis fixed, so it is R_placed a
        w0 = a00 * ax0 + a01 * ax1 + a02 * ax2
        w1 = a10 * ax0 + a11 * ax1 + a12 * ax2
        w2 = a20 * ax0 + a21 * ax1 + a22 * ax2
        qi = q[jint[i, _J_IQ]]
        if jint[i, _J_KIND] == REVOLUTE:
            ws[k, _WS_O] = t0
            ws[k, _WS_O + 1] = t1
            ws[k, _WS_O + 2] = t2
            s = np.sin(qi)
            c = np.cos(qi)
            u = 1.0 - c
            # Rodrigues: R_J = c I + s [a]x + (1 - c) a a^T
            j00 = c + u * ax0 * ax0
            j11 = c + u * ax1 * ax1
            j22 = c + u * ax2 * ax2
            j01 = u * ax0 * ax1 - s * ax2
            j10 = u * ax0 * ax1 + s * ax2
            j02 = u * ax0 * ax2 + s * ax1
            j20 = u * ax0 * ax2 - s * ax1
            j12 = u * ax1 * ax2 - s * ax0
            j21 = u * ax1 * ax2 + s * ax0
            r00 = a00 * j00 + a01 * j10 + a02 * j20
            r01 = a00 * j01 + a01 * j11 + a02 * j21
            r02 = a00 * j02 + a01 * j12 + a02 * j22
            r10 = a10 * j00 + a11 * j10 + a12 * j20
            r11 = a10 * j01 + a11 * j11 + a12 * j21
            r12 = a10 * j02 + a11 * j12 + a12 * j22
            r20 = a20 * j00 + a21 * j10 + a22 * j20
            r21 = a20 * j01 + a21 * j11 + a22 * j21
            r22 = a20 * j02 + a21 * j12 + a22 * j22
        else:
            # prismatic: the origin slides along the world axis, the rotation is kept
            t0 = t0 + w0 * qi
            t1 = t1 + w1 * qi
            t2 = t2 + w2 * qi
            ws[k, _WS_O] = t0
            ws[k, _WS_O + 1] = t1
            ws[k, _WS_O + 2] = t2
            r00, r01, r02 = a00, a01, a02
            r10, r11, r12 = a10, a11, a12
            r20, r21, r22 = a20, a21, a22
        ws[k, _WS_A] = w0
        ws[k, _WS_A + 1] = w1
        ws[k, _WS_A + 2] = w2
    x0 = freal[_F_POINT]
    x1 = freal[_F_POINT + 1]
    x2 = freal[_F_POINT + 2]
    p_out[0] = r00 * x0 + r01 * x1 + r02 * x2 + t0
    p_out[1] = r10 * x0 + r11 * x1 + r12 * x2 + t1
    p_out[2] = r20 * x0 + r21 * x1 + r22 * x2 + t2
    return r00, r01, r02, r10, r11, r12, r20, r21, r22


@jit
def point_position_into(jint, jreal, path, freal, q, p_out, ws):  # pragma: no cover
    """World position of a frame point, into ``p_out``.

    Parameters
    ----------
    jint, jreal : ndarray
        ``CompiledModel.jint`` and ``CompiledModel.jreal``.
    path, freal : ndarray
        ``FramePoint.arrays``.
    q : ndarray, shape (nq,)
        Configuration.
    p_out : ndarray, shape (3,)
        Output: the point in world coordinates.
    ws : ndarray, shape ``FramePoint.workspace().shape``
        Workspace (overwritten; its contents on entry do not matter).
    """
    _support_pass(jint, jreal, path, freal, q, p_out, ws)


@jit
def point_kinematics_into(jint, jreal, path, freal, q, p_out, Jp_out, Jw_out,
                          ws):  # pragma: no cover - compiled
    """Position and world-aligned Jacobians of a frame point, into preallocated arrays.

    Arrays only, allocates nothing: callable from another compiled loop.

    Parameters
    ----------
    jint, jreal : ndarray
        ``CompiledModel.jint`` and ``CompiledModel.jreal``.
    path, freal : ndarray
        ``FramePoint.arrays``.
    q : ndarray, shape (nq,)
        Configuration.
    p_out : ndarray, shape (3,)
        Output: the point in world coordinates.
    Jp_out : ndarray, shape (3, nv)
        Output: the point Jacobian, ``dp/dt = Jp v``.
    Jw_out : ndarray, shape (3, nv)
        Output: the frame's angular velocity in world axes is ``Jw v``.
    ws : ndarray, shape ``FramePoint.workspace().shape``
        Workspace (overwritten; its contents on entry do not matter).
    """
    _support_pass(jint, jreal, path, freal, q, p_out, ws)
    nv = Jp_out.shape[1]
    for r in range(3):
        for c in range(nv):
            Jp_out[r, c] = 0.0
            Jw_out[r, c] = 0.0
    px = p_out[0]
    py = p_out[1]
    pz = p_out[2]
    for k in range(path.shape[0]):
        i = path[k]
        iv = jint[i, _J_IV]
        w0 = ws[k, _WS_A]
        w1 = ws[k, _WS_A + 1]
        w2 = ws[k, _WS_A + 2]
        if jint[i, _J_KIND] == REVOLUTE:
            d0 = px - ws[k, _WS_O]
            d1 = py - ws[k, _WS_O + 1]
            d2 = pz - ws[k, _WS_O + 2]
            Jw_out[0, iv] = w0
            Jw_out[1, iv] = w1
            Jw_out[2, iv] = w2
            Jp_out[0, iv] = w1 * d2 - w2 * d1
            Jp_out[1, iv] = w2 * d0 - w0 * d2
            Jp_out[2, iv] = w0 * d1 - w1 * d0
        else:
            Jp_out[0, iv] = w0
            Jp_out[1, iv] = w1
            Jp_out[2, iv] = w2


# ---------------------------------------------------------------------------- wrappers
def _config(cm: CompiledModel, q: Any) -> np.ndarray:
    arr = np.ascontiguousarray(q, dtype=float)
    if arr.shape != (cm.nq,):
        raise ShapeError(f"q must have shape ({cm.nq},), got {np.shape(q)}")
    return arr


def point_position(cm: CompiledModel, fp: FramePoint, q: Any) -> np.ndarray:
    """World position of a frame point, as :func:`scara_pin.model.frames.point_position`.

    Parameters
    ----------
    cm : CompiledModel
    fp : FramePoint
        From :func:`compile_frame_point` on the model of ``cm``.
    q : array_like, shape (nq,)
        Configuration.

    Returns
    -------
    ndarray, shape (3,)
    """
    p = np.empty(3)
    point_position_into(cm.jint, cm.jreal, fp.path, fp.freal, _config(cm, q), p,
                        fp.workspace())
    return p


def point_kinematics(cm: CompiledModel, fp: FramePoint,
                     q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, point and angular Jacobians, as :func:`scara_pin.model.frames.point_kinematics`.

    Parameters
    ----------
    cm : CompiledModel
    fp : FramePoint
        From :func:`compile_frame_point` on the model of ``cm``.
    q : array_like, shape (nq,)
        Configuration.

    Returns
    -------
    p : ndarray, shape (3,)
        World position.
    Jp : ndarray, shape (3, nv)
        ``dp/dt = Jp v``; zero in the columns of joints off the frame's support.
    Jw : ndarray, shape (3, nv)
        The frame's angular velocity in world axes is ``Jw v``.
    """
    p = np.empty(3)
    Jp = np.empty((3, cm.nv))
    Jw = np.empty((3, cm.nv))
    point_kinematics_into(cm.jint, cm.jreal, fp.path, fp.freal, _config(cm, q), p, Jp, Jw,
                          fp.workspace())
    return p, Jp, Jw
