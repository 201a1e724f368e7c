"""Hybrid force/motion control of a frame point on a plane (:class:`HybridForceMotion`)
and its kernel.

The law is derived in :mod:`scara_pin.controllers.task`."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from scara_pin.control import LawState, LoweredLaw
from scara_pin.engines.registry import law_kernel
from scara_pin.engines.task_kinematics import jlog3_into, log3_into
from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.jit import jit
from scara_pin.model import RobotModel
from scara_pin.solvers.setvalued import implicit_switch_kernel

from .base import JointLaw, gains
from .sliding import (
    SWITCH_CODES,
    SWITCH_UNIT,
    implicit_scalar_kernel,
    integral_sliding_kernel,
    joint_error_kernel,
    sample_clock_kernel,
)
from .task import (
    FRAME_JACOBIANS,
    ORIENTATIONS,
    RANK_TOLERANCE,
    PlaneContact,
    check_options,
    estimation_flag,
    law_period,
    normal_rows,
    singular_error,
    start_task_state,
)
from .task_path import TaskPath

__all__ = ["HybridForceMotion", "hybrid_kernel"]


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
    Jp = frame[FRAME_JACOBIANS:FRAME_JACOBIANS + 3 * nv].reshape((3, nv))
    Jw = frame[FRAME_JACOBIANS + 3 * nv:FRAME_JACOBIANS + 6 * nv].reshape((3, nv))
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
    depth, rate, nb = normal_rows(frame, p, v, Jd)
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
                                  st[so[14]:so[14] + m], Mb, xi_m, np.empty((3, m))) < 0:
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
        check_options(switching, discretization, ("unit_vector", "sign"))
        if orientation not in ORIENTATIONS:
            raise ModelError(f"orientation={orientation!r}; expected one of "
                             f"{list(ORIENTATIONS)}")
        self.contact = PlaneContact(model, frame, offset, plane_point, normal, k)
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
        self.period = law_period(sample_time)
        self.needs_period = implicit
        self.disturbance_estimation = estimation_flag(disturbance_estimation, implicit)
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
        return start_task_state(super().initial_state(period), self)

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
        return singular_error(t, self.frame, q, self._what())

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
