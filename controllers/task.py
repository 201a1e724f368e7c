r"""Task-space sliding-mode laws: the paper's force law along a contact normal, and hybrid
force/motion control of a frame point on a plane, for any robot.

Notation (see :mod:`scara_pin.model.frames`): the contact point ``p(q)`` of a frame, the plane
``(p0, n)``, the penetration ``delta = n . (p0 - p)`` and its Jacobian
``J_delta = -n^T J_p``; the robot is pushed out of the surface by ``-J_delta^T f``.

**Force along the normal** (:class:`TaskSpaceForce`): eqs. (16)–(18) of the paper with
the joint position ``d`` replaced by ``delta``,

.. math::

    s = \mu \delta + \dot\delta + \gamma \int (f_c - f_d)\,dt, \qquad
    \ddot\delta_{ref} = -(\lambda s + \gamma (f_c - f_d) + \mu \dot\delta),
    \qquad f_c = k \max(0, \delta),

realised on the law's joints ``F`` with the inertia seen along the normal,
``m_n = (J_F M_FF^{-1} J_F^T)^{-1}`` (``J_F`` the columns of ``J_delta`` on ``F``):

.. math::

    a_F = M_{FF}^{-1} J_F^T m_n (\ddot\delta_{ref} - \dot J_\delta \dot q), \qquad
    \tau_F = [\mathrm{RNEA}(q, \dot q, a)]_F + J_F^T (f_c - \beta\,\xi).

On the SCARA with ``F = {d1}`` and the plane under the tool, ``delta = d1 - d0``,
``J_F = 1`` and ``m_n = M_44``: this *is* the joint law (18).

**Hybrid force/motion** (:class:`HybridForceMotion`): one task vector
``x = (delta, t1.(p - x_d), t2.(p - x_d), e_R)`` stacks the force-controlled normal, the
two tangential position errors and the selected orientation errors
(``e_R = S log3(R R_d^T)``), with Jacobian ``J = (J_delta; T J_p; S J_w)``.  Each block
asks for a task acceleration: the force law above on the normal, the sliding-mode
tracker of eq. (9) on the rest (``s = mu e + e_dot``,
``xddot_ref = xddot_d - mu e_dot - lam s``).  They are realised together by one joint acceleration
that gives the task exactly the acceleration asked (computed torque through a right
inverse of ``J``), with the switching scaled by the operational-space inertia (Khatib
1987) ``Lambda = (J M^-1 J^T)^-1`` of each block,

.. math::

    J^+ = J^T (J J^T)^{-1}, \qquad
    a = J^+ (\ddot x_{ref} + u - \dot J \dot q) + (I - J^+ J)\,a_0,

    \tau = \mathrm{RNEA}(q, \dot q, a) + J_\delta^T f_c, \qquad
    u = (-m_f^{-1} \beta_f \xi_f,\ -M_m^{-1} B \xi_m),

with each block's inertia ``m_f = ((Lambda^-1)_ff)^-1`` and ``M_m = ((Lambda^-1)_mm)^-1``.
The minimum-norm right inverse ``J^+`` (rather than the dynamically consistent
``M^-1 J^T Lambda``) leaves the joints the task does not move to the posture alone: with
the dynamically consistent one, the inertial coupling of the Panda's hand and fingers
held the fingers' world position and slid the finger joints out of their range.
The switching enters as an acceleration of its own block, so the closed loop in task
coordinates is ``s_b' = -lam s_b + M_b^-1 (p_b - B_b xi_b)`` block by block: the force
and motion blocks ask for accelerations of independent coordinates, their switchings do
not couple, and they cannot fight.  (Applying the switching as a task force ``J^T F``
instead couples them through ``Lambda^-1``: measured on the UR5 example, the implicit
force and motion switchings then lock into a period-2 oscillation, 7000 N m/s of torque
variation; decoupled, 2 N m/s.)  ``J_delta^T f_c`` cancels the contact force the law
expects; the null-space posture ``a_0 = -k_p (q - q_0) - k_d qdot`` (``q_0`` the first
sample's) acts in the null space of ``J`` only.  The implicit discretisation solves each
block's set-valued problem ``M_b s_b+ + T B_b xi_b = M_b (1 - T lam) s_b + T p_hat_b``
exactly, with the one-sample estimate ``p_hat_b``.

A Jacobian that loses rank (the arm stretched out, a wrist singularity) makes ``Lambda``
undefined: the laws refuse it at the sample it happens, naming the time, the frame and
the joint positions (:class:`TaskSingularityError`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState, LoweredLaw
from scara_pin.engines.dynamics import cholesky_into, cholesky_solve_into
from scara_pin.engines.registry import law_kernel
from scara_pin.engines.task_kinematics import jlog3_into, log3_into
from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.jit import jit
from scara_pin.model import RobotModel
from scara_pin.model.frames import ContactPlane, frame_id, offset_vector
from scara_pin.solvers.setvalued import implicit_switch_kernel

from .base import JointLaw, gains
from .sliding import (
    DISCRETIZATIONS,
    SWITCH_BOUNDARY,
    SWITCH_CODES,
    SWITCH_UNIT,
    implicit_scalar_kernel,
    integral_sliding_kernel,
    joint_error_kernel,
    sample_clock_kernel,
    start_clock,
)
from .task_path import TaskPath

__all__ = ["ORIENTATIONS", "HybridForceMotion", "TaskSingularityError", "TaskSpaceForce",
           "hybrid_kernel", "task_force_kernel"]

#: Which rotations a hybrid law holds: all three, only the one about the plane's normal
#: (a SCARA, whose tool can only turn about the vertical), or none.
ORIENTATIONS = ("full", "normal", "none")

#: Loss of rank: the smallest eigenvalue of the task's inverse inertia ``J M^-1 J^T``
#: normalised by its diagonal (``D^-1/2 J M^-1 J^T D^-1/2``, free of units; 1 for
#: decoupled directions) below this value; for the force law alone, the part of the
#: normal's Jacobian its joints reach, ``|J_F| / |J_delta|``, below it.  At 1e-4 the
#: task needs torques ~100 times those of a well-conditioned pose; measured in the press
#: examples the value stays above 0.4 (UR5) and 0.04 (Panda), and a SCARA driven to full
#: stretch passes from 1e-2 to 5e-6 within one 1 ms sample.
RANK_TOLERANCE = 1e-4


_F = 18  # the Jacobians' offset in a frame array (scara_pin.engines.layout)


@jit
def _normal_rows(frame, p, v, Jd):  # pragma: no cover - compiled
    """``J_delta = -n^T J_p`` into ``Jd``; the penetration, its rate, ``n . Jdot_p v``."""
    nv = v.shape[0]
    rate = 0.0
    for j in range(nv):
        x = -(p[3] * frame[_F + j] + p[4] * frame[_F + nv + j] + p[5] * frame[_F + 2 * nv + j])
        Jd[j] = x
        rate += x * v[j]
    depth = 0.0
    nb = 0.0
    for i in range(3):
        depth += p[3 + i] * (p[i] - frame[i])
        nb += p[3 + i] * frame[12 + i]
    return depth, rate, nb


@law_kernel
@jit
def task_force_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                      extra):  # pragma: no cover - compiled
    """The force law (16)-(18) along a contact normal: the kernel of
    :class:`TaskSpaceForce` (module docstring).

    ``ip = [n, switching, implicit, estimate, joints (n)]``, ``p = [plane point (3),
    normal (3), k, f_desired, mu, lam, beta, gamma, s0 (NaN: none), boundary_layer]``;
    state ``integral, t_prev, ftilde_prev`` (then ``t_last, s_prev, M_prev, xi_prev,
    p_hat`` when implicit); logs ``f_des, s_normal, xi_normal``.  -3: the law's joints
    cannot move the point along the normal.
    """
    n = ip[0]
    J = ip[4:4 + n]
    Jd = work[0]
    depth, rate, nb = _normal_rows(frame, p, v, Jd)
    bias = -nb
    JF = work[1, :n]
    w = work[2, :n]
    jfjf = 0.0
    jdjd = 0.0
    for j in range(v.shape[0]):
        jdjd += Jd[j] * Jd[j]
    for i in range(n):
        JF[i] = Jd[J[i]]
        jfjf += JF[i] * JF[i]
    if n == 1:
        w[0] = JF[0] / M[J[0], J[0]]
    else:  # M_FF^-1 J_F^T
        MF = np.empty((n, n))
        for i in range(n):
            for k in range(n):
                MF[i, k] = M[J[i], J[k]]
        L = np.empty((n, n))
        if not cholesky_into(MF, L):
            return -3
        cholesky_solve_into(L, JF.copy(), w)
    inv_m = 0.0
    for i in range(n):
        inv_m += JF[i] * w[i]
    if not (inv_m > 0.0 and jfjf > RANK_TOLERANCE**2 * max(jdjd, 1e-300)):
        return -3
    m_n = 1.0 / inv_m
    k, fd, mu, lam, beta, gamma = p[6], p[7], p[8], p[9], p[10], p[11]
    fc = 0.5 * k * (depth + abs(depth))
    ftilde = fc - fd
    s = integral_sliding_kernel(st, so, 0, t, depth, rate, ftilde, mu, gamma, p[12])
    a_n = -(lam * s + gamma * ftilde + mu * rate)
    if ip[2] == 1:
        has_prev = sample_clock_kernel(st, so[3], t, T)
        if has_prev < 0:
            return has_prev
        xi = implicit_scalar_kernel(m_n, s, st, so, 4, beta, 1.0 - T * lam, T,
                                    ip[3] == 1 and has_prev == 1)
    elif ip[1] == SWITCH_BOUNDARY:
        xi = min(1.0, max(-1.0, s / p[13]))
    else:
        xi = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    for i in range(n):
        j = J[i]
        a[j] += w[i] * (m_n * (a_n - bias))
        extra[j] += JF[i] * (-beta * xi + fc)
    log[lo[0]] = fd
    log[lo[1]] = s
    log[lo[2]] = xi
    return 0


@law_kernel
@jit
def hybrid_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                  extra):  # pragma: no cover - compiled
    """Hybrid force/motion control: the kernel of :class:`HybridForceMotion` (module
    docstring).  Numbers and state: :meth:`HybridForceMotion.lower_law`.  -3: the task
    Jacobian lost rank; -1: the implicit motion solve did not converge.
    """
    nv = v.shape[0]
    nr = ip[0]
    m = 2 + nr
    nt = 1 + m
    IQ = ip[4:4 + nv]
    CONT = ip[4 + nv:4 + 2 * nv]
    b = 12 + 3 * nr
    k, fd, fmu, flam, fbeta, fgam = p[b], p[b + 1], p[b + 2], p[b + 3], p[b + 4], p[b + 5]
    null_kp, null_kd, s0 = p[b + 6], p[b + 7], p[b + 8]
    mu = p[b + 19:b + 19 + m]
    lam = p[b + 19 + m:b + 19 + 2 * m]
    beta = p[b + 19 + 2 * m:b + 19 + 3 * m]
    R = frame[3:12].reshape((3, 3))
    Jp = frame[_F:_F + 3 * nv].reshape((3, nv))
    Jw = frame[_F + 3 * nv:_F + 6 * nv].reshape((3, nv))
    q_null = st[so[4]:so[4] + nv]
    R_des = st[so[5]:so[5] + 9].reshape((3, 3))
    if st[so[3]] == 0.0:  # the first sample: the posture and orientation to hold
        for i in range(nv):
            q_null[i] = (math.atan2(q[IQ[i] + 1], q[IQ[i]]) if CONT[i] == 1 else q[IQ[i]])
        for i in range(3):
            for j in range(3):
                R_des[i, j] = p[b + 10 + 3 * i + j] if p[b + 9] == 1.0 else R[i, j]
        st[so[3]] = 1.0
    Jt = np.empty((nt, nv))  # the task Jacobian, rows: normal, tangents, rotations
    Jd = Jt[0]
    depth, rate, nb = _normal_rows(frame, p, v, Jd)
    fc = 0.5 * k * (depth + abs(depth))
    ftilde = fc - fd
    s_f = integral_sliding_kernel(st, so, 0, t, depth, rate, ftilde, fmu, fgam, s0)
    a_f = -(flam * s_f + fgam * ftilde + fmu * rate)
    # the motion: tangential position and orientation, eq. (9) in task space
    e_m = np.empty(m)
    de_m = np.empty(m)
    ad_m = np.zeros(m)
    bias_m = np.empty(m)
    for r in range(2):
        tr = p[6 + 3 * r:9 + 3 * r]
        e = 0.0
        dv = 0.0
        acc = 0.0
        bb = 0.0
        for i in range(3):
            e += tr[i] * (frame[i] - ref[0, i])
            dv += tr[i] * ref[1, i]
            acc += tr[i] * ref[2, i]
            bb += tr[i] * frame[12 + i]
        row = Jt[1 + r]
        rv = 0.0
        for j in range(nv):
            x = tr[0] * Jp[0, j] + tr[1] * Jp[1, j] + tr[2] * Jp[2, j]
            row[j] = x
            rv += x * v[j]
        e_m[r] = e
        de_m[r] = rv - dv
        ad_m[r] = acc
        bias_m[r] = bb
    if nr > 0:
        Re = R @ R_des.T
        JL = np.empty((3, 3))
        jlog3_into(Re, JL)
        S = p[12:12 + 3 * nr].reshape((nr, 3))
        G = S @ (JL @ Re.T)
        Jo = G @ Jw
        lg = np.empty(3)
        log3_into(Re, lg)
        er = S @ lg
        for r in range(nr):
            row = Jt[3 + r]
            rv = 0.0
            for j in range(nv):
                row[j] = Jo[r, j]
                rv += Jo[r, j] * v[j]
            bb = 0.0
            for i in range(3):
                bb += G[r, i] * frame[15 + i]
            e_m[2 + r] = er[r]
            de_m[2 + r] = rv
            bias_m[2 + r] = bb
    s_m = np.empty(m)
    x_ref = np.empty(nt)
    x_ref[0] = a_f + nb
    for i in range(m):
        s_m[i] = mu[i] * e_m[i] + de_m[i]
        x_ref[1 + i] = (ad_m[i] - mu[i] * de_m[i] - lam[i] * s_m[i]) - bias_m[i]
    # the task's inverse inertia, its rank, and the blocks' inertias
    Linv = Jt @ Minv @ Jt.T
    ok = True
    dn = np.empty((nt, nt))
    for i in range(nt):
        for j in range(nt):
            dd = math.sqrt(abs(Linv[i, i])) * math.sqrt(abs(Linv[j, j]))
            if dd > 0.0:
                dn[i, j] = Linv[i, j] / dd
            else:
                ok = False
    rank = np.linalg.eigvalsh(dn)[0] if ok else 0.0
    if not rank > RANK_TOLERANCE:
        return -3
    a0 = np.empty(nv)
    for i in range(nv):
        a0[i] = -null_kp * joint_error_kernel(q, IQ[i], CONT[i] == 1, q_null[i]) \
            - null_kd * v[i]
    m_f = 1.0 / Linv[0, 0]
    Lmm = np.ascontiguousarray(Linv[1:, 1:])
    M_m = np.linalg.inv(Lmm)
    xi_m = np.empty(m)
    if ip[2] == 1:
        has_prev = sample_clock_kernel(st, so[6], t, T)
        if has_prev < 0:
            return has_prev
        est = ip[3] == 1 and has_prev == 1
        xi_f = implicit_scalar_kernel(m_f, s_f, st, so, 7, fbeta, 1.0 - T * flam, T, est)
        om = np.empty(m)
        for i in range(m):
            om[i] = 1.0 - T * lam[i]
        s_prev = st[so[11]:so[11] + m]
        M_prev = st[so[12]:so[12] + m * m].reshape((m, m))
        xi_prev = st[so[13]:so[13] + m]
        Mb = np.empty((m, m))
        if implicit_switch_kernel(M_m, np.arange(m), s_m, s_prev, M_prev, xi_prev, om, beta,
                                  T, est, ip[1] == SWITCH_UNIT, st[so[15]:so[15] + m],
                                  st[so[14]:so[14] + m], Mb, xi_m) < 0:
            return -3 if rank < 1e-2 else -1  # an ill-conditioned solve is the singularity's
        for i in range(m):
            s_prev[i] = s_m[i]
            xi_prev[i] = xi_m[i]
            for j in range(m):
                M_prev[i, j] = Mb[i, j]
    else:
        xi_f = 1.0 if s_f > 0.0 else (-1.0 if s_f < 0.0 else 0.0)
        if ip[1] == SWITCH_UNIT:
            ns = 0.0
            for i in range(m):
                ns += s_m[i] * s_m[i]
            ns = math.sqrt(ns)
            for i in range(m):
                xi_m[i] = s_m[i] / ns if ns > 0.0 else 0.0
        else:
            for i in range(m):
                xi_m[i] = 1.0 if s_m[i] > 0.0 else (-1.0 if s_m[i] < 0.0 else 0.0)
    # each block's switching as an acceleration of that block alone, realised by the
    # minimum-norm right inverse J+ = J^T (J J^T)^-1
    u = np.empty(nt)
    u[0] = -Linv[0, 0] * fbeta * xi_f
    bx = beta * xi_m
    um = Lmm @ bx
    for i in range(m):
        u[1 + i] = -um[i]
    rhs = x_ref + u - Jt @ a0
    sol = np.linalg.solve(Jt @ Jt.T, rhs)
    acc = Jt.T @ sol
    for j in range(nv):
        a[j] += acc[j] + a0[j]
        extra[j] += Jd[j] * fc
    for i in range(3):
        log[lo[0] + i] = frame[i]
        log[lo[1] + i] = ref[0, i]
    log[lo[2]] = fd
    log[lo[3]] = s_f
    log[lo[4]] = xi_f
    for i in range(m):
        log[lo[3] + 1 + i] = s_m[i]
        log[lo[4] + 1 + i] = xi_m[i]
    return 0


class TaskSingularityError(ScaraPinError, RuntimeError):
    """The task Jacobian of a task-space law lost rank during a run."""


def _options(switching: str, discretization: str, allowed: Sequence[str]) -> None:
    if switching not in allowed:
        raise ModelError(f"switching={switching!r}; expected one of {list(allowed)}")
    if discretization not in DISCRETIZATIONS:
        raise ModelError(
            f"discretization={discretization!r}; expected one of {list(DISCRETIZATIONS)}")


def _estimation(value: bool | None, implicit: bool) -> bool:
    if value is None:
        return implicit
    if value and not implicit:
        raise ModelError("disturbance_estimation needs discretization='implicit'")
    return bool(value)


def _period(sample_time: float | None) -> float | None:
    if sample_time is None:
        return None
    if not (isinstance(sample_time, int | float) and math.isfinite(sample_time)
            and sample_time > 0):
        raise ModelError(f"sample_time={sample_time!r}; expected a period > 0, or None to "
                         "take the run's control period")
    return float(sample_time)


class _PlaneContact:
    """The controller's model of a frame contact: frame, point, plane, stiffness."""

    def __init__(self, model: RobotModel, frame: str, offset: Any, plane_point: Any,
                 normal: Any, k: float) -> None:
        self.frame = frame
        self.fid = frame_id(model.pin_model, frame, "force law frame")
        self.offset = offset_vector(offset)
        self.plane = ContactPlane(plane_point, normal)
        self.k = float(gains(k, 1, "k")[0])

    def force(self, depth: float) -> float:
        """``k max(0, delta)`` (eq. 16 along the normal)."""
        return 0.5 * self.k * (depth + abs(depth))

    def describe(self) -> dict[str, Any]:
        return {"frame": self.frame, "offset": self.offset.tolist(),
                "plane_point": self.plane.point.tolist(),
                "normal": self.plane.normal.tolist(), "k": self.k}


def _singular(t: float, frame: str, q: np.ndarray, what: str) -> TaskSingularityError:
    return TaskSingularityError(
        f"the task Jacobian of frame '{frame}' lost rank at t={t:.6g} s ({what}) with "
        f"q={np.round(q, 4).tolist()}; keep the path away from the robot's singular "
        "configurations (stretched arm, aligned wrist axes)")


class TaskSpaceForce(JointLaw):
    r"""The paper's integral sliding-mode force law (eqs. 16–18) along a contact normal.

    See the module docstring for the law.  It acts on ``joints`` (default: all joints);
    in a :class:`~scara_pin.controllers.Stack` with joint-space laws, give it the joints
    the others leave free (on the SCARA: ``["d1"]``).  The other joints' accelerations
    are not compensated along the normal (zero on the SCARA, where the normal is the d1
    axis alone): they are part of the perturbation the law rejects.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    frame : str
        The frame whose point touches the plane.
    plane_point, normal : array_like, shape (3,)
        The plane (as the controller knows it) and its outward normal.
    k : float
        The contact stiffness the controller assumes [N/m].
    f_desired : float
        Desired normal force [N], > 0.
    mu, lam, beta, gamma : float
        Positive gains of eqs. (17)–(18).
    offset : array_like, shape (3,), optional
        The contact point in the frame (default its origin).
    joints : sequence of str, optional
        The joints that realise the force (default all).
    s0 : float, optional
        Initial value of the sliding variable (default: the integral starts at 0).
    switching : {"sign", "boundary_layer"}, optional
        In one dimension the unit vector is the sign.
    boundary_layer : float, optional
        Saturation width (explicit only).
    discretization : {"explicit", "implicit"}, optional
    sample_time : float, optional
        Control period the law is built for (default: the run's).
    disturbance_estimation : bool, optional
        The implicit law's one-sample estimate (default: on when implicit).
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        frame: str,
        plane_point: Any,
        normal: Any,
        k: float,
        f_desired: float,
        mu: float,
        lam: float,
        beta: float,
        gamma: float,
        offset: Any = None,
        joints: Sequence[str] | None = None,
        s0: float | None = None,
        switching: str = "sign",
        boundary_layer: float | None = None,
        discretization: str = "explicit",
        sample_time: float | None = None,
        disturbance_estimation: bool | None = None,
    ) -> None:
        super().__init__(model, joints)
        _options(switching, discretization, ("sign", "unit_vector", "boundary_layer"))
        if switching == "boundary_layer":
            if boundary_layer is None or not (boundary_layer > 0
                                              and math.isfinite(boundary_layer)):
                raise ModelError("switching='boundary_layer' needs boundary_layer > 0")
            if discretization == "implicit":
                raise ModelError("discretization='implicit' solves the set-valued switch "
                                 "exactly; use switching='sign' with it")
        self.contact = _PlaneContact(model, frame, offset, plane_point, normal, k)
        self.frame = frame
        self.f_desired = float(gains(f_desired, 1, "f_desired")[0])
        self.mu = float(gains(mu, 1, "mu")[0])
        self.lam = float(gains(lam, 1, "lam")[0])
        self.beta = float(gains(beta, 1, "beta")[0])
        self.gamma = float(gains(gamma, 1, "gamma")[0])
        self.s0 = None if s0 is None else float(gains(s0, 1, "s0", positive=False)[0])
        self.switching = switching
        self.boundary_layer = boundary_layer
        self.discretization = discretization
        implicit = discretization == "implicit"
        self.period = _period(sample_time)
        self.needs_period = implicit
        self.disturbance_estimation = _estimation(disturbance_estimation, implicit)
        self.force_objective = (frame, self.f_desired)
        self.log_shapes = {"f_des": (1,), "s_normal": (1,), "xi_normal": (1,)}
        shapes: dict[str, tuple[int, ...]] = {"integral": (), "t_prev": (),
                                              "ftilde_prev": ()}
        if implicit:
            shapes.update({"t_last": (), "s_prev": (1,), "M_prev": (1, 1), "xi_prev": (1,),
                           "p_hat": (1,)})
        self.state_shapes = shapes
        self.switching_code = SWITCH_CODES[switching]

    def initial_state(self, period: float) -> LawState:
        """Fresh memory: the integral not started (NaN), no previous sample.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
        """
        state = super().initial_state(period)
        state["integral"][()] = np.nan
        if self.discretization == "implicit":
            start_clock(state, self)
        return state

    def lower_law(self) -> LoweredLaw:
        """The law's kernel (:func:`task_force_kernel`), numbers and frame point.

        Returns
        -------
        LoweredLaw
        """
        c = self.contact
        ip = np.concatenate([[self.n, self.switching_code,
                              int(self.discretization == "implicit"),
                              int(self.disturbance_estimation)], self.joint_idx])
        p = np.concatenate([c.plane.point, c.plane.normal,
                            [c.k, self.f_desired, self.mu, self.lam, self.beta, self.gamma,
                             np.nan if self.s0 is None else self.s0,
                             self.boundary_layer or 0.0]])
        return LoweredLaw(self, task_force_kernel, self.joint_idx.astype(np.int64), p,
                          ip.astype(np.int64), needs_mass=True, frame=(c.fid, c.offset))

    def kernel_error(self, code: int, t: float, q: np.ndarray) -> ScaraPinError | None:
        """The error of the kernel's code -3 (the joints cannot move the point along the
        normal); None for the others.

        Parameters
        ----------
        code : int
        t : float
        q : numpy.ndarray

        Returns
        -------
        ScaraPinError or None
        """
        if code != -3:
            return None
        return _singular(t, self.frame, q, f"the joints {list(self.joint_names)} cannot "
                         "move the point along the normal")

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law and its gains.

        Returns
        -------
        dict
        """
        return {"law": type(self).__name__, "joints": list(self.joint_names),
                **self.contact.describe(), "f_desired": self.f_desired, "mu": self.mu,
                "lam": self.lam, "beta": self.beta, "gamma": self.gamma, "s0": self.s0,
                "switching": self.switching, "boundary_layer": self.boundary_layer,
                "discretization": self.discretization, "sample_time": self.period,
                "disturbance_estimation": self.disturbance_estimation}


class HybridForceMotion(JointLaw):
    r"""Hybrid force/motion sliding-mode control of a frame point on a plane.

    The normal force is regulated by the paper's integral law (eqs. 16–18 along the
    normal), the point follows a path in the plane and the frame holds an orientation,
    by the sliding-mode tracker of eq. (9) in task space, and a redundant arm's null
    space holds its first posture; how they are composed without fighting
    (operational-space inertia, one task vector) is in the module docstring.  The law
    drives every joint.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    frame : str
        The tool frame.
    plane_point, normal : array_like, shape (3,)
        The surface as the controller knows it, and its outward normal.
    k : float
        The contact stiffness the controller assumes [N/m].
    f_desired : float
        Desired normal force [N], > 0.
    path : TaskPath
        The desired path of the contact point in the plane.
    mu, lam, beta : float or array_like
        Gains of the motion block (``2 + n_R`` coordinates: two tangential, then the
        orientation's).
    force_mu, force_lam, force_beta, force_gamma : float
        Gains of the force law along the normal.
    offset : array_like, shape (3,), optional
        The contact point in the frame (default its origin).
    orientation : {"full", "normal", "none"}, optional
        Which rotations are held (default all three; ``"normal"``: only the rotation about
        the plane's normal, for a SCARA).
    orientation_target : array_like, shape (3, 3), optional
        The rotation to hold (world); default the frame's rotation at the first sample.
    null_kp, null_kd : float, optional
        Null-space posture gains [1/s^2, 1/s] (default 25, 10); the posture is the first
        sample's joint positions.
    s0 : float, optional
        Initial value of the force sliding variable (default: the integral starts at 0).
    switching : {"unit_vector", "sign"}, optional
        Switching of the motion block (default the unit vector of eq. 9); the force's is
        the sign.
    discretization : {"explicit", "implicit"}, optional
    sample_time : float, optional
        Control period the law is built for (default: the run's).
    disturbance_estimation : bool, optional
        The implicit law's one-sample estimate (default: on when implicit).
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        frame: str,
        plane_point: Any,
        normal: Any,
        k: float,
        f_desired: float,
        path: TaskPath,
        mu: Any,
        lam: Any,
        beta: Any,
        force_mu: float,
        force_lam: float,
        force_beta: float,
        force_gamma: float,
        offset: Any = None,
        orientation: str = "full",
        orientation_target: Any = None,
        null_kp: float = 25.0,
        null_kd: float = 10.0,
        s0: float | None = None,
        switching: str = "unit_vector",
        discretization: str = "explicit",
        sample_time: float | None = None,
        disturbance_estimation: bool | None = None,
    ) -> None:
        super().__init__(model, None)
        _options(switching, discretization, ("unit_vector", "sign"))
        if orientation not in ORIENTATIONS:
            raise ModelError(f"orientation={orientation!r}; expected one of "
                             f"{list(ORIENTATIONS)}")
        self.contact = _PlaneContact(model, frame, offset, plane_point, normal, k)
        self.frame = frame
        if not isinstance(path, TaskPath):
            raise ModelError(f"path: expected a scara_pin.controllers.TaskPath, got {path!r}")
        if not np.allclose(path.plane.normal, self.contact.plane.normal, atol=1e-12):
            raise ModelError("path: its plane's normal differs from the contact's; expected "
                             "the path in the contact plane")
        self.path = path
        self.orientation = orientation
        n = self.contact.plane.normal
        self._S = {"full": np.eye(3), "normal": n[None, :], "none": np.zeros((0, 3))}[
            orientation]
        n_rot = self._S.shape[0]
        self.n_task = 1 + 2 + n_rot
        if self.n_task > model.nv:
            raise ModelError(
                f"the hybrid law controls {self.n_task} task coordinates (normal, 2 "
                f"tangential, {n_rot} rotations) but the robot has {model.nv} joints; "
                "use orientation='normal' or 'none'")
        if orientation_target is not None:
            Rd = np.asarray(orientation_target, dtype=float)
            if not (Rd.shape == (3, 3) and np.all(np.isfinite(Rd))
                    and np.allclose(Rd @ Rd.T, np.eye(3), atol=1e-9)
                    and np.linalg.det(Rd) > 0.0):
                raise ModelError("orientation_target: expected a 3x3 rotation matrix")
            orientation_target = Rd
        self.orientation_target = orientation_target
        m = self.n_task - 1
        self.mu = gains(mu, m, "mu")
        self.lam = gains(lam, m, "lam")
        self.beta = gains(beta, m, "beta")
        self.force_mu = float(gains(force_mu, 1, "force_mu")[0])
        self.force_lam = float(gains(force_lam, 1, "force_lam")[0])
        self.force_beta = float(gains(force_beta, 1, "force_beta")[0])
        self.force_gamma = float(gains(force_gamma, 1, "force_gamma")[0])
        self.null_kp = float(gains(null_kp, 1, "null_kp")[0])
        self.null_kd = float(gains(null_kd, 1, "null_kd")[0])
        self.f_desired = float(gains(f_desired, 1, "f_desired")[0])
        self.s0 = None if s0 is None else float(gains(s0, 1, "s0", positive=False)[0])
        self.switching = switching
        self.discretization = discretization
        implicit = discretization == "implicit"
        self.period = _period(sample_time)
        self.needs_period = implicit
        self.disturbance_estimation = _estimation(disturbance_estimation, implicit)
        self.force_objective = (frame, self.f_desired)
        self.path_plane = self.contact.plane
        self.log_shapes = {"x": (3,), "x_des": (3,), "f_des": (1,),
                           "s_task": (self.n_task,), "xi_task": (self.n_task,)}
        # the integral of the force law, then the posture and orientation to hold (taken
        # at the first sample: "started"), then the implicit discretisation's memory
        shapes: dict[str, tuple[int, ...]] = {"integral": (), "t_prev": (),
                                              "ftilde_prev": (), "started": (),
                                              "q_null": (model.nv,), "R_des": (3, 3)}
        if implicit:
            shapes.update({"t_last": (), "f_s_prev": (1,), "f_M_prev": (1, 1),
                           "f_xi_prev": (1,), "f_p_hat": (1,), "s_prev": (m,),
                           "M_prev": (m, m), "xi_prev": (m,), "p_hat": (m,),
                           "status": (m,)})
        self.state_shapes = shapes

    def initial_state(self, period: float) -> LawState:
        """Fresh memory; the posture and orientation to hold are taken at the first sample.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
        """
        state = super().initial_state(period)
        state["integral"][()] = np.nan
        if self.discretization == "implicit":
            start_clock(state, self)
        return state

    def lower_law(self) -> LoweredLaw:
        """The law's kernel (:func:`hybrid_kernel`), numbers and frame point.

        ``ip = [rotations held, switching, implicit, estimate, configuration indices (nv),
        continuous (nv)]``; ``p = [plane point (3), normal (3), tangents (3, 3), the
        selected rotation axes (3 each), k, f_desired, force_mu, force_lam, force_beta,
        force_gamma, null_kp, null_kd, s0, has orientation_target, orientation_target
        (9), mu, lam, beta]``.

        Returns
        -------
        LoweredLaw
        """
        c = self.contact
        model = self.model
        ip = np.concatenate([[self._S.shape[0], SWITCH_CODES[self.switching],
                              int(self.discretization == "implicit"),
                              int(self.disturbance_estimation)],
                             model.configuration_indices,
                             model.continuous_joints.astype(np.int64)])
        Rd = self.orientation_target
        p = np.concatenate([c.plane.point, c.plane.normal, *c.plane.tangents,
                            self._S.ravel(),
                            [c.k, self.f_desired, self.force_mu, self.force_lam,
                             self.force_beta, self.force_gamma, self.null_kp, self.null_kd,
                             np.nan if self.s0 is None else self.s0,
                             0.0 if Rd is None else 1.0],
                            np.zeros(9) if Rd is None else Rd.ravel(),
                            self.mu, self.lam, self.beta])
        return LoweredLaw(self, hybrid_kernel, np.arange(model.nv, dtype=np.int64), p,
                          ip.astype(np.int64), needs_mass=True, needs_inverse=True,
                          reference=self.path, compiled_reference=self.path.lower(),
                          frame=(c.fid, c.offset))

    def kernel_error(self, code: int, t: float, q: np.ndarray) -> ScaraPinError | None:
        """The error of the kernel's code -3 (the task Jacobian lost rank); None for the
        others.

        Parameters
        ----------
        code : int
        t : float
        q : numpy.ndarray

        Returns
        -------
        ScaraPinError or None
        """
        if code != -3:
            return None
        return _singular(t, self.frame, q, self._what())

    def _what(self) -> str:
        parts = "normal, tangents" + ("" if self.orientation == "none" else
                                      " and orientation")
        return (f"{parts}; the normalised smallest eigenvalue of J M^-1 J^T fell below "
                f"{RANK_TOLERANCE:g}")

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law, its gains and path.

        Returns
        -------
        dict
        """
        return {"law": type(self).__name__, **self.contact.describe(),
                "f_desired": self.f_desired, "path": self.path.description,
                "mu": self.mu.tolist(), "lam": self.lam.tolist(), "beta": self.beta.tolist(),
                "force_mu": self.force_mu, "force_lam": self.force_lam,
                "force_beta": self.force_beta, "force_gamma": self.force_gamma,
                "orientation": self.orientation,
                "orientation_target": (None if self.orientation_target is None
                                       else self.orientation_target.tolist()),
                "null_kp": self.null_kp, "null_kd": self.null_kd, "s0": self.s0,
                "switching": self.switching, "discretization": self.discretization,
                "sample_time": self.period,
                "disturbance_estimation": self.disturbance_estimation}
