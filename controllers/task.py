r"""Task-space sliding-mode laws: the paper's force law along a contact normal, and hybrid
force/motion control of a frame point on a plane, for any robot.

Notation (see :mod:`scara_pin.frames`): the contact point ``p(q)`` of a frame, the plane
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
import pinocchio as pin

from scara_pin import dynamics
from scara_pin.control import LawState
from scara_pin.errors import ModelError, ScaraPinError, SolverError
from scara_pin.frames import (
    ContactPlane,
    frame_id,
    offset_vector,
    point_acceleration_bias,
    point_kinematics,
    rotation_error,
)
from scara_pin.model import RobotModel
from scara_pin.setvalued import implicit_switch

from .base import JointLaw, gains
from .force import integral_sliding
from .sliding import DISCRETIZATIONS, implicit_scalar, sample_clock, start_clock
from .task_path import TaskPath

__all__ = ["ORIENTATIONS", "HybridForceMotion", "TaskSingularityError", "TaskSpaceForce"]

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
            state.one_minus_Tlam = 1.0 - period * self.lam
        return state

    def _switch(self, t: float, s: float, m: float, state: LawState) -> float:
        if self.discretization == "implicit":
            has_prev = sample_clock(state, t)
            return implicit_scalar(m, s, state, self.beta, state.one_minus_Tlam,
                                   self.disturbance_estimation and has_prev)
        if self.switching == "boundary_layer":
            return min(1.0, max(-1.0, s / self.boundary_layer))
        return float(np.sign(s))

    def command(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
                log: dict) -> tuple[np.ndarray, np.ndarray]:
        """The joint accelerations and torques of the law on its joints.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        a_ref : numpy.ndarray, shape (n,)
        extra : numpy.ndarray, shape (n,)
        """
        c = self.contact
        pm, data = self.model.pin_model, state.data
        p, Jp, _ = point_kinematics(pm, data, q, c.fid, c.offset)
        n = c.plane.normal
        Jd = -(n @ Jp)  # d(delta)/dq
        depth = float(n @ (c.plane.point - p))
        rate = float(Jd @ v)
        bias = -float(n @ point_acceleration_bias(pm, data, q, v, c.fid, c.offset)[0])
        JF = Jd[self.sel]
        M = dynamics.mass_matrix(pm, data, q)
        MF = M[self.sel][:, self.sel]
        w = np.linalg.solve(MF, JF) if self.n > 1 else JF / MF[0, 0]  # M_FF^-1 J_F^T
        inv_m = float(JF @ w)
        if not (inv_m > 0.0 and float(JF @ JF) > RANK_TOLERANCE**2 * max(
                float(Jd @ Jd), 1e-300)):
            raise _singular(t, self.frame, q, "the joints "
                            f"{list(self.joint_names)} cannot move the point along the normal")
        m_n = 1.0 / inv_m
        fc = c.force(depth)
        ftilde = fc - self.f_desired
        s = integral_sliding(state, t, depth, rate, ftilde, self.mu, self.gamma, self.s0)
        a_n = -(self.lam * s + self.gamma * ftilde + self.mu * rate)
        xi = self._switch(t, s, m_n, state)
        a_ref = w * (m_n * (a_n - bias))
        extra = JF * (-self.beta * xi + fc)
        log["f_des"][0] = self.f_desired
        log["s_normal"][0] = s
        log["xi_normal"][0] = xi
        return a_ref, extra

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
        shapes: dict[str, tuple[int, ...]] = {"integral": (), "t_prev": (),
                                              "ftilde_prev": ()}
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
        state.R_des = self.orientation_target
        state.q_null = None
        if self.discretization == "implicit":
            start_clock(state, self)
            state.one_minus_Tlam = 1.0 - period * self.lam
            state.one_minus_Tlam_f = 1.0 - period * self.force_lam
            state.index = np.arange(self.n_task - 1)
        return state

    def _switch(self, t: float, s_f: float, s_m: np.ndarray, m_f: float, M_m: np.ndarray,
                state: LawState) -> tuple[float, np.ndarray]:
        if self.discretization == "explicit":
            if self.switching == "unit_vector":
                ns = math.sqrt(float(s_m @ s_m))
                xi_m = s_m / ns if ns > 0.0 else np.zeros_like(s_m)
            else:
                xi_m = np.sign(s_m)
            return float(np.sign(s_f)), xi_m
        has_prev = sample_clock(state, t)
        est = self.disturbance_estimation and has_prev
        xi_f = implicit_scalar(m_f, s_f, state, self.force_beta, state.one_minus_Tlam_f, est,
                               prefix="f_")
        prev = (state["s_prev"], state["M_prev"], state["xi_prev"]) if est else None
        xi_m, M = implicit_switch(M_m, state.index, s_m, prev, state.one_minus_Tlam,
                                  self.beta, state.period, self.switching == "unit_vector",
                                  state["status"], state["p_hat"])
        state["s_prev"][:] = s_m
        state["M_prev"][:] = M
        state["xi_prev"][:] = xi_m
        return xi_f, xi_m

    def command(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
                log: dict) -> tuple[np.ndarray, np.ndarray]:
        """The joint accelerations ``a`` and the torque ``J^T F`` (module docstring).

        :meth:`output` adds ``RNEA(q, v, a)``.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        a : numpy.ndarray, shape (nv,)
        extra : numpy.ndarray, shape (nv,)

        Raises
        ------
        TaskSingularityError
            The task Jacobian lost rank.
        """
        c = self.contact
        pm, data = self.model.pin_model, state.data
        p, Jp, Jw = point_kinematics(pm, data, q, c.fid, c.offset)
        R = data.oMf[c.fid].rotation.copy()
        b_lin, b_ang = point_acceleration_bias(pm, data, q, v, c.fid, c.offset)
        plane = c.plane
        n, T2 = plane.normal, plane.tangents
        if state.q_null is None:
            state.q_null = self.model.joint_positions(q)
            if state.R_des is None:
                state.R_des = R
        # the normal: the force law (16)-(18) on the penetration
        Jd = -(n @ Jp)
        depth = float(n @ (plane.point - p))
        rate = float(Jd @ v)
        fc = c.force(depth)
        ftilde = fc - self.f_desired
        s_f = integral_sliding(state, t, depth, rate, ftilde, self.force_mu,
                               self.force_gamma, self.s0)
        a_f = -(self.force_lam * s_f + self.force_gamma * ftilde + self.force_mu * rate)
        # the motion: tangential position and orientation, eq. (9) in task space
        xd, vd, ad = self.path(t)
        Jt = T2 @ Jp
        e = [T2 @ (p - xd)]
        de = [Jt @ v - T2 @ vd]
        ad_m = [T2 @ ad]
        bias_m = [T2 @ b_lin]
        rows = [Jd[None, :], Jt]
        if self._S.shape[0]:
            Re = R @ state.R_des.T
            # d/dt log3(Re) = Jlog3(Re) Re^T omega (omega in world axes); the derivative of
            # that map is neglected in the bias (second order in the error)
            G = self._S @ pin.Jlog3(Re) @ Re.T
            Jo = G @ Jw
            e.append(self._S @ rotation_error(R, state.R_des))
            de.append(Jo @ v)
            ad_m.append(np.zeros(self._S.shape[0]))
            bias_m.append(G @ b_ang)
            rows.append(Jo)
        e_m, de_m = np.concatenate(e), np.concatenate(de)
        s_m = self.mu * e_m + de_m
        a_m = np.concatenate(ad_m) - self.mu * de_m - self.lam * s_m
        J = np.vstack(rows)
        x_ref = np.concatenate(([a_f + float(n @ b_lin)], a_m - np.concatenate(bias_m)))
        # the task's inverse inertia, its rank, and the blocks' inertias
        Minv = dynamics.minverse(pm, data, q)
        Linv = J @ Minv @ J.T
        d = np.sqrt(np.abs(np.diag(Linv)))
        rank = (float(np.linalg.eigvalsh(Linv / np.outer(d, d))[0]) if np.all(d > 0.0)
                else 0.0)
        if not rank > RANK_TOLERANCE:
            raise _singular(t, self.frame, q, self._what(rank))
        a0 = -self.null_kp * self.position_error(q, state.q_null) - self.null_kd * v
        # each block's switching, as an acceleration of that block alone (its inertia
        # (Linv_bb)^-1): the blocks' switchings do not couple
        m_f = 1.0 / Linv[0, 0]
        M_m = np.linalg.inv(Linv[1:, 1:])
        try:
            xi_f, xi_m = self._switch(t, s_f, s_m, m_f, M_m, state)
        except SolverError:
            if rank < 1e-2:  # the ill-conditioned solve is the singularity's
                raise _singular(t, self.frame, q, self._what(rank)) from None
            raise
        u = np.concatenate(([-Linv[0, 0] * self.force_beta * xi_f],
                            -(Linv[1:, 1:] @ (self.beta * xi_m))))
        # realised by the minimum-norm right inverse J+ = J^T (J J^T)^-1: joints the task
        # does not move (a hand's fingers) follow the posture alone
        Jpinv = J.T @ np.linalg.inv(J @ J.T)
        a = Jpinv @ (x_ref + u - J @ a0) + a0
        log["x"][:] = p
        log["x_des"][:] = xd
        log["f_des"][0] = self.f_desired
        log["s_task"][0] = s_f
        log["s_task"][1:] = s_m
        log["xi_task"][0] = xi_f
        log["xi_task"][1:] = xi_m
        return a, Jd * fc

    def _what(self, rank: float) -> str:
        parts = "normal, tangents" + ("" if self.orientation == "none" else
                                      " and orientation")
        return f"{parts}; normalised smallest eigenvalue of J M^-1 J^T {rank:.2g}"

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
