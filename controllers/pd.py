r"""Computed-torque PD, the baseline (and the ``hold`` law of scenarios)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from scara_pin.control import LawState
from scara_pin.engine import LAW_PD, LoweredLaw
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

    def lower_law(self) -> LoweredLaw | str:
        """The PD as arrays for the compiled engine (:mod:`scara_pin.engine`).

        Returns
        -------
        LoweredLaw or str
        """
        traj = self.trajectory.lower()
        if isinstance(traj, str):
            return f"ComputedTorquePD: {traj} is not compiled"
        return LoweredLaw(LAW_PD, np.asarray(self.joint_idx, dtype=np.int64),
                          np.concatenate([self.kp, self.kd]), traj)

    def describe(self) -> dict[str, Any]:
        """A JSON-serialisable description.

        Returns
        -------
        dict
        """
        return {"law": "ComputedTorquePD", "joints": list(self.joint_names),
                "kp": self.kp.tolist(), "kd": self.kd.tolist(),
                "trajectory": self.trajectory.description}
