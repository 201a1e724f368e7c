"""The paper's force law along a contact normal (:class:`TaskSpaceForce`) and its kernel.

The law is derived in :mod:`scara_pin.controllers.task`."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState, LoweredLaw
from scara_pin.engines.dynamics import cholesky_into, cholesky_solve_into
from scara_pin.engines.registry import law_kernel
from scara_pin.errors import ModelError, ScaraPinError
from scara_pin.jit import jit
from scara_pin.model import RobotModel

from .base import JointLaw, gains
from .sliding import (
    SWITCH_BOUNDARY,
    SWITCH_CODES,
    implicit_scalar_kernel,
    integral_sliding_kernel,
    sample_clock_kernel,
    seen_inertia_kernel,
)
from .task import (
    RANK_TOLERANCE,
    PlaneContact,
    check_options,
    estimation_flag,
    law_period,
    normal_rows,
    singular_error,
    start_task_state,
)

__all__ = ["TaskSpaceForce", "task_force_kernel"]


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
    depth, rate, nb = normal_rows(frame, p, v, Jd)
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
    # the inertia the law's joints see inside the whole controller: M_FF, or on joints
    # coupled to the others' the Schur complement W_F = ((M^-1)_FF)^-1 (sliding.py)
    W = work[8 + v.shape[0]:8 + v.shape[0] + n, :n]
    coupled = seen_inertia_kernel(M, J, W, work[7])
    if n == 1:
        w[0] = JF[0] / (W[0, 0] if coupled else M[J[0], J[0]])
    else:  # W_F^-1 J_F^T
        MF = np.empty((n, n))
        for i in range(n):
            for k in range(n):
                MF[i, k] = W[i, k] if coupled else M[J[i], J[k]]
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
        check_options(switching, discretization, ("sign", "unit_vector", "boundary_layer"))
        if switching == "boundary_layer":
            if boundary_layer is None or not (boundary_layer > 0
                                              and math.isfinite(boundary_layer)):
                raise ModelError("switching='boundary_layer' needs boundary_layer > 0")
            if discretization == "implicit":
                raise ModelError("discretization='implicit' solves the set-valued switch "
                                 "exactly; use switching='sign' with it")
        self.contact = PlaneContact(model, frame, offset, plane_point, normal, k)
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
        self.period = law_period(sample_time)
        self.needs_period = implicit
        self.disturbance_estimation = estimation_flag(disturbance_estimation, implicit)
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
        return start_task_state(super().initial_state(period), self)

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
        return singular_error(t, self.frame, q, f"the joints {list(self.joint_names)} cannot "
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
