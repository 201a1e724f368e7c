r"""Computed-torque PD, the baseline (and the ``hold`` law of scenarios)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState
from scara_pin.errors import ModelError
from scara_pin.model import RobotModel

from .base import JointLaw, gains
from .trajectory import Trajectory

__all__ = ["ComputedTorquePD"]


class ComputedTorquePD(JointLaw):
    r"""Computed-torque PD baseline: ``tau = RNEA(q, qdot, qddot_d - Kp e - Kd edot)``.

    ``e`` is :meth:`~scara_pin.controllers.JointLaw.position_error` (a continuous joint's
    angle error wrapped to (-pi, pi]).  It has no memory; it logs ``q_des`` on its joints.

    Parameters
    ----------
    model : RobotModel
        The controller's model.
    trajectory : Trajectory
        Desired positions of the controlled joints.
    joints : sequence of str, optional
        Controlled joints (default: all).
    kp, kd : float or array_like
        Positive gains [1/s^2, 1/s].
    """

    def __init__(
        self,
        model: RobotModel,
        trajectory: Trajectory,
        *,
        joints: Sequence[str] | None = None,
        kp: Any,
        kd: Any,
    ) -> None:
        super().__init__(model, joints)
        self.kp = gains(kp, self.n, "kp")
        self.kd = gains(kd, self.n, "kd")
        if not isinstance(trajectory, Trajectory):
            raise ModelError(
                f"trajectory: expected a scara_pin.controllers.Trajectory, got {trajectory!r}")
        if trajectory.size != self.n:
            raise ModelError(f"trajectory has {trajectory.size} joints; expected {self.n}")
        self.trajectory = trajectory
        self.tracked_joints = self.joint_names
        self.log_shapes = {"q_des": (self.nv,)}

    def command(self, t: float, q: np.ndarray, v: np.ndarray, state: LawState,
                log: dict) -> tuple[np.ndarray, None]:
        """The acceleration this law asks for (no added torque).

        Parameters
        ----------
        t : float
        q, v : numpy.ndarray
        state : LawState
        log : dict of str to numpy.ndarray

        Returns
        -------
        a_ref : numpy.ndarray
        extra : None
        """
        qd, vd, ad = self.trajectory(t)
        sel = self.sel
        log["q_des"][sel] = qd
        return ad - self.kp * self.position_error(q, qd) - self.kd * (v[sel] - vd), None

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description.

        Returns
        -------
        dict
        """
        return {"law": "ComputedTorquePD", "joints": list(self.joint_names),
                "kp": self.kp.tolist(), "kd": self.kd.tolist(),
                "trajectory": self.trajectory.description}
