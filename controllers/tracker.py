r"""Sliding-mode trajectory tracking, eq. (9) of the paper, on any joints of any robot."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LoweredLaw
from scara_pin.engines.registry import law_kernel
from scara_pin.jit import inline_jit
from scara_pin.model import RobotModel
from scara_pin.solvers.setvalued import implicit_switch_kernel, solve_sgn_1d

from .base import gains
from .sliding import (
    SWITCH_UNIT,
    SlidingLaw,
    joint_error_kernel,
    sample_clock_kernel,
    seen_inertia_kernel,
    switch_explicit_kernel,
)
from .trajectory import Trajectory

__all__ = ["SlidingModeTracker", "tracker_kernel"]


@law_kernel
@inline_jit
def tracker_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                   extra):  # pragma: no cover - compiled
    """The sliding-mode tracker, eq. (9): the kernel of :class:`SlidingModeTracker`.

    ``ip = [n, switching, implicit (0 no, 1 yes, 2 solved with other laws: the kernel
    then gives s, its acceleration and its log only), estimate, joints (n),
    configuration indices (n), continuous (n)]``, ``p = [mu (n), lam (n), beta (n),
    boundary_layer]``; state (when implicit) ``t_last, s_prev, M_prev, xi_prev, p_hat,
    status``; logs ``q_des, s, xi``.
    """
    n = ip[0]
    sw = ip[1]
    J = ip[4:4 + n]
    s = work[0, :n]
    xi = work[1, :n]
    for i in range(n):
        j = J[i]
        mu, lam = p[i], p[n + i]
        de = v[j] - ref[1, i]
        s[i] = mu * joint_error_kernel(q, ip[4 + n + i], ip[4 + 2 * n + i] == 1, ref[0, i]) + de
        a[j] += ref[2, i] - mu * de - lam * s[i]
        log[lo[0] + j] = ref[0, i]
    beta = p[2 * n:3 * n]
    if ip[2] == 2:  # implicit, its switching solved with the others' (Stack, coupled)
        for i in range(n):
            log[lo[1] + J[i]] = s[i]
        return 0
    if ip[2] == 1:  # implicit: the switching solved for the predicted s (module sliding)
        has_prev = sample_clock_kernel(st, so[0], t, T)
        if has_prev < 0:
            return has_prev
        use = ip[3] == 1 and has_prev == 1
        s_prev = st[so[1]:so[1] + n]
        M_prev = st[so[2]:so[2] + n * n].reshape((n, n))
        xi_prev = st[so[3]:so[3] + n]
        p_hat = st[so[4]:so[4] + n]
        status = st[so[5]:so[5] + n]
        om = work[2, :n]
        for i in range(n):
            om[i] = 1.0 - T * p[n + i]
        # the inertia s sees inside the whole controller (seen_inertia_kernel): M_JJ on
        # joints decoupled from the others, the Schur complement W_J on a coupled arm
        W = work[8 + v.shape[0]:8 + v.shape[0] + n, :n]
        coupled = seen_inertia_kernel(M, J, W, work[7])
        if n == 1:  # in one dimension, in floats: sign and unit vector coincide
            j = J[0]
            m = W[0, 0] if coupled else M[j, j]
            if use:
                p_hat[0] = M_prev[0, 0] * (s[0] - om[0] * s_prev[0]) / T + beta[0] * xi_prev[0]
            xi[0] = solve_sgn_1d(m, m * om[0] * s[0] + T * p_hat[0], T * beta[0])[1]
            s_prev[0] = s[0]
            M_prev[0, 0] = m
            xi_prev[0] = xi[0]
        else:
            Mb = work[8:8 + n, :n]
            if coupled:
                code = implicit_switch_kernel(np.ascontiguousarray(W), np.arange(n), s,
                                              s_prev, M_prev, xi_prev, om, beta, T, use,
                                              sw == SWITCH_UNIT, status, p_hat, Mb, xi,
                                              work[3:6])
            else:
                code = implicit_switch_kernel(M, J, s, s_prev, M_prev, xi_prev, om, beta, T,
                                              use, sw == SWITCH_UNIT, status, p_hat, Mb, xi,
                                              work[3:6])
            if code < 0:
                return -1
            for i in range(n):
                s_prev[i] = s[i]
                xi_prev[i] = xi[i]
                for k in range(n):
                    M_prev[i, k] = Mb[i, k]
    else:
        switch_explicit_kernel(s, xi, sw, p[3 * n])
    for i in range(n):
        j = J[i]
        extra[j] += -beta[i] * xi[i]
        log[lo[1] + j] = s[i]
        log[lo[2] + j] = xi[i]
    return 0


class SlidingModeTracker(SlidingLaw):
    r"""Sliding-mode trajectory tracking, eq. (9) of the paper, on any joints of any robot.

    ``s = mu e + edot`` (eq. 8) with ``e = q - q_d`` (:meth:`position_error`: a
    continuous joint's angle error wrapped to (-pi, pi]) and

    .. math::  \tau = C(q,\dot q)\dot q + g(q) - \beta\,\mathrm{switch}(s)
               - M(q)(\mu \dot e + \lambda s - \ddot q_d)

    (``g`` added: erratum of eq. 1), computed as one RNEA.  See
    :mod:`scara_pin.controllers.sliding` for the discretisations.

    Parameters
    ----------
    model : RobotModel
        The controller's model of the robot (may differ from the plant's).
    trajectory : Trajectory
        Desired positions of the tracked joints (size = number of joints).
    joints : sequence of str, optional
        Tracked joints (default: all).  The law leaves the others' torques at 0.
    mu, lam, beta : float or array_like
        Positive gains (diagonal matrices of the paper), one per tracked joint.
    switching : {"unit_vector", "sign", "boundary_layer"}, optional
        ``s/||s||`` (eq. 9, default), componentwise sign, or saturation.
    boundary_layer : float, optional
        Width of the saturation for ``switching="boundary_layer"``.
    discretization : {"explicit", "implicit"}, optional
        As the paper writes it (default), or implicit (chattering-free).
    sample_time : float, optional
        The control period the law is built for.  Default: the period of the run it is
        used in (``simulate``'s ``control_period``); a run at another period is refused.
    disturbance_estimation : bool, optional
        One-sample perturbation estimate of the implicit law; default: on when implicit
        (the best practice), refused when explicit.
    """

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        joints: Sequence[str] | None = None,
        mu: Any,
        lam: Any,
        beta: Any,
        switching: str = "unit_vector",
        boundary_layer: float | None = None,
        discretization: str = "explicit",
        sample_time: float | None = None,
        disturbance_estimation: bool | None = None,
    ) -> None:
        super().__init__(
            model, joints, lam=lam, beta=beta, switching=switching,
            boundary_layer=boundary_layer, discretization=discretization,
            sample_time=sample_time, disturbance_estimation=disturbance_estimation,
        )
        self.mu = gains(mu, self.n, "mu")
        self._follow(trajectory)

    def sliding_variable(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """``s = mu e + edot`` at a state.

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
        """
        qd, vd, _ = self.trajectory(t)
        return self.mu * self.position_error(q, qd) + (v[self.sel] - vd)

    def lower_law(self, deferred: bool = False) -> LoweredLaw:
        """The tracker's kernel (:func:`tracker_kernel`) and numbers.

        Parameters
        ----------
        deferred : bool, optional
            The implicit switching is solved with other laws' (a coupled
            :class:`~scara_pin.controllers.Stack`): the kernel gives its sliding
            variable, acceleration and log, not its switching.

        Returns
        -------
        LoweredLaw
        """
        implicit = self.discretization == "implicit"
        ip = np.concatenate([[self.n, self.switching_code,
                              (2 if deferred else 1) if implicit else 0,
                              int(self.disturbance_estimation)], self.joint_arrays()])
        p = np.concatenate([self.mu, self.lam, self.beta, [self.boundary_layer or 0.0]])
        return LoweredLaw(self, tracker_kernel, self.joint_idx.astype(np.int64), p,
                          ip.astype(np.int64), needs_mass=self.discretization == "implicit",
                          reference=self.trajectory,
                          compiled_reference=self.trajectory.lower())

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law, its gains and trajectory.

        Returns
        -------
        dict
        """
        return {**super().describe(), "mu": self.mu.tolist(),
                "trajectory": self.trajectory.description}
