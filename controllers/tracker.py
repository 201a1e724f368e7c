r"""Sliding-mode trajectory tracking, eq. (9) of the paper, on any joints of any robot."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState
from scara_pin.engine import LAW_SLIDING, LoweredLaw
from scara_pin.errors import ModelError
from scara_pin.model import RobotModel

from .base import gains
from .sliding import SlidingLaw
from .trajectory import Trajectory

__all__ = ["SlidingModeTracker"]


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
        if not isinstance(trajectory, Trajectory):
            raise ModelError(
                f"trajectory: expected a scara_pin.controllers.Trajectory, got {trajectory!r}")
        if trajectory.size != self.n:
            raise ModelError(
                f"trajectory has {trajectory.size} joints; expected {self.n} "
                f"(the tracked joints {list(self.joint_names)})"
            )
        self.trajectory = trajectory
        self.tracked_joints = self.joint_names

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

    def surface(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
                log: dict) -> tuple[np.ndarray, np.ndarray, None]:
        """Sliding variable (eq. 8) and the acceleration of eq. (9).

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        s : numpy.ndarray
        a_ref : numpy.ndarray
            ``qdd_d - mu edot - lam s``.
        tau_ff : None
        """
        qd, vd, ad = self.trajectory(t)
        sel = self.sel
        de = v[sel] - vd
        s = self.mu * self.position_error(q, qd) + de
        a_ref = ad - self.mu * de - self.lam * s
        log["q_des"][sel] = qd
        return s, a_ref, None

    def lower_law(self) -> LoweredLaw | str:
        """The tracker as arrays for the compiled engine (:mod:`scara_pin.engine`).

        Returns
        -------
        LoweredLaw or str
        """
        return self._lowered(LAW_SLIDING, np.concatenate([self.mu, self.lam, self.beta]),
                             self.trajectory)

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description of the law, its gains and trajectory.

        Returns
        -------
        dict
        """
        return {**super().describe(), "mu": self.mu.tolist(),
                "trajectory": self.trajectory.description}
