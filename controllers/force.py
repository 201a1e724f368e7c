r"""Integral sliding-mode force regulation of a joint on a spring, eqs. (16)–(18)."""

from __future__ import annotations

from typing import Any

import numpy as np

from scara_pin.control import LawState, LoweredLaw
from scara_pin.engines.registry import law_kernel
from scara_pin.errors import ModelError
from scara_pin.jit import inline_jit
from scara_pin.model import RobotModel

from .base import gains
from .sliding import (
    SWITCH_BOUNDARY,
    SWITCH_UNIT,
    SlidingLaw,
    implicit_scalar_kernel,
    integral_sliding_kernel,
    sample_clock_kernel,
    seen_inertia_kernel,
)

__all__ = ["ForceAxis", "IntegralSlidingModeForce", "force_kernel"]


@law_kernel
@inline_jit
def force_kernel(t, T, q, v, M, Minv, ref, frame, p, ip, st, so, log, lo, work, a,
                 extra):  # pragma: no cover - compiled
    """The integral sliding-mode force law, eqs. (16)-(18): the kernel of
    :class:`IntegralSlidingModeForce`.

    ``ip = [switching, implicit (2: solved with other laws, as the tracker's), estimate,
    velocity index, configuration index]``,
    ``p = [mu, lam, beta, gamma, k, d0, f_desired, s0 (NaN: none), d_desired,
    boundary_layer]``; state ``integral, t_prev, ftilde_prev`` (then, when implicit,
    ``t_last, s_prev, M_prev, xi_prev, p_hat, status``); logs ``q_des, s, xi, f_des``.
    """
    iv = ip[3]
    mu, lam, beta, gamma = p[0], p[1], p[2], p[3]
    k, d0, fd = p[4], p[5], p[6]
    d = q[ip[4]]
    dd = v[iv]
    fc = 0.5 * k * (d - d0 + abs(d - d0))  # eq. (16), the controller's model
    ftilde = fc - fd
    s = integral_sliding_kernel(st, so, 0, t, d, dd, ftilde, mu, gamma, p[7])
    a_ref = -(lam * s + gamma * ftilde + mu * dd)
    if ip[1] == 2:  # implicit, its switching solved with the others' (Stack, coupled)
        a[iv] += a_ref
        extra[iv] += fc
        log[lo[0] + iv] = p[8]
        log[lo[1] + iv] = s
        log[lo[3]] = fd
        return 0
    if ip[1] == 1:
        has_prev = sample_clock_kernel(st, so[3], t, T)
        if has_prev < 0:
            return has_prev
        W = work[8 + v.shape[0]:9 + v.shape[0], :1]  # the inertia d sees (sliding.py)
        m = W[0, 0] if seen_inertia_kernel(M, ip[3:4], W, work[7]) else M[iv, iv]
        xi = implicit_scalar_kernel(m, s, st, so, 4, beta, 1.0 - T * lam, T,
                                    ip[2] == 1 and has_prev == 1)
    elif ip[0] == SWITCH_BOUNDARY:
        xi = min(1.0, max(-1.0, s / p[9]))
    elif ip[0] == SWITCH_UNIT:
        xi = s / abs(s) if s != 0.0 else 0.0
    else:
        xi = 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    a[iv] += a_ref
    extra[iv] += -beta * xi + fc
    log[lo[0] + iv] = p[8]
    log[lo[1] + iv] = s
    log[lo[2] + iv] = xi
    log[lo[3]] = fd
    return 0


class ForceAxis:
    """The paper's force axis (eqs. 16-18), shared by the force laws on a joint.

    The joint presses a unilateral spring ``f = k max(d - d0, 0)``; the sliding variable is
    ``s = mu d + d_dot + gamma * integral of (f_c - f_d)`` (rectangle rule, eq. 17).  A
    law mixes this class in before its algorithm's base class.
    """

    def _press(self, model: RobotModel, joint: str, mu: Any, gamma: Any, k: Any, d0: Any,
               f_desired: Any, s0: Any, algorithm_shapes: dict[str, tuple[int, ...]]
               ) -> None:
        """Check and keep the force axis's numbers; declare its state and log."""
        self.mu = gains(mu, 1, "mu")
        self.gamma = float(gains(gamma, 1, "gamma")[0])
        self.k = float(gains(k, 1, "k")[0])
        self.d0 = float(gains(d0, 1, "d0", positive=False)[0])
        self.f_desired = float(gains(f_desired, 1, "f_desired")[0])
        self.s0 = None if s0 is None else float(gains(s0, 1, "s0", positive=False)[0])
        kind = model.joint_kinds[joint]
        if kind == "continuous":
            raise ModelError(
                f"joint {joint!r} of the force law is {kind}; expected a prismatic or "
                "revolute joint (the spring acts on its position, which a continuous joint "
                "does not bound)"
            )
        self.joint = joint
        jid = model.pin_model.getJointId(joint)
        self._iq = int(model.pin_model.joints[jid].idx_q)
        self._iv = int(self.joint_idx[0])
        self.d_desired = self.d0 + self.f_desired / self.k
        self.force_objective = (joint, self.f_desired)
        self.log_shapes = {**self.log_shapes, "f_des": (1,)}
        # the integral of (17) and the rectangle rule's last sample (NaN: not started),
        # then the algorithm's memory
        self.state_shapes = {"integral": (), "t_prev": (), "ftilde_prev": (),
                             **algorithm_shapes}

    def initial_state(self, period: float) -> LawState:
        """Fresh memory: the integral not started yet (NaN), plus the algorithm's.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
        """
        state = super().initial_state(period)  # type: ignore[misc]
        state["integral"][()] = np.nan
        return state

    def spring_force(self, d: float) -> float:
        """The controller's model of the spring, eq. (16).

        Parameters
        ----------
        d : float

        Returns
        -------
        float
        """
        return 0.5 * self.k * (d - self.d0 + abs(d - self.d0))


class IntegralSlidingModeForce(ForceAxis, SlidingLaw):
    r"""Integral sliding-mode force regulation of one joint on a spring, eqs. (16)–(18).

    .. math::

        s_4 = \mu_4 d + \dot d + \gamma \int_0^t (f_c(d) - f_d)\,dt, \qquad
        \tau_4 = f_c - \beta_4\,\mathrm{sign}(s_4)
                 - m_3 (g + \lambda_4 s_4 + \gamma (f_c - f_d) + \mu_4 \dot d)

    with ``f_c = k (d - d0)`` for ``d >= d0`` (eq. 16).  In general form the bracket is
    one RNEA (``m_3`` is ``M_jj``, ``-m_3 g`` the joint's gravity term).  The integral is
    declared state (``state["integral"]``): at a run's first sample it is set so that
    ``s_4 = s0``; it then advances by the rectangle rule over each sample.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    joint : str
        The joint pressing on the spring (``"d1"``), prismatic or revolute (a continuous
        joint is refused).
    k, d0 : float
        Spring stiffness and rest position (known to the controller, as in the paper).
    f_desired : float
        Desired contact force ``f_d`` > 0 [N].
    mu, lam, beta, gamma : float
        Positive gains.
    s0 : float, optional
        Initial value of the sliding variable (the paper's ``s_4(0) = 0.1``); default: the
        integral starts at 0.
    switching, boundary_layer, discretization, sample_time, disturbance_estimation
        As in :class:`~scara_pin.controllers.SlidingModeTracker` (``"sign"`` by default,
        as eq. 18; in one dimension ``unit_vector`` is the same).
    """

    def __init__(
        self,
        model: RobotModel,
        *,
        joint: str,
        k: float,
        d0: float,
        f_desired: float,
        mu: float,
        lam: float,
        beta: float,
        gamma: float,
        s0: float | None = None,
        switching: str = "sign",
        boundary_layer: float | None = None,
        discretization: str = "explicit",
        sample_time: float | None = None,
        disturbance_estimation: bool | None = None,
    ) -> None:
        super().__init__(
            model, [joint], lam=lam, beta=beta, switching=switching,
            boundary_layer=boundary_layer, discretization=discretization,
            sample_time=sample_time, disturbance_estimation=disturbance_estimation,
        )
        self._press(model, joint, mu, gamma, k, d0, f_desired, s0, self.implicit_shapes)

    def lower_law(self, deferred: bool = False) -> LoweredLaw:
        """The force law's kernel (:func:`force_kernel`) and numbers.

        Parameters
        ----------
        deferred : bool, optional
            The implicit switching is solved with other laws' (a coupled
            :class:`~scara_pin.controllers.Stack`).

        Returns
        -------
        LoweredLaw
        """
        implicit = self.discretization == "implicit"
        ip = np.array([self.switching_code, (2 if deferred else 1) if implicit else 0,
                       int(self.disturbance_estimation), self._iv, self._iq], dtype=np.int64)
        p = np.array([self.mu[0], self.lam[0], self.beta[0], self.gamma, self.k, self.d0,
                      self.f_desired, np.nan if self.s0 is None else self.s0,
                      self.d_desired, self.boundary_layer or 0.0])
        return LoweredLaw(self, force_kernel, np.array([self._iv], dtype=np.int64), p, ip,
                          needs_mass=self.discretization == "implicit")

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law and its gains.

        Returns
        -------
        dict
        """
        return {**super().describe(), "mu": self.mu.tolist(), "gamma": self.gamma,
                "k": self.k, "d0": self.d0, "f_desired": self.f_desired, "s0": self.s0}
