r"""Integral sliding-mode force regulation of a joint on a spring, eqs. (16)–(18)."""

from __future__ import annotations

from typing import Any

import numpy as np

from scara_pin.control import LawState
from scara_pin.engine import LAW_FORCE, LoweredLaw
from scara_pin.errors import ModelError
from scara_pin.model import RobotModel

from .base import gains
from .sliding import SlidingLaw

__all__ = ["IntegralSlidingModeForce", "integral_sliding"]


def integral_sliding(state: LawState, t: float, d: float, dd: float, ftilde: float,
                     mu: float, gamma: float, s0: float | None) -> float:
    r"""The integral sliding variable (17), ``s = mu d + d_dot + gamma int (f_c - f_d) dt``.

    The integral lives in ``state["integral"]`` (NaN: not started).  At the first sample
    it is set so that ``s = s0`` (0 when ``s0`` is None); it then advances by the
    rectangle rule, ``(t - t_prev) * ftilde_prev``, with ``state["t_prev"]`` and
    ``state["ftilde_prev"]`` (updated here).

    Parameters
    ----------
    state : LawState
    t : float
    d, dd : float
        The constrained coordinate and its rate.
    ftilde : float
        ``f_c - f_d`` now.
    mu, gamma : float
    s0 : float or None

    Returns
    -------
    float
    """
    integral = state["integral"]
    if np.isnan(integral):
        integral[()] = 0.0 if s0 is None else (s0 - mu * d - dd) / gamma
    else:
        integral[()] = float(integral) + (t - float(state["t_prev"])) * float(
            state["ftilde_prev"])
    state["t_prev"][()] = t
    state["ftilde_prev"][()] = ftilde
    return mu * d + dd + gamma * float(integral)


class IntegralSlidingModeForce(SlidingLaw):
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
        self._lam0 = float(self.lam[0])
        self.log_shapes = {**self.log_shapes, "f_des": (1,)}
        # the integral of (17) and the rectangle rule's last sample; NaN: not started
        self.state_shapes = {**self.state_shapes, "integral": (), "t_prev": (),
                             "ftilde_prev": ()}

    def initial_state(self, period: float) -> LawState:
        """Fresh memory: the integral not started yet (NaN), plus the sliding law's.

        Parameters
        ----------
        period : float

        Returns
        -------
        LawState
        """
        state = super().initial_state(period)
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

    def surface(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
                log: dict) -> tuple[np.ndarray, float, float]:
        """Sliding variable (17) and the acceleration and feed-forward of law (18).

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        s : numpy.ndarray, shape (1,)
        a_ref : float
        tau_ff : float
            The spring force ``f_c``.
        """
        d = float(q[self._iq])
        dd = float(v[self._iv])
        fc = self.spring_force(d)
        ftilde = fc - self.f_desired
        mu = float(self.mu[0])
        s = integral_sliding(state, t, d, dd, ftilde, mu, self.gamma, self.s0)
        a_ref = -(self._lam0 * s + self.gamma * ftilde + mu * dd)
        log["q_des"][self.sel] = self.d_desired
        log["f_des"][0] = self.f_desired
        return np.array([s]), a_ref, fc

    def lower_law(self) -> LoweredLaw | str:
        """The force law as arrays for the compiled engine (:mod:`scara_pin.engine`).

        Returns
        -------
        LoweredLaw or str
        """
        params = np.array([self.mu[0], self.lam[0], self.beta[0], self.gamma, self.k,
                           self.d0, self.f_desired,
                           np.nan if self.s0 is None else self.s0, self.d_desired])
        return self._lowered(LAW_FORCE, params, iq=self._iq)

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law and its gains.

        Returns
        -------
        dict
        """
        return {**super().describe(), "mu": self.mu.tolist(), "gamma": self.gamma,
                "k": self.k, "d0": self.d0, "f_desired": self.f_desired, "s0": self.s0}
