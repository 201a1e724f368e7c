r"""Compiled task-space kinematics: a frame point's pose, Jacobians and ``Jdot v``; log3.

The compiled counterparts of what the task-space laws (``controllers/task.py``) take from
Pinocchio at every step:

====================================  ===================================================
kernel                                reference (:mod:`scara_pin.model.frames`, Pinocchio)
====================================  ===================================================
:func:`point_task_kinematics_into`    :func:`~scara_pin.model.frames.point_kinematics`,
                                      ``data.oMf[fid].rotation``,
                                      :func:`~scara_pin.model.frames.point_acceleration_bias`
:func:`log3_into`                     ``pinocchio.log3``
:func:`jlog3_into`                    ``pinocchio.Jlog3``
:func:`rotation_error_into`           :func:`~scara_pin.model.frames.rotation_error`
====================================  ===================================================

The kernels are ``numba.njit(cache=True, nogil=True)`` functions of arrays only that
allocate nothing, callable from another compiled loop; :func:`point_task_kinematics`,
:func:`log3`, :func:`jlog3` and :func:`rotation_error` are their Python wrappers.

Frame point
-----------
:func:`point_task_kinematics_into` takes the arrays of a
:class:`~scara_pin.engines.dynamics.CompiledModel` (``jint, jreal``) and of a
:class:`~scara_pin.engines.frames.FramePoint` (``path, freal``), and a workspace of
:func:`task_workspace` (the same shape as ``FramePoint.workspace()``). With the world
axes ``a_j`` and origins ``o_j`` of the joints of the frame's support (in root-to-frame
order) and the point ``p``, the columns of the ``LOCAL_WORLD_ALIGNED`` Jacobians are those
of :mod:`scara_pin.engines.frames` (revolute: ``J_w = a_j``, ``J_p = a_j x (p - o_j)``;
prismatic: ``J_w = 0``, ``J_p = a_j``). Their time derivatives at fixed ``v`` follow from
``d a_j/dt = omega_{j-1} x a_j`` (``omega_j`` the angular velocity of the body of joint
``j``, ``omega_{j-1}`` that of its parent on the support) and sum to

.. math::
    \dot J_\omega v = \sum_j \omega_{j-1} \times (J_{\omega,j} v_j), \qquad
    \dot J_p v = \sum_j (\omega_{j-1} + \omega_j) \times (J_{p,j} v_j),

the classical acceleration of the point at zero joint acceleration (centripetal
``omega x (omega x r)`` and Coriolis terms included) and the frame's angular
acceleration: exactly ``scara_pin.model.frames.point_acceleration_bias``. (The linear sum is the
derivative of ``sum_j a_j x (p - o_j) v_j`` after the Jacobi identity has merged
``(omega x a) x d + a x (omega x d)`` into ``omega x (a x d)``.) One pass composes the
placements (the support pass of :mod:`scara_pin.engines.frames`), a second one writes
the columns and accumulates the two sums.

Rotations
---------
:func:`log3_into` follows Pinocchio's convention: the matrix is first re-orthonormalised
from its first two columns (``c0, c1`` normalised, ``c2 = c0 x c1``, ``c0 = c1 x c2``);
the result is the rotation vector ``theta u`` with ``theta`` in ``[0, pi]``. Away from
``pi`` (``cos theta >= -1/2``) it is ``theta / sin(theta)`` times the axial vector of
``(R - R^T) / 2``, with ``theta = atan2(sin, cos)`` (no cancellation near the identity);
near ``pi`` it comes from the unit quaternion of ``R``, its vector part read from the
largest diagonal entry of ``R`` and its sign chosen so that the scalar part is ``>= 0``
(at exactly ``pi``, with a symmetric ``R``: the largest-diagonal component positive,
the first of equals), as Pinocchio chooses. :func:`jlog3_into` is

.. math::  J_{log}(r) = d(\theta)\, I + \tfrac12 [r]_\times + \alpha(\theta)\, r r^T,
           \quad d = \tfrac{\theta}{2}\cot\tfrac{\theta}{2}, \quad
           \alpha = \frac{1 - d}{\theta^2},

with ``cot(theta/2)`` evaluated as ``1 / tan(theta/2)`` and their Taylor series below
``theta = 1e-3``. Pinocchio evaluates ``cot(theta/2)`` as ``sin / (1 - cos)``, which loses
digits for ``1e-4 < theta < 1e-2`` (about ``1e-8`` of error in ``Jlog3`` at
``theta = 2e-4``); there these kernels are the accurate ones (see the tests).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from scara_pin.engines.compiled_model import REVOLUTE, CompiledModel
from scara_pin.engines.dynamics import _J_IV, _J_KIND, _inline
from scara_pin.engines.frames import (
    _F_ROT,
    _WS_A,
    _WS_O,
    FREAL_SIZE,
    FramePoint,
    _support_pass,
    compile_frame_point,
)
from scara_pin.errors import ShapeError
from scara_pin.jit import jit

__all__ = [
    "frame_arrays",
    "frame_inputs_into",
    "jlog3",
    "jlog3_into",
    "log3",
    "log3_into",
    "point_task_kinematics",
    "point_task_kinematics_into",
    "rotation_error",
    "rotation_error_into",
    "task_workspace",
]

# log3: below this cosine the quaternion route is taken (theta > 2 pi / 3)
_QUAT_COS = -0.5
# jlog3: below this angle, the Taylor series of d and alpha
_JLOG_TAYLOR = 1e-3


def task_workspace(fp: FramePoint) -> np.ndarray:
    """A new zeroed workspace for :func:`point_task_kinematics_into`.

    Parameters
    ----------
    fp : FramePoint

    Returns
    -------
    ndarray, shape ``(max(1, len(fp.path)), frames.WS_COLS)``
        The shape of ``fp.workspace()``: one workspace serves both
        :func:`~scara_pin.engines.frames.point_kinematics_into` and
        :func:`point_task_kinematics_into`.
    """
    return fp.workspace()


# ---------------------------------------------------------------------------- frame point
@jit
def point_task_kinematics_into(jint, jreal, path, freal, q, v, p_out, R_out, Jp_out, Jw_out,
                               bias_out, ws):  # pragma: no cover - compiled
    """Position, rotation, world-aligned Jacobians and ``Jdot v`` of a frame point.

    Arrays only, allocates nothing: callable from another compiled loop.

    Parameters
    ----------
    jint, jreal : ndarray
        ``CompiledModel.jint`` and ``CompiledModel.jreal``.
    path, freal : ndarray
        ``FramePoint.arrays`` (``freal`` of ``FREAL_SIZE`` entries: the point, then the
        frame's rotation in its parent joint).
    q : ndarray, shape (nq,)
        Configuration.
    v : ndarray, shape (nv,)
        Joint velocities.
    p_out : ndarray, shape (3,)
        Output: the point in world coordinates.
    R_out : ndarray, shape (3, 3)
        Output: the frame's rotation in the world (``data.oMf[fid].rotation``).
    Jp_out : ndarray, shape (3, nv)
        Output: the point Jacobian, ``dp/dt = Jp v``.
    Jw_out : ndarray, shape (3, nv)
        Output: the frame's angular velocity in world axes is ``Jw v``.
    bias_out : ndarray, shape (6,)
        Output: ``(dJp/dt v, dJw/dt v)``, world axes: the point's classical acceleration
        and the frame's angular acceleration at zero joint acceleration.
    ws : ndarray, shape ``task_workspace(fp).shape``
        Workspace (overwritten; its contents on entry do not matter).

    Raises
    ------
    ValueError
        ``freal`` has fewer than ``FREAL_SIZE`` entries (a frame point of an older layout).
    """
    if freal.shape[0] < FREAL_SIZE:
        raise ValueError("freal must hold FREAL_SIZE entries (point, frame rotation)")
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = _support_pass(jint, jreal, path, freal, q,
                                                                p_out, ws)
    # R = R_parent R_f
    f00 = freal[_F_ROT]
    f01 = freal[_F_ROT + 1]
    f02 = freal[_F_ROT + 2]
    f10 = freal[_F_ROT + 3]
    f11 = freal[_F_ROT + 4]
    f12 = freal[_F_ROT + 5]
    f20 = freal[_F_ROT + 6]
    f21 = freal[_F_ROT + 7]
    f22 = freal[_F_ROT + 8]
    R_out[0, 0] = r00 * f00 + r01 * f10 + r02 * f20
    R_out[0, 1] = r00 * f01 + r01 * f11 + r02 * f21
    R_out[0, 2] = r00 * f02 + r01 * f12 + r02 * f22
    R_out[1, 0] = r10 * f00 + r11 * f10 + r12 * f20
    R_out[1, 1] = r10 * f01 + r11 * f11 + r12 * f21
    R_out[1, 2] = r10 * f02 + r11 * f12 + r12 * f22
    R_out[2, 0] = r20 * f00 + r21 * f10 + r22 * f20
    R_out[2, 1] = r20 * f01 + r21 * f11 + r22 * f21
    R_out[2, 2] = r20 * f02 + r21 * f12 + r22 * f22
    nv = Jp_out.shape[1]
    for r in range(3):
        for c in range(nv):
            Jp_out[r, c] = 0.0
            Jw_out[r, c] = 0.0
    px = p_out[0]
    py = p_out[1]
    pz = p_out[2]
    # omega_{j-1} (w*) and the two sums (bl*, ba*)
    w0 = 0.0
    w1 = 0.0
    w2 = 0.0
    bl0 = 0.0
    bl1 = 0.0
    bl2 = 0.0
    ba0 = 0.0
    ba1 = 0.0
    ba2 = 0.0
    for k in range(path.shape[0]):
        i = path[k]
        iv = jint[i, _J_IV]
        vi = v[iv]
        a0 = ws[k, _WS_A]
        a1 = ws[k, _WS_A + 1]
        a2 = ws[k, _WS_A + 2]
        if jint[i, _J_KIND] == REVOLUTE:
            d0 = px - ws[k, _WS_O]
            d1 = py - ws[k, _WS_O + 1]
            d2 = pz - ws[k, _WS_O + 2]
            c0 = a1 * d2 - a2 * d1
            c1 = a2 * d0 - a0 * d2
            c2 = a0 * d1 - a1 * d0
            Jw_out[0, iv] = a0
            Jw_out[1, iv] = a1
            Jw_out[2, iv] = a2
            Jp_out[0, iv] = c0
            Jp_out[1, iv] = c1
            Jp_out[2, iv] = c2
            # angular: omega_{j-1} x (a v)
            e0 = a0 * vi
            e1 = a1 * vi
            e2 = a2 * vi
            ba0 += w1 * e2 - w2 * e1
            ba1 += w2 * e0 - w0 * e2
            ba2 += w0 * e1 - w1 * e0
            # linear: (omega_{j-1} + omega_j) x (Jp_j v), omega_j = omega_{j-1} + a v
            s0 = w0 + w0 + e0
            s1 = w1 + w1 + e1
            s2 = w2 + w2 + e2
            w0 += e0
            w1 += e1
            w2 += e2
        else:
            c0 = a0
            c1 = a1
            c2 = a2
            Jp_out[0, iv] = c0
            Jp_out[1, iv] = c1
            Jp_out[2, iv] = c2
            s0 = w0 + w0
            s1 = w1 + w1
            s2 = w2 + w2
        u0 = c0 * vi
        u1 = c1 * vi
        u2 = c2 * vi
        bl0 += s1 * u2 - s2 * u1
        bl1 += s2 * u0 - s0 * u2
        bl2 += s0 * u1 - s1 * u0
    bias_out[0] = bl0
    bias_out[1] = bl1
    bias_out[2] = bl2
    bias_out[3] = ba0
    bias_out[4] = ba1
    bias_out[5] = ba2


# ---------------------------------------------------------------------------- rotations
@_inline
def _log3_parts(m00, m01, m02, m10, m11, m12, m20, m21, m22):  # pragma: no cover - compiled
    """Rotation vector (x, y, z) and angle of a rotation matrix given by its entries."""
    # re-orthonormalise: c0, c1 normalised, c2 = c0 x c1, c0 = c1 x c2 (Pinocchio's way)
    n = np.sqrt(m00 * m00 + m10 * m10 + m20 * m20)
    x0 = m00 / n
    x1 = m10 / n
    x2 = m20 / n
    n = np.sqrt(m01 * m01 + m11 * m11 + m21 * m21)
    y0 = m01 / n
    y1 = m11 / n
    y2 = m21 / n
    z0 = x1 * y2 - x2 * y1
    z1 = x2 * y0 - x0 * y2
    z2 = x0 * y1 - x1 * y0
    x0 = y1 * z2 - y2 * z1
    x1 = y2 * z0 - y0 * z2
    x2 = y0 * z1 - y1 * z0
    # R = [x y z] (columns)
    r00, r01, r02 = x0, y0, z0
    r10, r11, r12 = x1, y1, z1
    r20, r21, r22 = x2, y2, z2
    tr = r00 + r11 + r22
    c = 0.5 * (tr - 1.0)
    if c >= _QUAT_COS:
        # axial vector of (R - R^T) / 2 is sin(theta) u
        s0 = 0.5 * (r21 - r12)
        s1 = 0.5 * (r02 - r20)
        s2 = 0.5 * (r10 - r01)
        s = np.sqrt(s0 * s0 + s1 * s1 + s2 * s2)
        theta = np.arctan2(s, c)
        t = theta / s if s > 0.0 else 1.0
        return t * s0, t * s1, t * s2, theta
    # near pi: the unit quaternion (w, qv); 4 q_i^2 = 1 + 2 R_ii - tr, read from the
    # largest one, the sign making w >= 0 (w = 0: q_i0 > 0)
    g0 = 2.0 * r00 - tr + 1.0
    g1 = 2.0 * r11 - tr + 1.0
    g2 = 2.0 * r22 - tr + 1.0
    if g0 >= g1 and g0 >= g2:
        h = np.sqrt(g0) if r21 >= r12 else -np.sqrt(g0)  # h = 2 q_0
        q0 = 0.5 * h
        q1 = (r10 + r01) / (2.0 * h)
        q2 = (r20 + r02) / (2.0 * h)
        w = (r21 - r12) / (2.0 * h)
    elif g1 >= g2:
        h = np.sqrt(g1) if r02 >= r20 else -np.sqrt(g1)  # h = 2 q_1
        q1 = 0.5 * h
        q2 = (r21 + r12) / (2.0 * h)
        q0 = (r01 + r10) / (2.0 * h)
        w = (r02 - r20) / (2.0 * h)
    else:
        h = np.sqrt(g2) if r10 >= r01 else -np.sqrt(g2)  # h = 2 q_2
        q2 = 0.5 * h
        q0 = (r02 + r20) / (2.0 * h)
        q1 = (r12 + r21) / (2.0 * h)
        w = (r10 - r01) / (2.0 * h)
    nq = np.sqrt(q0 * q0 + q1 * q1 + q2 * q2)
    theta = 2.0 * np.arctan2(nq, w)
    t = theta / nq
    return t * q0, t * q1, t * q2, theta


@_inline
def _jlog3_write(x, y, z, theta, out):  # pragma: no cover - compiled
    """Jlog3 of the rotation vector (x, y, z) of angle theta into out (3, 3)."""
    if theta < _JLOG_TAYLOR:
        t2 = theta * theta
        d = 1.0 - t2 / 12.0 - t2 * t2 / 720.0
        alpha = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    else:
        d = 0.5 * theta / np.tan(0.5 * theta)
        alpha = (1.0 - d) / (theta * theta)
    out[0, 0] = alpha * x * x + d
    out[1, 1] = alpha * y * y + d
    out[2, 2] = alpha * z * z + d
    axy = alpha * x * y
    axz = alpha * x * z
    ayz = alpha * y * z
    out[0, 1] = axy - 0.5 * z
    out[1, 0] = axy + 0.5 * z
    out[0, 2] = axz + 0.5 * y
    out[2, 0] = axz - 0.5 * y
    out[1, 2] = ayz - 0.5 * x
    out[2, 1] = ayz + 0.5 * x


@jit
def log3_into(R, out):  # pragma: no cover - compiled
    """The rotation vector of a rotation matrix, ``pinocchio.log3(R)``, into ``out``.

    Parameters
    ----------
    R : ndarray, shape (3, 3)
        A rotation matrix (re-orthonormalised first, as Pinocchio does).
    out : ndarray, shape (3,)
        Output: ``theta u``, ``theta`` in ``[0, pi]``.

    Returns
    -------
    float
        The angle ``theta``.
    """
    x, y, z, theta = _log3_parts(R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2],
                                 R[2, 0], R[2, 1], R[2, 2])
    out[0] = x
    out[1] = y
    out[2] = z
    return theta


@jit
def jlog3_into(R, out):  # pragma: no cover - compiled
    """The Jacobian of log3, ``pinocchio.Jlog3(R)``, into ``out``.

    ``d/dt log3(R) = Jlog3(R) w`` for ``dR/dt = R [w]x`` (right, body-axis derivative);
    for a world angular velocity ``omega`` (``dR/dt = [omega]x R``),
    ``d/dt log3(R) = Jlog3(R) R^T omega``.

    Parameters
    ----------
    R : ndarray, shape (3, 3)
    out : ndarray, shape (3, 3)
        Output.
    """
    x, y, z, theta = _log3_parts(R[0, 0], R[0, 1], R[0, 2], R[1, 0], R[1, 1], R[1, 2],
                                 R[2, 0], R[2, 1], R[2, 2])
    _jlog3_write(x, y, z, theta, out)


@jit
def rotation_error_into(R, R_des, out):  # pragma: no cover - compiled
    """``log3(R R_des^T)``, as :func:`scara_pin.model.frames.rotation_error`, into ``out``.

    Parameters
    ----------
    R, R_des : ndarray, shape (3, 3)
        The actual and the desired orientation.
    out : ndarray, shape (3,)
        Output: the rotation vector from the desired to the actual orientation, in world
        axes.

    Returns
    -------
    float
        Its angle.
    """
    m00 = R[0, 0] * R_des[0, 0] + R[0, 1] * R_des[0, 1] + R[0, 2] * R_des[0, 2]
    m01 = R[0, 0] * R_des[1, 0] + R[0, 1] * R_des[1, 1] + R[0, 2] * R_des[1, 2]
    m02 = R[0, 0] * R_des[2, 0] + R[0, 1] * R_des[2, 1] + R[0, 2] * R_des[2, 2]
    m10 = R[1, 0] * R_des[0, 0] + R[1, 1] * R_des[0, 1] + R[1, 2] * R_des[0, 2]
    m11 = R[1, 0] * R_des[1, 0] + R[1, 1] * R_des[1, 1] + R[1, 2] * R_des[1, 2]
    m12 = R[1, 0] * R_des[2, 0] + R[1, 1] * R_des[2, 1] + R[1, 2] * R_des[2, 2]
    m20 = R[2, 0] * R_des[0, 0] + R[2, 1] * R_des[0, 1] + R[2, 2] * R_des[0, 2]
    m21 = R[2, 0] * R_des[1, 0] + R[2, 1] * R_des[1, 1] + R[2, 2] * R_des[1, 2]
    m22 = R[2, 0] * R_des[2, 0] + R[2, 1] * R_des[2, 1] + R[2, 2] * R_des[2, 2]
    x, y, z, theta = _log3_parts(m00, m01, m02, m10, m11, m12, m20, m21, m22)
    out[0] = x
    out[1] = y
    out[2] = z
    return theta


# ---------------------------------------------------------------------------- wrappers
def _vector(cm_n: int, x: Any, what: str) -> np.ndarray:
    arr = np.ascontiguousarray(x, dtype=float)
    if arr.shape != (cm_n,):
        raise ShapeError(f"{what} must have shape ({cm_n},), got {np.shape(x)}")
    return arr


def _matrix3(R: Any, what: str) -> np.ndarray:
    arr = np.ascontiguousarray(R, dtype=float)
    if arr.shape != (3, 3):
        raise ShapeError(f"{what} must have shape (3, 3), got {np.shape(R)}")
    return arr


def point_task_kinematics(
    cm: CompiledModel, fp: FramePoint, q: Any, v: Any
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Pose, Jacobians and ``Jdot v`` of a frame point (wrapper of the kernel).

    Parameters
    ----------
    cm : CompiledModel
    fp : FramePoint
        From :func:`~scara_pin.engines.frames.compile_frame_point` on the model of ``cm``.
    q : array_like, shape (nq,)
        Configuration.
    v : array_like, shape (nv,)
        Joint velocities.

    Returns
    -------
    p : ndarray, shape (3,)
        World position of the point.
    R : ndarray, shape (3, 3)
        World rotation of the frame.
    Jp : ndarray, shape (3, nv)
        ``dp/dt = Jp v``.
    Jw : ndarray, shape (3, nv)
        The frame's angular velocity in world axes is ``Jw v``.
    bias : ndarray, shape (6,)
        ``(dJp/dt v, dJw/dt v)``, as :func:`scara_pin.model.frames.point_acceleration_bias`.
    """
    p = np.empty(3)
    R = np.empty((3, 3))
    Jp = np.empty((3, cm.nv))
    Jw = np.empty((3, cm.nv))
    bias = np.empty(6)
    point_task_kinematics_into(cm.jint, cm.jreal, fp.path, fp.freal, _vector(cm.nq, q, "q"),
                               _vector(cm.nv, v, "v"), p, R, Jp, Jw, bias, task_workspace(fp))
    return p, R, Jp, Jw, bias


def log3(R: Any) -> np.ndarray:
    """``pinocchio.log3(R)`` through :func:`log3_into`.

    Parameters
    ----------
    R : array_like, shape (3, 3)

    Returns
    -------
    ndarray, shape (3,)
    """
    out = np.empty(3)
    log3_into(_matrix3(R, "R"), out)
    return out


def jlog3(R: Any) -> np.ndarray:
    """``pinocchio.Jlog3(R)`` through :func:`jlog3_into`.

    Parameters
    ----------
    R : array_like, shape (3, 3)

    Returns
    -------
    ndarray, shape (3, 3)
    """
    out = np.empty((3, 3))
    jlog3_into(_matrix3(R, "R"), out)
    return out


def rotation_error(R: Any, R_des: Any) -> np.ndarray:
    """:func:`scara_pin.model.frames.rotation_error` through :func:`rotation_error_into`.

    Parameters
    ----------
    R, R_des : array_like, shape (3, 3)

    Returns
    -------
    ndarray, shape (3,)
    """
    out = np.empty(3)
    rotation_error_into(_matrix3(R, "R"), _matrix3(R_des, "R_des"), out)
    return out


# ------------------------------------------------------------- the task laws' frame input
def frame_arrays(pin_model: Any, cm: CompiledModel, fid: int,
                 offset: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A law's frame point as the compiled loop reads it: its joint path and ``freal``.

    Parameters
    ----------
    pin_model : pinocchio.Model
    cm : CompiledModel
        ``compile_model(pin_model)``.
    fid : int
        The Pinocchio frame id.
    offset : numpy.ndarray, shape (3,)
        The point in the frame.

    Returns
    -------
    path : numpy.ndarray of int64
    freal : numpy.ndarray, shape (FREAL_SIZE,)
    """
    fp = compile_frame_point(pin_model, cm, str(pin_model.frames[fid].name), offset)
    return np.array(fp.path, dtype=np.int64), np.array(fp.freal, dtype=float)


@jit
def frame_inputs_into(jint, jreal, path, freal, q, v, frame,
                      ws):  # pragma: no cover - compiled
    """:func:`point_task_kinematics_into` into a law's flat frame array
    (:mod:`scara_pin.engines.layout`)."""
    nv = v.shape[0]
    point_task_kinematics_into(jint, jreal, path, freal, q, v, frame[0:3],
                               frame[3:12].reshape((3, 3)),
                               frame[18:18 + 3 * nv].reshape((3, nv)),
                               frame[18 + 3 * nv:18 + 6 * nv].reshape((3, nv)),
                               frame[12:18], ws)
